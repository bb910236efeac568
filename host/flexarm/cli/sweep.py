"""`flexarm sweep`: a study as one command (flexarm.experiments.study).

The scenario as `flexarm sim` takes it, swept over a grid (`--grid K=V1,V2,...`, repeatable:
the product) and/or a random sample (`--sample N --range K=LO:HI ... --seed S`); every run's
metrics into one table (`--output FILE.csv`, one row per run: the swept values, the metrics as
`flexarm sim --json` gives them, `error`), optionally as Parquet too; a summary; a plot of one
metric over one or two swept keys. Runs on every local core (`--workers N` to choose) or on a
Dask cluster (`--scheduler tcp://HOST:PORT`); the table is the same either way. Progress and an
estimate of the time left on stderr. Ctrl-C or SIGTERM keeps the finished runs (exit 130 / 143);
`--resume` runs the rest. Bad input (keys, values, empty grids, an unreachable scheduler) exits 2
with one line before anything runs.
"""
import sys
import time

from flexarm.experiments import scenario, study as st
from flexarm_protocol.cli import UsageError, print_json

HELP = "run a study: one scenario over a grid or a sample of overrides, the metrics into one table"

EXIT_INTERRUPTED = {"SIGINT": 130, "SIGTERM": 143}
PROGRESS_EVERY_S = 5.0   # progress lines when stderr is not a terminal


def add_arguments(p):
    p.add_argument("--plant", required=True, help=f"arm: {' | '.join(scenario.PLANTS)}")
    p.add_argument("--controller", required=True, help=f"controller: {' | '.join(scenario.CONTROLLERS)}")
    p.add_argument("--move", required=True, metavar="DEG[,DEG]", help="slew per joint in degrees (as flexarm sim)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="simulated seconds of each run")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override for every run (as flexarm sim); repeatable")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="sweep KEY over these values; repeatable: the product of all grids")
    p.add_argument("--sample", type=int, default=None, metavar="N", help="N random points over the --range keys")
    p.add_argument("--range", action="append", default=[], metavar="KEY=LO:HI",
                   help="a sampled key, uniform in [LO, HI] (integers when both ends are); repeatable")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the sample (default 0)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help=f"local worker processes (default: every core, {st.local_cores()} here)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--connect-timeout", type=float, default=st.CONNECT_TIMEOUT_S, metavar="S",
                   help=f"wait this long for the scheduler and a worker (default {st.CONNECT_TIMEOUT_S:g} s)")
    p.add_argument("--output", required=True, metavar="FILE.csv", help="the table (one row per run)")
    p.add_argument("--parquet", metavar="FILE.parquet", help="also write the finished table as Parquet")
    p.add_argument("--resume", action="store_true", help="continue the study in --output: run only what is missing")
    p.add_argument("--retry-errors", action="store_true", help="with --resume: run the failed runs again too")
    p.add_argument("--plot", metavar="METRIC", help="plot this metric over the swept keys (needs --png)")
    p.add_argument("--plot-over", metavar="KEY[,KEY]", help="the one or two swept keys to plot over "
                   "(default: the swept keys, when there are at most two)")
    p.add_argument("--png", metavar="FILE", help="where --plot writes its PNG")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _duration(s):
    s = max(0.0, s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


class ProgressLine:
    """Progress on stderr: one line rewritten in place on a terminal, else a line at most
    every PROGRESS_EVERY_S seconds (and the last)."""

    def __init__(self, stream):
        self.stream = stream
        self.tty = stream.isatty()
        self.last = None
        self.width = 0

    def __call__(self, p):
        text = f"sweep {p.done}/{p.total} runs"
        if p.failed:
            text += f" ({p.failed} failed)"
        text += f", {_duration(p.elapsed_s)} elapsed"
        if p.eta_s is not None and p.done < p.total:
            text += f", ~{_duration(p.eta_s)} left"
        if self.tty:
            self.stream.write("\r" + text.ljust(self.width))
            self.width = len(text)
            self.stream.flush()
            return
        now = time.monotonic()
        if self.last is None or now - self.last >= PROGRESS_EVERY_S or p.done == p.total or p.ran == p.todo:
            self.stream.write(text + "\n")
            self.stream.flush()
            self.last = now

    def end(self):
        if self.tty and self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()


def _fmt(v):
    return "-" if v is None else f"{v:.6g}"


def _values(d):
    return " ".join(f"{k}={v}" for k, v in d.items())


def report_text(study, res, summary, args, png):
    out = sys.stdout
    n = study.size
    parts = ["grid " + " x ".join(str(len(v)) for _, v in study.grid)] if study.grid else []
    if study.ranges:
        parts.append(f"sample {study.sample}, seed {study.seed}")
    shape = " x ".join(parts)
    out.write(f"{study.plant} / {study.controller} / move {','.join(f'{v:g}' for v in study.move_deg)} deg, "
              f"{study.duration_s:g} s: {n} runs ({shape}) on {res.where['label']}\n")
    speed = (f" ({res.run_s / res.wall_s:.2f} runs at a time on average)"
             if res.ran and res.wall_s > 0 else "")
    out.write(f"  {res.finished - res.failed} ok, {res.failed} failed, {res.resumed} from the table, "
              f"{n - res.finished} not run; {res.wall_s:.1f} s wall, {res.run_s:.1f} s in runs "
              f"({res.run_cpu_s:.1f} s CPU){speed}\n")
    out.write(f"  {'metric':20s} {'min':>11s} {'median':>11s} {'max':>11s} {'runs':>5s}\n")
    for name, s in summary.items():
        out.write(f"  {name:20s} {_fmt(s.get('min')):>11s} {_fmt(s.get('median')):>11s} "
                  f"{_fmt(s.get('max')):>11s} {s['count']:5d}\n")
    if args.plot and summary.get(args.plot, {}).get("count"):
        s = summary[args.plot]
        out.write(f"  lowest {args.plot} {_fmt(s['min'])} at {_values(s['min_at'])}\n")
    errors = [r for r in res.rows if r is not None and r[-1]]
    for r in errors[:5]:
        out.write(f"  failed: {_values(dict(zip(study.keys, r)))}: {r[-1]}\n")
    if len(errors) > 5:
        out.write(f"  ... and {len(errors) - 5} more failed runs (column error)\n")
    out.write(f"  table: {args.output}\n")
    if args.parquet and not res.interrupted:
        out.write(f"  parquet: {args.parquet}\n")
    if png:
        out.write(f"  plot: {png}\n")


def run(args):
    sets = scenario.parse_sets(args.set)
    study = st.make_study(args.plant, args.controller, args.move, args.duration, sets, grid=args.grid,
                          sample=args.sample, ranges=args.range, seed=args.seed)
    if args.plot and not args.png:
        raise UsageError("--plot needs --png FILE")
    if args.png and not args.plot:
        raise UsageError("--png needs --plot METRIC")
    if args.plot_over and not args.plot:
        raise UsageError("--plot-over needs --plot METRIC")
    over = [k.strip() for k in args.plot_over.split(",")] if args.plot_over else None
    if args.plot:
        st.plot_keys(study, args.plot, over)
    if args.retry_errors and not args.resume:
        raise UsageError("--retry-errors needs --resume")
    if args.connect_timeout <= 0:
        raise UsageError(f"--connect-timeout {args.connect_timeout}: must be > 0")
    from pathlib import Path
    if Path(args.output).exists():
        if not args.resume:
            raise UsageError(f"--output {args.output} exists: --resume continues it; remove it to start again")
        st.load_finished(study, args.output, study.points(), args.retry_errors)   # the same study?
    if args.parquet:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise UsageError("--parquet needs pyarrow (run `make setup`)") from None
    pool = st.make_pool(args.workers, args.scheduler, args.connect_timeout)
    progress = ProgressLine(sys.stderr)
    try:
        with st.sigterm_raises():
            res = st.run_study(study, args.output, pool, resume=args.resume, retry_errors=args.retry_errors,
                               progress=progress)
    finally:
        progress.end()
        pool.close()
    png = None
    if not res.interrupted:
        if args.parquet:
            st.write_parquet(study, res.finished_rows(), args.parquet)
        if args.plot:
            png = st.plot(study, res.rows, args.plot, args.png, over)
    summary = st.summarize(study, res.rows)
    if args.json:
        print_json({"output": args.output, "study": st.study_path(args.output).name, "scenario": {
                    "plant": study.plant, "controller": study.controller, "move_deg": list(study.move_deg),
                    "duration_s": study.duration_s, "set": dict(study.sets)},
                    "keys": study.keys, "runs": study.size, "finished": res.finished, "failed": res.failed,
                    "resumed": res.resumed, "ran": res.ran, "interrupted": res.interrupted or None,
                    "where": res.where, "wall_s": res.wall_s, "run_s": res.run_s, "run_cpu_s": res.run_cpu_s,
                    "metrics": summary,
                    "errors": [{"values": dict(zip(study.keys, r)), "error": r[-1]}
                               for r in res.rows if r is not None and r[-1]][:20],
                    "parquet": args.parquet if args.parquet and not res.interrupted else None, "png": png})
    else:
        report_text(study, res, summary, args, png)
    if res.interrupted:
        sys.stderr.write(f"flexarm sweep: interrupted ({res.interrupted}): {res.finished}/{study.size} runs "
                         f"finished, kept in {args.output}; --resume runs the rest\n")
        return EXIT_INTERRUPTED[res.interrupted]
    return 0
