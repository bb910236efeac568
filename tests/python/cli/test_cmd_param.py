"""`flexarm param` against the in-process firmware node on a python-can virtual bus."""
import json
import threading

import can

from flexarm import cli
from flexarm.sil.bus_node import SilBusFirmware


def run_cli(argv, capsys):
    rc = cli.main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_param_cli_get_set_save(capsys):
    chan = "cli-param-test"
    bus = can.Bus(interface="virtual", channel=chan)
    fw = SilBusFirmware(bus, lockstep_timeout=0.002)
    stop = threading.Event()
    t = threading.Thread(target=fw.run, kwargs={"stop": stop.is_set}, daemon=True)
    t.start()
    base = ["param", "--interface", "virtual", "--channel", chan, "--timeout", "2", "--json"]
    try:
        rc, out, _ = run_cli(base + ["set", "ctl.kp=12.5", "ctl.mode.j2=pd"], capsys)
        assert rc == 0
        got = json.loads(out)
        assert got == {"ctl.kp.j1": 12.5, "ctl.kp.j2": 12.5, "ctl.kp.j3": 12.5, "ctl.mode.j2": "pd"}
        rc, out, _ = run_cli(base + ["get", "ctl.kp.j2", "sup.miss_limit"], capsys)
        assert rc == 0 and json.loads(out) == {"ctl.kp.j2": 12.5, "sup.miss_limit": 3}
        rc, out, _ = run_cli(base + ["save"], capsys)
        assert rc == 0 and json.loads(out) == {"record": 1}
        rc, out, _ = run_cli(base + ["set", "diag.ticks=4"], capsys)
        assert rc == 1 and json.loads(out)["status_name"] == "read-only"
        rc, _, err = run_cli(base[:-1] + ["set", "ctl.kp.j1=-3"], capsys)
        assert rc == 2 and err.count("\n") == 1 and "outside" in err
        rc, out, _ = run_cli(["param", "--json", "list", "sup."], capsys)
        names = [p["name"] for p in json.loads(out)["parameters"]]
        assert names[:3] == ["sup.miss_limit", "sup.max_delta_counter", "sup.enc_step_max"]
    finally:
        stop.set()
        t.join(timeout=5)
        bus.shutdown()
    rc, _, err = run_cli(["param", "--interface", "virtual", "--channel", "nobody", "--timeout", "0.2", "get",
                          "ctl.kp.j1"], capsys)
    assert rc == 2 and "no node 1 answered" in err
