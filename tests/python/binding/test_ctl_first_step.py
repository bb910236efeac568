"""A mode entered before the controller's first step holds where the arm is (not at 0).

The node configures its joints (ctl.mode default HOLD) at boot, before any sensor sample;
the first step must take the measured angle as the reference, or the arm is driven
towards 0 rad at power-up (seen in HIL: the elbow moved 6.7 deg before any request).
"""
import math

import pytest

from flexarm.binding.ctl import Controller
from flexarm.design.ctl_config import CtlConfig, JointConfig


@pytest.mark.parametrize("mode", ["hold", "pd", "feedback"])
@pytest.mark.parametrize("amp", ["velocity", "torque"])
def test_mode_before_first_step_holds_measured_angle(mode, amp):
    fb = {"kp": 3.0, "ka": 0.0, "filter_order": 8, "cutoff_hz": 7.0}
    c = Controller(CtlConfig([JointConfig(amp=amp, kp=5.0, kv=0.0, fb=fb)]))
    c.set_mode(0, mode, 0)
    theta = -math.pi / 2
    for k in range(5):
        out = c.step(k, theta=[theta], tip_acc=[0.0])[0]
        assert abs(out["cmd"]) < 1e-6, (k, out["cmd"])
        assert out["theta_ref"] == pytest.approx(theta, abs=1e-8)


def test_idle_first_then_mode_unchanged():
    c = Controller(CtlConfig([JointConfig(kp=5.0)]))
    c.step(0, theta=[0.3], tip_acc=[0.0])
    c.set_mode(0, "pd", 1)
    out = c.step(1, theta=[0.3], tip_acc=[0.0])[0]
    assert abs(out["cmd"]) < 1e-6 and out["theta_ref"] == pytest.approx(0.3, abs=1e-8)
