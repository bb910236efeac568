"""Bench devices between the arm's physics and the raw integers on the CAN bus.

Every device turns an SI quantity into the raw integer its hardware produces
(or a raw DAC code into an SI quantity) with the device's quantisation,
range, saturation and, where the hardware has it, noise. All numbers are
documented in the constructors; the arm models pick defaults from the papers.

Conventions (DESIGN.md, Numbers: conversions happen once, at the device edge):
- amplifier command: DAC code, int16, +-32767 = +-10 V (code * 10/32767 V).
- encoder: quadrature counter of `bits` bits (default 32) counting
  `cpr` counts per revolution (lines x 4), two's complement, sign-extended
  to int32, counting from 0 at joint angle 0 (homed), wrapping as the
  hardware counter does.
- accelerometer: +-5 g over +-5 V at 1 V/g into a 16-bit ADC whose full
  scale is +-5 V (int16 +-32767 = +-5 V = +-5 g); the analog output
  saturates at +-5 V.
- tachometer: V per rad/s into a 16-bit ADC over +-10 V.
- base strain gauge: bridge calibrated in root bending moment, int16 over
  +-`full_scale_nm` N m.
"""
import math

import numpy as np

from . import fixedmath as fm

DAC_FULL_SCALE_CODE = 32767
DAC_FULL_SCALE_V = 10.0
ADC_FULL_SCALE_CODE = 32767     # every sensor ADC: int16 +-32767 at +- its full-scale voltage
TACHO_ADC_FULL_SCALE_V = 10.0   # the tachometer ADC's input range: +-10 V over int16
G0 = 9.80665  # m/s^2 per g


def check_dac_code(code):
    """Validate one int16 DAC code; returns it as int."""
    c = int(code)
    if c != code or c < -32768 or c > 32767:
        raise ValueError(f"amplifier command {code!r} is not an int16 DAC code")
    return c


def dac_volts(code):
    """Volts out of the command DAC for an int16 code (-32768 clips to -10 V)."""
    c = max(-DAC_FULL_SCALE_CODE, min(DAC_FULL_SCALE_CODE, code))
    return c * (DAC_FULL_SCALE_V / DAC_FULL_SCALE_CODE)


def _sat16(x):
    """Round to nearest and saturate to the int16 range used on the bus (+-32767)."""
    if x != x:  # NaN guard: a broken model must not crash the bus codec
        return 0
    r = math.floor(x + 0.5)
    if r > 32767:
        return 32767
    if r < -32767:
        return -32767
    return int(r)


class Encoder:
    """Incremental quadrature encoder with a wrapping hardware counter."""

    def __init__(self, cpr, bits=32, offset_counts=0):
        if cpr <= 0 or int(cpr) != cpr:
            raise ValueError(f"encoder counts per revolution must be a positive integer, got {cpr!r}")
        if bits not in (16, 24, 32):
            raise ValueError(f"encoder counter width must be 16, 24 or 32 bits, got {bits!r}")
        self.cpr = int(cpr)
        self.bits = int(bits)
        self.offset_counts = int(offset_counts)
        self.counts_per_rad = self.cpr / (2.0 * math.pi)
        self._mod = 1 << self.bits
        self._half = 1 << (self.bits - 1)

    def counts(self, angle_rad):
        """Counter value (int32) for a joint angle: floor(angle * cpr / 2pi) + offset, wrapped."""
        n = math.floor(angle_rad * self.counts_per_rad) + self.offset_counts
        n = (n + self._half) % self._mod - self._half
        return int(n)

    def angle(self, counts):
        """Nominal angle of a count (lower edge of its cell) without unwrapping."""
        return counts / self.counts_per_rad


ACCEL_ADC_FULL_SCALE_V = 5.0   # the accelerometer ADC's input range: +-5 V over int16


class Accelerometer:
    """Single-axis tip accelerometer (Kistler PiezoBEAM class, Hillsley-Yurkovich sec. 2).

    range_g: analog output saturates at +-range_g (volts = g * sensitivity);
    sensitivity_v_per_g: 1 V/g; adc_full_scale_v: ADC input range +-5 V over int16;
    noise_density_g_rthz: white noise density (g/sqrt(Hz)), sampled at 1/dt so the rms
    per sample is density * sqrt(1/(2 dt)); rng: numpy Generator or None (noise off).
    highpass_hz: piezoelectric sensors do not pass DC; > 0 applies a first-order
    high-pass of that corner to the samples (y_k = a (y_k-1 + x_k - x_k-1),
    a = tau / (tau + dt)); 0 (default) = ideal DC response.
    counts() must be called once per sample instant (Plant.sample() does).
    """

    def __init__(self, dt, range_g=5.0, sensitivity_v_per_g=1.0, adc_full_scale_v=ACCEL_ADC_FULL_SCALE_V,
                 noise_density_g_rthz=50e-6, rng=None, mass_kg=0.0067, highpass_hz=0.0):
        if range_g <= 0 or sensitivity_v_per_g <= 0 or adc_full_scale_v <= 0:
            raise ValueError("accelerometer range, sensitivity and ADC full scale must be > 0")
        if noise_density_g_rthz < 0:
            raise ValueError("accelerometer noise density must be >= 0")
        self.range_g = float(range_g)
        self.sensitivity = float(sensitivity_v_per_g)
        self.adc_fs_v = float(adc_full_scale_v)
        self.mass_kg = float(mass_kg)
        self.counts_per_v = 32767.0 / self.adc_fs_v
        self.v_limit = self.range_g * self.sensitivity
        self.noise_rms_g = noise_density_g_rthz * math.sqrt(0.5 / dt)
        self.rng = rng if self.noise_rms_g > 0 else None
        if highpass_hz < 0:
            raise ValueError("accelerometer high-pass corner must be >= 0")
        if highpass_hz > 0:
            tau = 1.0 / (2.0 * math.pi * highpass_hz)
            self.hp_alpha = tau / (tau + dt)
        else:
            self.hp_alpha = None
        self.reset()

    def reset(self):
        self._hp_x = None
        self._hp_y = 0.0

    def counts(self, accel_mps2):
        """ADC counts (int16) for the acceleration along the sensitive axis."""
        g = accel_mps2 / G0
        if self.hp_alpha is not None:
            if self._hp_x is None:
                self._hp_x = g  # switched on in a steady state
            self._hp_y = self.hp_alpha * (self._hp_y + g - self._hp_x)
            self._hp_x = g
            g = self._hp_y
        if self.rng is not None:
            g += self.noise_rms_g * self.rng.standard_normal()
        v = g * self.sensitivity
        if v > self.v_limit:
            v = self.v_limit
        elif v < -self.v_limit:
            v = -self.v_limit
        return _sat16(v * self.counts_per_v)

    def mps2(self, counts):
        """Acceleration (m/s^2) of an ADC count (inverse of the noiseless conversion)."""
        return counts / self.counts_per_v / self.sensitivity * G0


class Tachometer:
    """Colocated velocity sensor: volts = v_per_rad_s * joint rate, 16-bit ADC over +-10 V."""

    def __init__(self, v_per_rad_s, adc_full_scale_v=TACHO_ADC_FULL_SCALE_V):
        if v_per_rad_s <= 0:
            raise ValueError("tachometer gain must be > 0")
        self.v_per_rad_s = float(v_per_rad_s)
        self.counts_per_rad_s = self.v_per_rad_s * 32767.0 / adc_full_scale_v

    def counts(self, rate_rad_s):
        return _sat16(rate_rad_s * self.counts_per_rad_s)


class StrainGauge:
    """Root bending-moment bridge: int16 counts over +-full_scale_nm N m."""

    def __init__(self, full_scale_nm):
        if full_scale_nm <= 0:
            raise ValueError("strain gauge full scale must be > 0")
        self.full_scale_nm = float(full_scale_nm)
        self.counts_per_nm = 32767.0 / self.full_scale_nm

    def counts(self, moment_nm):
        return _sat16(moment_nm * self.counts_per_nm)


class ModalSensor:
    """The modal state of a link as a bench measurement (SENSOR_MODAL_M<i> frames): per
    mode the amplitude delta_i in m Q27 and its rate in m/s Q24, each a 24-bit signed
    integer (+-0.0625 m, +-0.5 m/s), nearest, saturated at the range. De Luca-Siciliano
    section 5 assumes this state measured; the emulator gives its own, unfiltered."""

    DELTA_Q, RATE_Q, BITS = 27, 24, 24

    @classmethod
    def _raw(cls, value, q):
        hi = (1 << (cls.BITS - 1)) - 1
        raw = int(round(float(value) * (1 << q)))
        return max(-hi, min(hi, raw)), abs(raw) > hi

    @classmethod
    def counts(cls, deltas, rates):
        """[(delta raw, rate raw, saturated)] per mode."""
        out = []
        for d, r in zip(deltas, rates):
            dq, ds = cls._raw(d, cls.DELTA_Q)
            rq, rs = cls._raw(r, cls.RATE_Q)
            out.append((dq, rq, ds or rs))
        return out


class Amplifier:
    """Servo amplifier of one joint, in "torque" (current) or "velocity" mode.

    All parameters are at the joint (after any gearbox).

    torque mode: tau_ref = torque_per_volt * V; the current loop makes the joint
      torque follow tau_ref as a first-order lag of bandwidth torque_bandwidth_hz
      (exact exponential inside a tick, the command being held by the DAC);
      |tau| <= torque_limit.
    velocity mode (the Hillsley-Yurkovich amplifiers, an analog loop closed
      around the motor with a tachometer): the command passes an input low-pass
      of velocity_input_bandwidth_hz, w_ref = velocity_per_volt * V_f, and the
      loop torque is tau = velocity_loop_gain * (w_ref - w_joint), limited by
      the torque (current) limit and by the supply voltage through back-EMF:
      tau <= torque_limit * (1 - w/no_load_speed) when accelerating,
      tau >= -torque_limit * (1 + w/no_load_speed) when braking (motor line).
      The joint rate then follows w_ref as a low-pass whose corner is
      velocity_loop_gain / (inertia seen by the joint).
    """

    MODES = ("torque", "velocity")

    def __init__(self, mode, dt, torque_per_volt, torque_limit, torque_bandwidth_hz,
                 velocity_per_volt, velocity_loop_gain, velocity_input_bandwidth_hz,
                 no_load_speed):
        if mode not in self.MODES:
            raise ValueError(f"amplifier mode must be torque or velocity, got {mode!r}")
        for name, v in (("torque_per_volt", torque_per_volt), ("torque_limit", torque_limit),
                        ("torque_bandwidth_hz", torque_bandwidth_hz),
                        ("velocity_per_volt", velocity_per_volt),
                        ("velocity_loop_gain", velocity_loop_gain),
                        ("velocity_input_bandwidth_hz", velocity_input_bandwidth_hz),
                        ("no_load_speed", no_load_speed)):
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"amplifier {name} must be a positive number, got {v!r}")
        self.mode = mode
        self.dt = dt
        self.torque_per_volt = float(torque_per_volt)
        self.torque_limit = float(torque_limit)
        self.tau_c = 1.0 / (2.0 * math.pi * torque_bandwidth_hz)
        self.velocity_per_volt = float(velocity_per_volt)
        self.loop_gain = float(velocity_loop_gain)
        self.tau_v = 1.0 / (2.0 * math.pi * velocity_input_bandwidth_hz)
        self.no_load_speed = float(no_load_speed)
        self._exps = {}      # exponential factors of a tick, by (h, lag) / (mode, substeps, h, lag)
        self.reset()

    def _exp(self, a):
        return fm.exp(a)     # the same bits on every CPU (sim_plant.fixedmath), not libm's

    def reset(self):
        self.state = 0.0     # torque mode: joint torque (N m); velocity mode: filtered volts
        self.target = 0.0    # value the state relaxes to during this tick
        self.volts = 0.0

    def command(self, code):
        """Latch a DAC code for the coming tick."""
        self.volts = dac_volts(code)
        if self.mode == "torque":
            t = self.torque_per_volt * self.volts
            self.target = max(-self.torque_limit, min(self.torque_limit, t))
        else:
            self.target = self.volts

    def lag(self):
        return self.tau_c if self.mode == "torque" else self.tau_v

    def state_at(self, s, tau):
        """State s seconds into the tick (exact first-order response)."""
        return self.target + (self.state - self.target) * self._exp(-s / tau)

    def end_tick(self, h):
        T = self.lag()
        f = self._exps.get((h, T))
        if f is None:
            f = self._exps[(h, T)] = fm.exp(-h / T)
        self.state = self.target + (self.state - self.target) * f   # state_at(h, T), its factor kept

    def stage_values(self, substeps, h):
        """Amplifier states for the RK4 stages of each sub-step of this tick:
        list of (start, mid, end) per sub-step.

        velocity mode: the exact input-filter samples (its lag is slow next to h).
        torque mode: the current loop's lag (0.16 ms at 1 kHz) is much shorter than a
        sub-step, so samples would integrate its transient badly (Simpson on
        exp(-6 x)); instead the three values are chosen so that the RK4 update of a
        double integrator driven by tau(t) = c + d exp(-t/T) is exact for both the
        velocity (int tau) and the position (int (h - t) tau) increment, with the end
        value the true one. For constant or linear tau they are the samples.
        """
        T = self.lag()
        c = self.target
        d0 = self.state - c
        key = (self.mode, substeps, h, T)
        factors = self._exps.get(key)          # the exponentials of a tick repeat every tick: kept
        if self.mode != "torque":
            if factors is None:
                factors = self._exps[key] = [(fm.exp(-(j * h) / T), fm.exp(-(j * h + 0.5 * h) / T),
                                              fm.exp(-(j * h + h) / T)) for j in range(substeps)]
            return [(c + d0 * e0, c + d0 * em, c + d0 * e1) for e0, em, e1 in factors]
        if factors is None:
            factors = self._exps[key] = (fm.exp(-h / T), [fm.exp(-j * h / T) for j in range(substeps)])
        E, decay = factors
        out = []
        for j in range(substeps):
            d = d0 * decay[j]
            i0 = c * h + d * T * (1.0 - E)
            i1 = 0.5 * c * h * h + d * (h * T - T * T * (1.0 - E))
            g4 = c + d * E
            gm = 0.5 * (6.0 * i0 / h - 6.0 * i1 / (h * h) - g4)
            g1 = 6.0 * i1 / (h * h) - 2.0 * gm
            out.append((g1, gm, g4))
        return out

    def torque(self, x, rate):
        """Joint torque for amplifier state x (see state_at) and joint rate (rad/s)."""
        if self.mode == "torque":
            return x
        t = self.loop_gain * (self.velocity_per_volt * x - rate)
        lim = self.torque_limit
        w = rate / self.no_load_speed
        hi = lim * (1.0 - w)   # motor line: back-EMF eats the supply voltage
        lo = -lim * (1.0 + w)
        if hi > lim:
            hi = lim
        if lo < -lim:
            lo = -lim
        if t > hi:
            t = hi
        elif t < lo:
            t = lo
        return t



TRACKER_LSB_M = 2.0 ** -11          # m per count of SENSOR_TRACKER X/Y/Z (0.48828125 mm)
TRACKER_FULL_SCALE_COUNTS = 32767   # int16, +-15.9995 m
TRACKER_STATUS_OVER_RANGE = 0x1


class Tracker3D:
    """End-effector position tracker (the measurement Lee et al. eq. 55 assumes).

    A laser-tracker / optical-CMM class instrument at the arm's pivot, axes those of the
    paper's Fig. 1 (z up), reporting the end point (x*, y*, z*) as one int16 per axis in
    counts of TRACKER_LSB_M = 2^-11 m (0.488 mm), range +-32767 counts = +-15.9995 m
    (saturating; status bit0 when a coordinate was clipped), white Gaussian noise of
    `noise_m` rms per axis (rng: numpy Generator or None = noise off), a new measurement
    every `period_ticks` ticks (on ticks k with k % period_ticks == 0), taken
    `latency_ticks` ticks before the SYNC it answers (1: the frame of SYNC(k) carries the
    position at t_(k-1)). record(position) must be called once per tick instant, in
    order, from tick 0 (the arm was at rest at its tick-0 position before t_0).
    """

    def __init__(self, noise_m=1e-4, period_ticks=10, latency_ticks=1, rng=None):
        if noise_m < 0:
            raise ValueError("tracker noise must be >= 0")
        if int(period_ticks) != period_ticks or period_ticks < 1:
            raise ValueError("tracker period must be an integer number of ticks >= 1")
        if int(latency_ticks) != latency_ticks or latency_ticks < 0:
            raise ValueError("tracker latency must be an integer number of ticks >= 0")
        self.noise_m = float(noise_m)
        self.period = int(period_ticks)
        self.latency = int(latency_ticks)
        self.rng = rng if self.noise_m > 0 else None
        self.reset()

    def reset(self):
        import collections
        self._hist = collections.deque(maxlen=self.latency + 1)

    def record(self, position):
        """Store the true end-point position (m, 3 values) of the next tick instant."""
        p = tuple(float(v) for v in position)
        if not self._hist:
            self._hist.extend([p] * (self.latency + 1))
        else:
            self._hist.append(p)

    @staticmethod
    def quantise(position):
        """((x, y, z) counts, status) of a position in m: nearest count, saturated."""
        out, status = [], 0
        for v in position:
            r = math.floor(v / TRACKER_LSB_M + 0.5) if v == v else 0
            if r > TRACKER_FULL_SCALE_COUNTS or r < -TRACKER_FULL_SCALE_COUNTS:
                status |= TRACKER_STATUS_OVER_RANGE
                r = max(-TRACKER_FULL_SCALE_COUNTS, min(TRACKER_FULL_SCALE_COUNTS, r))
            out.append(int(r))
        return tuple(out), status

    def reading(self, tick):
        """(counts, status) for the answer to SYNC(tick), or (None, 0) on ticks without a
        measurement. Call once per tick (the noise is drawn here)."""
        if tick % self.period != 0 or not self._hist:
            return None, 0
        p = self._hist[0]
        if self.rng is not None:
            p = tuple(v + self.noise_m * self.rng.standard_normal() for v in p)
        return self.quantise(p)

    @staticmethod
    def metres(counts):
        """Position (m) of raw counts."""
        return tuple(c * TRACKER_LSB_M for c in counts)


def make_rng(seed):
    """Deterministic noise source (PCG64) for a seed."""
    return np.random.Generator(np.random.PCG64(int(seed)))
