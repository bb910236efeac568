"""The NBS scenario through the firmware node (node_step: the design block, cf.enable, the
tracker frame's input) gives the same DAC codes as the core engine (ctl_step directly)."""
import numpy as np
import pytest

from flexarm import sil
from flexarm.binding.node import SilNode
from flexarm.design.nbs import WORDS_BASE_ID
from flexarm.experiments import scenario


def test_node_engine_equals_core_engine_fig6():
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, 1.2, {"plant.case": "fig6"})
    core = sil.run(sc, engine="core")
    node = sil.run(sc, engine="node")
    for j in (1, 2):
        assert np.array_equal(core[f"dac{j}"], node[f"dac{j}"]), j
    assert np.ptp(core["dac2"]) > 1000 and core.meta["switch_tick"] is not None   # it moved, it switched


def test_design_block_refusals_keep_the_configuration():
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, 1.0, {"plant.case": "fig7"})
    n = SilNode()
    for i, w in enumerate(sc.cf_words):
        assert n.param_op("set", WORDS_BASE_ID + i, w)[0] == 0
    assert n.param_op("get", WORDS_BASE_ID + 7)[1] == sc.cf_words[7]
    assert n.param_op("set", WORDS_BASE_ID + len(sc.cf_words), 1)[0] != 0        # past the block: unknown
    for name in ("node.joints", "amp.type.j1", "amp.type.j2"):
        assert n.set(name, sc.node_params[name]) == 0
    # designed for Delta t = 1 ms: enabling with ctl.period_ticks = 2 is refused, nothing changes
    assert n.set("ctl.period_ticks", 2) == 0
    assert n.set("cf.enable", True) != 0 and n.get("cf.enable") == 0
    assert n.set("ctl.period_ticks", 1) == 0
    assert n.set("cf.enable", True) == 0
    # an observer whose error dynamics do not decay: Phi_f of axis 1 = identity (raw in its Q)
    from flexarm.design.nbs import AXIS_WORDS, HEAD_WORDS
    base = HEAD_WORDS + AXIS_WORDS + 10 + 7 + 100 + 10      # axis 1's Phi_f
    q = sc.cf_words[HEAD_WORDS + AXIS_WORDS + 10 + 2]       # its phif_q
    assert n.set("cf.enable", False) == 0
    for i in range(10):
        for k in range(10):
            assert n.param_op("set", WORDS_BASE_ID + base + 10 * i + k, (1 << q) if i == k else 0)[0] == 0
    assert n.set("cf.enable", True) != 0 and n.get("cf.enable") == 0


def test_cf_phase_trace_signal_is_the_laws_phase():
    """Trace signal cf_phase (what `flexarm hil` records to find the law's start and the
    switch): after every node step it equals the core engine's cf_phase column."""
    from flexarm.sil.runner import NodeRun
    from flexarm_protocol import codec
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, 0.8, {"plant.case": "fig6"})
    core = sil.run(sc, engine="core")
    run = NodeRun(sc)
    step, phases = run.node.step, []

    def recording_step(*a, **kw):
        out = step(*a, **kw)
        phases.append(run.node.signal(codec.sig_id("cf_phase", 0)))
        return out
    run.node.step = recording_step
    run.run()
    assert np.array_equal(np.array(phases, dtype=float), core["cf_phase"])
    assert phases[0] == 0 and phases[sc.move_tick - 1] == 1 and 2 in phases
