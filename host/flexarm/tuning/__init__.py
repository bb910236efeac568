"""Identification and shaper tuning.

`ident` is modal identification from one short excitation (pure numpy/scipy, no CAN);
`live` runs the identification and shaper experiments on a live node through
flexarm.client (excite, capture, fit, verify).
May import: flexarm.client (live only), flexarm.twins, flexarm_protocol, numpy, scipy.
"""
