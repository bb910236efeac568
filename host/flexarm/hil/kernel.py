"""The stock Debian kernel the HIL VM boots: resolved, fetched and cached, never installed.

The CI kernel has no CAN (CONFIG_CAN unset), so the VM path boots the kernel of the
distribution (which builds CAN and vcan as modules). The kernel package is the one the
metapackage ``linux-image-amd64`` depends on (``apt-cache depends``); it is fetched
with ``apt-get download`` and unpacked with ``dpkg-deb -x`` into a scratch directory,
from which only ``vmlinuz`` and the modules the VM loads are kept, in a cache
directory keyed by package name and version. Later runs reuse the cache.
"""
import fcntl
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from flexarm import REPO_ROOT
from flexarm.errors import FlexarmError

METAPACKAGE = "linux-image-amd64"

# Load order matters: each module depends only on the ones before it.
VM_MODULES = (
    "virtio_ring", "virtio", "virtio_pci_modern_dev", "virtio_pci_legacy_dev", "virtio_pci",
    "netfs", "fscache", "9pnet", "9pnet_virtio", "9p",
    "can", "can-raw", "can-dev", "vcan",
)

STAMP = "complete"


class KernelFetchError(FlexarmError, RuntimeError):
    """The VM kernel could not be resolved, fetched or unpacked (message says why)."""


@dataclass(frozen=True)
class VmKernel:
    package: str          # e.g. linux-image-6.1.0-58-amd64
    version: str          # Debian package version, e.g. 6.1.194-1
    release: str          # uname -r of the kernel, e.g. 6.1.0-58-amd64
    vmlinuz: Path
    modules: tuple        # Paths of the .ko files, in VM_MODULES order


def repo_root():
    """The checkout this package lives in (flexarm.REPO_ROOT)."""
    return REPO_ROOT


def cache_root():
    """Where the HIL environment keeps kernels, initramfs images and job dirs.

    ``$FLEXARM_HIL_CACHE`` if set, else ``build/hil`` of the checkout.
    """
    env = os.environ.get("FLEXARM_HIL_CACHE")
    return Path(env).resolve() if env else repo_root() / "build" / "hil"


def _run(argv, what, cwd=None):
    try:
        proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, check=False)
    except FileNotFoundError as exc:
        raise KernelFetchError(f"{what}: {argv[0]} not found ({exc})") from exc
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        raise KernelFetchError(f"{what} failed (exit {proc.returncode}): {' | '.join(tail)}")
    return proc.stdout


def resolve_package(metapackage=METAPACKAGE):
    """(package, version) of the kernel image the metapackage depends on, per apt."""
    out = _run(["apt-cache", "depends", metapackage], f"apt-cache depends {metapackage}")
    names = re.findall(r"^\s*Depends:\s*(linux-image-\S+)", out, re.MULTILINE)
    if not names:
        raise KernelFetchError(
            f"apt-cache depends {metapackage} names no linux-image-* package "
            "(is apt-get update done and the Debian main archive configured?)")
    package = names[0]
    policy = _run(["apt-cache", "policy", package], f"apt-cache policy {package}")
    match = re.search(r"Candidate:\s*(\S+)", policy)
    if not match or match.group(1) == "(none)":
        raise KernelFetchError(f"apt has no candidate version of {package}")
    return package, match.group(1)


def _kernel_dir(package, version):
    safe_version = re.sub(r"[^A-Za-z0-9.+~-]", "_", version)
    return cache_root() / "kernel" / f"{package}_{safe_version}"


def _load_cached(directory, package, version):
    if not (directory / STAMP).is_file():
        return None
    release = (directory / "release").read_text().strip()
    modules = tuple(directory / "modules" / f"{name}.ko" for name in VM_MODULES)
    vmlinuz = directory / "vmlinuz"
    if not vmlinuz.is_file() or not all(m.is_file() for m in modules):
        return None
    return VmKernel(package, version, release, vmlinuz, modules)


def newest_cached():
    """The most recently fetched complete kernel in the cache, or None.

    Runs do not ask apt again once a kernel is cached (fast, works offline);
    FLEXARM_HIL_KERNEL_REFRESH=1 makes ensure_kernel resolve the current package.
    """
    base = cache_root() / "kernel"
    if not base.is_dir():
        return None
    for directory in sorted(base.iterdir(), key=lambda d: (d / STAMP).stat().st_mtime
                            if (d / STAMP).is_file() else 0, reverse=True):
        try:
            package, version = (directory / "package").read_text().split()
        except (OSError, ValueError):
            continue
        cached = _load_cached(directory, package, version)
        if cached:
            return cached
    return None


def _find_module(tree, name):
    """Path of NAME.ko under lib/modules/<release>/kernel (plain .ko in Debian 12)."""
    hits = [p for p in tree.rglob(f"{name}.ko*") if p.name.split(".ko")[0] == name]
    if not hits:
        raise KernelFetchError(f"module {name}.ko not found in the kernel package")
    if hits[0].suffix != ".ko":
        raise KernelFetchError(f"module {hits[0].name} is compressed; the VM loader needs plain .ko")
    return hits[0]


def ensure_kernel(progress=None):
    """Return the cached VM kernel, fetching it first if needed.

    progress: callable(str) for one-line status messages (None = quiet).
    Raises KernelFetchError with the reason when apt cannot provide it.
    """
    say = progress or (lambda _msg: None)
    if not os.environ.get("FLEXARM_HIL_KERNEL_REFRESH"):
        cached = newest_cached()
        if cached:
            return cached
    package, version = resolve_package()
    directory = _kernel_dir(package, version)
    cached = _load_cached(directory, package, version)
    if cached:
        return cached
    directory.parent.mkdir(parents=True, exist_ok=True)
    # One fetch at a time per cache (parallel make, several engineers).
    with open(directory.parent / ".fetch.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        cached = _load_cached(directory, package, version)
        if cached:
            return cached
        return _fetch(package, version, directory, say)


def _fetch(package, version, directory, say):
    say(f"hil: fetching {package} {version} (apt-get download, about 70 MB, once) ...")
    with tempfile.TemporaryDirectory(prefix="fetch-", dir=directory.parent) as scratch:
        scratch = Path(scratch)
        _run(["apt-get", "download", f"{package}={version}"], f"apt-get download {package}", cwd=scratch)
        debs = sorted(scratch.glob("*.deb"))
        if not debs:
            raise KernelFetchError(f"apt-get download {package} produced no .deb")
        say(f"hil: unpacking {debs[0].name} (dpkg-deb -x, not installed) ...")
        tree = scratch / "tree"
        _run(["dpkg-deb", "-x", str(debs[0]), str(tree)], "dpkg-deb -x")
        images = sorted((tree / "boot").glob("vmlinuz-*"))
        if not images:
            raise KernelFetchError(f"{package} contains no boot/vmlinuz-*")
        release = images[0].name[len("vmlinuz-"):]
        module_tree = tree / "lib" / "modules" / release
        staging = scratch / "kernel"
        (staging / "modules").mkdir(parents=True)
        shutil.copy2(images[0], staging / "vmlinuz")
        for name in VM_MODULES:
            shutil.copy2(_find_module(module_tree, name), staging / "modules" / f"{name}.ko")
        (staging / "release").write_text(release + "\n")
        (staging / "package").write_text(f"{package} {version}\n")
        (staging / STAMP).write_text("ok\n")
        if directory.exists():
            shutil.rmtree(directory)
        os.replace(staging, directory)
    cached = _load_cached(directory, package, version)
    if cached is None:
        raise KernelFetchError(f"kernel cache {directory} incomplete after fetch")
    say(f"hil: kernel {release} cached in {directory}")
    return cached
