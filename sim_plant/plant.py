"""Common machinery of the arm models: parameter tables, stepping, readings, trace.

A model subclasses `Plant` and provides
  PARAMS            table of `Param` (key, default, unit, kind, doc, check)
  _build()          derive matrices from self.config (called once); ends with
                    _setup_kernels(kind, scratch size, output size)
  _initial_state()  x0 = [q..., qdot...] as self._kern.vector(...)
  _tick_kernel()    the per-tick function of sim_plant.dynamics (x, outputs in place)
  _outputs_at(x, u) the outputs of that function at any state (a list)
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
bit-identical readings and traces (noise comes from a seeded PCG64), whichever
`integrator` runs the tick (sim_plant.kernels: python or compiled) and on every CPU
(no libm, BLAS or SIMD-dispatched numpy function in the arithmetic: sim_plant.detmath).
"""
import csv
import math

from flexarm_protocol.cli import UsageError

from . import detmath, devices, dynamics, kernels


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


INTEGRATOR_PARAM = Param(
    "integrator", "auto", "1", "str",
    "how the tick's arithmetic runs: compiled (numba, about 10x faster) | python | auto "
    "(compiled when numba loads); the same bits either way (sim_plant.kernels)",
    choices=kernels.KINDS)


def positive(v):
    return None if v > 0 else "must be > 0"


def non_negative(v):
    return None if v >= 0 else "must be >= 0"


def in_range(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"must be in [{lo}, {hi}]"
    return check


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
        if hasattr(self, "_kern"):   # the models whose tick is sim_plant.dynamics's
            self._setup_devices()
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
        self._out_tick = -1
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
        nj = self.joint_count
        if len(commands) != nj:
            raise ValueError(f"{self.name}: expected {nj} command codes, got {len(commands)}")
        last = self._last
        if last is None or last.tick != self.tick:
            self.sample()  # the noise sequence does not depend on whether sample() was called
        amps = self.amplifiers
        for a, c in zip(amps, commands):
            if type(c) is not int or not -32768 <= c <= 32767:
                c = devices.check_dac_code(c)
            a.command(c)
        a0 = amps[0]
        a1 = amps[1] if nj > 1 else a0
        out = self._out
        r = self._tick_fn(self._par, self._dev, self._x, a0.target, a0.state, a1.target,
                          a1.state, self._h, self._wk, out)
        if r[0]:
            self._angle_error()
        a0.state = r[1]
        if nj > 1:
            a1.state = r[2]
        self.tick = tick = self.tick + 1
        self._out_tick = tick
        self._out_list = None      # out.tolist() when asked for (_outputs)
        row = self._row_out.tolist() if self._compiled else out[self._row[0]:self._row[1]]
        self.trace.rows.append((tick * self.dt, *row))
        # the readings at t_k+1: the tick's sensor values (accelerometers with noise or a
        # high-pass: the device's counts() of the kernel's axis acceleration, in joint order)
        acc = r[3 + nj:3 + 2 * nj]
        for a in self.accels:
            if not a.ideal:
                acc = tuple(a.counts(float(out[k])) for a, k in zip(self.accels, self._acc_axis))
                break
        self._last = SensorReadings(tick, r[3:3 + nj], acc, r[3 + 2 * nj:3 + 3 * nj],
                                    r[3 + 3 * nj:3 + 4 * nj])
        return self._last

    # --- the tick's arithmetic (sim_plant.dynamics via sim_plant.kernels) -------------
    def _setup_kernels(self, kind, wk_size, out_size, row):
        """Kernels of `kind` and their buffers; self._par_list must hold the parameters.
        wk_size(ns) -> the scratch size for ns sub-steps; row: where the trace row (the
        TRACE_COLUMNS after t) starts in the outputs."""
        self._row = (row, row + len(self.TRACE_COLUMNS) - 1)
        k = kernels.get(kind)
        self._kern = k
        self._compiled = k.kind == "compiled"
        self.integrator = k.kind
        self._par = k.vector(self._par_list)
        self._wk_size = wk_size
        self._out = k.vector([0.0] * out_size)
        self._tick_fn = self._tick_kernel()
        # the trace row's part of `out`: a view that stays valid (compiled), else the list
        self._row_out = self._out[self._row[0]:self._row[1]] if self._compiled else self._out
        self._out_tick = -1
        self._out_list = None

    def _setup_devices(self):
        """The devices' constants (dynamics.DEV_*) for the tick, once `substeps` is known."""
        ns, h = self.substeps, self._h
        nj = self.joint_count
        head, fac = [float(ns), float(nj)], []
        for j in range(nj):
            amp, f = self.amplifiers[j].kernel_constants(ns, h)
            row = (amp + self.encoders[j].kernel_constants() + self.accels[j].kernel_constants()
                   + self.tachos[j].kernel_constants() + self.strains[j].kernel_constants() + [0.0])
            assert len(row) == dynamics.DEV_J
            head += row
            fac += f
        k = self._kern
        self._dev = k.vector(head + fac)
        self._wk = k.vector([0.0] * self._wk_size(ns))
        if self._compiled:   # load (or compile) the machine code now, not in the first tick
            self._tick_fn(self._par, self._dev, self._kern.vector(self._x), 0.0, 0.0, 0.0, 0.0,
                          self._h, self._wk, self._out)

    def _outputs(self, x):
        """The kernel outputs at state x (a list): cached for the current state."""
        if x is self._x:
            if self._out_tick != self.tick:
                self._out_list = self._outputs_at(x, [a.state for a in self.amplifiers])
                self._out_tick = self.tick
            elif self._out_list is None:   # computed by the last tick
                self._out_list = self._out.tolist() if self._compiled else list(self._out)
            return self._out_list
        return self._outputs_at(x, [a.state for a in self.amplifiers])

    @staticmethod
    def _xlist(x):
        return x.tolist() if hasattr(x, "tolist") else list(x)

    def _trace_row(self, x):
        """Row of TRACE_COLUMNS at state x: t, then the kernel's trace-row outputs."""
        a, b = self._row
        return (self.tick * self.dt,) + tuple(self._outputs(x)[a:b])

    def _state_changed(self):
        self._out_tick = -1
        self._last = None
        self.trace.rows[-1] = self._trace_row(self._x)

    def _angle_error(self):
        raise ValueError(f"{self.name}: a joint angle left +-{detmath.TRIG_LIMIT:g} rad "
                         f"(the range of the plant's deterministic trigonometry)")

    def set_state(self, x):
        """Overwrite the full mechanical state [q..., qdot...] (tests, scenario setup)."""
        x = [float(v) for v in x]
        if len(x) != len(self._x):
            raise ValueError(f"{self.name}: state has {len(self._x)} entries, got {len(x)}")
        self._x = self._kern.vector(x)
        self._state_changed()

    def state_vector(self):
        """Copy of the mechanical state [q..., qdot...] (SI)."""
        return [float(v) for v in self._x]

    def modal_state(self):
        """(amplitudes [m], rates [m/s]) of joint 0's link modes, for a modal-state sensor."""
        raise ValueError(f"{self.name}: no modal-state sensor (one_link only)")
