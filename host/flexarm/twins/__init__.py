"""Double-precision twins of the firmware's fixed-point algorithms.

Each module is the textbook or paper formula in float64 next to the C it mirrors: `signal`
(shaper, Butterworth, trajectories), `ctl` (the controller step, firmware/core/ctl.c),
`inversion` (De Luca-Siciliano, inversion.c), `observer` (observer.c). Tests compare the C
core (flexarm.binding) with these.
May import: numpy, scipy, flexarm_protocol (the tick rate), flexarm.design (configuration types), flexarm.binding.core (only
to quantise constants exactly as the core does).
"""
