"""flexarm.experiments.study: a study, many runs of one scenario, through one runner.

A study is a base scenario (plant, controller, move, duration and `--set` overrides, as
`flexarm sim` takes them) and the points to run it at:
  grid     the product of the swept keys' values, in the order given, the last key fastest
  sample   N points, each `--range` key uniform in [LO, HI] (integers, both ends included,
           when both ends are integers; floats written with 6 significant digits), drawn
           point by point from numpy's PCG64 with the seed, so N points are the first N of
           a larger sample with the same seed
  both     every grid point with every sample point
Each point is one run: the base scenario with the point's values as further overrides,
built by flexarm.experiments.scenario.make_scenario, run in-process by flexarm.sil.run and
measured by flexarm.experiments.metrics.run_metrics (the `metrics` of `flexarm sim --json`).

Before anything runs, `make_study` builds the base scenario and, for every swept value on
its own (each grid value, each range's two ends), the base scenario with that value: a bad
key or value is refused with the scenario's own one-line message (UsageError). A run that
fails later (a combination the firmware refuses, an exception in the run, a worker process
that dies) is a row with its error.

Where the runs go: `LocalPool(n)`, n worker processes on this machine (default: every core
this process may use; each worker runs one run at a time, processes started fresh, BLAS
single-threaded as Dask's nanny makes its workers), or `DaskPool(address)`, the workers of a
dask.distributed scheduler. A run is deterministic (lockstep SIL, plant noise off unless set,
seeded when on); its row holds nothing of where, when or how fast it ran, and the table is
written in study order, so it is the same wherever it ran and in whatever order runs finished.

The table, CSV: one row per run, the swept values first (as given), then the plant's metrics
(metrics.metric_names; empty where a metric is undefined, e.g. a run that did not settle, or
where the run failed), then `error` (empty, or one line: the exception's type and message).
Finished rows are appended as they arrive, so an interrupted study keeps them (and the table
is rewritten in study order on the way out); `resume=True` reads them back and runs the rest.
Beside the table, FILE.study.json (`study_path(FILE)`) describes the study, so that a resume
is checked to continue the same study. Optionally the finished table is also written as
Parquet (pyarrow): swept columns as numbers where every value is one, metrics as float64.

May import flexarm.experiments (scenario, metrics, plots), flexarm.sil, dask.distributed.
"""
import csv
import itertools
import json
import math
import multiprocessing as mp
import os
import signal
import socket
import statistics
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import connection as mp_connection
from pathlib import Path

import numpy as np

from flexarm.experiments import metrics, scenario
from flexarm_protocol.cli import UsageError

MAX_RUNS = 1_000_000
SAMPLE_DIGITS = 6
CONNECT_TIMEOUT_S = 10.0
PREPARE_TIMEOUT_S = 300.0    # a worker's warm-up run (imports and first run on a loaded machine)
ERROR_COLUMN = "error"
# What Dask's nanny sets for its workers (distributed.nanny.pre-spawn-environ): one BLAS
# thread per process. Local workers get the same, so both run the same numeric code paths.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


class Terminated(BaseException):
    """SIGTERM arrived (raised by the handler of `sigterm_raises`); like KeyboardInterrupt,
    it ends a study that keeps its finished runs."""


@contextmanager
def sigterm_raises():
    """Within: SIGTERM raises Terminated in the main thread (no-op elsewhere)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


# ---------------------------------------------------------------------------------------------
# The study: base scenario and points

@dataclass
class Study:
    plant: str
    controller: str
    move_deg: tuple
    duration_s: float
    sets: dict                                   # base --set overrides (key -> text)
    grid: list = field(default_factory=list)     # [(key, [value text, ...])]
    ranges: list = field(default_factory=list)   # [(key, lo, hi, integer?)]
    sample: int = 0
    seed: int = 0

    @property
    def keys(self):
        """The swept keys, grid first (in order given), then the ranges."""
        return [k for k, _ in self.grid] + [k for k, *_ in self.ranges]

    @property
    def metric_names(self):
        return list(metrics.metric_names(self.plant))

    @property
    def columns(self):
        return self.keys + self.metric_names + [ERROR_COLUMN]

    @property
    def size(self):
        n = math.prod(len(v) for _, v in self.grid) if self.grid else 1
        return n * (self.sample if self.ranges else 1)

    def base(self):
        """What a worker needs to build any run's scenario (plain data)."""
        return {"plant": self.plant, "controller": self.controller, "move": list(self.move_deg),
                "duration_s": self.duration_s, "sets": dict(self.sets)}

    def _samples(self):
        rng = np.random.default_rng(self.seed)
        out = []
        for _ in range(self.sample):
            point = []
            for _key, lo, hi, integer in self.ranges:
                if integer:
                    point.append(str(int(rng.integers(lo, hi + 1))))
                else:
                    point.append(format_sample(rng.uniform(lo, hi)))
            out.append(tuple(point))
        return out

    def points(self):
        """[{key: value text}] in study order (the table's row order)."""
        grid = list(itertools.product(*[v for _, v in self.grid])) if self.grid else [()]
        samples = self._samples() if self.ranges else [()]
        keys = self.keys
        return [dict(zip(keys, g + s)) for g in grid for s in samples]

    def describe(self):
        """The study as plain data (FILE.study.json; compared on resume)."""
        return {"plant": self.plant, "controller": self.controller, "move_deg": list(self.move_deg),
                "duration_s": self.duration_s, "set": dict(self.sets),
                "grid": [[k, list(v)] for k, v in self.grid],
                "ranges": [[k, lo, hi] for k, lo, hi, _ in self.ranges],
                "sample": self.sample, "seed": self.seed, "columns": self.columns, "runs": self.size}


def format_sample(x):
    """A sampled float as the override text (and table cell): 6 significant digits."""
    return f"{float(x):.{SAMPLE_DIGITS}g}"


def _split_key_value(item, option):
    """'K=V' -> (K, V) through the scenario's own KEY=VALUE parser."""
    ((key, value),) = scenario.parse_sets([item], option=option).items()
    return key, value


def parse_grid(items):
    """['K=V1,V2,...', ...] -> [(K, [V1, V2, ...])]; one-line UsageError on an empty grid, an
    empty or repeated value or a key given twice."""
    out = []
    for item in items or ():
        key, text = _split_key_value(item, "--grid")
        values = [v.strip() for v in text.split(",")]
        if any(not v for v in values):
            raise UsageError(f"--grid {item!r}: empty value (expected KEY=V1,V2,...)")
        dup = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if dup is not None:
            raise UsageError(f"--grid {item!r}: value {dup} given twice")
        if key in (k for k, _ in out):
            raise UsageError(f"--grid {key}: key given twice (give its values in one --grid)")
        out.append((key, values))
    return out


def _number(text):
    try:
        return int(text), True
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        return None, False
    return v, False


def parse_ranges(items):
    """['K=LO:HI', ...] -> [(K, lo, hi, integer?)]; integers when both ends are."""
    out = []
    for item in items or ():
        key, text = _split_key_value(item, "--range")
        lo_t, sep, hi_t = text.partition(":")
        (lo, lo_int), (hi, hi_int) = _number(lo_t.strip()), _number(hi_t.strip())
        if not sep or lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
            raise UsageError(f"--range {item!r}: expected KEY=LO:HI (finite numbers)")
        if hi < lo:
            raise UsageError(f"--range {item!r}: HI < LO")
        if key in (k for k, *_ in out):
            raise UsageError(f"--range {key}: key given twice")
        integer = lo_int and hi_int
        out.append((key, int(lo) if integer else float(lo), int(hi) if integer else float(hi), integer))
    return out


def _range_ends(lo, hi, integer):
    return (str(lo), str(hi)) if integer else (format_sample(lo), format_sample(hi))


def _check_value(base_args, sets, key, value, option):
    try:
        scenario.make_scenario(*base_args, {**sets, key: value})
    except UsageError as e:
        msg = str(e)
        if msg.startswith("--set "):   # the scenario names the option it knows: say which one it was
            raise UsageError(option + msg[len("--set"):]) from None
        raise UsageError(f"{option} {key}={value}: {msg}") from None


def make_study(plant, controller, move, duration_s=None, sets=None, grid=(), sample=None, ranges=(), seed=0):
    """Parse and check a study; one-line UsageError on bad input, before anything runs.

    grid: ['K=V1,V2', ...]; ranges: ['K=LO:HI', ...] with sample N; sets: {key: text} (the
    base scenario's overrides, e.g. from scenario.parse_sets)."""
    sets = dict(sets or {})
    grid_axes = parse_grid(grid)
    range_axes = parse_ranges(ranges)
    if sample is not None and not range_axes:
        raise UsageError("--sample N needs the keys to sample: --range KEY=LO:HI")
    if range_axes and sample is None:
        raise UsageError("--range needs --sample N (how many points)")
    if sample is not None and sample < 1:
        raise UsageError(f"--sample {sample}: must be >= 1")
    if not grid_axes and not range_axes:
        raise UsageError("nothing to sweep: give --grid KEY=V1,V2,... or --sample N --range KEY=LO:HI")
    keys = [k for k, _ in grid_axes] + [k for k, *_ in range_axes]
    for k in keys:
        if keys.count(k) > 1:
            raise UsageError(f"{k}: both swept by --grid and sampled by --range")
        if k in sets:
            raise UsageError(f"{k}: both swept and given with --set")
    base_sc = scenario.make_scenario(plant, controller, move, duration_s, sets)   # the base scenario itself
    study = Study(plant, controller, tuple(base_sc.move_deg), base_sc.duration_s, sets, grid_axes, range_axes,
                  int(sample or 0), int(seed))
    if study.size > MAX_RUNS:
        raise UsageError(f"{study.size} runs: a study is at most {MAX_RUNS}")
    base_args = (plant, controller, study.move_deg, study.duration_s)
    for key, values in grid_axes:
        for v in values:
            _check_value(base_args, sets, key, v, "--grid")
    for key, lo, hi, integer in range_axes:
        for v in _range_ends(lo, hi, integer):
            _check_value(base_args, sets, key, v, "--range")
    return study


# ---------------------------------------------------------------------------------------------
# One run

_RUN_LOCK = threading.Lock()   # one run at a time per process: the SIL node library is process-global


def error_text(exc):
    """One line: the exception's type and the first line of its message."""
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0]}" if msg else type(exc).__name__


def run_point(base, overrides):
    """Run the base scenario with `overrides` -> {"metrics": dict | None, "error": str,
    "seconds": wall time of the run, "cpu_seconds": its CPU time}. Never raises for a failed
    run (its error is the result)."""
    from flexarm import sil
    t0 = time.perf_counter()
    with _RUN_LOCK:
        c0 = time.thread_time()
        try:
            sc = scenario.make_scenario(base["plant"], base["controller"], tuple(base["move"]), base["duration_s"],
                                        {**base["sets"], **overrides})
            m = metrics.run_metrics(sil.run(sc))
            out = {"metrics": m, "error": ""}
        except Exception as exc:    # noqa: BLE001 -- a failed run is a row with its error
            out = {"metrics": None, "error": error_text(exc)}
        out["cpu_seconds"] = time.thread_time() - c0
    out["seconds"] = time.perf_counter() - t0
    return out


def warm_up(base):
    """A worker's first run pays for imports, the C libraries and the plant's caches; run a
    10 ms scenario first so the runs' own times (and the estimate of the time left) are the
    runs'. Raises what the run raises (a Dask worker that cannot run flexarm is refused)."""
    from flexarm import sil
    with _RUN_LOCK:
        sil.run(scenario.make_scenario(base["plant"], base["controller"], tuple(base["move"]), 0.01, base["sets"]))


# ---------------------------------------------------------------------------------------------
# Where the runs go

def local_cores():
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # not Linux
        return os.cpu_count() or 1


@contextmanager
def _worker_start_env():
    """While starting worker processes: one BLAS thread, and SIGINT ignored (inherited, so a
    terminal's Ctrl-C reaches only this process, which stops the workers itself)."""
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    main = threading.current_thread() is threading.main_thread()
    old_int = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGINT, old_int)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_main(conn, fn, base):
    """A local worker: (index, overrides) in, (index, result) out, until None or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        warm_up(base)
    except Exception:   # noqa: BLE001 -- the runs will report it, each in its row
        pass
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        i, overrides = msg
        conn.send((i, fn(base, overrides)))


def _died(proc):
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            return f"worker process died (signal {signal.Signals(-code).name})"
        except ValueError:
            pass
    return f"worker process died (exit code {code})"


class LocalPool:
    """`workers` processes on this machine (default every core), one run at a time each."""

    kind = "local"

    def __init__(self, workers=None, fn=run_point):
        if workers is not None and workers < 1:
            raise UsageError(f"--workers {workers}: must be >= 1")
        self.workers = workers or local_cores()
        self.fn = fn

    def describe(self):
        return {"kind": "local", "workers": self.workers}

    @property
    def parallelism(self):
        return self.workers

    def label(self):
        return f"{self.workers} local process{'es' if self.workers != 1 else ''}"

    def _start(self, ctx, base):
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker_main, args=(child, self.fn, base), daemon=True)
        with _worker_start_env():
            proc.start()
        child.close()
        return {"proc": proc, "conn": parent, "task": None}

    def run(self, base, tasks, on_result):
        """Run tasks [(index, overrides)]; on_result(index, result) in this thread as each ends.
        A worker that dies takes its run with it as an error row; a fresh one takes its place."""
        ctx = mp.get_context("spawn")
        todo = deque(tasks)
        workers = []

        def retire(w):
            w["conn"].close()
            w["proc"].join(5)
            if w["proc"].is_alive():
                w["proc"].kill()
                w["proc"].join()
            workers.remove(w)

        def give(w):
            """Send the next task to w (a worker found dead on sending is replaced)."""
            while todo:
                task = todo.popleft()
                try:
                    w["conn"].send(task)
                except OSError:
                    todo.appendleft(task)
                    retire(w)
                    w = self._start(ctx, base)
                    workers.append(w)
                    continue
                w["task"] = task
                return

        try:
            for _ in range(min(self.workers, len(todo))):
                workers.append(self._start(ctx, base))
            for w in list(workers):
                give(w)
            while any(w["task"] is not None for w in workers):
                handles = {}
                for w in workers:
                    if w["task"] is not None:
                        handles[w["conn"]] = w
                        handles[w["proc"].sentinel] = w
                ready = mp_connection.wait(list(handles))
                for w in {id(handles[h]): handles[h] for h in ready}.values():
                    i = w["task"][0]
                    result = None
                    if w["conn"].poll():
                        try:
                            _, result = w["conn"].recv()
                        except (EOFError, OSError):
                            result = None
                    w["task"] = None
                    if result is not None:
                        on_result(i, result)
                        give(w)
                        continue
                    retire(w)     # died during the run: its run is an error row
                    on_result(i, {"metrics": None, "error": _died(w["proc"]), "seconds": 0.0})
                    if todo:
                        nw = self._start(ctx, base)
                        workers.append(nw)
                        give(nw)
            for w in workers:
                try:
                    w["conn"].send(None)
                except OSError:
                    pass
            for w in workers:
                w["proc"].join(5)
        finally:
            for w in workers:
                if w["proc"].is_alive():
                    w["proc"].kill()
            for w in workers:
                w["proc"].join()
                w["conn"].close()

    def prepare(self, base):
        """Nothing to check before the study: each worker warms up as it starts."""

    def close(self):
        pass


def _probe_tcp(address, timeout):
    """For tcp://HOST:PORT, a plain connect first: a closed port is refused at once."""
    if not address.startswith("tcp://"):
        return
    hostport = address[len("tcp://"):].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise UsageError(f"--scheduler {address}: expected tcp://HOST:PORT")
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as e:
        raise UsageError(f"--scheduler {address}: no scheduler reachable ({e.strerror or e})") from None


def _identify(address, timeout):
    """Ask ADDRESS who it is, bounded in time (a Client would wait on a port that accepts the
    connection and never answers): UsageError unless a Dask scheduler answers."""
    import asyncio
    from distributed.core import rpc

    async def ask():
        async with rpc(address, timeout=timeout) as r:
            return await asyncio.wait_for(r.identity(), timeout)

    try:
        ident = asyncio.run(ask())
    except Exception as e:   # noqa: BLE001 -- whatever answered, it is no scheduler
        why = f"no answer within {timeout:g} s" if isinstance(e, TimeoutError) else error_text(e)
        raise UsageError(f"--scheduler {address}: no Dask scheduler answers ({why})") from None
    if not isinstance(ident, dict) or ident.get("type") != "Scheduler":
        raise UsageError(f"--scheduler {address}: that is not a Dask scheduler")


class DaskPool:
    """The workers of the dask.distributed scheduler at `address`; connects (and checks there
    is a worker, with the same numpy and scipy as here) on construction: UsageError if not."""

    kind = "dask"

    def __init__(self, address, timeout=CONNECT_TIMEOUT_S, fn=run_point):
        import gc
        import io
        import logging
        from contextlib import redirect_stderr
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs dask.distributed (run `make setup`)") from None
        for name in ["distributed", *[n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]]:
            logging.getLogger(name).setLevel(logging.ERROR)   # its own warnings would break the one-line contract
        self.address, self.fn = address, fn
        _probe_tcp(address, timeout)
        _identify(address, timeout)
        err = None
        with redirect_stderr(io.StringIO()):   # a Client that fails to connect reports its clean-up there
            try:
                self.client = Client(address, timeout=timeout, set_as_default=False)
            except Exception as e:   # noqa: BLE001 -- any failure to connect is a usage error
                err = error_text(e)
            gc.collect()             # that clean-up happens now, quietly
        if err is not None:
            raise UsageError(f"--scheduler {address}: {err}")
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except Exception:   # noqa: BLE001
            self.close()
            raise UsageError(f"--scheduler {address}: no worker connected within {timeout:g} s") from None
        self._check_versions()
        self._warmed = False

    def prepare(self, base):
        """Every worker runs a 10 ms scenario (warm_up) before the study: a worker that cannot
        import flexarm or load its libraries is refused here, with one line."""
        if self._warmed:
            return
        futs = {w: self.client.submit(warm_up, base, workers=[w], allow_other_workers=False, pure=False)
                for w in sorted(self.workers())}
        try:
            for w, f in futs.items():
                try:
                    f.result(timeout=PREPARE_TIMEOUT_S)
                except Exception as e:   # noqa: BLE001 -- whatever stops the worker from running flexarm
                    why = (f"no answer within {PREPARE_TIMEOUT_S:g} s" if type(e).__name__ == "TimeoutError"
                           else error_text(e))
                    raise UsageError(f"--scheduler {self.address}: worker {w} cannot run the scenario: {why}") from None
        finally:
            for f in futs.values():
                f.release()
        self._warmed = True

    def _check_versions(self):
        versions = self.client.get_versions(packages=["numpy", "scipy"])
        mine = versions["client"]["packages"]
        for name, w in versions.get("workers", {}).items():
            theirs = w.get("packages", {})
            for pkg in ("python", "numpy", "scipy"):
                if theirs.get(pkg) != mine.get(pkg):
                    self.close()
                    raise UsageError(f"--scheduler {self.address}: worker {name} has {pkg} {theirs.get(pkg)}, "
                                     f"here {mine.get(pkg)}: runs there would not give the same table")

    def workers(self):
        info = self.client.scheduler_info()
        return info.get("workers", {})

    def describe(self):
        ws = self.workers()
        return {"kind": "dask", "scheduler": self.address, "workers": len(ws),
                "threads": sum(w.get("nthreads", 1) for w in ws.values())}

    @property
    def parallelism(self):
        return max(1, self.describe()["threads"])

    def label(self):
        d = self.describe()
        return f"Dask {self.address} ({d['workers']} workers, {d['threads']} threads)"

    def run(self, base, tasks, on_result):
        from distributed import as_completed
        self.prepare(base)
        futures = {}
        try:
            for i, overrides in tasks:
                futures[self.client.submit(self.fn, base, overrides, pure=False)] = i
            for fut in as_completed(list(futures), loop=self.client.loop):
                i = futures[fut]
                try:
                    # a result lost with its worker before it arrived is computed again: wait for it
                    result = fut.result()
                except Exception as exc:   # noqa: BLE001 -- the run's error (run_point itself never raises)
                    # KilledWorker names the task key and worker address: the row says what happened, alone
                    err = ("KilledWorker: every worker that ran it died (distributed.scheduler.allowed-failures + 1)"
                           if type(exc).__name__ == "KilledWorker" else error_text(exc))
                    result = {"metrics": None, "error": err, "seconds": 0.0}
                on_result(i, result)
                fut.release()
        except BaseException:
            try:
                self.client.cancel(list(futures), force=True)
            except Exception:   # noqa: BLE001 -- on the way out anyway
                pass
            raise

    def close(self):
        client = getattr(self, "client", None)
        if client is not None:
            try:
                client.close(timeout=5)
            except Exception:   # noqa: BLE001
                pass
            self.client = None


def make_pool(workers=None, scheduler=None, timeout=CONNECT_TIMEOUT_S):
    if workers is not None and scheduler:
        raise UsageError("--workers and --scheduler: give one (the Dask cluster has its own workers)")
    if scheduler:
        return DaskPool(scheduler, timeout)
    return LocalPool(workers)


# ---------------------------------------------------------------------------------------------
# The table

def study_path(output):
    """FILE.study.json beside the table FILE.csv."""
    p = Path(output)
    return p.with_name(p.stem + ".study.json") if p.suffix else p.with_name(p.name + ".study.json")


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def row_of(study, overrides, result):
    """The table row (strings) of a run."""
    m = result.get("metrics") or {}
    return ([overrides[k] for k in study.keys] + [_cell(m.get(n)) for n in study.metric_names]
            + [result.get("error", "").replace("\n", " ")])


def _write_rows(path, columns, rows):
    tmp = Path(str(path) + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        w.writerows(rows)
    os.replace(tmp, path)


def read_rows(path):
    """(header, rows) of a table CSV; a last line without its newline (the study was killed
    while writing it) is dropped."""
    with open(path, newline="") as f:
        text = f.read()
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    data = list(csv.reader(text.splitlines(keepends=True)))
    if not data:
        return [], []
    header, rows = data[0], data[1:]
    for r in rows:
        if len(r) != len(header):
            raise UsageError(f"--resume: {path}: a row has {len(r)} cells, the header {len(header)}")
    return header, rows


def _first_difference(a, b):
    for k in a:
        if a.get(k) != b.get(k):
            return k
    return next((k for k in b if k not in a), None)


def load_finished(study, output, points, retry_errors=False):
    """{plan index: row} of the finished runs in `output` (resume); UsageError if the file
    is another study's."""
    side = study_path(output)
    if not side.exists():
        raise UsageError(f"--resume: {side} missing: cannot tell that {output} is this study")
    try:
        saved = json.loads(side.read_text())
    except (OSError, ValueError) as e:
        raise UsageError(f"--resume: {side}: {e}") from None
    mine = study.describe()
    if saved != mine:
        k = _first_difference(saved, mine)
        raise UsageError(f"--resume: {output} is another study ({k}: {saved.get(k)!r} there, {mine.get(k)!r} here)")
    header, rows = read_rows(output)
    if header and header != study.columns:
        raise UsageError(f"--resume: {output} has other columns than this study")
    slots = {}
    for i, p in enumerate(points):
        slots.setdefault(tuple(p[k] for k in study.keys), deque()).append(i)
    done = {}
    nkeys = len(study.keys)
    for r in rows:
        key = tuple(r[:nkeys])
        if key not in slots or not slots[key]:
            raise UsageError(f"--resume: {output} holds a run that is not in this study ({', '.join(key)})")
        i = slots[key].popleft()
        if retry_errors and r[-1]:
            continue
        done[i] = r
    return done


def write_parquet(study, rows, path):
    """The table as Parquet: swept columns as int64 or float64 where every value is one (else
    text), metrics float64 (null where empty), error text (null where none)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise UsageError("--parquet needs pyarrow (run `make setup`)") from None
    cols = {}
    nkeys = len(study.keys)
    for j, name in enumerate(study.columns):
        vals = [r[j] for r in rows]
        if j < nkeys:
            nums = [_number(v) for v in vals]
            if all(is_int for _, is_int in nums):
                cols[name] = pa.array([x for x, _ in nums], pa.int64())
            elif all(x is not None for x, _ in nums):
                cols[name] = pa.array([float(x) for x, _ in nums], pa.float64())
            else:
                cols[name] = pa.array(vals, pa.string())
        elif name == ERROR_COLUMN:
            cols[name] = pa.array([v or None for v in vals], pa.string())
        else:
            cols[name] = pa.array([float(v) if v else None for v in vals], pa.float64())
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(cols), str(path))
    return str(path)


# ---------------------------------------------------------------------------------------------
# The runner

@dataclass
class StudyResult:
    study: Study
    points: list
    rows: list                 # row (strings) per point, None where not run
    resumed: int = 0           # rows taken from the file
    ran: int = 0               # runs finished in this call
    wall_s: float = 0.0
    run_s: float = 0.0         # sum of the runs' own wall times (this call)
    run_cpu_s: float = 0.0     # sum of the runs' CPU times (this call)
    interrupted: str = ""      # "", "SIGINT" or "SIGTERM"
    where: dict = field(default_factory=dict)

    @property
    def finished(self):
        return sum(r is not None for r in self.rows)

    @property
    def failed(self):
        return sum(1 for r in self.rows if r is not None and r[-1])

    def finished_rows(self):
        return [r for r in self.rows if r is not None]


@dataclass
class Progress:
    done: int          # finished rows (resumed included)
    total: int
    failed: int
    ran: int           # finished in this call
    todo: int          # runs this call set out to do
    elapsed_s: float
    run_s: float = 0.0     # the finished runs' own wall times, summed
    parallel: int = 1      # runs the pool runs at once

    @property
    def eta_s(self):
        """Seconds left: the runs left at the mean run time so far, `parallel` at a time
        (None before the first run ends)."""
        if self.ran == 0:
            return None
        left = self.todo - self.ran
        return left * (self.run_s / self.ran) / max(1, min(self.parallel, left)) if left else 0.0


def run_study(study, output, pool, resume=False, retry_errors=False, progress=None):
    """Run the study's unfinished points on `pool`, the table in `output` (CSV). progress:
    callable(Progress) after each run (and once before the first). Ctrl-C or Terminated
    (sigterm_raises) ends it early: the result says so and the table keeps the finished runs."""
    output = Path(output)
    points = study.points()
    rows = [None] * len(points)
    side = study_path(output)
    if resume and output.exists():
        for i, r in load_finished(study, output, points, retry_errors).items():
            rows[i] = r
    elif output.exists() and not resume:
        raise UsageError(f"--output {output} exists: --resume continues it; remove it to start again")
    todo = [(i, points[i]) for i in range(len(points)) if rows[i] is None]
    if todo:
        pool.prepare(study.base())   # may refuse the pool (UsageError): before the table is touched
    res = StudyResult(study, points, rows, resumed=sum(r is not None for r in rows),
                      where={**pool.describe(), "label": pool.label()})
    output.parent.mkdir(parents=True, exist_ok=True)
    side.write_text(json.dumps(study.describe(), indent=1, sort_keys=True) + "\n")
    _write_rows(output, study.columns, res.finished_rows())   # the journal: header and what is done
    parallel = pool.parallelism
    t0 = time.perf_counter()

    def report():
        if progress is not None:
            progress(Progress(res.finished, len(points), res.failed, res.ran, len(todo), time.perf_counter() - t0,
                              res.run_s, parallel))

    journal = open(output, "a", newline="")
    writer = csv.writer(journal, lineterminator="\n")

    def on_result(i, result):
        row = row_of(study, points[i], result)
        rows[i] = row
        writer.writerow(row)
        journal.flush()
        res.ran += 1
        res.run_s += float(result.get("seconds", 0.0))
        res.run_cpu_s += float(result.get("cpu_seconds", 0.0))
        report()

    try:
        report()
        if todo:
            pool.run(study.base(), todo, on_result)
    except KeyboardInterrupt:
        res.interrupted = "SIGINT"
    except Terminated:
        res.interrupted = "SIGTERM"
    finally:
        journal.close()
        res.wall_s = time.perf_counter() - t0
        _write_rows(output, study.columns, res.finished_rows())   # in study order
    return res


# ---------------------------------------------------------------------------------------------
# Summary and plot

def _float(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def summarize(study, rows):
    """{metric: {count, min, median, max, min_at, max_at}} over the runs that have it
    (min_at/max_at: the swept values of the first run at the extreme)."""
    keys = study.keys
    nkeys = len(keys)
    out = {}
    for j, name in enumerate(study.metric_names):
        vals = [(_float(r[nkeys + j]), r) for r in rows if r is not None and r[nkeys + j] != ""]
        vals = [(v, r) for v, r in vals if v is not None]
        if not vals:
            out[name] = {"count": 0}
            continue
        lo = min(vals, key=lambda vr: vr[0])
        hi = max(vals, key=lambda vr: vr[0])
        out[name] = {"count": len(vals), "min": lo[0], "median": statistics.median(v for v, _ in vals),
                     "max": hi[0], "min_at": dict(zip(keys, lo[1][:nkeys])),
                     "max_at": dict(zip(keys, hi[1][:nkeys]))}
    return out


def plot_keys(study, metric, over=None):
    """Check a plot request before the study runs -> the keys to plot over (1 or 2)."""
    if metric not in study.metric_names:
        raise UsageError(f"--plot {metric}: not a metric of {study.plant} ({', '.join(study.metric_names)})")
    keys = list(over) if over else list(study.keys)
    for k in keys:
        if k not in study.keys:
            raise UsageError(f"--plot-over {k}: not a swept key ({', '.join(study.keys)})")
    if not 1 <= len(keys) <= 2 or len(set(keys)) != len(keys):
        raise UsageError(f"--plot: over one or two swept keys (the study sweeps {len(study.keys)}; "
                         f"choose with --plot-over K[,K])")
    if len(keys) == 2 and len(study.keys) > 2:
        raise UsageError("--plot-over K1,K2: the other swept keys would give one cell several runs; "
                         "plot over one key (one line per value of the others)")
    return keys


METRIC_UNITS = (("_deg", "deg"), ("_s", "s"), ("_m", "m"))


def axis_label(study, name):
    """'name (unit)' for a swept key (sim_plant's or the parameter table's unit) or a metric."""
    unit = None
    if name in study.metric_names:
        unit = next((u for suffix, u in METRIC_UNITS if name.endswith(suffix)), None)
    elif name.startswith("plant."):
        import sim_plant
        unit = sim_plant.parameters(study.plant).get(name[6:], {}).get("unit")
    else:
        from flexarm_protocol import params as prm
        table = name[4:] if name.startswith("ctl.") and name[4:].split(".")[0] in ("shaper", "filter") else name
        try:
            unit = prm.lookup(prm.expand(table)[0]).unit
        except (ValueError, KeyError, IndexError):
            unit = None
    return f"{name} ({unit})" if unit and unit != "1" else name


def plot(study, rows, metric, path, over=None):
    """PNG of `metric` over one or two swept keys (flexarm.experiments.plots.study_metric)."""
    from flexarm.experiments import plots
    keys = plot_keys(study, metric, over)
    nkeys = len(study.keys)
    j = nkeys + study.metric_names.index(metric)
    runs = [{"values": dict(zip(study.keys, r[:nkeys])), "metric": _float(r[j]) if r[j] != "" else None,
             "error": r[-1]} for r in rows if r is not None]
    grid_keys = [k for k, _ in study.grid]
    heatmap = len(keys) == 2 and all(k in grid_keys for k in keys) and not study.ranges
    title = (f"{metric}: {study.plant} / {study.controller} / move "
             f"{','.join(f'{v:g}' for v in study.move_deg)} deg, {study.duration_s:g} s")
    labels = {k: axis_label(study, k) for k in [*keys, metric]}
    return plots.study_metric(runs, keys, metric, path, labels=labels, heatmap=heatmap, title=title)
