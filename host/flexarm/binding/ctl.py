"""flexarm.binding.ctl: ctypes binding to the controller modules of the C core.

Mirrors the public parameter/input/output structs of firmware/core (ctl.h,
inversion.h, observer.h, pd.h, accfb.h, slew.h) and wraps the step functions so
Python can drive the fixed-point controller (software in the loop) and compare
it with the double-precision twins (flexarm.twins.inversion, ref_observer,
ref_ctl). Library loading is flexarm.binding.core's.
"""
import ctypes

import numpy as np

from flexarm.binding import core
from flexarm.errors import FlexarmError

c_i32, c_u32, c_u8, c_bool, c_i64, c_int, c_uint = (ctypes.c_int32, ctypes.c_uint32, ctypes.c_uint8,
                                                    ctypes.c_bool, ctypes.c_int64, ctypes.c_int, ctypes.c_uint)

INV_MAX_MODES = 4
OBS_MAX_MODES = 4
OBS_MAX_STATES = 2 * (OBS_MAX_MODES + 1)
OBS_MAX_OUTPUTS = 3
CTL_MAX_JOINTS = 2
SLEW_MAX_MODES = 3
CF_MAX_ELEMS = 4
CF_MAX_STATES = 2 * (CF_MAX_ELEMS + 1)
CF_AXES = 2

STATUS = {0: "ok", -1: "arg", -2: "param", -3: "gamma", -4: "mode", -5: "state", -6: "move",
          -7: "singular", -8: "dependency", -9: "unstable"}


class CtlError(FlexarmError, RuntimeError):
    def __init__(self, fn, rc):
        super().__init__(f"{fn} returned {rc} ({STATUS.get(rc, '?')})")
        self.rc = rc


def _check(fn, rc):
    if rc != 0:
        raise CtlError(fn, rc)
    return rc


# Opaque state structs are allocated with room to spare; ctl_abi_sizes checks.
_OPAQUE = 1 << 17


def _opaque():
    return ctypes.create_string_buffer(_OPAQUE)


# ---------------------------------------------------------------- inversion

class InversionParams(ctypes.Structure):
    _fields_ = [("n_modes", c_u8), ("b11_0", c_i32), ("m_link", c_i32), ("m_load", c_i32),
                ("j_load", c_i32), ("length", c_i32), ("phi_e", c_i32 * INV_MAX_MODES),
                ("dphi_e", c_i32 * INV_MAX_MODES), ("sigma", c_i32 * INV_MAX_MODES),
                ("k", c_i32 * INV_MAX_MODES), ("f", c_i32 * INV_MAX_MODES), ("use_damping", c_bool),
                ("eta", c_i32), ("phi_eta", c_i32 * INV_MAX_MODES), ("gamma_margin", c_i32),
                ("kp", c_i32), ("kv", c_i32), ("form", c_u8), ("dk_theta", c_i32),
                ("dk_delta", c_i32 * INV_MAX_MODES), ("dk_theta_dot", c_i32),
                ("dk_delta_dot", c_i32 * INV_MAX_MODES), ("dk_tau", c_i32), ("amp_pole", c_i32)]


class InversionState(ctypes.Structure):
    _fields_ = [("theta", c_i32), ("theta_dot", c_i32), ("delta", c_i32 * INV_MAX_MODES),
                ("delta_dot", c_i32 * INV_MAX_MODES)]


class InversionRef(ctypes.Structure):
    _fields_ = [("y", c_i32), ("y_d", c_i32), ("y_dd", c_i32)]


def fill_struct(st, raw):
    """Set the fields of a ctypes struct from a dict (lists for arrays)."""
    for name, v in raw.items():
        cur = getattr(st, name)
        if isinstance(cur, ctypes.Array):
            for i, x in enumerate(v):
                if isinstance(cur[i], ctypes.Array):
                    for j, y in enumerate(x):
                        cur[i][j] = int(y)
                else:
                    cur[i] = int(x)
        else:
            setattr(st, name, v if isinstance(v, bool) else int(v))
    return st


def inversion_params(model):
    """InversionParams struct from a flexarm.twins.inversion.InversionModel."""
    return fill_struct(InversionParams(), model.raw())


def q(v, n):
    return core.to_q(v, n)


def state_struct(theta, theta_dot, delta, delta_dot):
    s = InversionState()
    s.theta = q(theta, 27)
    s.theta_dot = q(theta_dot, 24)
    for i, v in enumerate(delta):
        s.delta[i] = q(v, 27)
    for i, v in enumerate(delta_dot):
        s.delta_dot[i] = q(v, 24)
    return s


def ref_struct(y, y_d, y_dd):
    r = InversionRef()
    r.y, r.y_d, r.y_dd = q(y, 27), q(y_d, 24), q(y_dd, 20)
    return r


class Inversion:
    """The C inversion law (inversion.h); SI floats in and out."""

    def __init__(self, model):
        self.buf = _opaque()
        self.params = inversion_params(model)
        fn = core.declare("inversion_configure", c_int, [ctypes.c_void_p, ctypes.POINTER(InversionParams)])
        _check("inversion_configure", fn(self.buf, ctypes.byref(self.params)))
        self.m = model.m

    @staticmethod
    def gamma_of(model):
        """(status, Gamma) computed by the firmware for a model."""
        g = c_i32()
        p = inversion_params(model)
        fn = core.declare("inversion_gamma_of", c_int, [ctypes.POINTER(InversionParams), ctypes.POINTER(c_i32)])
        rc = fn(ctypes.byref(p), ctypes.byref(g))
        return rc, core.from_q(g.value, 30)

    @staticmethod
    def configure_status(model):
        buf = _opaque()
        p = inversion_params(model)
        fn = core.declare("inversion_configure", c_int, [ctypes.c_void_p, ctypes.POINTER(InversionParams)])
        return fn(buf, ctypes.byref(p))

    def gamma(self):
        return core.from_q(core.declare("inversion_gamma_q30", c_i32, [ctypes.c_void_p])(self.buf), 30)

    def ustar(self, a, theta_dot, delta, delta_dot):
        s = state_struct(0.0, theta_dot, delta, delta_dot)
        fn = core.declare("inversion_ustar", c_i32, [ctypes.c_void_p, c_i32, ctypes.POINTER(InversionState)])
        return core.from_q(fn(self.buf, q(a, 20), ctypes.byref(s)), 20)

    def cl(self, yd, yd_d, yd_dd, theta, theta_dot, delta, delta_dot):
        s = state_struct(theta, theta_dot, delta, delta_dot)
        r = ref_struct(yd, yd_d, yd_dd)
        fn = core.declare("inversion_cl", c_i32, [ctypes.c_void_p, ctypes.POINTER(InversionRef),
                                                 ctypes.POINTER(InversionState)])
        return core.from_q(fn(self.buf, ctypes.byref(r), ctypes.byref(s)), 20)

    def cl_step(self, yd, yd_d, yd_dd, theta, theta_dot, delta, delta_dot):
        """inversion_cl_step: the configured form, one tick (before advance())."""
        s = state_struct(theta, theta_dot, delta, delta_dot)
        r = ref_struct(yd, yd_d, yd_dd)
        fn = core.declare("inversion_cl_step", c_i32, [ctypes.c_void_p, ctypes.POINTER(InversionRef),
                                                      ctypes.POINTER(InversionState)])
        return core.from_q(fn(self.buf, ctypes.byref(r), ctypes.byref(s)), 20)

    def ol(self, yd, yd_d, yd_dd, theta, theta_dot):
        r = ref_struct(yd, yd_d, yd_dd)
        fn = core.declare("inversion_ol", c_i32, [ctypes.c_void_p, ctypes.POINTER(InversionRef), c_i32, c_i32])
        return core.from_q(fn(self.buf, ctypes.byref(r), q(theta, 27), q(theta_dot, 24)), 20)

    def advance(self, yd, yd_d, yd_dd):
        r = ref_struct(yd, yd_d, yd_dd)
        core.declare("inversion_advance", None, [ctypes.c_void_p, ctypes.POINTER(InversionRef)])(
            self.buf, ctypes.byref(r))

    def ref_state(self, yd, yd_d):
        r = ref_struct(yd, yd_d, 0.0)
        s = InversionState()
        core.declare("inversion_ref_state", None, [ctypes.c_void_p, ctypes.POINTER(InversionRef),
                                                   ctypes.POINTER(InversionState)])(
            self.buf, ctypes.byref(r), ctypes.byref(s))
        return (core.from_q(s.theta, 27), core.from_q(s.theta_dot, 24),
                np.array([core.from_q(s.delta[i], 27) for i in range(self.m)]),
                np.array([core.from_q(s.delta_dot[i], 24) for i in range(self.m)]))


# ---------------------------------------------------------------- observer

class ObserverParams(ctypes.Structure):
    _fields_ = [("n_modes", c_u8), ("n_outputs", c_u8), ("out_kind", c_u8 * OBS_MAX_OUTPUTS), ("u_q", c_u8),
                ("phi_q", c_u8), ("gam_q", c_u8), ("c_q", c_u8), ("d_q", c_u8), ("m_q", c_u8),
                ("x_q", c_u8 * OBS_MAX_STATES), ("phi", (c_i32 * OBS_MAX_STATES) * OBS_MAX_STATES), ("gam", c_i32 * OBS_MAX_STATES),
                ("c", (c_i32 * OBS_MAX_STATES) * OBS_MAX_OUTPUTS), ("d", c_i32 * OBS_MAX_OUTPUTS),
                ("m", (c_i32 * OBS_MAX_OUTPUTS) * OBS_MAX_STATES)]


def observer_params(design):
    """ObserverParams struct from a flexarm.design.observer.ObserverDesign."""
    return fill_struct(ObserverParams(), design.raw())


Y_Q = (27, 24, 20)  # OBS_Y_THETA, OBS_Y_TIP_ACC, OBS_Y_STRAIN (root moment N m) input formats
U_SCALE = {20: 20, 24: 24}


class Observer:
    """The C observer (observer.h); SI floats in and out."""

    def __init__(self, design, theta0=0.0):
        self.buf = _opaque()
        self.design = design
        self.params = observer_params(design)
        fn = core.declare("observer_configure", c_int, [ctypes.c_void_p, ctypes.POINTER(ObserverParams), c_i32])
        _check("observer_configure", fn(self.buf, ctypes.byref(self.params), q(theta0, 27)))
        self.m = design.m_obs

    @staticmethod
    def configure_status(raw):
        p = fill_struct(ObserverParams(), raw)
        fn = core.declare("observer_configure", c_int, [ctypes.c_void_p, ctypes.POINTER(ObserverParams), c_i32])
        return fn(_opaque(), ctypes.byref(p), 0)

    def correct(self, y_by_kind, u_prev):
        """y_by_kind: dict OBS_Y_* -> SI value."""
        arr = (c_i32 * OBS_MAX_OUTPUTS)()
        for kind, v in y_by_kind.items():
            arr[kind] = q(v, Y_Q[kind])
        core.declare("observer_correct", None, [ctypes.c_void_p, c_i32 * OBS_MAX_OUTPUTS, c_i32])(
            self.buf, arr, q(u_prev, self.design.u_q))

    def predict(self, u):
        core.declare("observer_predict", None, [ctypes.c_void_p, c_i32])(self.buf, q(u, self.design.u_q))

    def state(self):
        """[theta, delta.., theta_d, delta_d..] in SI."""
        g = lambda name: core.declare(name, c_i32, [ctypes.c_void_p])  # noqa: E731
        gi = lambda name: core.declare(name, c_i32, [ctypes.c_void_p, c_uint])  # noqa: E731
        th = core.from_q(g("observer_theta")(self.buf), 27)
        thd = core.from_q(g("observer_theta_dot")(self.buf), 24)
        dl = [core.from_q(gi("observer_delta")(self.buf, i), 27) for i in range(self.m)]
        dd = [core.from_q(gi("observer_delta_dot")(self.buf, i), 24) for i in range(self.m)]
        return np.array([th] + dl + [thd] + dd)


# ---------------------------------------------------------------- controller (ctl.h)

class PdParams(ctypes.Structure):
    _fields_ = [("kp", c_i32), ("kv", c_i32), ("kff_v", c_i32), ("kff_a", c_i32)]


class AccfbParams(ctypes.Structure):
    _fields_ = [("kp", c_i32), ("ka", c_i32), ("filter_order", c_u8), ("filter_cutoff_q16", c_u32)]


class ShaperModeP(ctypes.Structure):
    _fields_ = [("freq_q16", c_u32), ("zeta_q30", c_i32)]


class SlewParams(ctypes.Structure):
    _fields_ = [("type", c_u8), ("n_impulses", c_u8), ("n_modes", c_u8), ("modes", ShaperModeP * SLEW_MAX_MODES),
                ("mask", c_u8)]


SCHED_MAX_POINTS = 8
SCHED_MODES = 3


class SchedTable(ctypes.Structure):
    """sched.h sched_table_t: modes over the elbow angle."""
    _fields_ = [("points", c_u8), ("parts", c_u8), ("elbow_q27", c_i32 * SCHED_MAX_POINTS),
                ("mode", (ShaperModeP * SCHED_MODES) * SCHED_MAX_POINTS)]


class JointParams(ctypes.Structure):
    _fields_ = [("amp", c_u8), ("out_limit", c_i32), ("rate_limit", c_i32), ("bumpless_ticks", c_u32),
                ("vel_filter_hz_q16", c_u32), ("pd", PdParams), ("fb_enabled", c_bool), ("fb", AccfbParams),
                ("slew_enabled", c_bool), ("slew", SlewParams), ("obs_enabled", c_bool), ("obs", ObserverParams)]


_CF_MAT = (c_i32 * CF_MAX_STATES) * CF_MAX_STATES
_CF_VEC = c_i32 * CF_MAX_STATES


class CfAxisParams(ctypes.Structure):
    """cfine_axis_params_t (cfine.h)."""
    _fields_ = [("x_q", c_u8 * CF_MAX_STATES), ("phic_q", c_u8), ("gamc_q", c_u8), ("phif_q", c_u8),
                ("gamfu_q", c_u8), ("gamfd_q", c_u8), ("k_q", c_u8), ("rest_q", c_u8),
                ("phic", _CF_MAT), ("gamc", _CF_VEC), ("phif", _CF_MAT), ("gamfu", _CF_VEC), ("gamfd", _CF_VEC),
                ("k", _CF_VEC), ("rest", _CF_VEC), ("c_pd", c_i32), ("d_pd", c_i32), ("sw", c_i32),
                ("gamn", (c_i32 * CF_MAX_ELEMS) * CF_MAX_STATES), ("gamcn", _CF_VEC)]


class CfParams(ctypes.Structure):
    """cfine_params_t (cfine.h)."""
    _fields_ = [("n_hat", c_u8), ("period_ticks", c_u8), ("theta_f", c_i32), ("phi_f", c_i32),
                ("l_plus_d", c_i32), ("uz_f_tip", c_i32), ("nhat", c_u8), ("grav", c_i32),
                ("xd", c_i32 * CF_MAX_ELEMS), ("uzf", c_i32 * CF_MAX_ELEMS), ("ax", CfAxisParams * CF_AXES)]


def cf_params(design_raw, st=None):
    """CfParams from flexarm.design.nbs.CfDesign.raw()."""
    st = CfParams() if st is None else st
    r = dict(design_raw)
    axes = r.pop("ax")
    fill_struct(st, r)
    for a, ar in enumerate(axes):
        fill_struct(st.ax[a], ar)
    return st


class CtlParams(ctypes.Structure):
    _fields_ = [("n_joints", c_u8), ("joint", JointParams * CTL_MAX_JOINTS), ("inv_enabled", c_bool),
                ("inv", InversionParams), ("cf_enabled", c_bool), ("cf", CfParams),
                ("sched", SchedTable)]


class CtlInputs(ctypes.Structure):
    _fields_ = [("theta", c_i32 * CTL_MAX_JOINTS), ("omega", c_i32 * CTL_MAX_JOINTS),
                ("tip_acc", c_i32 * CTL_MAX_JOINTS), ("strain", c_i32 * CTL_MAX_JOINTS),
                ("delta", c_i32 * INV_MAX_MODES), ("delta_dot", c_i32 * INV_MAX_MODES), ("valid", c_u32),
                ("tracker", c_i32 * 3)]


class JointOut(ctypes.Structure):
    _fields_ = [("cmd", c_i32), ("cmd_kind", c_u8), ("mode", c_u8), ("flags", c_u8), ("theta_ref", c_i32),
                ("omega_ref", c_i32), ("acc_ref", c_i32), ("theta_sref", c_i32), ("omega_sref", c_i32),
                ("acc_filt", c_i32), ("omega_used", c_i32), ("y_out", c_i32), ("est_theta", c_i32),
                ("est_omega", c_i32), ("est_delta", c_i32 * INV_MAX_MODES), ("raw_cmd", c_i32)]


class CfOut(ctypes.Structure):
    """ctl_cf_out_t (ctl.h)."""
    _fields_ = [("phase", c_u8), ("update", c_u8), ("switch_tick", c_u32), ("u", c_i32 * CF_AXES),
                ("delta", c_i32 * 3), ("x", (c_i32 * CF_MAX_STATES) * CF_AXES)]


class CtlOutputs(ctypes.Structure):
    _fields_ = [("j", JointOut * CTL_MAX_JOINTS), ("tick", c_u32), ("cf", CfOut)]


def in_theta(j):
    return 1 << (4 * j)


def in_omega(j):
    return 1 << (1 + 4 * j)


def in_acc(j):
    return 1 << (2 + 4 * j)


def in_strain(j):
    return 1 << (3 + 4 * j)


IN_MODAL = 1 << 16
IN_TRACKER = 1 << 17
TRACKER_Q = 24   # m Q24 (cfine.h CF_LEN_Q)


def in_held(j):
    return 1 << (20 + j)
FLAGS = {"sat": 0x01, "rate": 0x02, "moving": 0x04, "shaping": 0x08, "fb_phase": 0x10, "no_acc": 0x20,
         "state_fallback": 0x40, "no_theta": 0x80}


def abi_sizes():
    arr = (c_u32 * 16)()
    n = core.declare("ctl_abi_sizes", c_uint, [ctypes.POINTER(c_u32), c_uint])(arr, 16)
    return [arr[i] for i in range(n)]


def check_abi():
    """The mirrored structs have the C sizes (ctl_abi_sizes)."""
    s = abi_sizes()
    mine = [None, ctypes.sizeof(CtlParams), ctypes.sizeof(CtlInputs), ctypes.sizeof(CtlOutputs),
            ctypes.sizeof(InversionParams), ctypes.sizeof(ObserverParams), ctypes.sizeof(SlewParams),
            ctypes.sizeof(AccfbParams), None, None, ctypes.sizeof(CfParams)]
    for i, m in enumerate(mine):
        if m is not None and m != s[i]:
            raise RuntimeError(f"ABI mismatch for struct #{i}: python {m}, C {s[i]}")
    if max(s[0], s[8], s[9], s[11]) > _OPAQUE:
        raise RuntimeError("opaque buffer too small")
    return s


def ctl_params(config):
    """CtlParams struct from a flexarm.design.ctl_config.CtlConfig."""
    p = CtlParams()
    raw = config.raw()
    p.n_joints = raw["n_joints"]
    p.inv_enabled = raw["inv_enabled"]
    if raw["inv_enabled"]:
        fill_struct(p.inv, raw["inv"])
    p.cf_enabled = raw.get("cf_enabled", False)
    if p.cf_enabled:
        cf_params(raw["cf"], p.cf)
    for j, jr in enumerate(raw["joint"]):
        jp = p.joint[j]
        for key in ("amp", "out_limit", "rate_limit", "bumpless_ticks", "vel_filter_hz_q16", "fb_enabled",
                    "slew_enabled", "obs_enabled"):
            setattr(jp, key, jr[key])
        fill_struct(jp.pd, jr["pd"])
        if "fb" in jr:
            fill_struct(jp.fb, jr["fb"])
        if "slew" in jr:
            s = jr["slew"]
            jp.slew.type, jp.slew.n_impulses, jp.slew.n_modes = s["type"], s["n_impulses"], s["n_modes"]
            for i, m in enumerate(s["modes"]):
                jp.slew.modes[i].freq_q16, jp.slew.modes[i].zeta_q30 = m["freq_q16"], m["zeta_q30"]
            jp.slew.mask = s.get("mask", 7)
        if "obs" in jr:
            fill_struct(jp.obs, jr["obs"])
    if "sched" in raw:
        t = raw["sched"]
        p.sched.points, p.sched.parts = t["points"], t["parts"]
        for k, (e, ms) in enumerate(zip(t["elbow_q27"], t["mode"])):
            p.sched.elbow_q27[k] = e
            for i, m in enumerate(ms):
                p.sched.mode[k][i].freq_q16, p.sched.mode[k][i].zeta_q30 = m["freq_q16"], m["zeta_q30"]
    return p


class Controller:
    """The C controller (ctl.h). SI in, SI out; raw structs available as .inputs / .outputs."""

    def __init__(self, config=None):
        check_abi()
        self.buf = _opaque()
        self.inputs = CtlInputs()
        self.outputs = CtlOutputs()
        core.declare("ctl_init", None, [ctypes.c_void_p])(self.buf)
        self.config = None
        if config is not None:
            self.configure(config)

    def configure(self, config, check=True):
        self.params = ctl_params(config)
        rc = core.declare("ctl_configure", c_int, [ctypes.c_void_p, ctypes.POINTER(CtlParams)])(
            self.buf, ctypes.byref(self.params))
        if check:
            _check("ctl_configure", rc)
        if rc == 0:
            self.config = config
        return rc

    def reconfigure(self, config, tick, check=True):
        """ctl_reconfigure: new parameters, the joints held where they are (ctl.h)."""
        self.params = ctl_params(config)
        rc = core.declare("ctl_reconfigure", c_int, [ctypes.c_void_p, ctypes.POINTER(CtlParams), c_u32])(
            self.buf, ctypes.byref(self.params), tick)
        if check:
            _check("ctl_reconfigure", rc)
        if rc == 0:
            self.config = config
        return rc

    def set_mode(self, joint, mode, tick, check=True):
        from flexarm.design.ctl_config import MODE_ID
        rc = core.declare("ctl_set_mode", c_int, [ctypes.c_void_p, c_uint, c_int, c_u32])(
            self.buf, joint, MODE_ID[mode] if isinstance(mode, str) else int(mode), tick)
        return _check("ctl_set_mode", rc) if check else rc

    def move(self, joint, target, duration, profile, tick, check=True):
        from flexarm.design.ctl_config import PROFILES
        rc = core.declare("ctl_move", c_int, [ctypes.c_void_p, c_uint, c_i32, c_u32, c_int, c_u32])(
            self.buf, joint, q(target, 27), int(duration), PROFILES[profile], tick)
        return _check("ctl_move", rc) if check else rc

    def stop(self, joint, tick):
        return _check("ctl_stop", core.declare("ctl_stop", c_int, [ctypes.c_void_p, c_uint, c_u32])(
            self.buf, joint, tick))

    def step_raw(self, tick):
        """ctl_step with self.inputs (raw) -> self.outputs (raw); returns the status."""
        return core.declare("ctl_step", c_int, [ctypes.c_void_p, c_u32, ctypes.POINTER(CtlInputs),
                                                ctypes.POINTER(CtlOutputs)])(
            self.buf, tick, ctypes.byref(self.inputs), ctypes.byref(self.outputs))

    def set_inputs(self, theta=(), omega=None, tip_acc=None, strain=None, delta=None, delta_dot=None,
                   held=(), tracker=None):
        """SI values; None = not valid. Lists per joint. held: joints whose values are a
        sample held from an earlier tick (CTL_IN_HELD, a lost frame)."""
        inp = self.inputs
        valid = 0
        for j in held:
            valid |= in_held(j)
        for j, v in enumerate(theta):
            if v is not None:
                inp.theta[j] = q(v, 27)
                valid |= in_theta(j)
        for arr, name, qq, bit in ((omega, "omega", 24, in_omega), (tip_acc, "tip_acc", 24, in_acc),
                                   (strain, "strain", 20, in_strain)):
            if arr is None:
                continue
            for j, v in enumerate(arr):
                if v is not None:
                    getattr(inp, name)[j] = q(v, qq)
                    valid |= bit(j)
        if delta is not None:
            for i, v in enumerate(delta):
                inp.delta[i] = q(v, 27)
            for i, v in enumerate(delta_dot):
                inp.delta_dot[i] = q(v, 24)
            valid |= IN_MODAL
        if tracker is not None:
            for i, v in enumerate(tracker):
                inp.tracker[i] = q(v, TRACKER_Q)
            valid |= IN_TRACKER
        inp.valid = valid

    def step(self, tick, **inputs):
        """Set inputs (SI) and step; returns a list of per-joint dicts (SI)."""
        self.set_inputs(**inputs)
        rc = self.step_raw(tick)
        if rc != 0:
            raise CtlError("ctl_step", rc)
        return self.decode()

    def cf(self):
        """The coarse/fine block's outputs of the last step (ctl_cf_out_t) in SI: phase (0 off,
        1 coarse, 2 fine), update, switch_tick, u (rad/s^2), delta (m), x (per axis, SI with
        the design's state formats)."""
        o = self.outputs.cf
        xq = [list(self.params.cf.ax[a].x_q) for a in range(CF_AXES)]
        n = 2 * (self.params.cf.n_hat + 1)
        return {"phase": o.phase, "update": o.update, "switch_tick": o.switch_tick,
                "u": [core.from_q(o.u[a], 20) for a in range(CF_AXES)],
                "delta": [core.from_q(o.delta[i], TRACKER_Q) for i in range(3)],
                "x": [[o.x[a][i] / (1 << xq[a][i]) for i in range(n)] for a in range(CF_AXES)]}

    def decode(self):
        out = []
        n = len(self.config.joints) if self.config else CTL_MAX_JOINTS
        for j in range(n):
            o = self.outputs.j[j]
            cq = 24 if o.cmd_kind == 0 else 20
            out.append({"cmd": core.from_q(o.cmd, cq), "cmd_raw": o.cmd, "raw_cmd": core.from_q(o.raw_cmd, cq),
                        "cmd_kind": "velocity" if o.cmd_kind == 0 else "torque", "mode": o.mode,
                        "flags": o.flags, "theta_ref": core.from_q(o.theta_ref, 27),
                        "omega_ref": core.from_q(o.omega_ref, 24), "acc_ref": core.from_q(o.acc_ref, 20),
                        "theta_sref": core.from_q(o.theta_sref, 27), "omega_sref": core.from_q(o.omega_sref, 24),
                        "acc_filt": core.from_q(o.acc_filt, 24), "omega_used": core.from_q(o.omega_used, 24),
                        "y_out": core.from_q(o.y_out, 27), "est_theta": core.from_q(o.est_theta, 27),
                        "est_omega": core.from_q(o.est_omega, 24),
                        "est_delta": [core.from_q(o.est_delta[i], 27) for i in range(INV_MAX_MODES)]})
        return out
