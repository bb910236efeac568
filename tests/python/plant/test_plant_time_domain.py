"""The simulated response rings at the frequencies modes() reports (integrator vs linearisation)."""
import numpy as np
import pytest

import sim_plant
from sim_plant import modal


def _peak_hz(signal, dt, fmin, fmax):
    x = np.asarray(signal, dtype=float)
    x = (x - x.mean()) * np.hanning(len(x))
    n = 16 * len(x)
    spec = np.abs(np.fft.rfft(x, n))
    f = np.fft.rfftfreq(n, dt)
    band = (f > fmin) & (f < fmax)
    i = np.argmax(np.where(band, spec, 0.0))
    return f[i]


def test_one_link_free_rings_at_modes():
    p = sim_plant.make_plant("one_link", noise=False, joints="free")
    f_modes, _ = p.modes()
    for _ in range(20):
        p.advance([20000])  # 20 ms torque pulse, then zero torque
    acc = [p.advance([0]).accel[0] for _ in range(6000)]
    assert _peak_hz(acc, p.dt, 1.0, 8.0) == pytest.approx(f_modes[0], rel=0.02)
    assert _peak_hz(acc, p.dt, 8.0, 30.0) == pytest.approx(f_modes[1], rel=0.02)


def test_two_link_locked_like_servo_rings_at_modes():
    """Shoulder pulse through its velocity loop, elbow in its loop too (joints=servo)."""
    p = sim_plant.make_plant("two_link", noise=False, elbow_deg=90, joints="servo")
    f, z = p.modes()
    fd = modal.damped_hz(f, z)
    for _ in range(150):
        p.advance([6000, 0])
    acc = [p.advance([0, 0]).accel for _ in range(8000)]
    a1 = [a[0] for a in acc]
    assert _peak_hz(a1, p.dt, 0.5, 1.8) == pytest.approx(fd[0], rel=0.05)
