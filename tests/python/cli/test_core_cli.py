"""`flexarm shaper` and `flexarm filter`: JSON contract and one-line errors."""
import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.signal as ss

from flexarm import cli
from flexarm.binding import core
from flexarm_protocol.generated import TICK_S
from flexarm.twins import signal as ref


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_shaper_json_contract(capsys):
    rc, out, err = run_cli(capsys, "shaper", "--mode", "1.07:0.11", "--mode", "2.33:0.065", "--impulses", "2", "--json")
    assert rc == 0 and err == ""
    obj = json.loads(out)
    assert out.count("\n") == 1
    assert len(obj["ticks"]) == len(obj["times_s"]) == len(obj["amplitudes"]) == 4
    assert sum(obj["amplitudes_q30"]) == 2**30
    assert obj["times_s"] == pytest.approx([t * TICK_S for t in obj["ticks"]], abs=1e-12)
    assert obj["amplitudes"] == [a / 2**30 for a in obj["amplitudes_q30"]]
    times, amps = ref.shaper([(70124 / 65536, round(0.11 * 2**30) / 2**30),
                              (round(2.33 * 65536) / 65536, round(0.065 * 2**30) / 2**30)], 2)
    assert obj["amplitudes"] == pytest.approx(amps, abs=3e-9)


def test_shaper_dt_and_types(capsys):
    rc, out, _ = run_cli(capsys, "shaper", "--mode", "2:0", "--type", "zvd", "--dt", "0.0005", "--json")
    obj = json.loads(out)
    assert rc == 0 and obj["ticks"] == [0, 500, 1000] and obj["dt_s"] == 0.0005
    assert obj["impulses_per_mode"] == 3
    rc, out, _ = run_cli(capsys, "shaper", "--mode", "2:0", "--impulses", "3")
    assert rc == 0 and "tick" in out


@pytest.mark.parametrize("typ,count", [("zv", 2), ("zvd", 3), ("mzv", 3), ("ei", 3), ("2hump_ei", 4),
                                       ("3hump_ei", 5)])
def test_shaper_each_type_json(capsys, typ, count):
    """--json as before plus design_times_s (before rounding to ticks), amplitudes (one per
    designed impulse) and the robustness figures: V at -20, -10, +10, +20 % frequency error."""
    rc, out, err = run_cli(capsys, "shaper", "--type", typ, "--mode", "2.5:0.1", "--json")
    assert rc == 0 and err == ""
    obj = json.loads(out)
    assert obj["type"] == typ and obj["impulses_per_mode"] == count
    assert len(obj["design_times_s"]) == len(obj["amplitudes"]) == len(obj["ticks"]) == count
    times, amps = ref.shaper_mode(round(2.5 * 65536) / 65536, round(0.1 * 2**30) / 2**30, None, typ)
    assert obj["design_times_s"] == pytest.approx(times, abs=1e-8)
    assert obj["amplitudes"] == pytest.approx(amps, abs=1e-8)
    (r,) = obj["robustness"]
    assert r["frequency_error"] == [-0.2, -0.1, 0.1, 0.2] and len(r["residual_vibration"]) == 4
    assert all(0 <= v < 1 for v in r["residual_vibration"])
    assert r["residual_at_design_unrounded"] < (0.053 if "ei" in typ else 1e-6)
    assert obj["duration_s"] == obj["ticks"][-1] / 1000


def test_shaper_plot_and_compare(tmp_path, capsys):
    png = tmp_path / "v.png"
    rc, out, _ = run_cli(capsys, "shaper", "--type", "ei", "--mode", "1.07:0.11", "--mode", "2.33:0.065",
                         "--plot", str(png), "--compare", "--json")
    assert rc == 0
    obj = json.loads(out)
    assert obj["plot"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(obj["compare"]) == {"zv", "zvd", "mzv", "2hump_ei", "3hump_ei"}
    # robustness ranks as published: over +-20 % the EI family keeps V lower than ZV
    worst = {k: max(max(r["residual_vibration"]) for r in v["robustness"]) for k, v in obj["compare"].items()}
    mine = max(max(r["residual_vibration"]) for r in obj["robustness"])
    assert worst["3hump_ei"] < worst["zvd"] < worst["zv"] and mine < worst["zv"]
    assert obj["compare"]["3hump_ei"]["duration_s"] > obj["compare"]["zv"]["duration_s"]
    # a type that refuses the modes is listed with its reason
    rc, out, _ = run_cli(capsys, "shaper", "--type", "zv", "--mode", "2:0.35", "--compare", "--json")
    c = json.loads(out)["compare"]
    assert "refused" in c["2hump_ei"] and "refused" in c["3hump_ei"] and "robustness" in c["ei"]


@pytest.mark.parametrize("argv,needle", [
    (["--mode", "abc:0.1", "--impulses", "2"], "must be a number"),
    (["--mode", "2.0", "--impulses", "2"], "F:ZETA"),
    (["--mode", "2:nan", "--impulses", "2"], "finite"),
    (["--mode", "2:0.995", "--impulses", "2"], "out of range"),
    (["--mode=-2:0.1", "--impulses", "2"], "out of range"),
    (["--mode", "300:0.1", "--impulses", "2"], "out of range"),
    (["--mode", "0.05:0.1", "--impulses", "2"], "history"),
    (["--mode", "2:0.1", "--impulses", "two"], "integer"),
    (["--mode", "2:0.1", "--impulses", "1"], "impulse count"),
    (["--mode", "2:0.1", "--impulses", "2", "--dt", "0"], "--dt"),
    (["--mode", "2:0.1", "--impulses", "2", "--dt", "x"], "--dt"),
    (["--mode", "2:0.1"], "needs --impulses"),
    (["--mode", "2:0.1", "--type", "zv", "--impulses", "2"], "--impulses applies to --type nimpulse only"),
    (["--mode", "2:0.45", "--type", "ei"], "out of range for ei"),
    (["--mode", "2:0.25", "--type", "3hump_ei"], "[0, 0.2]"),
    (["--mode", "2:0.1", "--type", "ei", "--compare"], "--compare goes with"),
])
def test_shaper_bad_input_one_line(capsys, argv, needle):
    rc, out, err = run_cli(capsys, "shaper", *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and needle in err


def test_filter_json_and_csv(tmp_path, capsys):
    x = 3.0 * np.sin(2 * np.pi * 1.5 * np.arange(3000) / 1000) + 0.5 * np.sin(2 * np.pi * 60 * np.arange(3000) / 1000)
    inp = tmp_path / "in.csv"
    inp.write_text("# tip acceleration, m/s^2\n" + "\n".join(f"{v:.9f}" for v in x) + "\n")
    outp = tmp_path / "out.csv"
    rc, out, err = run_cli(capsys, "filter", "--order", "8", "--cutoff", "7", "--fs", "1000",
                           "--input", str(inp), "--output", str(outp), "--json")
    assert rc == 0 and err == ""
    obj = json.loads(out)
    assert obj["n_samples"] == 3000 and obj["output_csv"] == str(outp)
    y = np.loadtxt(outp)
    q = obj["q_format"]
    raw = np.round(np.round(x, 9) * 2**q)
    sos = core.sos_to_float(obj["sections_q30"])
    zi = ss.sosfilt_zi(sos) * raw[0]
    yr, _ = ss.sosfilt(sos, raw, zi=zi)
    assert np.max(np.abs(y - yr / 2**q)) < 1e-6
    # the 60 Hz part is gone (> 60 dB down), the 1.5 Hz part passes (amplitude ~3)
    k = np.arange(1000, 3000)
    def amplitude(sig, f):
        return 2 * abs(np.mean(sig[1000:] * np.exp(-2j * np.pi * f * k / 1000)))
    assert amplitude(y, 60.0) < 0.5e-3
    assert amplitude(y, 1.5) == pytest.approx(3.0, rel=0.01)


@pytest.mark.parametrize("content,extra,needle", [
    ("", [], "no samples"),
    ("# only a comment\n\n", [], "no samples"),
    ("1.0\nfoo\n", [], ":2: sample must be a number"),
    ("1.0,2.0\n", [], "one column"),
    ("1.0\ninf\n", [], "finite"),
    ("1.0\n", ["--order", "0"], "out of range"),
    ("1.0\n", ["--cutoff", "0.5"], "out of range"),
    ("1.0\n", ["--cutoff", "abc"], "must be a number"),
    ("1.0\n", ["--fs", "1e3"], "integer"),
    ("1e300\n", [], "does not fit"),
])
def test_filter_bad_input_one_line(tmp_path, capsys, content, extra, needle):
    inp = tmp_path / "in.csv"
    inp.write_text(content)
    base = {"--order": "4", "--cutoff": "7", "--fs": "1000"}
    for k, v in zip(extra[::2], extra[1::2]):
        base[k] = v
    argv = ["filter", "--input", str(inp)] + [a for kv in base.items() for a in kv]
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and needle in err


def test_real_process_exit_status(tmp_path):
    empty = tmp_path / "e.csv"
    empty.write_text("")
    p = subprocess.run([sys.executable, "-m", "flexarm.cli", "filter", "--order", "8", "--cutoff", "7", "--fs", "1000",
                        "--input", str(empty)], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and p.stdout == ""
