"""Controller configuration in SI units -> the raw parameters of ctl.h.

`CtlConfig` / `JointConfig` hold the parameters as an engineer states them
(rad/s per rad, N m per rad, Hz, ...). `raw()` gives the dict of raw integers
for the ctypes mirror of ctl_params_t (flexarm.binding.ctl) and `quantized()` the
same configuration rounded to what the firmware holds, for the double twin
(flexarm.twins.ctl). Formats: ctl.h, pd.h, accfb.h, slew.h.
"""
from dataclasses import dataclass, field, replace

MODES = ("idle", "hold", "pd", "pd_ff", "feedback", "shaped", "composite", "shaped_fb", "inversion_ol",
         "inversion_cl", "coarse_fine")
MODE_ID = {name: i for i, name in enumerate(MODES)}
PROFILES = {"step": 0, "cycloid": 1, "pulse": 2, "quintic": 3}
AMPS = {"velocity": 0, "torque": 1}
SHAPER_TYPES = {"nimpulse": 0, "mzv": 1, "ei": 2}
CMD_Q = {"velocity": 24, "torque": 20}
KA_Q = 20


def _r(v, q):
    raw = int(round(float(v) * (1 << q)))
    return max(-(1 << 31), min((1 << 31) - 1, raw))


def _qz(v, q):
    return _r(v, q) / (1 << q)


@dataclass
class JointConfig:
    """One joint. Gains in the units of the amplifier's command (pd.h, accfb.h)."""
    amp: str = "velocity"
    out_limit: float = 10.0          # rad/s or N m
    rate_limit: float = 0.0          # per tick, same unit; 0 = none
    bumpless_ticks: int = 0
    vel_filter_hz: float = 50.0
    kp: float = 0.0
    kv: float = 0.0
    kff_v: float = 0.0
    kff_a: float = 0.0
    fb: dict = None                  # {"kp", "ka", "filter_order", "cutoff_hz"}
    slew: dict = None                # {"type", "n_impulses", "modes": [(f_hz, zeta), ...]}
    obs: object = None               # flexarm.design.observer.ObserverDesign

    @property
    def cmd_q(self):
        return CMD_Q[self.amp]

    def raw(self):
        out = {"amp": AMPS[self.amp], "out_limit": _r(self.out_limit, self.cmd_q),
               "rate_limit": _r(self.rate_limit, self.cmd_q), "bumpless_ticks": int(self.bumpless_ticks),
               "vel_filter_hz_q16": _r(self.vel_filter_hz, 16),
               "pd": {"kp": _r(self.kp, 16), "kv": _r(self.kv, 16), "kff_v": _r(self.kff_v, 16),
                      "kff_a": _r(self.kff_a, 16)},
               "fb_enabled": self.fb is not None, "slew_enabled": self.slew is not None,
               "obs_enabled": self.obs is not None}
        if self.fb is not None:
            out["fb"] = {"kp": _r(self.fb["kp"], 16), "ka": _r(self.fb["ka"], KA_Q),
                         "filter_order": int(self.fb.get("filter_order", 8)),
                         "filter_cutoff_q16": _r(self.fb.get("cutoff_hz", 7.0), 16)}
        if self.slew is not None:
            modes = list(self.slew.get("modes", []))
            out["slew"] = {"type": SHAPER_TYPES[self.slew.get("type", "nimpulse")],
                           "n_impulses": int(self.slew.get("n_impulses", 2)), "n_modes": len(modes),
                           "modes": [{"freq_q16": _r(f, 16), "zeta_q30": _r(z, 30)} for f, z in modes]}
        if self.obs is not None:
            out["obs"] = self.obs.raw()
        return out

    def quantized(self):
        q = self.cmd_q
        fb = None
        if self.fb is not None:
            fb = dict(self.fb, kp=_qz(self.fb["kp"], 16), ka=_qz(self.fb["ka"], KA_Q),
                      cutoff_hz=_qz(self.fb.get("cutoff_hz", 7.0), 16),
                      filter_order=int(self.fb.get("filter_order", 8)))
        slew = None
        if self.slew is not None:
            slew = dict(self.slew, modes=[(_qz(f, 16), _qz(z, 30)) for f, z in self.slew.get("modes", [])])
        return replace(self, out_limit=_qz(self.out_limit, q), rate_limit=_qz(self.rate_limit, q),
                       vel_filter_hz=_qz(self.vel_filter_hz, 16), kp=_qz(self.kp, 16), kv=_qz(self.kv, 16),
                       kff_v=_qz(self.kff_v, 16), kff_a=_qz(self.kff_a, 16), fb=fb, slew=slew,
                       obs=self.obs.quantized() if self.obs is not None else None)


@dataclass
class CtlConfig:
    joints: list = field(default_factory=list)
    inversion: object = None         # flexarm.twins.inversion.InversionModel (joint 0)
    cf: object = None                # flexarm.design.nbs.CfDesign (coarse/fine, two joints)

    def raw(self):
        return {"n_joints": len(self.joints), "joint": [j.raw() for j in self.joints],
                "inv_enabled": self.inversion is not None,
                "inv": self.inversion.raw() if self.inversion is not None else {},
                "cf_enabled": self.cf is not None, "cf": self.cf.raw() if self.cf is not None else {}}

    def quantized(self):
        return CtlConfig([j.quantized() for j in self.joints],
                         self.inversion.quantized() if self.inversion is not None else None,
                         self.cf.quantized() if self.cf is not None else None)
