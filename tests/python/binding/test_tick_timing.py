"""Tick timing (hal.h hal_tick_timing, issue 20): the port measures each tick's lateness and
the node exports it as the read-only, never-saved diag.late_* parameters; the client, the
console's `status`, `flexarm param get 'diag.*'` and `flexarm param dump` show it. The SIL
HAL stands in for the Linux port's real-time mode (sil_tick_timing_set); the real port is
exercised in tests/hil/test_realtime.py."""
import json
import threading

import can
import pytest

from flexarm import cli
from flexarm.binding.node import LATE_BINS, SilNode
from flexarm.console import commands as console_commands  # noqa: F401 - registers the commands
from flexarm.console.session import Session
from flexarm.sil.bus_node import SilBusFirmware
from flexarm_protocol import params as prm

LATE_NAMES = ["diag.late_lt50us", "diag.late_lt100us", "diag.late_lt200us", "diag.late_lt500us",
              "diag.late_lt1000us", "diag.late_overrun"]
TIMING = {"late": (990, 40, 6, 2, 1, 3), "late_max_us": 41250, "deadline_miss": 5}


def test_declared_read_only_live_and_not_stored():
    names = [p.name for p in prm.PARAMS if p.name.startswith("diag.late_")]
    assert names == LATE_NAMES + ["diag.late_max_us", "diag.late_deadline_miss"]
    assert len(LATE_NAMES) == LATE_BINS
    for n in names:
        p = prm.lookup(n)
        assert p.ro and p.live and p.type == "u32", n


def test_sil_node_exports_what_the_port_measures():
    node = SilNode()
    for n in LATE_NAMES + ["diag.late_max_us", "diag.late_deadline_miss"]:
        assert node.get(n) == 0, n                         # lockstep / SIL: nothing measured
    node.set_tick_timing(**TIMING)
    assert [node.get(n) for n in LATE_NAMES] == list(TIMING["late"])
    assert node.get("diag.late_max_us") == 41250 and node.get("diag.late_deadline_miss") == 5
    node.set_tick_timing(late=(0, 0, 0, 0, 0, 0xFFFFFFFF), late_max_us=0xFFFFFFFF)   # u32 range
    assert node.get("diag.late_overrun") == 0xFFFFFFFF and node.get("diag.late_max_us") == 0xFFFFFFFF
    with pytest.raises(ValueError):
        node.set_tick_timing(late=(1, 2, 3))


def test_console_status_formats_it():
    t = console_commands.tick_timing({**{n: v for n, v in zip(LATE_NAMES, TIMING["late"])},
                                      "diag.late_max_us": 41250, "diag.late_deadline_miss": 5,
                                      "diag.ticks": 1042, "diag.overruns": 57})
    assert t["measured"] and sum(t["histogram"].values()) == 1042 == t["ticks_run"]
    assert console_commands.fmt_tick_timing(t) == (
        "tick late <50us 990  <100us 40  <200us 6  <500us 2  <1ms 1  >=1 tick 3  max 41250 us  "
        "past deadline 5  overruns 57")
    zero = console_commands.tick_timing({n: 0 for n in console_commands.TIMING_COUNTERS}
                                        | {"diag.ticks": 10, "diag.overruns": 0})
    assert console_commands.fmt_tick_timing(zero) == "tick timing: not measured (lockstep or SIL: no deadlines)"


@pytest.fixture()
def bus_node():
    chan = "tick-timing-test"
    bus = can.Bus(interface="virtual", channel=chan)
    fw = SilBusFirmware(bus, lockstep_timeout=0.002)
    fw.node.set_tick_timing(**TIMING)
    stop = threading.Event()
    t = threading.Thread(target=fw.run, kwargs={"stop": stop.is_set}, daemon=True)
    t.start()
    try:
        yield chan
    finally:
        stop.set()
        t.join(timeout=5)
        bus.shutdown()


def test_console_status_cli_get_and_dump_show_it(bus_node, capsys, tmp_path):
    from flexarm.client.node import Client
    chan = bus_node
    c = Client(bus=can.Bus(interface="virtual", channel=chan), timeout=2.0)
    try:
        lines = []
        s = Session(c, out=lines.append)
        s.execute("status")
        timing = s.results[-1]["timing"]
        assert timing["histogram"] == dict(zip(["<50us", "<100us", "<200us", "<500us", "<1ms", ">=1 tick"],
                                               TIMING["late"]))
        assert timing["max_us"] == 41250 and timing["deadline_miss"] == 5 and timing["measured"]
        assert [x for x in lines if x.startswith("tick late ")] == [console_commands.fmt_tick_timing(timing)]
    finally:
        c.close()
    base = ["param", "--interface", "virtual", "--channel", chan, "--timeout", "2"]
    assert cli.main(base + ["--json", "get", "diag.*"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert set(got) == {p.name for p in prm.PARAMS if p.name.startswith("diag.")}
    assert [got[n] for n in LATE_NAMES] == list(TIMING["late"]) and got["diag.late_max_us"] == 41250
    assert cli.main(base + ["get", "diag.late_*"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "diag.late_lt50us = 990 tick" and "diag.late_max_us = 41250 us" in out
    dump = tmp_path / "params.json"
    assert cli.main(base + ["dump", str(dump)]) == 0
    assert "diag.* readings" in capsys.readouterr().out
    doc = json.loads(dump.read_text())
    assert doc["diag"]["diag.late_overrun"] == 3 and doc["diag"]["diag.late_deadline_miss"] == 5
    assert not [n for n in doc["params"] if n.startswith("diag.")]      # never written back
    assert cli.main(base + ["restore", str(dump)]) == 0                 # a dump with readings restores
