"""Hardware in the loop: the firmware binary and the plant node on a real SocketCAN vcan.

`env` runs a command beside a live vcan0 (`native` where this kernel has CAN, else `vm`: a
QEMU VM booting the stock Debian `kernel`); `node` is a live node (firmware process + plant
process, lockstep: the flexarm.sil.wiring ends FirmwareProcess and PlantProcess) inside that
environment; `scenario` runs a scenario over vcan
(`python -m flexarm.hil.scenario`), planned by `plan`; `capture` records the bus in candump
format; `bench` measures the environment; `errors` are its exceptions and exit statuses.
May import: flexarm.client, flexarm.experiments (scenario, traces), flexarm.sil (the
scenario's SIL twin), flexarm_protocol, python-can. Never the console or CLI.
"""
