"""Common machinery of the arm models: parameter tables, stepping, readings, trace.

A model subclasses `Plant` and provides
  PARAMS            table of `Param` (key, default, unit, kind, doc, check)
  _build()          derive matrices from self.config (called once)
  _initial_state()  list/array x0 = [q..., qdot...]
  _deriv(x, u)      time derivative of the state, u = amplifier states (one per joint)
  _sensors(x)       (encoder counts, accel counts, tacho counts, strain counts)
  _trace_row(x)     tuple of floats matching TRACE_COLUMNS
  true_state(), modes()

Stepping contract (DESIGN.md, "The tick"): at tick k the plant holds x(t_k);
sample() returns the sensor values at t_k (what SYNC(k) gets); advance(cmd)
latches the DAC codes of command(k) in the amplifiers (zero-order hold),
integrates [t_k, t_k+1) with `substeps` fixed RK4 steps (amplifier lags are
exact exponentials inside the tick, see Amplifier.stage_values) and returns the
readings at t_k+1.
Everything is deterministic: the same configuration and commands give
bit-identical readings and traces (noise comes from a seeded PCG64).
"""
import csv
import math

from flexarm_protocol.cli import UsageError

from . import devices


class ConfigError(UsageError, ValueError):
    """A configuration the plant refuses (a key, a value, a combination): bad input, so one
    line and exit 2 on a command line (UsageError); a ValueError to API callers."""

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


class Param:
    """One configuration key of a model.

    kind: "float", "int", "bool", "str" (with choices) or "floats" (tuple of floats).
    check(value) -> None or a message saying why the value is not physical.
    """

    def __init__(self, key, default, unit, kind, doc, check=None, choices=None):
        self.key, self.default, self.unit, self.kind = key, default, unit, kind
        self.doc, self.check, self.choices = doc, check, choices

    def coerce(self, value):
        k = self.key
        try:
            if self.kind == "float":
                if isinstance(value, bool):
                    raise ValueError
                v = float(value)
                if not math.isfinite(v):
                    raise ValueError
            elif self.kind == "int":
                if isinstance(value, bool):
                    raise ValueError
                if isinstance(value, str):
                    v = int(value.strip(), 0)
                else:
                    v = int(value)
                    if v != value:
                        raise ValueError
            elif self.kind == "bool":
                if isinstance(value, str):
                    s = value.strip().lower()
                    if s in _TRUE:
                        v = True
                    elif s in _FALSE:
                        v = False
                    else:
                        raise ValueError
                elif value in (0, 1, True, False):
                    v = bool(value)
                else:
                    raise ValueError
            elif self.kind == "str":
                v = str(value)
            elif self.kind == "floats":
                if isinstance(value, str):
                    parts = [p for p in value.replace(";", ",").split(",") if p.strip()]
                    v = tuple(float(p) for p in parts)
                else:
                    v = tuple(float(p) for p in value)
                if not all(math.isfinite(p) for p in v):
                    raise ValueError
            else:  # pragma: no cover - table error
                raise AssertionError(self.kind)
        except (TypeError, ValueError):
            raise ConfigError(f"config {k}={value!r}: expected {self.kind}") from None
        if self.choices is not None and v not in self.choices:
            raise ConfigError(f"config {k}={value!r}: must be one of {'|'.join(self.choices)}")
        if self.check is not None:
            why = self.check(v)
            if why:
                raise ConfigError(f"config {k}={value!r}: {why}")
        return v


def positive(v):
    return None if v > 0 else "must be > 0"


def non_negative(v):
    return None if v >= 0 else "must be >= 0"


def in_range(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"must be in [{lo}, {hi}]"
    return check


# --- sensor configuration keys every model declares alike (sim_plant.devices) ---------
def encoder_cpr(default, doc, key="encoder_cpr", check=positive):
    """An encoder's counts per revolution after x4 decoding (devices.Encoder)."""
    return Param(key, default, "counts/rev", "int", doc, check)


ENCODER_BITS = Param("encoder_bits", 32, "bit", "int", "hardware counter width (16, 24 or 32)",
                     lambda v: None if v in (16, 24, 32) else "must be 16, 24 or 32")
ACCELEROMETER = (   # devices.Accelerometer
    Param("accel_range_g", 5.0, "g", "float", "accelerometer range (output saturates)", positive),
    Param("accel_sensitivity", 1.0, "V/g", "float", "accelerometer sensitivity", positive),
    Param("accel_noise_density", 50e-6, "g/sqrt(Hz)", "float", "accelerometer noise density",
          non_negative),
    Param("accel_highpass_hz", 0.0, "Hz", "float",
          "piezo accelerometer low-frequency corner (0 = DC response)", non_negative),
)
SENSOR_NOISE = (
    Param("noise", True, "1", "bool", "sensor noise on/off"),
    Param("seed", 1, "1", "int", "noise seed (PCG64)", non_negative),
)


def tachometer_gain(default):
    """devices.Tachometer: volts per rad/s into the +-10 V ADC."""
    return Param("tacho_v_per_rad_s", default, "V/(rad/s)", "float", "tachometer gain (+-10 V ADC)",
                 positive)


def strain_full_scale(default, doc="root strain gauge full scale"):
    """devices.StrainGauge: the bending moment at the ADC's full scale."""
    return Param("strain_full_scale", default, "N m", "float", doc, positive)


class SensorReadings:
    """Raw device values at one tick instant (what the sensor frames carry).

    tick:    tick index k of the sampling instant t_k = k * dt
    encoder: tuple of int32 encoder counter values, one per joint
    accel:   tuple of int16 tip-accelerometer ADC counts, one per link
    tacho:   tuple of int16 tachometer ADC counts, one per joint
    strain:  tuple of int16 base (root) strain-gauge counts, one per link
    """

    __slots__ = ("tick", "encoder", "accel", "tacho", "strain")

    def __init__(self, tick, encoder, accel, tacho, strain):
        self.tick, self.encoder, self.accel, self.tacho, self.strain = (
            tick, encoder, accel, tacho, strain)

    def as_dict(self):
        return {"tick": self.tick, "encoder": list(self.encoder), "accel": list(self.accel),
                "tacho": list(self.tacho), "strain": list(self.strain)}

    def __eq__(self, other):
        return isinstance(other, SensorReadings) and self.as_dict() == other.as_dict()

    def __repr__(self):
        return (f"SensorReadings(tick={self.tick}, encoder={self.encoder}, accel={self.accel}, "
                f"tacho={self.tacho}, strain={self.strain})")


def column_unit(name):
    """SI unit of a TRACE_COLUMNS entry (for CSV headers "name [unit]")."""
    if name == "t":
        return "s"
    if name == "energy":
        return "J"
    if name in ("torque", "tau1", "tau2"):
        return "N m"
    if name.startswith("theta"):
        return "rad/s" if name.endswith("_dot") else "rad"
    if name.startswith("delta"):
        return "m/s" if name.endswith("_dot") else "m"
    return "m"   # positions: tip_x, tip_y, elbow_x, elbow_y, tip_deflection


class Trace:
    """True state recorded once per tick (row k is the state at t_k)."""

    def __init__(self, columns):
        self.columns = tuple(columns)
        self.rows = []
        self.first_tick = 0       # tick of rows[0] (moves on with drop_before)

    def __len__(self):
        return len(self.rows)

    def clear(self):
        self.rows.clear()
        self.first_tick = 0

    def drop_before(self, tick):
        """Forget the rows of ticks before `tick` (long runs keep memory flat)."""
        n = max(0, min(len(self.rows), tick - self.first_tick))
        del self.rows[:n]
        self.first_tick += n

    def as_arrays(self):
        """dict column -> numpy array."""
        import numpy as np
        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.columns))
        return {c: data[:, i] for i, c in enumerate(self.columns)}

    def to_csv(self, path):
        """Write the trace as CSV with a header row "name [unit]" (repr-exact floats)."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([f"{c} [{column_unit(c)}]" for c in self.columns])
            for r in self.rows:
                w.writerow([repr(float(v)) for v in r])


class Plant:
    """Base class; see the module docstring and sim_plant.__init__ for the API."""

    name = "plant"
    joint_count = 1
    PARAMS = ()
    TRACE_COLUMNS = ()

    def __init__(self, **config):
        table = {p.key: p for p in self.PARAMS}
        unknown = sorted(set(config) - set(table))
        if unknown:
            raise ConfigError(f"unknown config key for {self.name}: {', '.join(unknown)} "
                             f"(known: {', '.join(sorted(table))})")
        self._given = set(config)
        cfg = {}
        for key, p in table.items():
            cfg[key] = p.coerce(config[key]) if key in config else p.default
        self._params = table
        self.config = cfg
        self.config_units = {k: p.unit for k, p in table.items()}
        self.dt = cfg["dt"]
        self._build()
        self._x = self._initial_state()
        self.substeps = cfg["substeps"] or self.auto_substeps()
        self._h = self.dt / self.substeps
        self.trace = Trace(self.TRACE_COLUMNS)
        self.reset()

    AUTO_STEP_OSC = 0.05   # rad of an oscillatory pole per RK4 step
    AUTO_STEP_REAL = 0.8   # |lambda| h of a real (first-order, decaying) pole per step

    def auto_substeps(self):
        """RK4 steps per tick: oscillatory poles turn <= 0.05 rad per step (RK4 energy
        error ~ (w h)^6/144 per step), real poles (servo lags) have |lambda| h <= 0.8."""
        import numpy as np
        import scipy.linalg
        need = 1.0
        for joints in ("free", "servo", "locked"):
            mass, damp, stiff = self.linear_matrices(joints)
            n = mass.shape[0]
            a = np.zeros((2 * n, 2 * n))
            a[:n, n:] = np.eye(n)
            a[n:, :n] = -np.linalg.solve(mass, stiff)
            a[n:, n:] = -np.linalg.solve(mass, damp)
            for lam in scipy.linalg.eigvals(a):
                osc = abs(lam.imag) > 1e-9 * max(1.0, abs(lam))
                lim = self.AUTO_STEP_OSC if osc else self.AUTO_STEP_REAL
                need = max(need, abs(lam) * self.dt / lim)
        return max(1, int(math.ceil(need - 1e-9)))

    # --- configuration -------------------------------------------------------------
    def describe(self):
        """dict key -> {"value", "unit", "doc"} of every effective parameter."""
        return {k: {"value": self.config[k], "unit": p.unit, "doc": p.doc}
                for k, p in self._params.items()}

    @property
    def amplifier_modes(self):
        """Tuple of "torque"/"velocity", one per joint."""
        return tuple(a.mode for a in self.amplifiers)

    # --- stepping ------------------------------------------------------------------
    def reset(self):
        """Back to the initial state at tick 0 (noise generator re-seeded, trace cleared)."""
        self.tick = 0
        self._x = self._initial_state()
        for a in self.amplifiers:
            a.reset()
        self._rng_reset()
        self.trace.clear()
        self.trace.rows.append(self._trace_row(self._x))
        self._last = None

    def _rng_reset(self):
        pass

    @property
    def time(self):
        """Simulated time t_k = tick * dt (s)."""
        return self.tick * self.dt

    def sample(self):
        """Sensor readings at the current tick instant t_k (cached, noise drawn once)."""
        if self._last is None or self._last.tick != self.tick:
            enc, acc, tac, stn = self._sensors(self._x)
            self._last = SensorReadings(self.tick, enc, acc, tac, stn)
        return self._last

    def advance(self, commands):
        """Apply command(k) (int16 DAC codes, one per joint) over one tick; readings at t_k+1."""
        if len(commands) != self.joint_count:
            raise ValueError(f"{self.name}: expected {self.joint_count} command codes, "
                             f"got {len(commands)}")
        if self._last is None or self._last.tick != self.tick:
            self.sample()  # the noise sequence does not depend on whether sample() was called
        for a, c in zip(self.amplifiers, commands):
            a.command(devices.check_dac_code(c))
        x = self._x
        h = self._h
        deriv = self._deriv
        add = self._axpy
        stages = [a.stage_values(self.substeps, h) for a in self.amplifiers]
        for j in range(self.substeps):
            u1 = [st[j][0] for st in stages]
            um = [st[j][1] for st in stages]
            u4 = [st[j][2] for st in stages]
            k1 = deriv(x, u1)
            k2 = deriv(add(x, 0.5 * h, k1), um)
            k3 = deriv(add(x, 0.5 * h, k2), um)
            k4 = deriv(add(x, h, k3), u4)
            x = self._rk4_combine(x, h, k1, k2, k3, k4)
        for a in self.amplifiers:
            a.end_tick(self.dt)
        self._x = x
        self.tick += 1
        self.trace.rows.append(self._trace_row(x))
        return self.sample()

    # list-based state by default; numpy models override these two
    @staticmethod
    def _axpy(x, a, y):
        return [xi + a * yi for xi, yi in zip(x, y)]

    @staticmethod
    def _rk4_combine(x, h, k1, k2, k3, k4):
        c = h / 6.0
        return [xi + c * (a + 2.0 * b + 2.0 * cc + d)
                for xi, a, b, cc, d in zip(x, k1, k2, k3, k4)]


    def set_state(self, x):
        """Overwrite the full mechanical state [q..., qdot...] (tests, scenario setup)."""
        x = list(float(v) for v in x)
        if len(x) != len(self._x):
            raise ValueError(f"{self.name}: state has {len(self._x)} entries, got {len(x)}")
        self._x = type(self._x)(x) if not isinstance(self._x, list) else x
        self._last = None
        self.trace.rows[-1] = self._trace_row(self._x)

    def state_vector(self):
        """Copy of the mechanical state [q..., qdot...] (SI)."""
        return [float(v) for v in self._x]

    def modal_state(self):
        """(amplitudes [m], rates [m/s]) of joint 0's link modes, for a modal-state sensor."""
        raise ValueError(f"{self.name}: no modal-state sensor (one_link only)")
