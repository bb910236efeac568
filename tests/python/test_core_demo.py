"""make demo: the three controllers of Hillsley-Yurkovich 5.2, metrics table, two PNGs."""
import json

from flexarm import demo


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
    assert set(m) == {"feedback", "shaped", "composite"}
    assert m["composite"]["settling_time_s"] < m["feedback"]["settling_time_s"]
    assert m["composite"]["undershoot_deg"] < m["feedback"]["undershoot_deg"]
    assert len(obj["traces"]) == 3
