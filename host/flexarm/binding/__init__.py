"""ctypes bindings of the C firmware, the code the real node runs, built for the host.

`core` binds the signal core (build/host/libflexarm_core.so: fixed-point helpers, shaper,
Butterworth, trajectories), `ctl` the controller modules of the core (ctl.h and friends),
`node` the whole firmware node (build/host/libflexarm_node.so: core + app + generated codec).
The double-precision twins these are compared with live in `flexarm.twins`.
May import: flexarm_protocol, flexarm.design (configuration types), numpy; `node` imports
sim_plant only to read a plant's device scales. Never the client, console or CLI.
"""
