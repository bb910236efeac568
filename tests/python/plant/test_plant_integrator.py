"""Sub-stepping: the default step count is converged, and RK4 converges at 4th order
(the current loop's fast lag is integrated exactly, Amplifier.stage_values)."""
import math

import numpy as np
import pytest

import sim_plant
from flexarm_protocol.generated import TICK_S


def _run(name, substeps, ticks=800, **cfg):
    p = sim_plant.make_plant(name, noise=False, substeps=substeps, **cfg)
    n = p.joint_count
    for k in range(ticks):
        p.advance([int(15000 * math.sin(0.004 * k + j)) for j in range(n)])
    return np.array(p.state_vector())


@pytest.mark.parametrize("name", ["one_link", "two_link"])
def test_torque_mode_fourth_order_and_default_converged(name):
    ref = _run(name, 12, amplifier="torque")
    e1 = np.max(np.abs(_run(name, 1, amplifier="torque") - ref))
    e2 = np.max(np.abs(_run(name, 2, amplifier="torque") - ref))
    assert e2 < e1 / 10.0          # ~16 for 4th order
    default = _run(name, 0, amplifier="torque")
    assert np.max(np.abs(default - ref)) < 1e-5 * max(1.0, np.max(np.abs(ref)))


def test_velocity_mode_default_converged():
    """Velocity mode with torque saturation (kinks: no 4th order): 1e-4 relative."""
    ref = _run("two_link", 8)
    assert np.max(np.abs(_run("two_link", 0) - ref)) < 1e-4 * np.max(np.abs(ref))


def test_stage_values_exact_moments():
    from sim_plant.devices import Amplifier
    a = Amplifier("torque", TICK_S, 1.0, 10.0, 1000.0, 1.0, 1.0, 50.0, 10.0)
    a.state = 0.3
    a.command(int(32767 * 0.25))  # 2.5 V -> 2.5 N m
    h = TICK_S / 3
    T = a.lag()
    for j, (g1, gm, g4) in enumerate(a.stage_values(3, h)):
        s0 = j * h
        t = np.linspace(0, h, 20001)
        tau = a.target + (a.state - a.target) * np.exp(-(s0 + t) / T)
        i0 = np.trapezoid(tau, t)
        i1 = np.trapezoid((h - t) * tau, t)
        assert h * (g1 + 4 * gm + g4) / 6 == pytest.approx(i0, rel=1e-7)
        assert h * h * (g1 + 2 * gm) / 6 == pytest.approx(i1, rel=1e-7)
        assert g4 == pytest.approx(tau[-1], rel=1e-12)
