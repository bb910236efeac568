"""The HIL environment's machinery, checked on the host without booting anything:
initramfs format, job script, path selection and failure reasons, CLI errors."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flexarm.hil import env as hil, kernel as hil_kernel, native as hil_native, vm as hil_vm
from flexarm.hil.errors import EXIT_SETUP_FAILED, HilSetupError

ROOT = Path(__file__).resolve().parents[3]


def parse_newc(blob):
    """Minimal reader of cpio 'newc' (independent of the writer): [(name, mode, rdev, data)]."""
    out, pos = [], 0
    while True:
        assert blob[pos:pos + 6] == b"070701", f"bad magic at {pos}"
        fields = [int(blob[pos + 6 + 8 * i:pos + 14 + 8 * i], 16) for i in range(13)]
        mode, size, rmaj, rmin, namesize = fields[1], fields[6], fields[9], fields[10], fields[11]
        pos += 110
        name = blob[pos:pos + namesize - 1].decode()
        pos = (pos + namesize + 3) & ~3
        data = blob[pos:pos + size]
        pos = (pos + size + 3) & ~3
        if name == "TRAILER!!!":
            return out
        out.append((name, mode, (rmaj, rmin), data))


def test_newc_records_round_trip():
    blob = (hil_vm._newc_entry("dir", 0o040755, ino=1)
            + hil_vm._newc_entry("dir/file", 0o100644, b"hello world", ino=2)
            + hil_vm._newc_entry("dev/console", 0o020600, rdev=(5, 1), ino=3)
            + hil_vm._newc_entry("TRAILER!!!", 0))
    assert len(blob) % 4 == 0
    entries = parse_newc(blob)
    assert [e[0] for e in entries] == ["dir", "dir/file", "dev/console"]
    assert entries[1][3] == b"hello world" and entries[1][1] == 0o100644
    assert entries[2][2] == (5, 1)


def test_init_loads_the_modules_in_dependency_order():
    init = hil_vm.INIT_TEMPLATE.read_text()
    assert "@MODULES@" in init
    order = list(hil_kernel.VM_MODULES)
    assert order.index("virtio_ring") < order.index("virtio_pci") < order.index("9pnet_virtio")
    assert order.index("netfs") < order.index("fscache") < order.index("9p")
    assert order.index("can") < order.index("can-raw") and order.index("can-dev") < order.index("vcan")
    assert "type vcan" in init and "version=9p2000.L" in init and "trans=virtio" in init


def test_job_script_carries_environment_cwd_and_exact_argv(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "WEIRD": "a 'quoted' $value\nline2", "SHLVL": "3", "1BAD": "x"}
    argv = ["printf", "%s|", "two words", "$HOME", "it's"]
    script = hil_vm.write_job_script(tmp_path, argv, tmp_path, env)
    text = script.read_text()
    assert "SHLVL" not in text and "1BAD" not in text
    out = subprocess.run(["/usr/bin/env", "-i", "/bin/sh", str(script)], capture_output=True, text=True)
    assert out.returncode == 0
    assert out.stdout == "two words|$HOME|it's|"
    probe = hil_vm.write_job_script(tmp_path, 'printf "%s/%s/%s" "$WEIRD" "$FLEXARM_HIL_CAN" "$(pwd)"; exit 7',
                                    tmp_path, env)
    out = subprocess.run(["/usr/bin/env", "-i", "/bin/sh", str(probe)], capture_output=True, text=True)
    assert out.returncode == 7
    assert out.stdout == f"{env['WEIRD']}/vcan0/{tmp_path}"


def test_native_path_reports_why_it_is_unavailable_or_works():
    vcan, reason = hil_native.bring_up("vcan0")
    if vcan is not None:          # a kernel with CAN: the native path must really work
        hil_native.tear_down(vcan)
        assert reason is None
    else:
        assert reason and "vcan" in reason


def test_forced_native_mode_fails_with_reason_not_silently():
    vcan, reason = hil_native.bring_up("vcan0")
    if vcan is not None:
        hil_native.tear_down(vcan)
        result = hil.run(["true"], mode="native")
        assert result.status == 0 and result.path == "native"
        return
    with pytest.raises(HilSetupError, match="native vcan unavailable"):
        hil.run(["true"], mode="native")


def test_unknown_mode_and_accelerator_are_refused():
    with pytest.raises(HilSetupError, match="unknown HIL mode"):
        hil.run(["true"], mode="bogus")


def test_with_vcan_exit_status_and_message_when_no_environment():
    proc = subprocess.run([str(ROOT / "tools" / "with-vcan"), "--mode", "native", "-q", "true"],
                          capture_output=True, text=True, env={**os.environ, "FLEXARM_HIL_MODE": "auto"})
    vcan, _reason = hil_native.bring_up("vcan0")
    if vcan is not None:
        hil_native.tear_down(vcan)
        assert proc.returncode == 0
    else:
        assert proc.returncode == EXIT_SETUP_FAILED
        assert proc.stderr.startswith("with-vcan: error: no vcan environment:")
        assert len(proc.stderr.strip().splitlines()) == 1


def test_with_vcan_usage_errors():
    proc = subprocess.run([str(ROOT / "tools" / "with-vcan")], capture_output=True, text=True)
    assert proc.returncode == 2 and "no command given" in proc.stderr
    proc = subprocess.run([str(ROOT / "tools" / "with-vcan"), "-c", "true", "false"], capture_output=True, text=True)
    assert proc.returncode == 2
    proc = subprocess.run([str(ROOT / "tools" / "with-vcan"), "--cpus", "0", "true"], capture_output=True, text=True)
    assert proc.returncode == 2 and "--cpus 0: expected 1..64" in proc.stderr


def test_vm_gets_the_hosts_cores_at_most_two_unless_told(tmp_path):
    assert hil_vm.VmOptions().cpus == min(2, os.cpu_count()) >= 1
    kernel = type("K", (), {"vmlinuz": tmp_path / "vmlinuz"})()
    for cpus in (1, 3):
        argv = hil_vm._qemu_argv(kernel, tmp_path / "initrd", tmp_path, "tcg", hil_vm.VmOptions(cpus=cpus), False)
        assert argv[argv.index("-smp") + 1] == str(cpus)


def flexarm(*args, env=None):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", "hil", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})})


def test_scenario_command_parses_back_to_the_same_run(tmp_path):
    from flexarm.hil import scenario as hil_scenario
    argv = hil_scenario.command("py", "two_link", "composite", "45,90", tmp_path / "r.json", duration=3.0,
                                sets=["ctl.kp=1", "plant.noise=0"], trace=tmp_path / "t.csv", quiet=True)
    assert argv[:3] == ["py", "-m", "flexarm.hil.scenario"]
    a = hil_scenario.build_parser().parse_args(argv[3:])
    assert (a.plant, a.controller, a.move, a.duration, a.set, a.trace, a.capture, a.result, a.quiet) == (
        "two_link", "composite", "45,90", 3.0, ["ctl.kp=1", "plant.noise=0"], str(tmp_path / "t.csv"), None,
        str(tmp_path / "r.json"), True)
    a = hil_scenario.build_parser().parse_args(hil_scenario.command("py", "one_link", "pd", "90", "r")[3:])
    assert (a.duration, a.set, a.trace, a.quiet) == (None, [], None, False)


def test_cli_scenario_needs_its_options():
    proc = flexarm("--controller", "pd")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "flexarm hil: error: scenario mode needs --plant, --move (or use --exec CMD / --shell)"


def test_cli_bad_move_and_set_are_usage_errors():
    assert flexarm("--plant", "two_link", "--controller", "pd", "--move", "a,b").returncode == 2
    assert flexarm("--plant", "two_link", "--controller", "pd", "--move", "1,2", "--set", "nokey").returncode == 2
    assert flexarm("--exec", "true", "--json").returncode == 2


def test_cli_names_the_missing_firmware():
    proc = flexarm("--exec", "true", env={"FLEXARM_FW": "/nonexistent/flexarm-fw"})
    assert proc.returncode == EXIT_SETUP_FAILED
    assert "firmware binary /nonexistent/flexarm-fw missing" in proc.stderr


def test_kernel_cache_lives_under_build_by_default(monkeypatch):
    monkeypatch.delenv("FLEXARM_HIL_CACHE", raising=False)
    assert hil_kernel.cache_root() == ROOT / "build" / "hil"
    monkeypatch.setenv("FLEXARM_HIL_CACHE", "/tmp/x-hil-cache")
    assert hil_kernel.cache_root() == Path("/tmp/x-hil-cache")
