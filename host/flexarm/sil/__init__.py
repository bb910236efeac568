"""Software in the loop: the firmware stepped against the plant emulator, in this process.

The one entry point to run a scenario in-process is `flexarm.sil.run(scenario)` (module
`runner`): the firmware node library (or the bare core, `engine="core"`) in lockstep with
sim_plant, returning the per-tick trace; `flexarm sim` is its command line. The other
modules are the pieces tests and tools need: `wiring` (a firmware node and a plant node on one
CAN channel in lockstep: the ends in-process or as processes, the base of every rig),
`rig` (SilRig: the C node and the plant CAN node on a python-can virtual bus, for the console
and client tests), `bus_node` (the Linux port's tick loop, once, and the in-process node on a
python-can bus), `fault_rig` (FaultRig: a wiring with the fault table's measurements),
`core_loop` (the controller against its double twin, inputs replayed), `shaper_check`
(a shaper tried on the two-link emulator) and `bench` (`make bench`'s SIL speed).
May import: flexarm.binding, flexarm.design, flexarm.experiments (scenario, trace),
flexarm.client (the rigs' client), flexarm.tuning (shaper_check), flexarm_protocol, sim_plant.
"""
from flexarm.sil.runner import run

__all__ = ["run"]
