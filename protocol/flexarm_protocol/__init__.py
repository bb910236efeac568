"""The flexarm CAN protocol on the Python side, shared by the host and the plant emulator.

Declared once in protocol/flexarm.dbc and protocol/params.toml; `generated` holds the tables
tools/gen_protocol.py (`make gen`) makes from them (a test fails when it is stale). `codec`
encodes and decodes frames with node-relative ids and E2E protection, `e2e` is the counter +
CRC-8 (the twin of firmware/app/e2e.c), `params` the parameter table by name with SI <-> raw,
`cli` the command-line contract both nodes' tools obey, `frames` a node's frames on a
python-can bus (the per-tick I/O path of both nodes).
May import: cantools, python-can and the standard library. Never flexarm or sim_plant.
"""
