#!/usr/bin/env python3
"""Run the libFuzzer targets for a set time each and print executions, crashes and
coverage (make fuzz, make test-fuzz).

For each target NAME: first the past findings tests/fuzz/regressions/NAME/* are replayed
(each must run clean), then BUILD/bin/NAME on the corpus BUILD/corpus/NAME (grows across runs)
seeded from BUILD/seeds/NAME, for SECONDS, one process (-fork is not used: 2 cores are
shared). Crash inputs are written to BUILD/crash/NAME/. Exit status 1 when any target
crashed, leaked, timed out or did not run; the reason is printed.
Usage: fuzz_run.py --build DIR --seconds S NAME [NAME ...]
"""
import argparse
import re
import subprocess
import sys
from pathlib import Path


def run_target(build, name, seconds):
    corpus = build / "corpus" / name
    seeds = build / "seeds" / name
    crash = build / "crash" / name
    for d in (corpus, crash):
        d.mkdir(parents=True, exist_ok=True)
    if not seeds.is_dir() or not any(seeds.iterdir()):
        return {"name": name, "ok": False, "why": f"no seeds in {seeds}"}
    # past findings first: every input in tests/fuzz/regressions/NAME must run clean
    reg = Path(__file__).resolve().parents[1] / "tests" / "fuzz" / "regressions" / name
    if reg.is_dir() and any(reg.iterdir()):
        rp = subprocess.run([str(build / "bin" / name), "-runs=0", str(reg)], capture_output=True,
                            text=True, timeout=300)
        if rp.returncode != 0:
            why = [ln for ln in rp.stderr.splitlines() if "ERROR" in ln or "runtime error" in ln]
            return {"name": name, "ok": False, "why": f"regression input fails: {why[:1]}"}
    before = set(crash.iterdir())
    cmd = [str(build / "bin" / name), str(corpus), str(seeds), f"-max_total_time={seconds}",
           "-print_final_stats=1", "-timeout=10", "-rss_limit_mb=1024", "-max_len=4096",
           f"-artifact_prefix={crash}/"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 120)
    log = p.stderr
    execs = re.findall(r"stat::number_of_executed_units:\s*(\d+)", log)
    cov = re.findall(r"\bcov: (\d+) ft: (\d+)", log)
    corp = re.findall(r"\bcorp: (\d+)/", log)
    new = sorted(set(crash.iterdir()) - before)
    res = {"name": name, "execs": int(execs[-1]) if execs else 0,
           "cov": int(cov[-1][0]) if cov else 0, "ft": int(cov[-1][1]) if cov else 0,
           "corpus": int(corp[-1]) if corp else 0, "crashes": len(new), "rc": p.returncode}
    res["ok"] = p.returncode == 0 and not new and res["execs"] > 0
    if not res["ok"]:
        tail = [ln for ln in log.splitlines() if "ERROR" in ln or "invariant" in ln or "runtime error" in ln]
        res["why"] = (tail[0] if tail else f"exit {p.returncode}") + (f"; inputs: {', '.join(map(str, new))}" if new else "")
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", type=Path, required=True)
    ap.add_argument("--seconds", type=int, default=60)
    ap.add_argument("names", nargs="+")
    a = ap.parse_args(argv)
    results = [run_target(a.build, n, a.seconds) for n in a.names]
    print(f"{'target':14} {'executions':>11} {'exec/s':>8} {'crashes':>8} {'cov(edges)':>11} {'features':>9} {'corpus':>7}")
    for r in results:
        if "execs" in r:
            print(f"{r['name']:14} {r['execs']:>11} {r['execs'] // max(a.seconds, 1):>8} {r['crashes']:>8} "
                  f"{r['cov']:>11} {r['ft']:>9} {r['corpus']:>7}")
        if not r["ok"]:
            print(f"{r['name']}: FAILED: {r['why']}")
    bad = [r for r in results if not r["ok"]]
    print(f"fuzz: {len(results) - len(bad)} of {len(results)} targets clean, {a.seconds} s each")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
