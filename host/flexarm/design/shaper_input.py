"""The user's input shaper modes, read once for every front end (flexarm shaper, the
console's `shaper` command): F:ZETA text -> (f_hz, zeta), with the limits the firmware
core's shaper design enforces (firmware/core/shaper.h: 0 < f <= fs/4, 0 <= zeta < 0.99),
and the shaper types, the choices of the node's shaper.type parameter."""
from flexarm_protocol import params as prm
from flexarm_protocol.cli import UsageError, number
from flexarm_protocol.generated import TICK_HZ

ZETA_MAX = 0.99          # shaper.h: damping ratio in [0, 0.99)
SHAPER_TYPES = tuple(prm.lookup("shaper.type").choices)


def parse_mode(text, fs_hz=TICK_HZ):
    """'F:ZETA' (undamped natural frequency in Hz, damping ratio) -> (f, zeta), checked
    against the core's limits at sample rate fs_hz; UsageError (one line) otherwise."""
    parts = str(text).split(":")
    if len(parts) != 2:
        raise UsageError(f"--mode expects F:ZETA (e.g. 2.5:0.065), got {text!r}")
    f, z = number(parts[0], "mode frequency"), number(parts[1], "mode damping ratio")
    if f <= 0 or f > fs_hz / 4:
        raise UsageError(f"mode frequency {f:g} Hz out of range (0, fs/4 = {fs_hz / 4:g}]")
    if not 0 <= z < ZETA_MAX:
        raise UsageError(f"damping ratio {z:g} out of range [0, {ZETA_MAX:g})")
    return f, z
