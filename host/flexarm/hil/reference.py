"""SIL traces computed on this machine's own CPU, outside the HIL VM, for the HIL tier to
compare its runs with (`make hil-reference`, which `make test-hil` runs first).

Why: a HIL test that computes its SIL trace inside the VM compares the VM's CPU with
itself; the claim is that `flexarm sim` on the user's machine and the firmware over vcan in
the VM (QEMU TCG, another CPU) give the same bits. So the SIL side is computed here, before
the VM boots, and read by the test over the VM's 9p root.

    python -m flexarm.hil.reference [--out DIR] [NAME...]

writes DIR/NAME.csv (the `flexarm sim --trace` of the scenario) and DIR/NAME.json:
its argv, its metrics, the digest of every input the trace depends on (the plant, the host package, the
protocol, the firmware's node library), and the machine it ran on (CPU model, `hil path`:
"host"). A test takes a reference only when the digest of the inputs it sees is the same
(`check()`), else it fails with the reason; run inside the HIL VM this refuses (exit 2).
"""
import argparse
import contextlib
import hashlib
import io
import json
import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
DEFAULT_DIR = ROOT / "build" / "hil" / "reference"

# name -> `flexarm sim` arguments (the trace goes to DIR/NAME.csv)
SCENARIOS = {
    # Hillsley-Yurkovich section 5.2: the two-link composite move, the whole 3 s run
    "hy52_composite_3s": ["--plant", "two_link", "--controller", "composite", "--move", "45,90", "--duration", "3"],
}

# what a SIL trace is a function of (besides the CPU, which it must not be)
INPUT_GLOBS = ("sim_plant/*.py", "sim_plant/*.c", "host/flexarm/**/*.py", "protocol/flexarm_protocol/**/*.py",
               "protocol/*.toml", "protocol/*.dbc", "build/host/libflexarm_node.so")


def inputs_digest(root=ROOT):
    """sha256 over the relative paths and contents of every input file (sorted)."""
    root = Path(root)
    h = hashlib.sha256()
    files = sorted({p for g in INPUT_GLOBS for p in root.glob(g) if p.is_file() and "__pycache__" not in p.parts})
    for p in files:
        h.update(str(p.relative_to(root)).encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def write(names=None, out_dir=DEFAULT_DIR):
    """Run the scenarios with `flexarm sim` in this process; returns the paths written."""
    from flexarm.cli import main as flexarm_main
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    digest = inputs_digest()
    written = []
    for name in names or sorted(SCENARIOS):
        if name not in SCENARIOS:
            raise SystemExit(f"flexarm.hil.reference: unknown scenario {name!r} (known: {', '.join(SCENARIOS)})")
        csv = out_dir / f"{name}.csv"
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            status = flexarm_main(["sim", *SCENARIOS[name], "--trace", str(csv), "--json"])
        if status:
            raise SystemExit(f"flexarm.hil.reference: flexarm sim for {name} exited {status}")
        meta = {"scenario": name, "argv": ["flexarm", "sim", *SCENARIOS[name]], "inputs_sha256": digest,
                "metrics": json.loads(out.getvalue())["metrics"],
                "cpu_model": cpu_model(), "machine": platform.machine(), "hil_path": "host",
                "python": platform.python_version()}
        (out_dir / f"{name}.json").write_text(json.dumps(meta, indent=1) + "\n")
        written.append(csv)
    return written


def check(name, out_dir=DEFAULT_DIR):
    """(trace path, metadata) of a reference the inputs seen here match; ValueError with the
    reason (missing, stale, computed inside the VM) otherwise."""
    out_dir = Path(out_dir)
    csv, meta_path = out_dir / f"{name}.csv", out_dir / f"{name}.json"
    if not csv.is_file() or not meta_path.is_file():
        raise ValueError(f"no host SIL reference {csv}: run `make hil-reference` (outside the VM) first")
    meta = json.loads(meta_path.read_text())
    if meta.get("hil_path") != "host":
        raise ValueError(f"{meta_path}: not computed on the host ({meta.get('hil_path')!r})")
    if meta.get("inputs_sha256") != inputs_digest():
        raise ValueError(f"{meta_path}: stale (the plant, host package, protocol or node library changed "
                         "since): run `make hil-reference` again")
    return csv, meta


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.hil.reference", description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(DEFAULT_DIR), help="directory (default build/hil/reference)")
    p.add_argument("names", nargs="*", help=f"scenarios (default all: {', '.join(SCENARIOS)})")
    args = p.parse_args(argv)
    if os.environ.get("FLEXARM_HIL_PATH") == "vm":
        sys.stderr.write("flexarm.hil.reference: inside the HIL VM; the reference is the host CPU's: "
                         "run it outside (make hil-reference)\n")
        return 2
    for path in write(args.names, args.out):
        print(f"hil-reference: {path} ({cpu_model()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
