#!/usr/bin/env bash
# make setup: install what a fresh Debian 12 machine lacks, then the project's .venv.
# Debian packages are listed once here; Python pins live in requirements.lock.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(
  gcc make libcmocka-dev valgrind            # host build, unit tier, callgrind bench
  python3 python3-venv                       # .venv (when the system python is used)
  clang libclang-rt-14-dev                   # libFuzzer, ASan/UBSan
  qemu-system-x86 busybox-static cpio kmod   # HIL VM path (kernels without CAN)
  iproute2 can-utils                         # vcan, candump
  stress-ng                                  # CPU + memory load beside real-time mode (tests/hil/test_realtime.py)
  qemu-system-arm gcc-arm-none-eabi libnewlib-arm-none-eabi openocd  # target tier, flashing
)

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    echo "setup: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "setup: missing Debian packages; run: sudo apt-get install -y ${missing[*]}" >&2
    exit 1
  fi
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.lock
.venv/bin/python -m pip install -q --disable-pip-version-check --no-build-isolation --no-deps -e .
echo "setup: ok"
