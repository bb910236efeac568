"""The protocol declarations: generated files current, DBC rules, parameter table, bus load."""
import re
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from flexarm_protocol import generated as gen_protocol, params, codec as protocol

ROOT = Path(__file__).resolve().parents[3]
import busload  # noqa: E402
import gen_protocol as gen_tool  # noqa: E402


def test_generated_files_are_current():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_protocol.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_generated_c_codec_has_no_floating_point():
    text = (ROOT / "protocol" / "gen" / "c" / "flexarm.c").read_text()
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    assert not re.search(r"\b(float|double)\b", code)


def test_dbc_matches_generated_copy():
    assert gen_protocol.DBC_TEXT == (ROOT / "protocol" / "flexarm.dbc").read_text()


def test_ids_by_priority_and_e2e_layout():
    db = protocol.database()
    by = {m.name: m for m in db.messages}
    assert all(m.frame_id <= 0x7FF and not m.is_extended_frame for m in db.messages)
    # SYNC and the SYNC-paced frames (every tick; the NBS tracker every 10th) before
    # parameters, telemetry and heartbeat
    cyclic = [m for m in db.messages if 0 < (m.cycle_time or 0) <= 10]
    others = [m for m in db.messages if m not in cyclic and m.name != "STOP_REQ"]
    assert by["SYNC"].frame_id == min(m.frame_id for m in cyclic)
    assert max(m.frame_id for m in cyclic) < min(m.frame_id for m in others)
    assert by["HEARTBEAT"].frame_id == max(m.frame_id for m in db.messages)
    for name in gen_protocol.E2E_FRAMES:
        sig = {s.name: s for s in by[name].signals}
        assert (sig["Crc"].start, sig["Crc"].length) == (0, 8), name
        assert (sig["Counter"].start, sig["Counter"].length) == (8, 4), name
        assert sig["Counter"].maximum == 14
    assert set(gen_protocol.E2E_FRAMES) == {m.name for m in cyclic}


def test_node_relative_ids():
    assert protocol.can_id("HEARTBEAT", 1) == 0x701
    assert protocol.can_id("HEARTBEAT", 5) == 0x705
    assert protocol.can_id("SYNC", 5) == 0x080
    assert protocol.message_for_id(0x583, node_id=3).name == "PARAM_RSP"


def test_param_table_invariants():
    ids = [p.id for p in params.PARAMS]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    assert params.SCHEMA_CRC == gen_tool.schema_crc(gen_tool.load_params())
    h = (ROOT / "protocol" / "gen" / "c" / "prm_table.h").read_text()
    assert f"#define PRM_SCHEMA_CRC 0x{params.SCHEMA_CRC:08X}u" in h
    for p in params.PARAMS:
        assert p.raw_min <= p.raw_default <= p.raw_max, p.name
        assert p.help
    # the names the SIL/CLI --set will use
    for name in ("ctl.kp.j1", "ctl.ka.j2", "shaper.f1_hz", "filter.cutoff_hz", "sup.miss_limit",
                 "amp.dac_per_unit.j1", "conv.enc_rad_per_count.j2", "trace.length"):
        assert name in params.BY_NAME
    assert params.expand("ctl.kp") == ["ctl.kp.j1", "ctl.kp.j2", "ctl.kp.j3"]
    with pytest.raises(ValueError):
        params.lookup("ctl.kp")
    with pytest.raises(ValueError):
        params.lookup("ctl.nonsense")


def test_param_si_raw_conversion():
    kp = params.lookup("ctl.kp.j1")
    assert kp.to_raw(20) == 20 << 16
    assert kp.from_raw(20 << 16) == 20
    with pytest.raises(ValueError):
        kp.to_raw(-1)
    mode = params.lookup("ctl.mode.j1")
    assert mode.to_raw("composite") == 6 and mode.from_raw(6) == "composite"
    # the enum is ctl.h's ctl_mode_t (as flexarm.design.ctl_config names it)
    from flexarm.design import ctl_config
    assert mode.choices == ctl_config.MODES
    assert params.lookup("ctl.profile.j1").choices == tuple(ctl_config.PROFILES)
    assert params.lookup("shaper.type").choices == tuple(ctl_config.SHAPER_TYPES)
    crc = params.lookup("node.schema_crc")
    assert crc.wire(0xFFFFFFFF) == -1 and crc.from_raw(-1) == 0xFFFFFFFF
    enc = params.lookup("conv.enc_rad_per_count.j1")
    assert abs(enc.from_raw(enc.raw_default) * 7200 - 2 * 3.141592653589793) < 1e-6


def test_frame_bits_formula():
    assert busload.frame_bits(0) == 55
    assert busload.frame_bits(8) == 135


def test_two_link_bus_load_under_half():
    db = cantools.database.load_file(str(ROOT / "protocol" / "flexarm.dbc"))
    load, rows = busload.bus_load(db, joints=2)
    names = {r["name"] for r in rows}
    assert names == {"SYNC", "SENSOR_J1", "SENSOR_J2", "COMMAND", "HEARTBEAT", "CAN_STATUS"}
    expected = (75 + 2 * 135 + 135) * 1000 + 135 * 10 + 135 * 1
    assert load == pytest.approx(expected / 1e6)
    assert load < 0.5
    # the optional tachometer/strain frames are reported, not part of the budget
    load_aux, aux_rows = busload.bus_load(db, joints=2, aux=True)
    assert load_aux > load and not any(r["name"].startswith("SENSOR_MODAL") for r in aux_rows)


def test_one_link_closed_loop_inversion_bus_load():
    """inversion_cl: one joint and the modal state of its two modes (SENSOR_MODAL_M1, M1)."""
    db = cantools.database.load_file(str(ROOT / "protocol" / "flexarm.dbc"))
    base, _ = busload.bus_load(db, joints=1)
    load, rows = busload.bus_load(db, joints=1, modal=2)
    assert {r["name"] for r in rows} - {r["name"] for r in busload.bus_load(db, joints=1)[1]} == \
        {"SENSOR_MODAL_M1", "SENSOR_MODAL_M2"}
    # 61.6 %: the 50 % budget (DESIGN.md) is the two-link arm's; this bench carries one joint
    assert load == pytest.approx(base + 2 * 135 * 1000 / 1e6) and load < 0.65


def test_nbs_link_bus_load_with_tracker_under_half():
    """The NBS link: two joints and the end-point tracker frame every 10 ms."""
    db = cantools.database.load_file(str(ROOT / "protocol" / "flexarm.dbc"))
    base, _ = busload.bus_load(db, joints=2)
    load, rows = busload.bus_load(db, joints=2, tracker=True)
    by = {r["name"]: r for r in rows}
    assert set(by) - {r["name"] for r in busload.bus_load(db, joints=2)[1]} == {"SENSOR_TRACKER"}
    assert by["SENSOR_TRACKER"]["cycle_ms"] == 10 and by["SENSOR_TRACKER"]["length"] == 8
    assert load == pytest.approx(base + 135 * 100 / 1e6) and load < 0.5
    # the tachometer/strain set does not carry it
    assert "SENSOR_TRACKER" not in {r["name"] for r in busload.bus_load(db, joints=2, aux=True)[1]}


def test_nbs_link_bus_load_at_fig6_tracker_rate_and_with_the_hil_trace_stream():
    """The NBS set as the Fig. 6 scenario runs it (Delta t = 1 ms: the tracker frame every
    tick, plant.tracker_period_ticks = ctl.period_ticks) and with `flexarm hil`'s streamed
    trace (4 channels every tick: 4 TRACE_DATA frames per tick): both over the 50 % budget,
    figures stated in docs/experiments-nbs.md; only the 100 Hz tracker set is within it."""
    db = cantools.database.load_file(str(ROOT / "protocol" / "flexarm.dbc"))
    nbs, _ = busload.bus_load(db, joints=2, tracker=True)
    fig6, rows = busload.bus_load(db, joints=2, tracker=True, tracker_period_ms=1)
    assert {r["name"]: r["cycle_ms"] for r in rows}["SENSOR_TRACKER"] == 1
    assert fig6 == pytest.approx(nbs + 135 * 900 / 1e6) and fig6 > 0.5
    streamed, rows = busload.bus_load(db, joints=2, tracker=True, trace_frames_per_tick=4)
    assert streamed == pytest.approx(nbs + 4 * 135 * 1000 / 1e6)
    assert {r["name"] for r in rows} >= {"SYNC", "SENSOR_J1", "SENSOR_J2", "SENSOR_TRACKER", "COMMAND",
                                         "HEARTBEAT", "TRACE_DATA"}
    # the trace a 1 Mbit/s bus can still carry beside the NBS set within 50 %: under 0.04 frames per tick
    room = (0.5 - nbs) * 1e6 / 135 / 1000
    assert 0 < room < 0.04


def test_busload_measured_from_a_capture(tmp_path):
    """--capture: worst-case bits of every recorded frame over the run's ticks (its SYNCs)."""
    log = tmp_path / "bus.log"
    lines = []
    for k in range(10):
        lines += [f"({k}.000000) vcan0 080#0000", f"({k}.000100) vcan0 181#0000000000000000",
                  f"({k}.000200) vcan0 201#0000000000000000"]
    lines.append("(10.0) vcan0 601#0000000000000000")
    log.write_text("\n".join(lines) + "\n")
    db = cantools.database.load_file(str(ROOT / "protocol" / "flexarm.dbc"))
    load, ticks, rows = busload.measured_load(db, log)
    assert ticks == 10
    assert load == pytest.approx((10 * (75 + 135 + 135) + 135) / 0.010 / 1e6)
    assert {r["name"]: r["per_tick"] for r in rows}["SENSOR_J1"] == 1.0
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "busload.py"), "--capture", str(tmp_path / "none.log")],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_busload_cli_json():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "busload.py"), "--json"],
                       capture_output=True, text=True, check=True)
    import json
    obj = json.loads(r.stdout)
    assert obj["load"] < 0.5 and obj["joints"] == 2
