"""Double-precision twin of firmware/core/ctl.c (the controller step).

Same modes, reference generator, shaped reference, composite switch at t = T,
bumpless offset, saturation and rate limit as ctl.c, in float64, built from the
quantized configuration (flexarm.design.ctl_config.CtlConfig.quantized()) so that the
C controller and the twin differ only by the C arithmetic's rounding. The
signal-core twins (trajectory, shaper sequence, Butterworth sections) are those
of flexarm.twins.signal / flexarm.binding.core; the laws are flexarm.twins.inversion and
flexarm.twins.observer.
"""
import math
from collections import deque

import numpy as np
from scipy import signal

from flexarm.binding import core
from flexarm.twins import signal as ref_signal
from flexarm.design.ctl_config import MODE_ID, MODES, PROFILES
from flexarm.twins.inversion import InversionLaw
from flexarm.twins.observer import Observer

FS = 1000.0
TRAJ_KIND = {1: "cosine", 2: "pulse", 3: "quintic"}
F_SAT, F_RATE, F_MOVING, F_SHAPING, F_FB, F_NO_ACC, F_FALLBACK, F_NO_THETA = (1, 2, 4, 8, 16, 32, 64, 128)


def _same(a, b):
    """Equal quantized configurations (dataclasses holding numpy arrays)."""
    import pickle
    return pickle.dumps(a) == pickle.dumps(b)


class _Traj:
    def __init__(self, kind, k0, n, p0, dist):
        self.kind, self.k0, self.n, self.p0, self.dist = kind, k0, n, p0, dist

    def eval(self, k):
        if k < self.k0:
            return self.p0, 0.0, 0.0
        if k >= self.k0 + self.n:
            return self.p0 + self.dist, 0.0, 0.0
        s = (k - self.k0) / self.n
        p, v, a = ref_signal.trajectory(self.kind, s, self.dist, self.n / FS)
        if self.kind == "pulse":
            a = self.dist / (self.n / FS) * FS if k == self.k0 else 0.0
        return self.p0 + p, v, a

    def done(self, k):
        return k >= self.k0 + self.n


class _Shaper:
    """theta_s(k) = sum A_i theta_r(k - t_i) with the firmware's quantized sequence."""

    def __init__(self, slew):
        modes = slew.get("modes", [])
        if modes:
            seq = core.shaper_design(modes, slew.get("n_impulses", 2), slew.get("type", "nimpulse"))
            self.ticks, self.amps = seq["ticks"], seq["amplitudes"]
        else:
            self.ticks, self.amps = [0], [1.0]
        self.duration = max(self.ticks)
        self.reset(0.0)

    def reset(self, v):
        self.hist = deque([v] * (self.duration + 1), maxlen=self.duration + 1)
        self.s_now = self.s_next = v

    def step(self, r_next):
        self.s_now = self.s_next
        self.hist.append(r_next)
        self.s_next = sum(a * self.hist[-1 - t] for t, a in zip(self.ticks, self.amps))

    @property
    def vel(self):
        return (self.s_next - self.s_now) * FS


class _Butter:
    def __init__(self, order, cutoff_hz):
        self.sos = core.sos_to_float(core.butter_design(order, cutoff_hz, int(FS))) if order else None
        self.reset(0.0)

    def reset(self, v):
        self.y = v
        if self.sos is not None:
            self.zi = signal.sosfilt_zi(self.sos) * v

    def step(self, x):
        if self.sos is None:
            self.y = x
        else:
            y, self.zi = signal.sosfilt(self.sos, [x], zi=self.zi)
            self.y = float(y[0])
        return self.y


class _Joint:
    def __init__(self, jc):
        self.c = jc
        self.traj = None
        self.moving = False
        self.ref_target = 0.0
        self.theta_r = self.omega_r = self.acc_r = 0.0
        self.mode = MODE_ID["idle"]
        self.comp_fb = False
        self.comp_switch = 0
        self.active_prev = False
        self.need_bump = False
        self.leaving_idle = False
        self.bump_off = 0.0
        self.cmd_prev = 0.0
        self.theta_prev = 0.0
        self.omega_f = 0.0
        self.have_prev = False
        self.prev_gap = 1       # ticks from theta_prev's sample (held samples, CTL_IN_HELD)
        self.decay = math.exp(-1.0 / jc.bumpless_ticks) if jc.bumpless_ticks > 0 else 0.0
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * jc.vel_filter_hz / FS)
        self.fb = _Butter(jc.fb["filter_order"], jc.fb["cutoff_hz"]) if jc.fb is not None else None
        self.slew = _Shaper(jc.slew) if jc.slew is not None else None
        self.obs = Observer(jc.obs) if jc.obs is not None else None

    def ref_pos_at(self, k):
        return self.traj.eval(k)[0] if self.moving else self.ref_target


class RefController:
    """Float twin of ctl_t. Same call sequence as flexarm.binding.ctl.Controller."""

    def __init__(self, config):
        self.cfg = config.quantized()
        self.j = [_Joint(jc) for jc in self.cfg.joints]
        self.inv = InversionLaw(self.cfg.inversion) if self.cfg.inversion is not None else None

    # ------------------------------------------------------------ commands
    def _composite_arm(self, cj, tick):
        end = cj.traj.k0 + cj.traj.n if cj.moving else tick
        if cj.comp_fb:
            cj.need_bump = True
        cj.comp_fb = False
        cj.comp_switch = end + (cj.slew.duration if cj.slew else 0)

    def reconfigure(self, config, tick):
        """Twin of ctl_reconfigure (ctl.h): new laws, every joint held where it is."""
        new = config.quantized()
        joints = []
        for j, jc in enumerate(new.joints):
            if j >= len(self.j):
                nj = _Joint(jc)
                nj.ref_unset = True
                joints.append(nj)
                continue
            cj, oc = self.j[j], self.j[j].c
            ref_pos = cj.ref_pos_at(tick)
            same_amp = oc.amp == jc.amp
            fb_kept = (oc.fb is not None and jc.fb is not None and same_amp and
                       (oc.fb["filter_order"], oc.fb["cutoff_hz"]) == (jc.fb["filter_order"], jc.fb["cutoff_hz"]))
            slew_kept = oc.slew is not None and jc.slew is not None and oc.slew == jc.slew
            obs_kept = oc.obs is not None and jc.obs is not None and same_amp and _same(oc.obs, jc.obs)
            acc_f = cj.fb.y if cj.fb is not None else 0.0
            cj.c = jc
            if jc.fb is None:
                cj.fb = None
            elif not fb_kept:
                cj.fb = _Butter(jc.fb["filter_order"], jc.fb["cutoff_hz"])
                cj.fb.reset(acc_f)
            if jc.slew is None:
                cj.slew = None
            elif not slew_kept:
                cj.slew = _Shaper(jc.slew)
                cj.slew.reset(ref_pos)
                if MODES[cj.mode] == "composite" and not cj.comp_fb:
                    end = cj.traj.k0 + cj.traj.n if cj.moving else tick
                    cj.comp_switch = end + cj.slew.duration
            if jc.obs is None:
                cj.obs = None
            elif not obs_kept:
                cj.obs = Observer(jc.obs)
                cj.obs.reset(cj.theta_prev if cj.have_prev else ref_pos)
            cj.decay = math.exp(-1.0 / jc.bumpless_ticks) if jc.bumpless_ticks > 0 else 0.0
            cj.alpha = 1.0 - math.exp(-2.0 * math.pi * jc.vel_filter_hz / FS)
            if not same_amp:
                cj.cmd_prev, cj.active_prev, cj.bump_off = 0.0, False, 0.0
            mode = MODES[cj.mode]
            if ((mode in ("feedback", "composite", "shaped_fb") and cj.fb is None) or
                    (mode in ("shaped", "composite", "shaped_fb") and cj.slew is None) or
                    (mode.startswith("inversion") and (j != 0 or new.inversion is None or jc.amp != "torque"))):
                cj.ref_target, cj.moving, cj.comp_fb = ref_pos, False, False
                cj.mode = MODE_ID["hold"]
            if MODES[cj.mode] != "idle":
                cj.need_bump = True
            joints.append(cj)
        self.j = joints
        if new.inversion is None:
            self.inv = None
        elif self.inv is None or self.cfg.inversion is None or not _same(self.cfg.inversion, new.inversion):
            self.inv = InversionLaw(new.inversion)
        self.cfg = new

    def set_mode(self, joint, mode, tick):
        m = MODE_ID[mode] if isinstance(mode, str) else int(mode)
        cj = self.j[joint]
        if m == cj.mode and MODES[m] != "composite":
            return
        if cj.mode == MODE_ID["idle"] and m != MODE_ID["idle"]:
            cj.leaving_idle = True
        if MODES[m] == "hold":
            cj.ref_target = cj.ref_pos_at(tick)
            cj.moving = False
        if MODES[m] == "composite":
            self._composite_arm(cj, tick)
        if m != cj.mode:
            cj.need_bump = True
        cj.mode = m

    def move(self, joint, target, duration, profile, tick):
        cj = self.j[joint]
        if MODES[cj.mode] == "idle":
            raise ValueError("a move needs an active mode (ctl_move: CTL_ERR_MODE)")
        target = round(target * 2**27) / 2**27
        start = cj.ref_pos_at(tick)
        if PROFILES[profile] == 0:
            cj.moving = False
            cj.ref_target = target
        else:
            cj.traj = _Traj(TRAJ_KIND[PROFILES[profile]], tick, int(duration), start, target - start)
            cj.moving = True
            cj.ref_target = target
        if MODES[cj.mode] == "composite":
            self._composite_arm(cj, tick)

    def stop(self, joint, tick):
        cj = self.j[joint]
        cj.ref_target = cj.ref_pos_at(tick)
        cj.moving = False
        if MODES[cj.mode] not in ("hold", "idle"):
            cj.need_bump = True
            cj.mode = MODE_ID["hold"]

    # ------------------------------------------------------------ step
    def step(self, tick, theta=(), omega=None, tip_acc=None, strain=None, delta=None, delta_dot=None,
             held=()):
        """held: joints whose inputs are a sample held from an earlier tick (ctl.h
        CTL_IN_HELD): no rate-estimate update, no observer correction."""
        return [self._step_joint(j, tick, theta, omega, tip_acc, strain, delta, delta_dot, j in held)
                for j in range(len(self.j))]

    @staticmethod
    def _pd(c, th_d, th, w_d, w, a_d, ff):
        return c.kff_v * w_d + (c.kff_a * a_d if ff else 0.0) + c.kp * (th_d - th) + c.kv * (w_d - w)

    @staticmethod
    def _accfb(c, alpha, th_d, th):
        return c.fb["kp"] * (th_d - th) - c.fb["ka"] * alpha   # eqs. 24-25

    def _step_joint(self, j, tick, theta, omega, tip_acc, strain, delta, delta_dot, held=False):
        cj, c = self.j[j], self.j[j].c
        mode = MODES[cj.mode]
        inv_here = j == 0 and self.inv is not None
        flags = 0
        out = {"mode": cj.mode}
        th = theta[j] if j < len(theta) else None
        if th is None:
            cj.cmd_prev = 0.0
            cj.active_prev = False
            cj.have_prev = False
            cj.bump_off = 0.0
            out.update(cmd=0.0, flags=F_NO_THETA)
            return out
        if not cj.have_prev:
            cj.theta_prev, cj.omega_f, cj.have_prev, cj.prev_gap = th, 0.0, True, 1
            if mode == "idle":
                cj.ref_target, cj.moving = th, False
            if cj.slew:
                cj.slew.reset(cj.ref_pos_at(tick))
            if cj.obs:
                cj.obs.reset(th)
        if held:   # a held sample adds no angle difference; the next fresh one spans the gap
            cj.prev_gap = min(cj.prev_gap + 1, 1000)
        else:
            w_raw = (th - cj.theta_prev) * FS / cj.prev_gap
            cj.omega_f += cj.alpha * (w_raw - cj.omega_f)
            cj.theta_prev, cj.prev_gap = th, 1
        if mode == "idle":
            cj.moving, cj.ref_target = False, th
        if cj.leaving_idle:
            cj.leaving_idle = False
            if cj.slew:
                cj.slew.reset(cj.ref_pos_at(tick))
            if inv_here:
                self.inv.reset()
        if cj.moving:
            cj.theta_r, cj.omega_r, cj.acc_r = cj.traj.eval(tick)
            if cj.traj.done(tick):
                cj.moving, cj.ref_target = False, cj.theta_r
        else:
            cj.theta_r, cj.omega_r, cj.acc_r = cj.ref_target, 0.0, 0.0
        if cj.slew:
            cj.slew.step(cj.ref_pos_at(tick + 1))
        acc_ok = tip_acc is not None and j < len(tip_acc) and tip_acc[j] is not None
        acc_in = tip_acc[j] if acc_ok else 0.0
        if not acc_ok:
            flags |= F_NO_ACC
        alpha = cj.fb.step(acc_in) if cj.fb else acc_in
        if cj.obs:
            ys = {0: th, 1: tip_acc[j] if acc_ok else None,
                  2: strain[j] if strain is not None and strain[j] is not None else None}
            kinds = c.obs.out_kind
            if not held and all(ys[k] is not None for k in kinds):
                cj.obs.correct([ys[k] for k in kinds], cj.cmd_prev)
        est = cj.obs.x.copy() if cj.obs else None
        if omega is not None and j < len(omega) and omega[j] is not None:
            w = omega[j]
        elif cj.obs:
            w = cj.obs.x[c.obs.m_obs + 1]
        else:
            w = cj.omega_f
        ths, ws = (cj.slew.s_now, cj.slew.vel) if cj.slew else (cj.theta_r, cj.omega_r)
        vel_amp = c.amp == "velocity"
        raw, bump_from, bump_from_law = 0.0, cj.cmd_prev, False
        state = None
        if mode in ("hold", "pd"):
            raw = self._pd(c, cj.theta_r, th, cj.omega_r, w, cj.acc_r, False)
        elif mode == "pd_ff":
            raw = self._pd(c, cj.theta_r, th, cj.omega_r, w, cj.acc_r, True)
        elif mode == "feedback":
            raw = self._accfb(c, alpha, cj.theta_r, th)
        elif mode in ("composite", "shaped"):
            slew_cmd = ws if vel_amp else self._pd(c, ths, th, ws, w, 0.0, False)
            raw = slew_cmd
            if mode == "composite":
                if not cj.comp_fb and tick - cj.comp_switch >= 0:
                    cj.comp_fb, cj.need_bump = True, True
                    bump_from, bump_from_law = slew_cmd, True
                if cj.comp_fb:
                    raw = self._accfb(c, alpha, cj.ref_target, th)
                    flags |= F_FB
        elif mode == "shaped_fb":
            if vel_amp:
                raw = ws + self._accfb(c, alpha, ths, th)
            else:
                raw = self._pd(c, ths, th, ws, w, 0.0, False) + self._accfb(c, alpha, th, th)
        elif mode == "inversion_ol":
            raw = self.inv.ol(cj.theta_r, cj.omega_r, cj.acc_r, th, w)
            state = self.inv.ref_state(cj.theta_r, cj.omega_r)
        elif mode == "inversion_cl":
            m = self.inv.md.m
            if delta is not None:
                dl, dd = np.asarray(delta[:m], float), np.asarray(delta_dot[:m], float)
            elif cj.obs:
                mo = c.obs.m_obs
                dl = np.zeros(m)
                dd = np.zeros(m)
                dl[:mo] = cj.obs.x[1:mo + 1][:m]
                dd[:mo] = cj.obs.x[mo + 2:][:m]
            else:
                _, _, dl, dd = self.inv.ref_state(cj.theta_r, cj.omega_r)
                flags |= F_FALLBACK
            raw = self.inv.cl_step(cj.theta_r, cj.omega_r, cj.acc_r, th, w, dl, dd)  # the configured form
            state = (th, w, dl, dd)
        if inv_here:
            self.inv.advance(cj.theta_r, cj.omega_r, cj.acc_r)
        cmd = 0.0
        if mode != "idle":
            if cj.need_bump:
                cj.need_bump = False
                cj.bump_off = (bump_from - raw) if ((cj.active_prev or bump_from_law) and cj.decay > 0) else 0.0
            cmd = raw + cj.bump_off
            cj.bump_off *= cj.decay
            if cmd > c.out_limit:
                cmd, flags = c.out_limit, flags | F_SAT
            elif cmd < -c.out_limit:
                cmd, flags = -c.out_limit, flags | F_SAT
            if c.rate_limit > 0:
                lo, hi = cj.cmd_prev - c.rate_limit, cj.cmd_prev + c.rate_limit
                if cmd > hi:
                    cmd, flags = hi, flags | F_RATE
                elif cmd < lo:
                    cmd, flags = lo, flags | F_RATE
            cj.active_prev = True
        else:
            cj.need_bump, cj.bump_off, cj.active_prev = False, 0.0, False
        if cj.obs:
            cj.obs.predict(cmd)
        if cj.moving:
            flags |= F_MOVING
        out.update(cmd=cmd, raw_cmd=raw, flags=flags, theta_ref=cj.theta_r, omega_ref=cj.omega_r,
                   acc_ref=cj.acc_r, theta_sref=ths, omega_sref=ws, acc_filt=alpha, omega_used=w)
        if est is not None:
            out["est"] = est
        if state is not None:
            out["est_delta"] = list(state[2])
        cj.cmd_prev = cmd
        return out
