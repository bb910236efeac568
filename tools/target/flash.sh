#!/usr/bin/env bash
# make flash: program build/target/flexarm.elf into a Nucleo-F446RE through its on-board
# ST-LINK with openocd (board/st_nucleo_f4.cfg), verify, reset and run.
# On failure prints ONE line with the reason and exits non-zero.
set -uo pipefail
elf=${1:-build/target/flexarm.elf}
if ! command -v openocd >/dev/null 2>&1; then
  echo "flash: openocd not installed (make setup installs it)" >&2; exit 1
fi
if [ ! -f "$elf" ]; then
  echo "flash: $elf missing (run make target)" >&2; exit 1
fi
log=$(mktemp)
trap 'rm -f "$log"' EXIT
if openocd -f board/st_nucleo_f4.cfg -c "program $elf verify reset exit" >"$log" 2>&1; then
  echo "flash: $elf programmed and verified; target reset"
  exit 0
fi
if grep -qiE "open failed|no device found|unable to open|LIBUSB_ERROR|couldn't open|could not find" "$log"; then
  reason="no ST-LINK probe found (connect the Nucleo's USB; check udev permissions)"
elif grep -qiE "unable to connect to the target|init mode failed|target voltage" "$log"; then
  reason="ST-LINK found but the MCU does not answer (power, jumpers CN2, or hold reset while connecting)"
elif grep -qiE "verify failed|checksum mismatch" "$log"; then
  reason="verification failed after programming"
else
  reason="openocd failed: $(grep -m1 -iE 'error' "$log" || tail -n1 "$log")"
fi
echo "flash: $reason" >&2
exit 1
