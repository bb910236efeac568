"""HIL: the bus rows of the fault table (docs/faults.md, "Faults and reactions") against the real
flexarm-fw binary on vcan0 in lockstep, the plant node in this process injecting the fault
(flexarm.sil.fault_rig.FaultRig with flexarm.hil.node.FirmwareProcess). Test bodies:
tests/support/fault_cases.py (shared with the SIL run tests/python/sil/test_faults_sil.py). Each is a short lockstep run; a missing frame
costs the firmware its lockstep timeout (conftest.FAULT_LOCKSTEP_TIMEOUT_S), so bursts are short."""


import fault_cases as fc


def _report(name, out):
    print(f"HIL {name}: detection {out[0]} ticks, reaction {out[1]} ticks")


def test_frame_loss_burst(rig):
    _report("frame loss", fc.row_frame_loss(rig))


def test_node_silent(rig):
    _report("node silent", fc.row_node_silent(rig))


def test_crc_errors(rig):
    _report("CRC errors", fc.row_crc_error(rig))


def test_payload_corruption(rig):
    _report("payload corruption", fc.row_payload_corrupt(rig))


def test_delayed_frames(rig):
    _report("delayed frames", fc.row_delayed_frames(rig))


def test_duplicates_counted_only(rig):
    fc.row_duplicates_counted_only(rig)


def test_second_node_with_firmware_ids(rig):
    _report("impostor", fc.row_impostor(rig))
