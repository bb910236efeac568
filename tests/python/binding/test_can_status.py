"""CAN_STATUS (the node's CAN controller error state, hal.h hal_can_status): the C node
encodes what its port reports, cantools decodes it from protocol/flexarm.dbc, the client
and the console show it."""
from pathlib import Path

import cantools

from flexarm.console import commands as console_commands, view as console_view  # noqa: F401 - registers the commands
from flexarm_protocol import codec as protocol
from flexarm.console.session import Session
from flexarm.binding.node import CAN_ST_BUS_OFF, CAN_ST_PASSIVE, CAN_ST_WARNING, SilNode
from flexarm.sil.rig import SilRig

ROOT = Path(__file__).resolve().parents[3]
DBC = cantools.database.load_file(str(ROOT / "protocol" / "flexarm.dbc"))
MSG = DBC.get_message_by_name("CAN_STATUS")


def run_ticks(node, first, last):
    frames = []
    for k in range(first, last + 1):
        node.tick_begin(k)
        node.tick_end()
        frames += [(k, fid, data) for fid, data in node.sent()]
    return frames


def test_frame_declared_low_rate_node_relative():
    assert MSG.frame_id == 0x6F1 and MSG.length == 8 and MSG.cycle_time == 1000
    assert MSG.frame_id == protocol.can_id("CAN_STATUS", 1)
    # nodes 1..15: between every node's requests and every node's heartbeat (which stays last)
    assert protocol.can_id("TRACE_REQ", 15) < MSG.frame_id
    assert protocol.can_id("CAN_STATUS", 15) == 0x6FF < protocol.can_id("HEARTBEAT", 1)
    assert MSG.get_signal_by_name("LastError").choices[6] == "crc"


def test_sil_node_encodes_the_port_status_once_a_second():
    """Node 2 (id + 1), once per second at tick 550 + 1000 n: not on a heartbeat tick."""
    node = SilNode(node_id=2)
    node.set_can_status(tx_errors=200, rx_errors=5, state=CAN_ST_WARNING | CAN_ST_PASSIVE,
                        last_error=6, bus_off_count=2, bus_off_recoveries=1, rx_overruns=9)
    frames = run_ticks(node, 0, 1600)
    status = [(k, data) for k, fid, data in frames if fid == 0x6F2]
    assert [k for k, _ in status] == [550, 1550]
    assert not [f for f in frames if f[1] == 0x6F1]            # node 2 uses id + 1
    v = MSG.decode(status[0][1], decode_choices=True)
    assert v["Tec"] == 200 and v["Rec"] == 5
    assert (v["ErrorWarning"], v["ErrorPassive"], v["BusOff"]) == (1, 1, 0)
    assert str(v["LastError"]) == "crc"
    assert (v["BusOffCount"], v["BusOffRecoveries"], v["RxOverruns"]) == (2, 1, 9)
    f = protocol.can_status_fields(protocol.decode("CAN_STATUS", status[0][1]))
    assert f["state"] == "error_passive" and f["last_error"] == "crc"


def test_sil_node_bus_off_and_saturation():
    node = SilNode()
    node.set_can_status(tx_errors=248, state=CAN_ST_BUS_OFF, bus_off_count=70000,
                        bus_off_recoveries=65535, rx_overruns=1000)
    (_, _, data), = [f for f in run_ticks(node, 545, 555) if f[1] == 0x6F1]
    v = MSG.decode(data, decode_choices=False)
    assert v["BusOff"] == 1 and v["ErrorPassive"] == 1 and v["Tec"] == 248
    assert (v["BusOffCount"], v["BusOffRecoveries"], v["RxOverruns"]) == (65535, 65535, 255)
    assert protocol.can_status_fields(v)["state"] == "bus_off"
    node.set_can_status()                                      # vcan/SIL default: zeros
    (_, _, data), = [f for f in run_ticks(node, 1545, 1555) if f[1] == 0x6F1]
    assert data == bytes(8)


def test_client_and_console_show_it():
    with SilRig("two_link", {"seed": 4}) as rig:
        rig.firmware.node.set_can_status(tx_errors=97, rx_errors=3, state=CAN_ST_WARNING,
                                         last_error=3, bus_off_count=0, rx_overruns=4)
        c = rig.client()
        try:
            st = c.can_status(timeout=30.0)
            assert st["state"] == "error_warning" and st["tec"] == 97 and st["rec"] == 3
            assert st["last_error"] == "ack" and st["rx_overruns"] == 4
            lines = []
            s = Session(c, out=lines.append)
            s.execute("status")
            assert s.results[-1]["can"]["tec"] == 97
            line = [x for x in lines if x.startswith("can controller")]
            assert line == ["can controller error_warning  tec 97  rec 3  last error ack  "
                            "bus-off 0  recoveries 0  rx overruns 4"]
            snap = {"values": {}, "status": c.status(), "counters": {}, "can": s.results[-1]["can"]}
            from rich.console import Console
            con = Console(record=True, width=160)
            con.print(console_view.render(snap, 2, 0.0))
            assert "error_warning" in con.export_text()
        finally:
            c.close()


def test_console_before_the_first_can_status():
    assert console_commands.fmt_can_controller(None).startswith("can controller: no CAN_STATUS yet")
