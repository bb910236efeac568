"""Design-time math on the host, in double: what the firmware is configured with.

`ctl_config` turns a controller stated in SI (gains, modes, filter) into the raw
parameters of ctl.h; `ctl_model` derives controller parameters from a plant description
and the papers (the De Luca-Siciliano inversion model, Hillsley-Yurkovich gains);
`observer` is the observer design of Lee et al. (Bass-Gura pole placement, discretisation);
`node_params` gives parameter sets for the node by name, ready for the parameter service;
`shaper_input` reads the user's shaper modes (F:ZETA) with the core's limits; `edge` holds
the node's edge conversions (SI <-> device counts) of a sim_plant plant, written once.
May import: flexarm_protocol, flexarm.twins, sim_plant.devices (the plant's device numbers:
`edge`, the edge conversions of a plant), numpy, scipy. No CAN, no ctypes.
"""
