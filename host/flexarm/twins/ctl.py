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

from flexarm_protocol.generated import TICK_HZ
from flexarm.binding import core
from flexarm.twins import signal as ref_signal
from flexarm.design.ctl_config import MODE_ID, MODES, PROFILES
from flexarm.twins.inversion import InversionLaw
from flexarm.twins.observer import Observer

FS = float(TICK_HZ)   # tick rate, Hz (fx_signals.h FXS_TICK_HZ): every rate dependence of the twin derives from it
TRAJ_KIND = {1: "cycloid", 2: "pulse", 3: "quintic"}
F_SAT, F_RATE, F_MOVING, F_SHAPING, F_FB, F_NO_ACC, F_FALLBACK, F_NO_THETA = (1, 2, 4, 8, 16, 32, 64, 128)
HELD_GAP_MAX = 1000   # ticks: bound of the held-sample gap counter (ctl.c CTL_HELD_GAP_MAX)


def _same(a, b):
    """Equal quantized configurations (dataclasses holding numpy arrays)."""
    import pickle
    return pickle.dumps(a) == pickle.dumps(b)


def _valid(values, j):
    """values[j] when it is given (its CTL_IN_* bit set), else None."""
    return values[j] if values is not None and j < len(values) and values[j] is not None else None


class _Tick:
    """What the blocks of one joint's tick hand on to each other (ctl.c ctl_tick_t)."""
    __slots__ = ("theta", "held", "acc_in", "alpha", "omega", "ths", "ws", "state", "raw", "bump_from",
                 "bump_from_law", "flags")

    def __init__(self, theta, held, cmd_prev):
        self.theta, self.held = theta, held
        self.acc_in = self.alpha = self.omega = self.ths = self.ws = 0.0
        self.state = None       # (theta, theta_dot, delta, delta_dot) the inversion law used
        self.raw = 0.0          # law output, before the switch offset and the limits
        self.bump_from = cmd_prev
        self.bump_from_law = False
        self.flags = 0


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

    # One tick of one joint: the blocks of ctl.c's ctl_step_joint, in the same order and under
    # the same names (ctl.c's static ctl_X is _X here).

    @staticmethod
    def _no_angle(cj, out):
        """No angle, no law: command 0, the laws restart from the next valid sample."""
        cj.cmd_prev = 0.0
        cj.active_prev = False
        cj.have_prev = False
        cj.bump_off = 0.0
        out.update(cmd=0.0, flags=F_NO_THETA)

    @staticmethod
    def _first_angle(cj, th, tick):
        """The first valid angle: the rate estimate, the shaper and the observer restart there;
        IDLE takes the reference from the arm."""
        cj.theta_prev, cj.omega_f, cj.have_prev, cj.prev_gap = th, 0.0, True, 1
        if MODES[cj.mode] == "idle":
            cj.ref_target, cj.moving = th, False
        if cj.slew:
            cj.slew.reset(cj.ref_pos_at(tick))
        if cj.obs:
            cj.obs.reset(th)

    @staticmethod
    def _rate_estimate(cj, th, held):
        """Joint rate: first-order low-pass of the angle difference. A held sample adds no
        difference; the next fresh one spans the gap."""
        if held:
            cj.prev_gap = min(cj.prev_gap + 1, HELD_GAP_MAX)
            return
        w_raw = (th - cj.theta_prev) * FS / cj.prev_gap
        cj.omega_f += cj.alpha * (w_raw - cj.omega_f)
        cj.theta_prev, cj.prev_gap = th, 1

    @staticmethod
    def _reference(cj, tick):
        """The move reference at `tick`; ends the move when its last point is reached."""
        if cj.moving:
            cj.theta_r, cj.omega_r, cj.acc_r = cj.traj.eval(tick)
            if cj.traj.done(tick):
                cj.moving, cj.ref_target = False, cj.theta_r
        else:
            cj.theta_r, cj.omega_r, cj.acc_r = cj.ref_target, 0.0, 0.0

    def _reference_step(self, j, tick, th):
        """The references of this tick: IDLE follows the arm; the first active tick after IDLE
        restarts the shaper and the inversion's reference deflection; the shaper is fed
        theta_r(k+1)."""
        cj = self.j[j]
        if MODES[cj.mode] == "idle":
            cj.moving, cj.ref_target = False, th
        if cj.leaving_idle:
            cj.leaving_idle = False
            if cj.slew:
                cj.slew.reset(cj.ref_pos_at(tick))
            if j == 0 and self.inv is not None:
                self.inv.reset()
        self._reference(cj, tick)
        if cj.slew:
            cj.slew.step(cj.ref_pos_at(tick + 1))

    @staticmethod
    def _filter_acc(cj, tip_acc, j, t):
        """Tip acceleration into the Butterworth; an invalid one is fed as 0 (F_NO_ACC)."""
        acc = _valid(tip_acc, j)
        t.acc_in = acc if acc is not None else 0.0
        if acc is None:
            t.flags |= F_NO_ACC
        t.alpha = cj.fb.step(t.acc_in) if cj.fb else t.acc_in

    @staticmethod
    def _observer_correct(cj, tip_acc, strain, j, t):
        """Observer measurement update with the command of the last tick; skipped when one of
        its measurements is missing or the sample is held."""
        ys = {0: t.theta, 1: _valid(tip_acc, j), 2: _valid(strain, j)}
        kinds = cj.c.obs.out_kind
        if not t.held and all(ys[k] is not None for k in kinds):
            cj.obs.correct([ys[k] for k in kinds], cj.cmd_prev)

    @staticmethod
    def _joint_rate(cj, omega, j):
        """The joint rate the laws use: tachometer, else observer, else the filtered difference."""
        w = _valid(omega, j)
        if w is not None:
            return w
        if cj.obs:
            return cj.obs.x[cj.c.obs.m_obs + 1]
        return cj.omega_f

    @staticmethod
    def _shaped_reference(cj, t):
        """theta_s(k), w_s(k); the move reference without a shaper."""
        t.ths, t.ws = (cj.slew.s_now, cj.slew.vel) if cj.slew else (cj.theta_r, cj.omega_r)

    def _slew_law(self, cj, t):
        """The shaped slew: velocity amplifier w_s open loop; torque amplifier PD on theta_s."""
        if cj.c.amp == "velocity":
            return t.ws
        return self._pd(cj.c, t.ths, t.theta, t.ws, t.omega, 0.0, False)

    def _law_composite(self, cj, tick, t):
        """Composite control: the shaped slew until t = T, then eqs. 24-25 on the target,
        bumpless against the slew law at T."""
        slew_cmd = self._slew_law(cj, t)
        if not cj.comp_fb and tick - cj.comp_switch >= 0:
            cj.comp_fb, cj.need_bump = True, True
            t.bump_from, t.bump_from_law = slew_cmd, True
        if cj.comp_fb:
            t.raw = self._accfb(cj.c, t.alpha, cj.ref_target, t.theta)
            t.flags |= F_FB
        else:
            t.raw = slew_cmd

    def _inv_cl_state(self, cj, delta, delta_dot, t):
        """The modal state of u_CL,PD: modal inputs, else the observer, else the reference
        deflection (F_FALLBACK)."""
        m = self.inv.md.m
        if delta is not None:
            dl, dd = np.asarray(delta[:m], float), np.asarray(delta_dot[:m], float)
        elif cj.obs:
            mo = cj.c.obs.m_obs
            dl = np.zeros(m)
            dd = np.zeros(m)
            dl[:mo] = cj.obs.x[1:mo + 1][:m]
            dd[:mo] = cj.obs.x[mo + 2:][:m]
        else:
            _, _, dl, dd = self.inv.ref_state(cj.theta_r, cj.omega_r)
            t.flags |= F_FALLBACK
        t.state = (t.theta, t.omega, dl, dd)

    def _law(self, j, tick, delta, delta_dot, t):
        """The law of the joint's mode: t.raw."""
        cj = self.j[j]
        c, mode = cj.c, MODES[cj.mode]
        if mode in ("hold", "pd"):
            t.raw = self._pd(c, cj.theta_r, t.theta, cj.omega_r, t.omega, cj.acc_r, False)
        elif mode == "pd_ff":
            t.raw = self._pd(c, cj.theta_r, t.theta, cj.omega_r, t.omega, cj.acc_r, True)
        elif mode == "feedback":
            t.raw = self._accfb(c, t.alpha, cj.theta_r, t.theta)
        elif mode == "composite":
            self._law_composite(cj, tick, t)
        elif mode == "shaped":
            t.raw = self._slew_law(cj, t)
        elif mode == "shaped_fb":
            if c.amp == "velocity":
                t.raw = t.ws + self._accfb(c, t.alpha, t.ths, t.theta)
            else:
                t.raw = self._pd(c, t.ths, t.theta, t.ws, t.omega, 0.0, False) + self._accfb(c, t.alpha, t.theta,
                                                                                           t.theta)
        elif mode == "inversion_ol":
            t.raw = self.inv.ol(cj.theta_r, cj.omega_r, cj.acc_r, t.theta, t.omega)
            t.state = self.inv.ref_state(cj.theta_r, cj.omega_r)
        elif mode == "inversion_cl":
            self._inv_cl_state(cj, delta, delta_dot, t)
            _, _, dl, dd = t.state
            t.raw = self.inv.cl_step(cj.theta_r, cj.omega_r, cj.acc_r, t.theta, t.omega, dl, dd)  # the configured form

    @staticmethod
    def _bumpless(cj, t):
        """The law plus the switch offset, which decays by exp(-1/bumpless_ticks) per tick."""
        if cj.need_bump:
            cj.need_bump = False
            cj.bump_off = (t.bump_from - t.raw) if ((cj.active_prev or t.bump_from_law) and cj.decay > 0) else 0.0
        cmd = t.raw + cj.bump_off
        cj.bump_off *= cj.decay
        return cmd

    @staticmethod
    def _limit(c, cj, cmd, t):
        """|cmd| <= out_limit, then |cmd - cmd_prev| <= rate_limit."""
        if cmd > c.out_limit:
            cmd, t.flags = c.out_limit, t.flags | F_SAT
        elif cmd < -c.out_limit:
            cmd, t.flags = -c.out_limit, t.flags | F_SAT
        if c.rate_limit > 0:
            lo, hi = cj.cmd_prev - c.rate_limit, cj.cmd_prev + c.rate_limit
            if cmd > hi:
                cmd, t.flags = hi, t.flags | F_RATE
            elif cmd < lo:
                cmd, t.flags = lo, t.flags | F_RATE
        return cmd

    def _command(self, cj, t):
        """The amplifier command: the law with the switch offset, limited; IDLE: exactly 0."""
        if MODES[cj.mode] == "idle":
            cj.need_bump, cj.bump_off, cj.active_prev = False, 0.0, False
            return 0.0
        cmd = self._limit(cj.c, cj, self._bumpless(cj, t), t)
        cj.active_prev = True
        return cmd

    @staticmethod
    def _trace(cj, t, cmd, out):
        """The traced signals; the estimate is the one this tick's law used (before the time update)."""
        flags = t.flags | (F_MOVING if cj.moving else 0)
        out.update(cmd=cmd, raw_cmd=t.raw, flags=flags, theta_ref=cj.theta_r, omega_ref=cj.omega_r,
                   acc_ref=cj.acc_r, theta_sref=t.ths, omega_sref=t.ws, acc_filt=t.alpha, omega_used=t.omega)
        if cj.obs:
            out["est"] = cj.obs.x.copy()
        if t.state is not None:
            out["est_delta"] = list(t.state[2])

    def _step_joint(self, j, tick, theta, omega, tip_acc, strain, delta, delta_dot, held=False):
        """Twin of ctl_step_joint."""
        cj = self.j[j]
        out = {"mode": cj.mode}
        th = theta[j] if j < len(theta) else None
        if th is None:
            self._no_angle(cj, out)
            return out
        t = _Tick(th, held, cj.cmd_prev)
        if not cj.have_prev:
            self._first_angle(cj, th, tick)
        self._rate_estimate(cj, th, held)
        self._reference_step(j, tick, th)
        self._filter_acc(cj, tip_acc, j, t)
        if cj.obs:
            self._observer_correct(cj, tip_acc, strain, j, t)
        t.omega = self._joint_rate(cj, omega, j)
        self._shaped_reference(cj, t)
        self._law(j, tick, delta, delta_dot, t)
        if j == 0 and self.inv is not None:
            self.inv.advance(cj.theta_r, cj.omega_r, cj.acc_r)
        cmd = self._command(cj, t)
        self._trace(cj, t, cmd, out)
        if cj.obs:
            cj.obs.predict(cmd)
        cj.cmd_prev = cmd
        return out
