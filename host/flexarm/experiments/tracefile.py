"""flexarm.experiments.tracefile: the per-tick trace of a scenario run (SIL or HIL) and its CSV file.

A `Trace` is columns (name, unit) + one numpy array per column + `meta` (the scenario:
plant, controller, move, targets, eta, ...; what flexarm.experiments.metrics needs). Row k is tick k:
the plant's true state at t_k, the raw readings sampled at t_k, and the DAC codes of
command(k) applied over [t_k, t_k+1). `TraceRecorder` builds one from the plant side of
a run, so SIL (flexarm.sil.runner) and HIL (flexarm.hil.plan.HilPlan, from the plant node's
log and the node's reference trace) record identically: same columns, units and values.

CSV: one header row "name [unit]" per column, then one row per tick; floats written
repr-exact, integers (ticks, counts, codes) as integers. `read_trace_csv` reads it back.
"""
import csv
import math

import numpy as np

DEG = 180.0 / math.pi


class Trace:
    def __init__(self, columns, data, meta=None):
        self.columns = list(columns)          # [(name, unit)]
        self.data = data                      # name -> ndarray
        self.meta = dict(meta or {})

    def __getitem__(self, name):
        return self.data[name]

    def __contains__(self, name):
        return name in self.data

    def __len__(self):
        return len(self.data[self.columns[0][0]]) if self.columns else 0

    @property
    def names(self):
        return [n for n, _ in self.columns]

    def units(self):
        return dict(self.columns)


INT_UNITS = ("count", "tick", "code")


def write_trace_csv(path, trace):
    """Write `trace` as CSV with a header of named columns with units."""
    names = trace.names
    cols = [trace.data[n] for n in names]
    ints = [u in INT_UNITS for _, u in trace.columns]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([f"{n} [{u}]" for n, u in trace.columns])
        for i in range(len(trace)):
            w.writerow([str(int(c[i])) if isint else repr(float(c[i])) for c, isint in zip(cols, ints)])


def read_trace_csv(path):
    """CSV written by write_trace_csv -> Trace (meta empty)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty trace")
    columns = []
    for h in rows[0]:
        if not (h.endswith("]") and " [" in h):
            raise ValueError(f"{path}: header {h!r} is not 'name [unit]'")
        name, unit = h[:-1].split(" [", 1)
        columns.append((name, unit))
    arr = np.array(rows[1:], dtype=float).reshape(len(rows) - 1, len(columns))
    return Trace(columns, {n: arr[:, i] for i, (n, _) in enumerate(columns)})


class TraceRecorder:
    """Collects rows from the plant side of a run: call `record(plant, readings, dac,
    reference)` once per tick k, after the node answered command(k) and before
    plant.advance(dac). reference: controller reference angle per joint (rad) or None."""

    def __init__(self, plant, meta):
        self.plant = plant
        self.meta = dict(meta)
        self.n = plant.joint_count
        self.rows = []
        self.state_cols = [c for c in plant.TRACE_COLUMNS if c != "t"]

    def record(self, readings, dac, reference=None):
        row = self.plant.trace.rows[-1]   # true state at t_k (row k)
        self.record_row(readings.tick, row, readings.encoder, readings.accel, dac, reference)

    def record_row(self, tick, state_row, encoder, accel, dac, reference=None):
        """One row from its parts (e.g. read back from the plant node's log in HIL):
        state_row in plant.TRACE_COLUMNS order, raw counts, DAC codes, reference (rad)."""
        ref = list(reference) if reference is not None else [math.nan] * self.n
        self.rows.append((tick, tuple(state_row), [int(v) for v in encoder], [int(v) for v in accel],
                          [int(v) for v in dac], ref))

    def trace(self):
        n = self.n
        pcols = self.plant.TRACE_COLUMNS
        cols, data = [("t", "s"), ("tick", "tick")], {}
        ticks = np.array([r[0] for r in self.rows], dtype=np.int64)
        data["tick"] = ticks
        data["t"] = ticks * self.plant.dt
        states = np.array([r[1] for r in self.rows], dtype=float)
        by = {c: states[:, i] for i, c in enumerate(pcols)}
        joint_names = ["theta"] if n == 1 else ["theta1", "theta2"]
        for j, jn in enumerate(joint_names):
            cols.append((f"{jn}", "deg"))
            data[jn] = by[jn] * DEG
            cols.append((f"{jn}_ref", "deg"))
            data[f"{jn}_ref"] = np.array([r[5][j] for r in self.rows], dtype=float) * DEG
            for key, unit, idx in (("encoder", "count", 2), ("accel", "count", 3), ("dac", "count", 4)):
                name = f"{key}{j + 1}"
                cols.append((name, unit))
                data[name] = np.array([r[idx][j] for r in self.rows], dtype=np.int64)
        if self.plant.name == "nbs_link":
            for c in ("tip_x", "tip_y", "tip_z", "tip_uy", "tip_uz", "delta_y", "delta_z"):
                cols.append((c, "m"))
                data[c] = by[c]
            for c in ("theta1_tip", "theta2_tip"):   # eqs. 94-95
                cols.append((c, "deg"))
                data[c] = by[c] * DEG
            for c in ("tau1", "tau2"):
                cols.append((c, "N m"))
                data[c] = by[c]
        elif self.plant.name == "two_link":
            for c in ("elbow_x", "elbow_y", "tip_x", "tip_y"):
                cols.append((c, "m"))
                data[c] = by[c]
            cols.append(("endpoint", "deg"))
            # the plant's atan2 (sim_plant.fixedmath), not libm's: the same bits on every CPU
            from sim_plant import fixedmath
            data["endpoint"] = np.degrees(fixedmath.atan2_array(by["tip_y"], by["tip_x"]))
            for c in pcols:
                if c.startswith("delta"):
                    cols.append((c, "m/s" if c.endswith("_dot") else "m"))
                    data[c] = by[c]
            for c in ("tau1", "tau2"):
                cols.append((c, "N m"))
                data[c] = by[c]
        else:
            for c in ("tip_x", "tip_y", "tip_deflection"):
                cols.append((c, "m"))
                data[c] = by[c]
            for c in pcols:
                if c.startswith("delta"):
                    cols.append((c, "m/s" if c.endswith("_dot") else "m"))
                    data[c] = by[c]
            cols.append(("torque", "N m"))
            data["torque"] = by["torque"]
            eta = float(self.meta.get("eta_m", 0.0))
            if eta > 0:
                m = sum(1 for c in pcols if c.startswith("delta") and not c.endswith("_dot"))
                phi = self.plant.mode_set.phi(np.array([eta / self.plant.length]))
                w = sum(by[f"delta{i + 1}"] * float(np.ravel(phi[i])[0]) for i in range(m))
                y = by["theta"] + w / eta
            else:
                y = by["theta"]
            cols.append(("y_eta", "deg"))
            data["y_eta"] = y * DEG
        return Trace(cols, data, self.meta)


def trace_differences(a, b):
    """Where two traces differ, as a list of one-line reasons (empty: equal bit for bit):
    the columns with their units, the row count, then every column's values (NaN equals
    NaN, no tolerance)."""
    if a.columns != b.columns:
        return [f"columns differ: {a.columns} != {b.columns}"]
    if len(a) != len(b):
        return [f"row counts differ: {len(a)} != {len(b)}"]
    out = []
    for name in a.names:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        same = (x == y) | (np.isnan(x) & np.isnan(y)) if x.dtype.kind == "f" or y.dtype.kind == "f" else x == y
        if not np.all(same):
            i = int(np.argmin(same))
            out.append(f"{name}: {int(np.size(same) - np.count_nonzero(same))} rows differ, first row {i}: "
                       f"{x[i]!r} != {y[i]!r}")
    return out
