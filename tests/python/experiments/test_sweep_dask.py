"""`flexarm sweep` on a local two-worker Dask cluster gives the same table as on local processes.

The cluster is the one docs/studies.md shows: `dask scheduler` and two `dask worker`s on
127.0.0.1 only, started here as subprocesses (own sessions), each bounded in time (the
scheduler exits after 5 idle minutes, a worker a minute after losing its scheduler) and
stopped at the end. The study is the Hillsley-Yurkovich 5.2 composite move (45, 90 deg, 3 s)
over a 3 x 3 grid of the tip accelerometer mass and the shoulder feedback gain. The same
cluster also shows what is refused before anything runs (a scheduler without workers, a worker
that cannot run the scenario) and that a run whose worker dies is a row.
"""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexarm.experiments import study as st
import flexarm_cli
from flexarm_cli import in_process

HERE = Path(__file__).resolve().parent
DASK = Path(sys.executable).with_name("dask")
START_TIMEOUT_S = 90
HY52 = ["--plant", "two_link", "--controller", "composite", "--move", "45,90", "--duration", "3"]
GRID = ["--grid", "plant.accel_mass=0.0067,0.0134,0.0201", "--grid", "ctl.fb_kp.j1=2,3,4"]


class Cluster:
    """Processes of a local Dask cluster on 127.0.0.1, each in its own session."""

    def __init__(self, tmp):
        self.tmp, self.procs, self.logs, self.address = tmp, [], [], None

    def start(self, name, *args, env=None):
        log = open(self.tmp / f"{name}.log", "w")
        self.logs.append(log)
        self.procs.append(subprocess.Popen([str(DASK), *map(str, args)], stdout=log, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, cwd=self.tmp, start_new_session=True,
                                           env={**os.environ, **(env or {})}))

    def logs_text(self):
        return "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in sorted(self.tmp.glob("*.log")))

    def start_scheduler(self, env=None):
        """The scheduler (it exits after 5 idle minutes)."""
        sched_file = self.tmp / "scheduler.json"
        self.start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                   "--scheduler-file", sched_file, "--idle-timeout", "300", env=env)
        deadline = time.monotonic() + START_TIMEOUT_S
        while self.address is None:
            assert self.procs[0].poll() is None, "dask scheduler exited\n" + self.logs_text()
            assert time.monotonic() < deadline, "dask scheduler did not start\n" + self.logs_text()
            try:
                self.address = json.loads(sched_file.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.2)
        assert self.address.startswith("tcp://127.0.0.1:"), self.address

    def start_worker(self, name, env=None):
        """One single-threaded worker (it exits a minute after losing its scheduler)."""
        self.start(name, "worker", self.address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                   "--host", "127.0.0.1", "--name", name, "--local-directory", self.tmp / name,
                   "--death-timeout", "60", env=env)

    def wait_for_workers(self, n):
        from distributed import Client
        with Client(self.address, timeout=START_TIMEOUT_S, set_as_default=False) as c:
            try:
                c.wait_for_workers(n, timeout=START_TIMEOUT_S)
            except Exception:
                pytest.fail(f"{n} dask workers did not connect\n" + self.logs_text())

    def stop(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for log in self.logs:
            log.close()


def die_at_fb_kp_3(base, overrides):
    """A run function whose process dies on one point (a crash in the C core would)."""
    if overrides.get("ctl.fb_kp.j1") == "3":
        os._exit(7)
    return st.run_point(base, overrides)


def table(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.mark.slow
def test_hy52_grid_on_a_local_dask_cluster_gives_the_table_of_local_processes(tmp_path):
    local = tmp_path / "local.csv"
    r = in_process("sweep", *HY52, *GRID, "--output", local, "--json")
    assert r.returncode == 0, r.stderr
    rep_local = json.loads(r.stdout)
    assert rep_local["where"]["kind"] == "local"

    cluster = tmp_path / "cluster"
    cluster.mkdir()
    on_dask = tmp_path / "dask.csv"
    # scheduler and workers can import this module (die_at_fb_kp_3, below): the scheduler
    # unpickles the task graph too
    path = {"PYTHONPATH": os.pathsep.join([str(HERE), str(Path(flexarm_cli.__file__).parent)])}
    c = Cluster(cluster)
    try:
        c.start_scheduler(env=path)
        # a scheduler without workers is refused with one line before anything runs
        alone = in_process("sweep", *HY52, *GRID, "--scheduler", c.address, "--connect-timeout", "2",
                           "--output", tmp_path / "alone.csv")
        for n in range(2):
            c.start_worker(f"w{n}", env=path)
        c.wait_for_workers(2)
        r = in_process("sweep", *HY52, *GRID, "--scheduler", c.address, "--output", on_dask, "--json",
                       "--plot", "settling_time_s", "--png", tmp_path / "settling.png")
        # a run whose worker process dies, however often the scheduler retries it, is a row
        s = st.make_study("two_link", "composite", "45,90", 0.1, {}, grid=["ctl.fb_kp.j1=2,3,4,5"])
        pool = st.DaskPool(c.address, fn=die_at_fb_kp_3)
        try:
            st.run_study(s, tmp_path / "killed.csv", pool)
        finally:
            pool.close()
        c.wait_for_workers(2)     # their nannies restart them
        # a worker that cannot run the scenario (here: no firmware node library) is refused
        # with one line before anything runs
        c.start_worker("broken", env={"FLEXARM_NODE_LIB": str(tmp_path / "missing.so")})
        c.wait_for_workers(3)
        refused = in_process("sweep", *HY52, *GRID, "--scheduler", c.address, "--output", tmp_path / "no.csv")
    finally:
        c.stop()
    assert alone.returncode == 2 and alone.stderr.count("\n") == 1, alone.stderr
    assert "no worker connected within 2 s" in alone.stderr and not (tmp_path / "alone.csv").exists()
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "worker" in refused.stderr and "cannot run the scenario" in refused.stderr, refused.stderr
    assert "missing.so not found" in refused.stderr and not (tmp_path / "no.csv").exists()
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["where"]["kind"] == "dask" and rep["where"]["workers"] == 2
    assert rep["finished"] == 9 and rep["failed"] == 0

    killed = table(tmp_path / "killed.csv")[1:]
    assert [r[0] for r in killed] == ["2", "3", "4", "5"]
    assert killed[1][-1].startswith("KilledWorker: every worker that ran it died")
    assert [r[-1] for i, r in enumerate(killed) if i != 1] == ["", "", ""]

    assert on_dask.read_bytes() == local.read_bytes()
    rows = table(on_dask)
    assert rows[0][:3] == ["plant.accel_mass", "ctl.fb_kp.j1", "settling_time_s"] and rows[0][-1] == "error"
    assert len(rows) == 10 and all(r[-1] == "" for r in rows[1:])
    assert len({tuple(r[2:-1]) for r in rows[1:]}) == 9          # every point a different run
    assert all(r[2] != "" for r in rows[1:])                     # every run settles within 3 s
    assert (tmp_path / "settling.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
