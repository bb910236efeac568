"""The node's parameter table by name, with SI <-> raw conversion (raw = round(SI 2^q)).

Declared once in protocol/params.toml; this reads the generated tables (generated.PARAMS).
"""
from dataclasses import dataclass

from flexarm_protocol import generated as gen


@dataclass(frozen=True)
class Param:
    id: int
    name: str
    type: str
    q: int
    unit: str
    min: float
    max: float
    default: float
    raw_min: int
    raw_max: int
    raw_default: int
    ro: bool
    live: bool
    idle: bool
    choices: tuple
    joint: object
    mode: object
    point: object
    help: str

    def to_raw(self, value):
        """SI value (or enum choice name / bool) -> raw int (range checked)."""
        if self.type == "enum" and isinstance(value, str):
            if value not in self.choices:
                raise ValueError(f"{self.name}: {value!r} is not one of {', '.join(self.choices)}")
            raw = self.choices.index(value)
        elif self.type == "bool" and isinstance(value, str):
            low = value.lower()
            if low not in ("0", "1", "true", "false", "on", "off"):
                raise ValueError(f"{self.name}: {value!r} is not a boolean")
            raw = 1 if low in ("1", "true", "on") else 0
        else:
            raw = round(float(value) * (1 << self.q))
        if not self.raw_min <= raw <= self.raw_max:
            raise ValueError(f"{self.name}: {value} outside [{self.min}, {self.max}] {self.unit}".rstrip())
        return raw

    def from_raw(self, raw):
        """Raw int as received (int32 on the wire) -> SI value (enum: choice name)."""
        if self.type == "u32":
            raw &= 0xFFFFFFFF
        if self.type == "enum":
            return self.choices[raw] if 0 <= raw < len(self.choices) else raw
        if self.type == "bool":
            return bool(raw)
        return raw / (1 << self.q) if self.q else raw

    def wire(self, raw):
        """Raw value as the int32 Value signal carries it."""
        raw &= 0xFFFFFFFF
        return raw - (1 << 32) if raw >= 1 << 31 else raw


PARAMS = tuple(Param(**{**p, "choices": tuple(p["choices"])}) for p in gen.PARAMS)
BY_NAME = {p.name: p for p in PARAMS}
BY_ID = {p.id: p for p in PARAMS}
SCHEMA_CRC = gen.SCHEMA_CRC


def _indexed(name):
    """The per-joint (.jN), per-mode (.mN) or per-breakpoint (.kN) parameters of a base name."""
    out = []
    for n in BY_NAME:
        head, _, tail = n.rpartition(".")
        if head == name and len(tail) >= 2 and tail[0] in "jmk" and tail[1:].isdigit():
            out.append(n)
    return out


def lookup(name):
    """Parameter by exact name; a name without .jN that exists per joint raises with a hint."""
    if name in BY_NAME:
        return BY_NAME[name]
    joints = _indexed(name)
    if joints:
        raise ValueError(f"{name} is per joint/mode/breakpoint: use {', '.join(joints)}")
    raise ValueError(f"unknown parameter {name!r}")


def expand(name):
    """Names a user key stands for: 'ctl.kp' -> ctl.kp.j1..j2 (all joints), 'inv.k' ->
    inv.k.m1..m4 (all modes), 'shaper.schedule.z1' -> .k0..k7 (all breakpoints), exact
    otherwise."""
    if name in BY_NAME:
        return [name]
    joints = _indexed(name)
    if not joints:
        raise ValueError(f"unknown parameter {name!r}")
    return joints
