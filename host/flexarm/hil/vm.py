"""VM path of the HIL environment: a QEMU micro-VM whose stock kernel has SocketCAN.

The guest is the host itself, seen through 9p: a busybox initramfs loads the virtio,
9p and CAN modules, mounts the host's root file system (``-virtfs path=/``), creates
``vcan0``, chroots into the host root and runs the command there with the host's
environment and working directory, so the project's ``.venv`` and build outputs work
unchanged. The command's stdout/stderr and exit status come back through files in a
job directory on the shared file system; the host relays the output while it runs.

TCG is the default accelerator (KVM guests hang on the CI machines); KVM is only
tried when asked for, behind the boot timeout, falling back to TCG.
"""
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from flexarm.hil import kernel as hil_kernel
from flexarm.hil.errors import HilSetupError, HilTimeout

QEMU = "qemu-system-x86_64"
BUSYBOX_CANDIDATES = ("/bin/busybox", "/usr/bin/busybox")
MOUNT_TAG = "hostroot"
JOB_TAG = "job"
# 9p cache mode of the host root in the guest. "loose" lets the guest cache pages and
# dentries (python imports about 3x faster under TCG); what the guest writes reaches
# the host at the final sync, what the host changes during a run may not be seen.
ROOT_9P_OPTS = ",cache=loose"
CAN_CHANNEL = "vcan0"

# The guest's /init, a template (@MODULES@ is the module load order, @TAG@/@JOBTAG@ the 9p tags,
# @ROOTOPTS@ the host root's mount options, @CHANNEL@ the bus).
INIT_TEMPLATE = Path(__file__).with_name("guest_init.sh")

# Environment variables not carried from the host into the guest command.
ENV_SKIP = {"PWD", "OLDPWD", "SHLVL", "_", "MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKE_TERMOUT",
            "MAKE_TERMERR"}


def default_cpus():
    """vCPUs of the VM when not given: the host's cores, at most 2."""
    return max(1, min(2, os.cpu_count() or 1))


@dataclass
class VmOptions:
    accel: str = "tcg"            # "tcg" or "kvm" (kvm falls back to tcg on boot timeout)
    memory_mb: int = 1024
    # vCPUs: TCG runs one host thread per vCPU (MTTCG), so the parallel HIL tier and the
    # lockstep pair (firmware and plant node) get a host core each; more than the host has
    # only slows every one of them.
    cpus: int = field(default_factory=default_cpus)
    boot_timeout_s: float = 90.0
    kvm_boot_timeout_s: float = 20.0
    extra_append: str = ""


@dataclass
class VmResult:
    status: int                   # the command's exit status
    boot_s: float                 # host wall time from QEMU start to vcan0 up
    guest_uptime_s: float         # guest's /proc/uptime when vcan0 was up
    accel: str
    kernel: str
    timings: dict = field(default_factory=dict)


def find_busybox():
    for path in BUSYBOX_CANDIDATES:
        p = Path(path)
        if p.is_file() and _is_static(p):
            return p
    raise HilSetupError("no static busybox found (install busybox-static: make setup)")


def _is_static(path):
    with open(path, "rb") as fh:
        head = fh.read(4096)
    # A dynamic ELF names its interpreter (PT_INTERP); the static busybox does not.
    return head[:4] == b"\x7fELF" and b"/lib64/ld-linux" not in head and b"/lib/ld-linux" not in head


def _newc_entry(name, mode, data=b"", rdev=(0, 0), ino=0):
    """One cpio 'newc' record (the format the kernel unpacks as initramfs)."""
    name_bytes = name.encode() + b"\0"
    fields = [ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev[0], rdev[1], len(name_bytes), 0]
    header = b"070701" + b"".join(b"%08X" % f for f in fields)
    out = header + name_bytes
    out += b"\0" * (-len(out) % 4)
    out += data
    out += b"\0" * (-len(out) % 4)
    return out


def build_initramfs(kernel, progress=None):
    """Write (once, cached by content hash) the guest initramfs and return its path."""
    busybox = find_busybox().read_bytes()
    names = list(hil_kernel.VM_MODULES)
    init = (INIT_TEMPLATE.read_text().replace("@MODULES@", " ".join(names))
            .replace("@TAG@", MOUNT_TAG).replace("@JOBTAG@", JOB_TAG)
            .replace("@ROOTOPTS@", os.environ.get("FLEXARM_HIL_9P_OPTS", ROOT_9P_OPTS)).replace("@CHANNEL@", CAN_CHANNEL)).encode()
    digest = hashlib.sha256(init + busybox)
    modules = []
    for name, path in zip(names, kernel.modules):
        data = Path(path).read_bytes()
        digest.update(name.encode() + data)
        modules.append((name, data))
    target = hil_kernel.cache_root() / "initramfs" / f"{kernel.release}-{digest.hexdigest()[:16]}.cpio"
    if target.is_file():
        return target
    if progress:
        progress(f"hil: building initramfs {target.name}")
    entries = []
    ino = 1
    dir_mode, file_mode, exec_mode, chr_mode = 0o040755, 0o100644, 0o100755, 0o020600
    for d in ("bin", "dev", "proc", "sys", "host", "modules"):
        entries.append(_newc_entry(d, dir_mode, ino=ino)); ino += 1
    entries.append(_newc_entry("dev/console", chr_mode, rdev=(5, 1), ino=ino)); ino += 1
    entries.append(_newc_entry("bin/busybox", exec_mode, busybox, ino=ino)); ino += 1
    entries.append(_newc_entry("init", exec_mode, init, ino=ino)); ino += 1
    for name, data in modules:
        entries.append(_newc_entry(f"modules/{name}.ko", file_mode, data, ino=ino)); ino += 1
    entries.append(_newc_entry("TRAILER!!!", 0))
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(f".tmp{os.getpid()}")
    tmp.write_bytes(b"".join(entries))
    os.replace(tmp, target)
    return target


def write_job_script(job_dir, command, cwd, env, shell_mode=False):
    """run.sh: the host environment, the working directory, then the command.

    command is a shell string (run by /bin/sh -c) or an argv list.
    """
    lines = ["# generated by flexarm.hil.vm: runs inside the VM's chroot of the host root"]
    for key in sorted(env):
        if key in ENV_SKIP or not key.replace("_", "a").isalnum() or key[0].isdigit():
            continue
        lines.append(f"export {key}={shlex.quote(env[key])}")
    # Scratch files (pytest's capture, tempfile) on the guest's tmpfs: 9p cannot truncate an
    # open file that was already unlinked (ENOENT), which is how TemporaryFile works.
    lines.append("export TMPDIR=/dev/shm")
    lines.append("export FLEXARM_HIL_PATH=vm")
    lines.append(f"export FLEXARM_HIL_CAN={CAN_CHANNEL}")
    if shell_mode:
        size = shutil.get_terminal_size(fallback=(80, 24))
        lines.append(f"stty rows {size.lines} cols {size.columns} 2>/dev/null")
    lines.append(f"cd {shlex.quote(str(cwd))} || exit 125")
    if isinstance(command, (list, tuple)):
        lines.append("exec " + shlex.join(str(a) for a in command))
    else:
        lines.append("exec /bin/sh -c " + shlex.quote(command))
    path = Path(job_dir) / "run.sh"
    path.write_text("\n".join(lines) + "\n")
    return path


class _Relay(threading.Thread):
    """Copies a growing file (written by the guest over 9p) to a host file descriptor."""

    def __init__(self, path, fd):
        super().__init__(daemon=True)
        self.path, self.fd = Path(path), fd
        self.done = threading.Event()
        self.offset = 0

    def pump(self):
        try:
            with open(self.path, "rb") as fh:
                fh.seek(self.offset)
                while True:
                    chunk = fh.read(65536)
                    if not chunk:
                        break
                    self.offset += len(chunk)
                    os.write(self.fd, chunk)
        except FileNotFoundError:
            pass

    def run(self):
        while not self.done.wait(0.05):
            self.pump()
        self.pump()


def _qemu_argv(kernel, initramfs, job_dir, accel, opts, shell_mode):
    if shutil.which(QEMU) is None:
        raise HilSetupError(f"{QEMU} not found (install qemu-system-x86: make setup)")
    model = "passthrough" if os.geteuid() == 0 else "none"
    append = (f"console=ttyS0 quiet loglevel=3 panic=-1 rdinit=/init "
              f"flexarm.job={job_dir} flexarm.mode={'shell' if shell_mode else 'batch'} {opts.extra_append}")
    argv = [QEMU, "-accel", accel, "-M", "pc", "-cpu", "max" if accel == "tcg" else "host",
            "-m", str(opts.memory_mb), "-smp", str(opts.cpus),
            "-nodefaults", "-no-user-config", "-display", "none", "-vga", "none", "-nic", "none",
            "-no-reboot",
            "-kernel", str(kernel.vmlinuz), "-initrd", str(initramfs), "-append", append.strip(),
            "-virtfs", f"local,path=/,mount_tag={MOUNT_TAG},security_model={model},multidevs=remap,id=hostroot",
            "-virtfs", f"local,path={job_dir},mount_tag={JOB_TAG},security_model={model},id=job"]
    if shell_mode:
        argv += ["-chardev", "stdio,id=con,signal=off", "-serial", "chardev:con"]
    else:
        argv += ["-chardev", f"file,id=con,path={job_dir}/console.log", "-serial", "chardev:con"]
    return argv


def _console_tail(job_dir, lines=15):
    try:
        text = (Path(job_dir) / "console.log").read_text(errors="replace")
    except FileNotFoundError:
        return "(no console output)"
    tail = [ln for ln in text.replace("\r", "").splitlines() if ln.strip()][-lines:]
    return "\n".join(tail) if tail else "(empty console)"


def _read_tail(path, chars=600):
    try:
        return path.read_text(errors="replace").strip()[-chars:]
    except OSError:
        return ""


def _kill(proc):
    if proc.poll() is None:
        proc.kill()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass


def _boot_and_run(kernel, initramfs, job_dir, accel, opts, shell_mode, timeout_s, boot_timeout_s, progress,
                  out_fds=(1, 2)):
    """One QEMU run. Returns VmResult; raises HilSetupError / HilTimeout."""
    argv = _qemu_argv(kernel, initramfs, job_dir, accel, opts, shell_mode)
    (Path(job_dir) / "qemu.argv").write_text(shlex.join(argv) + "\n")
    relays = []
    if not shell_mode:
        relays = [_Relay(Path(job_dir) / "stdout", out_fds[0]), _Relay(Path(job_dir) / "stderr", out_fds[1])]
    started = time.monotonic()
    # Batch: own session, so a terminal ^C reaches us (we kill QEMU) and not QEMU first.
    # Shell: QEMU must stay in the terminal's foreground group to read the keyboard.
    # QEMU's own messages go to a file (a pipe nobody drains could stall a long run).
    with open(Path(job_dir) / "qemu.stderr", "wb") as qemu_log:
        proc = subprocess.Popen(argv, stdin=None if shell_mode else subprocess.DEVNULL,
                                stdout=None if shell_mode else subprocess.DEVNULL,
                                stderr=None if shell_mode else qemu_log,
                                start_new_session=not shell_mode)
    booted = Path(job_dir) / "booted"
    status = Path(job_dir) / "status"
    error = Path(job_dir) / "error"
    try:
        boot_s = None
        while boot_s is None:
            if booted.exists():
                boot_s = time.monotonic() - started
                break
            if proc.poll() is not None:
                reason = error.read_text().strip() if error.exists() else "QEMU exited before vcan0 was up"
                qemu_err = _read_tail(Path(job_dir) / "qemu.stderr")
                raise HilSetupError(f"VM boot failed ({accel}): {reason}; QEMU exit {proc.returncode}"
                                    f"{': ' + qemu_err if qemu_err else ''}\n{_console_tail(job_dir)}")
            if time.monotonic() - started > boot_timeout_s:
                raise HilTimeout(f"VM boot ({accel}) did not bring up vcan0 within {boot_timeout_s:.0f} s\n"
                                 f"{_console_tail(job_dir)}", boot=True)
            time.sleep(0.02)
        try:
            uptime = float(booted.read_text().strip() or "nan")
        except ValueError:
            uptime = float("nan")
        if progress:
            progress(f"hil: VM up ({accel}, kernel {kernel.release}) in {boot_s:.1f} s, vcan0 ready")
        for r in relays:
            r.start()
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        command_end = None
        while proc.poll() is None:
            if command_end is None and status.exists():
                command_end = time.monotonic()
            if deadline is not None and time.monotonic() > deadline:
                raise HilTimeout(f"command did not finish within {timeout_s:.0f} s (VM killed)")
            time.sleep(0.05)
        for r in relays:
            r.done.set()
            r.join()
        if not status.exists():
            reason = error.read_text().strip() if error.exists() else "no exit status written"
            raise HilSetupError(f"VM ended without the command's exit status: {reason}\n{_console_tail(job_dir)}")
        ended = time.monotonic()
        command_end = command_end or ended
        return VmResult(int(status.read_text().strip()), boot_s, uptime, accel, kernel.release,
                        {"command_s": round(command_end - started - boot_s, 3),
                         "shutdown_s": round(ended - command_end, 3),
                         "vm_total_s": round(ended - started, 3)})
    finally:
        _kill(proc)
        for r in relays:
            r.done.set()
        for r in relays:
            if r.is_alive():
                r.join(timeout=2)


# The project's Python sources, byte-compiled on the host before a boot: under TCG,
# compiling them again in every guest process costs seconds (PYTHONDONTWRITEBYTECODE
# is often set, so the guest would never cache them itself).
PRECOMPILE_DIRS = ("host", "sim_plant", "tests", "tools")


def precompile_project():
    import compileall
    root = hil_kernel.repo_root()
    for name in PRECOMPILE_DIRS:
        if (root / name).is_dir():
            compileall.compile_dir(str(root / name), quiet=2, workers=1)


def run_in_vm(command, cwd=None, env=None, timeout_s=None, opts=None, shell_mode=False,
              progress=None, keep_job=False, out_fds=(1, 2)):
    """Boot the VM, bring up vcan0, run command (shell string or argv) in the host root.

    Returns VmResult (status = the command's exit status). Raises HilSetupError when
    the VM cannot be set up (kernel fetch, QEMU, boot) and HilTimeout on a timeout.
    out_fds: host file descriptors that receive the command's stdout and stderr.
    """
    opts = opts or VmOptions()
    cwd = Path(cwd or os.getcwd()).resolve()
    env = dict(os.environ if env is None else env)
    try:
        kernel = hil_kernel.ensure_kernel(progress)
    except hil_kernel.KernelFetchError as exc:
        raise HilSetupError(f"VM kernel: {exc}") from exc
    initramfs = build_initramfs(kernel, progress)
    precompile_project()
    jobs = hil_kernel.cache_root() / "jobs"
    jobs.mkdir(parents=True, exist_ok=True)
    job_dir = Path(tempfile.mkdtemp(prefix="job-", dir=jobs))
    try:
        write_job_script(job_dir, command, cwd, env, shell_mode)
        accel = opts.accel
        if accel == "kvm":
            if not os.access("/dev/kvm", os.R_OK | os.W_OK):
                accel = "tcg"
            else:
                try:
                    if progress:
                        progress(f"hil: booting VM with KVM (falls back to TCG after {opts.kvm_boot_timeout_s:.0f} s)")
                    return _boot_and_run(kernel, initramfs, job_dir, "kvm", opts, shell_mode, timeout_s,
                                         opts.kvm_boot_timeout_s, progress, out_fds)
                except (HilTimeout, HilSetupError) as exc:
                    if isinstance(exc, HilTimeout) and not exc.boot:
                        raise
                    if progress:
                        progress("hil: KVM boot failed; retrying with TCG")
                    for leftover in ("booted", "status", "error", "stdout", "stderr", "console.log"):
                        (job_dir / leftover).unlink(missing_ok=True)
                    accel = "tcg"
        if accel != "tcg":
            raise HilSetupError(f"unknown accelerator {accel!r} (tcg or kvm)")
        if progress:
            progress(f"hil: booting VM (TCG, kernel {kernel.release}) ...")
        return _boot_and_run(kernel, initramfs, job_dir, "tcg", opts, shell_mode, timeout_s,
                             opts.boot_timeout_s, progress, out_fds)
    finally:
        if not keep_job:
            shutil.rmtree(job_dir, ignore_errors=True)
