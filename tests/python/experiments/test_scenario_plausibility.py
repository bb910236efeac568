"""Supervisor plausibility limits of a scenario (flexarm.experiments.scenario.plausibility_params) from
the plant's devices: the node defaults (protocol/params.toml) are the derivation for the
default two-link apparatus, other devices get their own values, and a step move widens
the following-error limit by the step (its reference has no path to follow)."""
import math

import pytest

from flexarm_protocol import params
from flexarm_protocol.generated import TICK_S
from flexarm.experiments import scenario


def sup(sc):
    return {k: v for k, v in sc.node_params.items() if k.startswith("sup.")}


def test_two_link_profile_move_uses_the_table_defaults():
    s = sup(scenario.make_scenario("two_link", "composite", "45,90", 1.0, {}))
    for name in ("sup.enc_step_max", "sup.acc_rail", "sup.follow_max"):
        assert s[name] == params.lookup(name).default, name
    # the derivation written in params.toml: 4 x the shoulder's no-load speed in counts/tick
    assert s["sup.enc_step_max"] == math.ceil(4 * 12.0 * TICK_S * 7200 / (2 * math.pi))


def test_step_move_widens_the_following_limit_by_the_step():
    s = sup(scenario.make_scenario("two_link", "feedback", "45,90", 1.0, {}))
    assert s["sup.follow_max"] == pytest.approx(math.radians(90) + 0.5, abs=2 ** -26)


def test_encoder_limit_follows_the_counts_per_rev():
    s = sup(scenario.make_scenario("one_link", "pd", "90", 1.0, {"plant.encoder_cpr": "1048576"}))
    assert s["sup.enc_step_max"] == math.ceil(4 * 30.0 * TICK_S * 1048576 / (2 * math.pi))


def test_accelerometer_rail_follows_the_sensor_range():
    s = sup(scenario.make_scenario("two_link", "composite", "10,10", 1.0, {"plant.accel_range_g": "2"}))
    assert s["sup.acc_rail"] == round(2.0 / 5.0 * 32767)
