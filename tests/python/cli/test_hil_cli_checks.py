"""`flexarm hil` checks the scenario as `flexarm sim` builds it before any VM boots: a
configuration the firmware refuses (eta beyond the stability bound) or a plant key the model
does not have exits 2 with one line."""
import subprocess
import sys


def hil(*args):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", "hil", "--json", *args],
                          capture_output=True, text=True, timeout=120, check=False)


def test_eta_beyond_the_bound_refused_before_boot():
    r = hil("--plant", "one_link", "--controller", "inversion_ol", "--move", "90", "--set", "ctl.eta=0.6096")
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "stability bound" in r.stderr and "booting" not in r.stderr


def test_a_plant_key_the_model_lacks_is_refused_before_boot():
    r = hil("--plant", "two_link", "--controller", "shaped", "--move", "20,20", "--set", "plant.modal_sensor=1")
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "modal_sensor" in r.stderr and "booting" not in r.stderr


def test_identify_joint_0_is_one_line_before_the_bus_is_opened():
    """Joints are numbered from 1 (1 = shoulder, 2 = elbow): `--joint 0` (the issue's first
    command) is refused with one line naming the numbering, before any bus is opened (the
    channel here does not exist)."""
    import flexarm_cli
    r = flexarm_cli.in_process("identify", "--channel", "vcan-none", "--joint", "0")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "numbered from 1" in r.stderr and "adapter" not in r.stderr, r.stderr
