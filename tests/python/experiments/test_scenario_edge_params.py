"""The scenario layer gives the node the accelerometer conversion of the plant's devices:
conv.acc_per_count must turn the plant's ADC counts back into m/s^2 for any sensor
sensitivity and range (the range only clips, it does not scale)."""
import pytest

import sim_plant
from sim_plant.devices import G0, Accelerometer
from flexarm_protocol.generated import TICK_S
from flexarm.experiments import scenario

Q24 = 2.0 ** 24


@pytest.mark.parametrize("sensitivity, range_g", [(1.0, 5.0), (0.5, 5.0), (1.0, 2.0), (2.0, 2.5)])
def test_acc_per_count_inverts_the_plant_adc(sensitivity, range_g):
    plant = sim_plant.make_plant("two_link", noise=False, accel_sensitivity=sensitivity,
                                 accel_range_g=range_g)
    params = scenario.edge_params(plant, {})
    per_count = params["conv.acc_per_count.j1"]
    sensor = Accelerometer(TICK_S, range_g=range_g, sensitivity_v_per_g=sensitivity,
                           noise_density_g_rthz=0.0)
    accel = 0.8 * range_g * G0               # inside the range: no clipping
    measured = sensor.counts(accel) * per_count
    assert measured == pytest.approx(accel, rel=2e-3, abs=2 * per_count)
