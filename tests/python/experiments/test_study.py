"""Studies (flexarm.experiments.study, `flexarm sweep`): points, refusals before anything runs,
rows equal to `flexarm sim`, the same table whatever the workers, failed runs as rows,
interrupt and resume, Parquet, the plot. Short runs (a few tenths of a simulated second)."""
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from flexarm.experiments import metrics, scenario, study as st
from flexarm import sil
from flexarm_cli import in_process
from flexarm_protocol.cli import UsageError

BASE = ["--plant", "two_link", "--controller", "composite", "--move", "45,90"]
# two keys each valid alone; shaper.f1_hz=0.3 with 4 impulses is a shaper the firmware
# refuses (ctl_configure -8): that run fails, the others do not
FAILING_GRID = ["--grid", "shaper.f1_hz=0.3,0.7", "--grid", "shaper.impulses=2,4"]


def sweep(*args):
    return in_process("sweep", *BASE, *map(str, args))


def table(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def one_line_refusal(r, *words):
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("flexarm sweep: error: "), r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


# ---- the study's points --------------------------------------------------------------------

def test_grid_is_the_product_in_order_last_key_fastest():
    s = st.make_study("two_link", "composite", "45,90", 0.1, {},
                      grid=["plant.accel_mass=0.0067,0.0134", "ctl.fb_kp.j1=2,3,4"])
    assert s.keys == ["plant.accel_mass", "ctl.fb_kp.j1"] and s.size == 6
    assert [tuple(p.values()) for p in s.points()] == [
        ("0.0067", "2"), ("0.0067", "3"), ("0.0067", "4"), ("0.0134", "2"), ("0.0134", "3"), ("0.0134", "4")]
    assert s.columns == s.keys + list(metrics.metric_names("two_link")) + ["error"]


def test_sample_is_seeded_in_range_and_a_prefix_of_a_larger_one():
    def study(n, seed=5):
        return st.make_study("two_link", "composite", "45,90", 0.1, {}, sample=n, seed=seed,
                             ranges=["plant.accel_mass=0.005:0.02", "ctl.fb_kp.j1=1:4"])
    a, b = study(20).points(), study(20).points()
    assert a == b
    assert study(7).points() == a[:7]
    assert study(20, seed=6).points() != a
    for p in a:
        assert 0.005 <= float(p["plant.accel_mass"]) <= 0.02
        assert p["ctl.fb_kp.j1"] in {"1", "2", "3", "4"}      # integers, both ends included
    assert {p["ctl.fb_kp.j1"] for p in a} == {"1", "2", "3", "4"}


def test_grid_with_sample_is_every_grid_point_with_every_sample_point():
    s = st.make_study("two_link", "composite", "45,90", 0.1, {}, grid=["ctl.fb_kp.j1=2,3"], sample=3,
                      ranges=["plant.accel_mass=0.005:0.02"], seed=1)
    pts = s.points()
    assert s.size == len(pts) == 6
    masses = [p["plant.accel_mass"] for p in pts]
    assert masses[:3] == masses[3:] and [p["ctl.fb_kp.j1"] for p in pts] == ["2"] * 3 + ["3"] * 3


# ---- refused with one line, before anything runs ---------------------------------------------

@pytest.mark.parametrize("args,words", [
    (["--grid", "plant.no_such_key=1,2"], ["unknown config key", "no_such_key"]),
    (["--grid", "ctl.no_such=1,2"], ["--grid ctl.no_such", "unknown parameter"]),
    (["--grid", "nokey=1,2"], ["keys start with plant. or ctl."]),
    (["--grid", "ctl.fb_kp.j1=2,abc"], ["--grid ctl.fb_kp.j1=abc"]),
    (["--grid", "ctl.fb_kp.j1=2,1e9"], ["--grid ctl.fb_kp.j1=1e9", "outside"]),
    (["--grid", "ctl.fb_kp.j1="], ["--grid", "expected KEY=VALUE"]),
    (["--grid", "ctl.fb_kp.j1=2,,3"], ["empty value"]),
    (["--grid", "ctl.fb_kp.j1=2,2"], ["given twice"]),
    (["--grid", "ctl.fb_kp.j1=2", "--grid", "ctl.fb_kp.j1=3"], ["key given twice"]),
    (["--grid", "ctl.fb_kp.j1=2,3", "--set", "ctl.fb_kp.j1=1"], ["both swept and given with --set"]),
    ([], ["nothing to sweep"]),
    (["--sample", "4"], ["--range"]),
    (["--range", "plant.accel_mass=0.01:0.02"], ["--sample"]),
    (["--sample", "4", "--range", "plant.accel_mass=0.02:0.01"], ["HI < LO"]),
    (["--sample", "4", "--range", "plant.accel_mass=a:b"], ["expected KEY=LO:HI"]),
    (["--sample", "4", "--range", "plant.accel_mass=-1:0.01"], ["--range", "must be >= 0"]),
    (["--grid", "ctl.fb_kp.j1=2,3", "--workers", "0"], ["--workers 0"]),
    (["--grid", "ctl.fb_kp.j1=2,3", "--plot", "no_metric", "--png", "x.png"], ["--plot no_metric"]),
    (["--grid", "ctl.fb_kp.j1=2,3", "--plot", "settling_time_s"], ["--png"]),
    (["--grid", "ctl.fb_kp.j1=2,3", "--plot", "settling_time_s", "--png", "x.png", "--plot-over", "plant.x"],
     ["not a swept key"]),
])
def test_bad_input_is_refused_with_one_line_before_anything_runs(tmp_path, args, words):
    out = tmp_path / "t.csv"
    r = sweep("--duration", "0.1", *args, "--output", out)
    one_line_refusal(r, *words)
    assert not out.exists() and not st.study_path(out).exists()


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_refused_with_one_line(tmp_path):
    out = tmp_path / "t.csv"
    r = sweep("--duration", "0.1", "--grid", "ctl.fb_kp.j1=2,3", "--scheduler", f"tcp://127.0.0.1:{free_port()}",
              "--connect-timeout", "3", "--output", out)
    one_line_refusal(r, "--scheduler tcp://127.0.0.1:", "no scheduler reachable")
    assert not out.exists()
    r = sweep("--duration", "0.1", "--grid", "ctl.fb_kp.j1=2,3", "--scheduler", "tcp://127.0.0.1", "--output", out)
    one_line_refusal(r, "expected tcp://HOST:PORT")
    with socket.socket() as silent:       # accepts connections (the kernel does), never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen(4)
        r = sweep("--duration", "0.1", "--grid", "ctl.fb_kp.j1=2,3", "--connect-timeout", "2",
                  "--scheduler", f"tcp://127.0.0.1:{silent.getsockname()[1]}", "--output", out)
    one_line_refusal(r, "no Dask scheduler answers (no answer within 2 s)")
    assert not out.exists()


def test_an_existing_table_is_not_overwritten(tmp_path):
    out = tmp_path / "t.csv"
    out.write_text("precious\n")
    r = sweep("--duration", "0.1", "--grid", "ctl.fb_kp.j1=2,3", "--output", out)
    one_line_refusal(r, "exists", "--resume")
    assert out.read_text() == "precious\n"


# ---- the rows ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def failing_grid(tmp_path_factory):
    """The 2 x 2 grid with one failing run, on one local worker: (path, rows, JSON report)."""
    out = tmp_path_factory.mktemp("study") / "ref.csv"
    r = sweep("--duration", "0.3", *FAILING_GRID, "--workers", "1", "--output", out, "--json")
    assert r.returncode == 0, r.stderr
    return out, table(out), json.loads(r.stdout)


def test_a_row_holds_what_flexarm_sim_reports(failing_grid):
    _, rows, _ = failing_grid
    header, row = rows[0], rows[1]
    assert row[:2] == ["0.3", "2"] and row[-1] == ""
    r = in_process("sim", *BASE, "--duration", "0.3", "--set", "shaper.f1_hz=0.3", "--set", "shaper.impulses=2",
                   "--json")
    m = json.loads(r.stdout)["metrics"]
    for name, cell in zip(header[2:-1], row[2:-1]):
        assert (float(cell) if cell else None) == m[name], name


def test_a_failed_run_is_a_row_with_its_error(failing_grid):
    _, rows, rep = failing_grid
    assert [r[:2] for r in rows[1:]] == [["0.3", "2"], ["0.3", "4"], ["0.7", "2"], ["0.7", "4"]]
    bad = rows[2]
    assert bad[-1] == "UsageError: controller configuration refused by the firmware (ctl_configure -8)"
    assert all(c == "" for c in bad[2:-1])
    assert all(r[-1] == "" for i, r in enumerate(rows[1:]) if i != 1)
    assert rep["runs"] == rep["finished"] == 4 and rep["failed"] == 1 and rep["interrupted"] is None
    assert rep["errors"] == [{"values": {"shaper.f1_hz": "0.3", "shaper.impulses": "4"}, "error": bad[-1]}]


def test_the_table_is_the_same_with_two_workers(failing_grid, tmp_path):
    ref, _, _ = failing_grid
    out = tmp_path / "two.csv"
    r = sweep("--duration", "0.3", *FAILING_GRID, "--workers", "2", "--output", out)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes() == ref.read_bytes()
    assert "sweep 4/4 runs (1 failed)" in r.stderr       # the progress line
    assert "3 ok, 1 failed" in r.stdout and "failed: shaper.f1_hz=0.3 shaper.impulses=4" in r.stdout


def test_metric_names_are_run_metrics_keys():
    for plant, ctrl, move in (("two_link", "composite", "10,10"), ("one_link", "pd", "10")):
        tr = sil.run(scenario.make_scenario(plant, ctrl, move, 0.05, {}))
        assert tuple(metrics.run_metrics(tr)) == metrics.metric_names(plant)


def die_at_fb_kp_3(base, overrides):
    """A run function whose process dies on one point (a crash in the C core would)."""
    if overrides.get("ctl.fb_kp.j1") == "3":
        os._exit(7)
    return st.run_point(base, overrides)


def test_a_worker_that_dies_is_a_row_and_the_study_goes_on(tmp_path):
    s = st.make_study("two_link", "composite", "45,90", 0.1, {}, grid=["ctl.fb_kp.j1=2,3,4,5"])
    res = st.run_study(s, tmp_path / "t.csv", st.LocalPool(2, fn=die_at_fb_kp_3))
    rows = table(tmp_path / "t.csv")[1:]
    assert [r[0] for r in rows] == ["2", "3", "4", "5"]
    assert rows[1][-1] == "worker process died (exit code 7)"
    assert [r[-1] for i, r in enumerate(rows) if i != 1] == ["", "", ""]
    assert res.finished == 4 and res.failed == 1


# ---- interrupt and resume ------------------------------------------------------------------

INTERRUPT_GRID = ["--duration", "0.4", "--grid", "ctl.fb_kp.j1=1,2,3", "--grid", "ctl.ka.j1=0,0.001,0.002,0.003"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "whole.csv"
    r = sweep(*INTERRUPT_GRID, "--workers", "2", "--output", out)
    assert r.returncode == 0, r.stderr
    return out


def rows_in(path):
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


@pytest.mark.slow   # a study in a subprocess, twice
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_study_keeps_its_runs_and_resume_completes_it(tmp_path, uninterrupted, sig, code):
    out = tmp_path / "t.csv"
    cmd = [sys.executable, "-m", "flexarm.cli", "sweep", *BASE, *INTERRUPT_GRID, "--workers", "2", "--output", str(out)]
    # own session: SIGINT to its process group is what a terminal's Ctrl-C does
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while rows_in(out) < 1 and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert p.poll() is None, "the study ended before it was interrupted"
        os.killpg(p.pid, sig) if sig == signal.SIGINT else p.send_signal(sig)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == code, stderr
    assert "interrupted" in stderr and "--resume" in stderr and "Traceback" not in stderr
    kept = table(out)
    assert 1 <= len(kept) - 1 < 12
    whole = table(uninterrupted)
    assert kept[0] == whole[0] and all(r in whole[1:] for r in kept[1:])   # finished runs only, none half-done
    assert all(r[-1] == "" for r in kept[1:])
    r = sweep(*INTERRUPT_GRID, "--workers", "2", "--output", out, "--resume", "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["resumed"] == len(kept) - 1 and rep["ran"] == 12 - rep["resumed"]
    assert out.read_bytes() == uninterrupted.read_bytes()


def test_resume_refuses_another_study(tmp_path, uninterrupted):
    out = tmp_path / "t.csv"
    out.write_bytes(uninterrupted.read_bytes())
    st.study_path(out).write_bytes(st.study_path(uninterrupted).read_bytes())
    r = sweep("--duration", "0.5", *INTERRUPT_GRID[2:], "--output", out, "--resume")
    one_line_refusal(r, "another study", "duration_s")
    st.study_path(out).unlink()
    r = sweep(*INTERRUPT_GRID, "--output", out, "--resume")
    one_line_refusal(r, "missing")
    assert out.read_bytes() == uninterrupted.read_bytes()


def test_resume_drops_a_row_cut_short_and_runs_it_again(tmp_path, uninterrupted):
    out = tmp_path / "t.csv"
    whole = uninterrupted.read_bytes()
    out.write_bytes(whole[:len(whole) - 9])        # killed while writing the last row
    st.study_path(out).write_bytes(st.study_path(uninterrupted).read_bytes())
    r = sweep(*INTERRUPT_GRID, "--workers", "1", "--output", out, "--resume", "--json")
    rep = json.loads(r.stdout)
    assert rep["resumed"] == 11 and rep["ran"] == 1
    assert out.read_bytes() == whole


def test_resume_retry_errors_runs_the_failed_ones_again(failing_grid, tmp_path):
    ref, _, _ = failing_grid
    out = tmp_path / "t.csv"
    out.write_bytes(ref.read_bytes())
    st.study_path(out).write_bytes(st.study_path(ref).read_bytes())
    r = sweep("--duration", "0.3", *FAILING_GRID, "--workers", "1", "--output", out, "--resume", "--retry-errors",
              "--json")
    rep = json.loads(r.stdout)
    assert rep["resumed"] == 3 and rep["ran"] == 1 and rep["failed"] == 1
    assert out.read_bytes() == ref.read_bytes()


# ---- Parquet and the plot ------------------------------------------------------------------

def test_parquet_and_plots(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "t.csv"
    r = sweep("--duration", "0.2", "--grid", "ctl.fb_kp.j1=2,3", "--grid", "plant.accel_mass=0.0067,0.0134",
              "--output", out, "--parquet", tmp_path / "t.parquet", "--plot", "residual_pp_deg",
              "--png", tmp_path / "t.png")
    assert r.returncode == 0, r.stderr
    rows = table(out)
    t = pq.read_table(tmp_path / "t.parquet")
    assert t.column_names == rows[0]
    assert str(t.schema.field("ctl.fb_kp.j1").type) == "int64"
    assert str(t.schema.field("plant.accel_mass").type) == "double"
    got = t.to_pylist()
    for row, rec in zip(rows[1:], got):
        for name, cell in zip(rows[0], row):
            v = rec[name]
            assert (cell == "" and v is None) or (name == "error" and cell == (v or "")) or float(cell) == v, name
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same rows over one key (one line per value of the other)
    s = st.Study("two_link", "composite", (45.0, 90.0), 0.2, {},
                 grid=[("ctl.fb_kp.j1", ["2", "3"]), ("plant.accel_mass", ["0.0067", "0.0134"])])
    png = st.plot(s, rows[1:], "residual_pp_deg", tmp_path / "one.png", over=["plant.accel_mass"])
    assert open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    three = st.Study("two_link", "composite", (45.0, 90.0), 0.2, {},
                     grid=[("ctl.fb_kp.j1", ["2", "3"]), ("plant.accel_mass", ["0.0067"]), ("ctl.ka.j1", ["0"])])
    with pytest.raises(UsageError, match="one or two"):
        st.plot_keys(three, "residual_pp_deg")
    with pytest.raises(UsageError, match="several runs"):
        st.plot_keys(three, "residual_pp_deg", over=["ctl.fb_kp.j1", "ctl.ka.j1"])
    assert st.plot_keys(three, "residual_pp_deg", over=["ctl.ka.j1"]) == ["ctl.ka.j1"]
