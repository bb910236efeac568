"""The interactive and scriptable tuning console (`flexarm console`).

`session` is the command registry and script runner; the command modules (`commands`:
parameters, motion, status; `tune`: identify and shaper design/apply/verify; `capture`:
trace upload, plot, bus record; `view`: the live monitor and banner) each register their
commands; `complete` is tab completion.
May import: flexarm.client, flexarm.tuning, flexarm.binding (the shaper the core designs),
flexarm.experiments (traces, plots, the --move parser), flexarm.design (the shaper modes
parser), flexarm_protocol. Never flexarm.cli.
"""
