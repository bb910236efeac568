"""make demo: the three controllers of Hillsley-Yurkovich 5.2 and the two scheduled-shaper runs,
metrics table, two PNGs."""
import json

from flexarm.experiments import demo


def test_demo_metrics_and_pngs(tmp_path, capsys):
    assert demo.main(["--mode", "sil", "--outdir", str(tmp_path), "--duration", "3", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    for key in ("endpoint_png", "joints_png"):
        assert (tmp_path / key.replace("_png", ".png").replace("endpoint", "hy52_endpoint")
                .replace("joints", "hy52_joints")).exists()
        assert obj[key].endswith(".png")
    from pathlib import Path
    assert Path(obj["endpoint_png"]).stat().st_size > 20000
    m = obj["metrics"]
    assert set(m) == {"feedback", "shaped", "composite", "shaped_sched", "composite_sched"}
    assert m["composite"]["settling_time_s"] < m["feedback"]["settling_time_s"]
    assert m["composite"]["undershoot_deg"] < m["feedback"]["undershoot_deg"]
    # issue 18's claims, as the demo shows them: the scheduled shaper leaves at most a third of the
    # fixed shaper's residual vibration shaped only, and composite with it settles no later
    assert m["shaped_sched"]["residual_pp_deg"] <= m["shaped"]["residual_pp_deg"] / 3
    assert m["composite_sched"]["settling_time_s"] <= m["composite"]["settling_time_s"]
    assert obj["paper"]["shaped_sched"] == "not in the paper"
    assert len(obj["traces"]) == 5 and all(Path(t).exists() for t in obj["traces"])


JOB = r"""
import json, sys, time
import pytest

pytestmark = pytest.mark.slow   # whole-scenario runs: `pytest -m 'not slow'` leaves them out
bus = sys.argv[sys.argv.index("--channel") + 1]
start = time.monotonic()
print("working", file=sys.stderr, flush=True)
time.sleep(0.4)
json.dump({"bus": bus, "start": start, "end": time.monotonic()}, open(sys.argv[1], "w"))
sys.exit(int(sys.argv[2]))
"""


def test_demo_runs_share_the_buses_one_run_per_bus_at_a_time(tmp_path):
    import sys
    lines = []
    jobs = [(f"run{i}", [sys.executable, "-c", JOB, str(tmp_path / f"{i}.json"), str(int(i == 3))])
            for i in range(4)]
    done = demo.run_on_buses(jobs, ["busA", "busB"], say=lines.append, poll_s=0.02)
    assert {k: v[0] for k, v in done.items()} == {"run0": 0, "run1": 0, "run2": 0, "run3": 1}
    spans = [json.loads((tmp_path / f"{i}.json").read_text()) for i in range(4)]
    assert all(s["bus"] == done[f"run{i}"][1] for i, s in enumerate(spans))
    for bus in ("busA", "busB"):          # never two runs on one bus at once
        mine = sorted((s["start"], s["end"]) for s in spans if s["bus"] == bus)
        assert mine and all(a[1] <= b[0] for a, b in zip(mine, mine[1:]))
    assert max(sum(s["start"] <= t < s["end"] for s in spans) for t in (x["start"] for x in spans)) == 2
    for i in range(4):                    # every stderr line passed on with its run's label
        assert f"run{i}: working" in lines and any(m.startswith(f"run{i}: started on bus") for m in lines)


def test_demo_runs_quiet_pass_on_only_what_the_runs_say(tmp_path):
    import sys
    lines = []
    jobs = [("a", [sys.executable, "-c", JOB, str(tmp_path / "a.json"), "0"])]
    assert demo.run_on_buses(jobs, ["busA"], say=lines.append, poll_s=0.02, quiet=True) == {"a": (0, "busA")}
    assert lines == ["a: working"]
