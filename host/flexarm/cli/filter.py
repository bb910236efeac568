"""`flexarm filter`: run the firmware's fixed-point Butterworth over a column of samples."""
import math
import sys

import numpy as np

from flexarm.binding import core
from flexarm_protocol.cli import number, print_json
from flexarm_protocol.cli import UsageError

HELP = "filter one column of samples (physical units) with the firmware's fixed-point Butterworth"


def add_arguments(p):
    p.add_argument("--order", required=True, metavar="N", help="filter order 1..8")
    p.add_argument("--cutoff", required=True, metavar="HZ", help="-3 dB frequency in Hz, fs/1000 .. fs/4")
    p.add_argument("--fs", required=True, metavar="HZ", help="sample rate in Hz (integer)")
    p.add_argument("--input", metavar="CSV", help="one column of samples, physical units (default: stdin); "
                   "blank lines and lines starting with # are ignored; the filter starts at rest at the first sample")
    p.add_argument("--output", metavar="CSV", help="write the filtered column here (default: stdout, "
                   "or the 'output' field with --json)")
    p.add_argument("--q", metavar="BITS", help="fractional bits of the int32 samples (default: the largest "
                   "that leaves 2x headroom over the input peak)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _int(text, what):
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"{what} must be an integer, got {text!r}") from None


def read_column(stream, name):
    values = []
    for lineno, line in enumerate(stream, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        if "," in text or ";" in text or "\t" in text:
            raise UsageError(f"{name}:{lineno}: expected one column, got {text!r}")
        values.append(number(text, f"{name}:{lineno}: sample"))
    if not values:
        raise UsageError(f"{name}: no samples (empty input)")
    return np.array(values)


def choose_q(peak):
    """Largest Q in [0, 30] with 2 * peak < 2^31 / 2^Q (headroom for the filter's overshoot)."""
    if peak == 0:
        return 30
    q = int(math.floor(math.log2(2**31 / (2.0 * peak))))
    return max(0, min(30, q))


def run(args):
    order = _int(args.order, "--order")
    cutoff = number(args.cutoff, "--cutoff")
    fs = _int(args.fs, "--fs")
    if not 1 <= order <= 8:
        raise UsageError(f"--order {order} out of range 1..8")
    if not 1 <= fs <= 100000:
        raise UsageError(f"--fs {fs} out of range 1..100000 Hz")
    if not fs / 1000 <= cutoff <= fs / 4:
        raise UsageError(f"--cutoff {cutoff:g} Hz out of range [fs/1000, fs/4] = [{fs / 1000:g}, {fs / 4:g}]")
    if args.input:
        try:
            with open(args.input, encoding="utf-8") as fh:
                x = read_column(fh, args.input)
        except OSError as exc:
            raise UsageError(f"cannot read {args.input}: {exc.strerror}") from None
    else:
        x = read_column(sys.stdin, "stdin")
    peak = float(np.max(np.abs(x)))
    q = choose_q(peak) if args.q is None else _int(args.q, "--q")
    if not 0 <= q <= 30:
        raise UsageError(f"--q {q} out of range 0..30")
    if peak * 2**q >= 2**31:
        raise UsageError(f"sample magnitude {peak:g} does not fit int32 in Q{q}")
    raw = np.round(x * 2**q).astype(np.int64)
    f = core.Butter(int(raw[0]))
    try:
        f.configure(order, cutoff, fs)
    except core.ButterError as exc:
        raise UsageError(f"filter refused (code {exc.code}): {exc}") from None
    y = f.run(raw).astype(np.float64) / 2**q
    lines = "".join(f"{v:.10g}\n" for v in y)
    if args.output:
        try:
            with open(args.output, "w", encoding="utf-8") as fh:
                fh.write(lines)
        except OSError as exc:
            raise UsageError(f"cannot write {args.output}: {exc.strerror}") from None
    if args.json:
        out = {"order": order, "cutoff_hz": cutoff, "fs_hz": fs, "q_format": q, "n_samples": int(len(y)),
               "sections_q30": [list(s) for s in f.sections]}
        if args.output:
            out["output_csv"] = args.output
        else:
            out["output"] = [float(v) for v in y]
        print_json(out)
    elif not args.output:
        sys.stdout.write(lines)
    return 0
