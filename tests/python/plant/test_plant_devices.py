"""Devices: encoder quantisation and wrap, accelerometer range/ADC/noise, DAC, determinism."""
import math

import numpy as np
import pytest

import sim_plant
from sim_plant import devices
from flexarm_protocol.generated import TICK_S


def test_encoder_quantisation_and_wrap():
    e = devices.Encoder(7200)
    step = 2 * math.pi / 7200
    assert e.counts(0.0) == 0
    assert e.counts(0.999 * step) == 0 and e.counts(1.001 * step) == 1
    assert e.counts(-0.001 * step) == -1          # floor: the counter steps down at once
    assert e.counts(2 * math.pi) == 7200
    e16 = devices.Encoder(2000, bits=16)
    assert e16.counts(32767.5 * 2 * math.pi / 2000) == 32767
    assert e16.counts(32768.5 * 2 * math.pi / 2000) == -32768   # wraps like a 16-bit timer
    e32 = devices.Encoder(1048576)
    revs = 2048  # 2^31 counts
    assert e32.counts(revs * 2 * math.pi + 1e-3) < 0             # int32 wrap
    assert -2 ** 31 <= e32.counts(revs * 2 * math.pi + 1e-3) < 2 ** 31
    with pytest.raises(ValueError):
        devices.Encoder(0)


def test_accelerometer_adc_and_saturation():
    a = devices.Accelerometer(TICK_S, noise_density_g_rthz=0.0)
    g = devices.G0
    assert a.counts(0.0) == 0
    assert a.counts(1.0 * g) == round(32767 / 5)
    assert a.counts(-2.5 * g) == math.floor(-2.5 * 32767 / 5 + 0.5)  # nearest, ties up
    assert a.counts(5.0 * g) == 32767
    assert a.counts(7.9 * g) == 32767 and a.counts(-80 * g) == -32767
    lsb = 5 * g / 32767
    assert a.counts(0.49 * lsb) == 0 and a.counts(0.51 * lsb) == 1
    assert a.mps2(a.counts(1.234)) == pytest.approx(1.234, abs=lsb)


def test_accelerometer_noise_density():
    rng = devices.make_rng(7)
    a = devices.Accelerometer(TICK_S, noise_density_g_rthz=1e-3, rng=rng)
    c = np.array([a.counts(0.0) for _ in range(20000)])
    rms_g = c.std() * 5 / 32767
    assert rms_g == pytest.approx(1e-3 * math.sqrt(500), rel=0.05)


def test_dac_codes():
    assert devices.dac_volts(32767) == pytest.approx(10.0)
    assert devices.dac_volts(-32767) == pytest.approx(-10.0)
    assert devices.dac_volts(-32768) == pytest.approx(-10.0)
    assert devices.dac_volts(1) == pytest.approx(10 / 32767)
    p = sim_plant.make_plant("one_link")
    for bad in (40000, -40000, 1.5, "x"):
        with pytest.raises(ValueError):
            p.advance([bad])
    with pytest.raises(ValueError):
        p.advance([1, 2])


@pytest.mark.parametrize("name", ["one_link", "two_link"])
def test_determinism_and_reset(name):
    def run(**cfg):
        cfg.setdefault("seed", 3)
        p = sim_plant.make_plant(name, **cfg)
        n = p.joint_count
        out = [p.sample().as_dict()]
        for k in range(300):
            out.append(p.advance([int(9000 * math.sin(k / 20))] * n).as_dict())
        return p, out
    p1, a = run()
    p2, b = run()
    assert a == b
    assert p1.trace.rows == p2.trace.rows
    p1.reset()
    n = p1.joint_count
    again = [p1.sample().as_dict()] + [p1.advance([int(9000 * math.sin(k / 20))] * n).as_dict()
                                      for k in range(300)]
    assert again == a
    _, c = run(noise=False)
    assert c != a                      # noise is on by default and seeded
    _, d = run(seed=4)
    assert d != a
    # sampling without advancing draws no extra noise
    p3 = sim_plant.make_plant(name, seed=3)
    for _ in range(5):
        p3.sample()
    assert p3.advance([0] * n).as_dict() == sim_plant.make_plant(name, seed=3).advance([0] * n).as_dict()


def test_trace_export(tmp_path):
    p = sim_plant.make_plant("two_link", noise=False)
    for _ in range(10):
        p.advance([1000, -1000])
    path = tmp_path / "trace.csv"
    p.trace.to_csv(path)
    lines = path.read_text().splitlines()
    from sim_plant.plant import column_unit
    assert lines[0].split(",") == [f"{c} [{column_unit(c)}]" for c in p.trace.columns]   # named, with units
    assert lines[0].split(",")[:3] == ["t [s]", "theta1 [rad]", "theta2 [rad]"] and "tau1 [N m]" in lines[0]
    assert len(lines) == 12
    arr = p.trace.as_arrays()
    assert arr["t"][-1] == pytest.approx(0.01)


def test_config_coercion_and_description():
    p = sim_plant.make_plant("two_link", elbow_deg="90", noise="off", encoder_cpr_2="4096")
    assert p.config["elbow_deg"] == 90.0 and p.config["noise"] is False
    assert p.encoders[1].cpr == 4096
    d = p.describe()
    assert d["length_1"]["unit"] == "m" and d["length_1"]["value"] == 0.75
    assert p.amplifier_modes == ("velocity", "velocity")
    assert sim_plant.make_plant("one_link").amplifier_modes == ("torque",)
    with pytest.raises(ValueError):
        sim_plant.make_plant("two_link", noise="maybe")
    with pytest.raises(ValueError):
        sim_plant.parse_config(["a=1", "a=2"])
    assert sim_plant.parameters("one_link")["encoder_cpr"]["default"] == 7200


def test_accelerometer_highpass_option():
    a = devices.Accelerometer(TICK_S, noise_density_g_rthz=0.0, highpass_hz=0.5)
    g = devices.G0
    assert a.counts(0.0) == 0
    first = a.counts(1.0 * g)
    tau = 1 / (2 * math.pi * 0.5)
    alpha = tau / (tau + TICK_S)
    assert first == math.floor(alpha * 32767 / 5 + 0.5)
    for _ in range(int(3 * tau / TICK_S)):
        last = a.counts(1.0 * g)
    assert abs(last) < 0.06 * first  # DC is not passed: decays like exp(-t/tau)
    a.reset()
    assert a.counts(2.0 * g) == 0   # switched on in a steady state


def test_joint_friction_damps_free_modes():
    plain = sim_plant.make_plant("one_link", noise=False, joints="free")
    rough = sim_plant.make_plant("one_link", noise=False, joints="free", joint_friction=0.5)
    assert max(plain.modes()[1]) < 1e-9 < min(rough.modes()[1])
    p = sim_plant.make_plant("one_link", noise=False, joint_friction=0.5)
    x = p.state_vector()
    x[p._m + 1] = 1.0
    p.set_state(x)
    for _ in range(2000):
        p.advance([0])
    assert abs(p.true_state()["theta_dot"][0]) < 0.2


def test_modal_sensor_quantises_and_saturates_at_24_bits():
    """SENSOR_MODAL_M<i> values: m Q27 and m/s Q24, nearest, saturated at +-(2^23 - 1) with
    the saturation reported."""
    c = devices.ModalSensor.counts([0.01, -1.0, 2 ** -28 * 1.2], [0.25, 0.0, -0.6])
    assert c[0] == (round(0.01 * 2 ** 27), round(0.25 * 2 ** 24), False)
    assert c[1] == (-(2 ** 23 - 1), 0, True)
    assert c[2] == (1, -(2 ** 23 - 1), True)


def test_modal_state_of_the_one_link_arm_and_none_for_two_links():
    p = sim_plant.make_plant("one_link", noise=False, modal_sensor=True)
    x = p.state_vector()
    x[1], x[4] = 0.004, -0.03                 # [theta, d1, d2, theta_dot, d1_dot, d2_dot]
    p.set_state(x)
    deltas, rates = p.modal_state()
    assert deltas == [0.004, 0.0] and rates == [-0.03, 0.0]
    with pytest.raises(ValueError, match="no modal-state sensor"):
        sim_plant.make_plant("two_link", noise=False).modal_state()
