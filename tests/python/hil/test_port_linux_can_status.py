"""The Linux port's hal_can_status: SocketCAN error frames (linux/can/error.h) folded into
the hal.h error state, built for the host (vcan itself never produces error frames)."""
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
ERR = 0x20000000                     # CAN_ERR_FLAG
CRTL, PROT, ACK, BUSOFF, RESTARTED, CNT = 0x4, 0x8, 0x20, 0x40, 0x100, 0x200


def frame(cls, d1=0, d2=0, d3=0, tec=0, rec=0):
    return [f"{ERR | cls:x}", bytes([0, d1, d2, d3, 0, 0, tec, rec]).hex()]


def fold(tmp_path, *frames):
    exe = tmp_path / "canerr"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Werror",
                    "-D_GNU_SOURCE", f"-I{ROOT / 'firmware/hal'}", f"-I{ROOT / 'firmware/port/linux'}",
                    str(ROOT / "tests/port/linux_can_error.c"), str(ROOT / "firmware/port/linux/hal_linux.c"),
                    "-o", str(exe)], check=True)
    args = [a for f in frames for a in f]
    out = subprocess.run([str(exe), *args], check=True, capture_output=True, text=True).stdout
    return [list(map(int, line.split())) for line in out.splitlines()]


def test_error_frames_to_status(tmp_path):
    rows = fold(tmp_path,
                frame(CRTL | CNT, d1=0x08, tec=97, rec=0),          # TX warning
                frame(PROT | CNT, d2=0x04, d3=0x00, tec=105),        # stuff error
                frame(CRTL | CNT, d1=0x20, tec=130),                 # TX passive
                frame(ACK | CNT, tec=138),                           # no ACK
                frame(BUSOFF | CNT, tec=255),                        # bus off
                frame(BUSOFF),                                       # reported twice: one entry
                frame(RESTARTED),                                    # restarted: error active
                frame(CRTL, d1=0x01),                                # RX overflow
                frame(PROT | CNT, d2=0x00, d3=0x08, tec=8, rec=1),   # error in the CRC sequence
                frame(PROT, d2=0x10),                                # could not send recessive
                frame(CRTL | CNT, d1=0x40, tec=3, rec=0))            # back to error active
    # tx rx state lec bus_off recoveries rx_overruns; state bits warning 1, passive 2, bus off 4
    assert rows == [[97, 0, 1, 0, 0, 0, 0],
                    [105, 0, 1, 1, 0, 0, 0],
                    [130, 0, 3, 1, 0, 0, 0],
                    [138, 0, 3, 3, 0, 0, 0],
                    [255, 0, 7, 3, 1, 0, 0],
                    [255, 0, 7, 3, 1, 0, 0],
                    [0, 0, 0, 3, 1, 1, 0],
                    [0, 0, 0, 3, 1, 1, 1],
                    [8, 1, 0, 6, 1, 1, 1],
                    [8, 1, 0, 4, 1, 1, 1],
                    [3, 0, 0, 4, 1, 1, 1]]
