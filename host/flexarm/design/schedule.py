"""flexarm.design.schedule: the shaper's mode table over the elbow angle (firmware/core/sched.h),
as parameters by name (protocol/params.toml shaper.schedule.*).

A table is a list of rows (elbow_deg, [(f_hz, zeta), ...]) in ascending elbow angle: the
angle between the links (180 deg = extended, as Hillsley-Yurkovich Table 1), one (f, zeta)
per mode slot (up to 3; slot order = shaper.f1..f3, the order the joints' shaper.modes.jN
masks select from).

  plant_table(plant, config, elbows_deg, joints="servo")  rows from the emulated arm's own
      modes (sim_plant modes(), what `flexarm-plant modes` prints) at those elbow angles;
      joints="servo": both joints in their velocity loops, as during a shaped move
  table_params(rows, parts=None) -> {name: SI value}: every shaper.schedule.* entry, the
      unused breakpoints and slots filled, shaper.schedule.points LAST (the node checks the
      table as a whole when points is written: write in this order)
  table_from_params(values) -> rows (the inverse, for a node's table)
  check_table(rows) -> None or raises ValueError with a one-line reason (what the firmware
      would refuse: fewer than 2 or more than 8 breakpoints, angles not strictly increasing or
      outside [0, 180] deg, a slot used at some breakpoints only, a frequency or damping ratio
      outside the parameter table's ranges)
"""
import math

from flexarm_protocol import params as prm

MAX_POINTS = 8
SLOTS = 3
AUTO_ELBOWS_DEG = (45.0, 90.0, 135.0, 180.0)


def plant_table(plant_name, config=None, elbows_deg=AUTO_ELBOWS_DEG, joints="servo"):
    """Rows from the plant model's modes at each elbow angle (the configuration keys that set
    the pose are dropped: the angle is given)."""
    import sim_plant
    cfg = {k: v for k, v in dict(config or {}).items()
           if k not in ("theta1_deg", "theta2_deg", "elbow_deg", "q0", "joints")}
    cfg.setdefault("noise", "0")
    rows = []
    for e in elbows_deg:
        plant = sim_plant.make_plant(plant_name, **cfg, elbow_deg=str(e), joints=joints)
        f, z = plant.modes()
        rows.append((float(e), [(float(fi), float(zi)) for fi, zi in zip(f, z)][:SLOTS]))
    return rows


def check_table(rows):
    if not 2 <= len(rows) <= MAX_POINTS:
        raise ValueError(f"shaper table: {len(rows)} breakpoint(s); the firmware takes 2 to {MAX_POINTS}")
    prev = None
    for e, modes in rows:
        if not 0.0 <= e <= 180.0:
            raise ValueError(f"shaper table: elbow angle {e:g} deg outside [0, 180]")
        if prev is not None and e <= prev:
            raise ValueError(f"shaper table: elbow angles not strictly increasing ({prev:g} then {e:g} deg)")
        prev = e
    n = len(rows[0][1])
    if not 1 <= n <= SLOTS or any(len(m) != n for _, m in rows):
        raise ValueError(f"shaper table: every breakpoint needs the same number of modes (1 to {SLOTS})")
    fmax = prm.lookup("shaper.schedule.f1_hz.k0").max
    zmax = prm.lookup("shaper.schedule.z1.k0").max
    for e, modes in rows:
        for i, (f, z) in enumerate(modes):
            if not 0.0 < f <= fmax:
                raise ValueError(f"shaper table: mode {i + 1} at {e:g} deg: frequency {f:g} Hz outside (0, {fmax:g}]")
            if not 0.0 <= z <= zmax:
                raise ValueError(f"shaper table: mode {i + 1} at {e:g} deg: damping ratio {z:g} outside [0, {zmax:g}]")


def table_params(rows, parts=None):
    check_table(rows)
    out = {}
    last_e, last_m = rows[-1]
    for k in range(MAX_POINTS):
        e, modes = rows[k] if k < len(rows) else (last_e, last_m)
        out[f"shaper.schedule.elbow.k{k}"] = math.radians(e)
        for s in range(SLOTS):
            f, z = modes[s] if s < len(modes) else (0.0, 0.02)
            out[f"shaper.schedule.f{s + 1}_hz.k{k}"] = f
            out[f"shaper.schedule.z{s + 1}.k{k}"] = z
    if parts is not None:
        out["shaper.schedule.parts"] = int(parts)
    out["shaper.schedule.points"] = len(rows)
    return out


def table_from_params(values):
    """rows of a table given as shaper.schedule.* values (SI); [] when points = 0"""
    n = int(values.get("shaper.schedule.points", 0))
    rows = []
    for k in range(n):
        modes = []
        for s in range(SLOTS):
            f = float(values[f"shaper.schedule.f{s + 1}_hz.k{k}"])
            if f > 0:
                modes.append((f, float(values[f"shaper.schedule.z{s + 1}.k{k}"])))
        rows.append((math.degrees(float(values[f"shaper.schedule.elbow.k{k}"])), modes))
    return rows


def param_names():
    """Every shaper.schedule.* parameter name, points last (the order to write them)."""
    names = [p.name for p in prm.PARAMS if p.name.startswith("shaper.schedule.") and p.name != "shaper.schedule.points"]
    return names + ["shaper.schedule.points"]
