"""Scenarios and the papers' experiments: what a run is, how it went, and its figures.

`scenario` defines one run (plant, controller, move, duration, overrides) for SIL and HIL
alike; `papers` holds the papers' experiments as named scenario sets with the papers'
figures (`python -m flexarm.experiments NAME`); `metrics` measures a run from its trace,
`tracefile` is the per-tick trace and its CSV, `plots` draws PNGs, `demo` is `make demo`,
`hy_gain_study` repeats Hillsley-Yurkovich's gain-tuning procedure, `study` is the one runner
of studies (a scenario over a grid or sample of overrides, on every local core or a Dask
cluster; `flexarm sweep`).
May import: flexarm.sil (in-process runs), flexarm.hil (runs over vcan), flexarm.design,
flexarm.binding, flexarm.twins, flexarm_protocol, sim_plant (and dask.distributed, for
`study`). Never the console or CLI.
"""
