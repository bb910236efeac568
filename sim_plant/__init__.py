"""sim_plant: emulator of the flexible arms of the papers (plant, sensors, amplifiers).

Stable public API (other areas depend on it; numpy/scipy only, no firmware):

    import sim_plant
    plant = sim_plant.make_plant("two_link", elbow_deg=90, noise=False)
    r0 = plant.sample()                 # SensorReadings at t_0 (what SYNC(0) gets)
    r1 = plant.advance([code1, code2])  # apply command(0) over [t_0, t_1), readings at t_1

make_plant(name, **config) -> Plant
    name: "one_link" (De Luca-Siciliano section-5 arm), "two_link"
    (Hillsley-Yurkovich apparatus) or "nbs_link" (Lee et al., NBS: the single
    flexible link in 3-D, finite elements; sim_plant.nbs_link's docstring is its
    interface, sim_plant.nbs_cases the paper's cases). Unknown name or key, wrong type
    or a non-physical value raises ValueError with a one-line reason. Values may be
    given as strings ("2", "true", "0.1,0.2"): they are coerced by the key's
    declared type, so `--config KEY=VALUE` / `--set plant.KEY=VALUE` pass straight in.
    sim_plant.parse_config(["k=v", ...]) -> dict does the KEY=VALUE splitting.
    sim_plant.parameters(name) -> {key: {"default", "unit", "kind", "doc"}} lists every key.

Config keys most scenarios use (all keys: sim_plant.parameters(name) or describe()):
    common     dt (s, 0.001), substeps (0 = auto), integrator (auto|compiled|python: the
               tick compiled by numba or interpreted, the same bits; auto = compiled when
               numba loads, SIM_PLANT_INTEGRATOR overrides; plant.integrator says which ran),
               amplifier (torque|velocity), joints
               (locked|free|servo, for modes()), noise (bool), seed, q0 (rad list),
               theta1_deg, accel_noise_density, accel_highpass_hz, encoder_bits
    one_link   encoder_cpr (7200), load_scale (2 = double M_L and J_L), passive_damping
               (1 = f_i = 0.2 sqrt(k_i)), modes (2), joint_friction; default amplifier torque
    two_link   elbow_deg (180 = extended) or theta2_deg, encoder_cpr_1 (7200),
               encoder_cpr_2 (2000), encoder_cpr (both), modes_per_link (1),
               amplifier_1 / amplifier_2, joint_friction_1/_2, elbow_locked (simulate the
               Table 1 bracket); default amplifier velocity
    nbs_link   SI: length_m, r_outer_m, r_inner_m, youngs_pa, density_kg_m3, payload_n,
               payload_node, elements, target_theta_deg, target_phi_deg, target_r_m,
               gravity, damping (eq. 92 beta), slide_min_m/slide_max_m, theta0_deg,
               phi0_deg, drive_bandwidth_hz (200), velocity_per_volt, encoder_cpr (2^20),
               tracker_*; joints = [theta, phi], velocity-loop drives only; defaults: the
               paper's common parameters with the Fig. 7 arm

Plant
    advance(commands) -> SensorReadings
        commands: one int16 DAC code per joint (+-32767 = +-10 V; exactly what the
        CAN command frame carries); latched by the amplifiers (zero-order hold) for
        exactly one tick `dt` (default 1 ms), integrated with `substeps` fixed RK4
        steps (amplifier lags are exact exponentials inside the tick). Returns the
        readings sampled at t_{k+1}. Deterministic: the same config and commands
        give bit-identical readings and traces, interpreted or compiled, on every CPU
        (no libm, BLAS or SIMD-dispatched numpy in the plant's arithmetic: sim_plant.detmath,
        detlinalg). Cost: see `make bench`.
    sample() -> SensorReadings at the current tick t_k (noise drawn once per tick).
    reset()   back to tick 0 and the initial state; noise re-seeded; trace cleared.
    tick, time (s), dt, joint_count, amplifier_modes ("velocity"/"torque" per joint)
    config: dict key -> effective value; config_units: key -> unit;
    describe(): key -> {"value", "unit", "doc"}.
    true_state() -> dict (SI): tick, t, theta, theta_dot, theta_ddot (per joint),
        delta, delta_dot (modal amplitudes in m; two_link: per link), joint_torque,
        tip_position [x, y] (two_link also elbow_position), tip_deflection,
        tip_slope, endpoint_x_error (x-component of the end-point error w.r.t. the
        rigid arm at the measured joint angles, De Luca Figs 4, 9), tip_accel_link_frame,
        tip_accel_sensor (m/s^2 along the accelerometer axis), energy;
        one_link also link_points / link_point_angles y(eta) (section 4).
        one_link: link_point_angles(eta) y(eta) = theta + w(eta)/eta; endpoint_error(theta_ref).
    trace: Trace, one row per tick (row k = true state at t_k): columns, rows,
        as_arrays() -> {column: ndarray}, to_csv(path).
    modes() -> (frequencies_hz ascending, damping_ratios): undamped natural
        frequencies and damping ratios of the oscillatory modes of the arm
        linearised at its current configuration, with config `joints`:
        locked | free | servo (two_link: locked = elbow bracketed at elbow_deg,
        shoulder in its velocity loop, as in Table 1; free = torque mode, zero
        torque; servo = both amplifiers in their velocity loop, zero command;
        one_link: locked = joint clamped (the clamped-mass frequencies of section 5)).
        Rigid-body and real poles are not listed.
    set_state(x), state_vector(): the mechanical state [q..., qdot...] (SI).
    energy(): kinetic + elastic energy (J).

SensorReadings (raw device integers, the sensor frames' payload)
    (nbs_link: NbsReadings, plus tracker = (x, y, z) int16 counts of 2^-11 m of the end
    point or None on ticks without a measurement, and tracker_status)
    tick; encoder: int32 counter per joint (wraps at `encoder_bits`, default 32,
    homed at angle 0); accel: int16 ADC counts per link tip (+-32767 = +-5 V =
    +-5 g at 1 V/g, saturating); tacho: int16 counts per joint (+-10 V ADC,
    tacho_v_per_rad_s); strain: int16 counts per link root (bending moment over
    +-strain_full_scale N m). as_dict().

Devices (sim_plant.devices; defaults per model, all overridable by config):
    encoders: one_link `encoder_cpr` (7200 = 1800 lines x4); two_link
      `encoder_cpr_1` = 7200 (1800 lines x4), `encoder_cpr_2` = 2000 (500 pulses/rev
      x4), `encoder_cpr` = N sets both (e.g. 1048576 for a high-resolution option).
    accelerometers: +-5 g range (`accel_range_g`), 1 V/g (`accel_sensitivity`),
      16-bit ADC over +-5 V, white noise `accel_noise_density` (50 ug/sqrt(Hz)),
      seeded PCG64 noise (`seed`, `noise` on/off); 6.7 g each (two_link mass model).
      They measure the acceleration of the tip point along the normal of the
      deformed link at the tip: tangential (L thetadd, wdd) and centripetal
      (thetad^2 terms) contributions in the link frame.
    amplifiers (`amplifier` = torque|velocity; two_link also amplifier_1/_2):
      velocity mode: input low-pass `velocity_input_bandwidth_hz`, w_ref =
      velocity_per_volt * V, tau = velocity_loop_gain * (w_ref - w), torque limit and
      back-EMF line (no_load_speed); torque mode: torque_per_volt, current loop of
      torque_bandwidth_hz, torque_limit. DAC quantisation: integer codes, 10/32767 V.

Functions
    gamma_samples(count=...) -> dict eta_ft, gamma, eta_star_ft (one_link Gamma(eta),
      section 4) and sim_plant.beam (frequency equation, mode shapes, beam.gamma) are the
      double-precision references for the firmware's inversion law.

CLI: flexarm-plant modes --model NAME [--config KEY=VALUE ...] --json;
     flexarm-plant gamma --model one_link --json;
     flexarm-plant static --model nbs_link [--case figN] [--config KEY=VALUE ...] --json.
"""
from .plant import ConfigError, Plant, SensorReadings, Trace

__all__ = ["MODELS", "Plant", "SensorReadings", "Trace", "make_plant", "parameters",
           "parse_config", "gamma_samples"]

MODELS = ("one_link", "two_link", "nbs_link")


def _model_class(name):
    if name == "one_link":
        from .one_link import OneLinkArm
        return OneLinkArm
    if name == "two_link":
        from .two_link import TwoLinkArm
        return TwoLinkArm
    if name == "nbs_link":
        from .nbs_link import NbsLink
        return NbsLink
    raise ConfigError(f"unknown plant model {name!r} (known: {', '.join(MODELS)})")


def make_plant(name, **config):
    """Build a plant model by name with config overrides (see module doc)."""
    return _model_class(name)(**config)


def parameters(name):
    """Every config key of a model: {key: {"default", "unit", "kind", "doc"}}."""
    cls = _model_class(name)
    return {p.key: {"default": p.default, "unit": p.unit, "kind": p.kind, "doc": p.doc}
            for p in cls.PARAMS}


def parse_config(items):
    """["KEY=VALUE", ...] -> {KEY: "VALUE"} (values coerced later by make_plant)."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise ConfigError(f"config {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        k = k.strip()
        if not k:
            raise ConfigError(f"config {item!r}: empty key")
        if k in out:
            raise ConfigError(f"config {k}: given twice")
        out[k] = v.strip()
    return out


def gamma_samples(count=401, **config):
    """Gamma(eta) of the one-link arm on `count` points of [0, L] (paper units, ft).

    Returns {"eta_ft": [...], "gamma": [...], "eta_star_ft": first zero or None,
    "eta_star_m": ...}. config: one_link keys (e.g. load_scale=2).
    """
    import numpy as np

    from .one_link import FT
    if count < 2:
        raise ConfigError("gamma: need at least 2 samples")
    p = make_plant("one_link", **config)
    eta = np.linspace(0.0, p.length, int(count))
    g = p.gamma(eta)
    z = p.gamma_zero()
    return {"eta_ft": [float(v / FT) for v in eta], "gamma": [float(v) for v in g],
            "eta_star_ft": None if z is None else z / FT, "eta_star_m": z}
