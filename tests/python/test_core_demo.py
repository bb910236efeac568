"""Interim demo: shaped steps through the C core cancel the mode, the PNG is written."""
import json

from flexarm import demo


def test_demo_metrics_and_png(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert demo.main(["--output", str(png), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert png.exists() and png.stat().st_size > 10000 and obj["png"] == str(png)
    cases = obj["cases"]
    assert cases["unshaped"]["residual_deg"] > 5.0            # the mode rings
    assert cases["ZV (N=2)"]["residual_deg"] < 0.05           # tick rounding only
    assert cases["ZVD (N=3)"]["residual_deg"] < 0.005
    assert cases["ZVD (N=3)"]["duration_s"] > cases["ZV (N=2)"]["duration_s"]
