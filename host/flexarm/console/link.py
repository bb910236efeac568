"""flexarm.console.link: the console's watch on its node's heartbeat: loss, return, restart.

`Link(session)` watches the heartbeats its client receives (flexarm.client keeps the newest
and when it came) from a thread of its own, started by start():

  - lost: no heartbeat for LOSS_PERIODS heartbeat intervals (the longer of node.hb_period_ms
    and the longest gap seen between two heartbeats) and at least MIN_LOSS_S, and no answer
    to one request (diag.ticks, within the client's answer timeout, at least PROBE_S)
    either: a lockstep node slower than real time (a loaded host, the HIL VM) answers it
    and is not taken for a lost one. The request is
    only made while no command uses the client (a running command sees the loss itself,
    as a timeout). One line:
        node 1 lost: no heartbeat for 1.2 s (last tick 51234); commands are refused until it is back
    Commands that need the node are refused meanwhile (Link.refusal(): one ConsoleError line).
  - back: heartbeats again. The node is identified again (schema CRC, as at connect) and
    one line says how long it was away and whether it restarted (its tick counter, the
    heartbeat's Tick, began again below the last one seen):
        node 1 back after 3.4 s (restarted: tick counter began again at 200, state operational, faults none)
        node 1 back after 0.9 s (not restarted: tick 52300 follows 51234, state operational, faults none)
    A node whose schema no longer matches is reported and stays refused.

Lines go through session.out (the console's print; the interactive prompt shows them above
its input line). The client, its bus and the session stay as they are: nothing crashes and
nothing is opened again, the node's answers come back on the same bus.
"""
import threading
import time

from flexarm.errors import FlexarmError, NodeAbsent, NodeError, NodeTimeout

LOSS_PERIODS = 3          # heartbeat intervals without one before the node counts as lost
MIN_LOSS_S = 0.5          # never fewer seconds than this (scheduling of the host itself)
PROBE_S = 1.0             # least answer timeout of the request that confirms a loss (else the client's)
POLL_S = 0.05
HB_TICK_MASK = (1 << 24) - 1   # HEARTBEAT.Tick: 24 bits of the node's tick counter


class Link:
    def __init__(self, session, loss_periods=LOSS_PERIODS, min_loss_s=MIN_LOSS_S):
        self.session = session
        self.loss_periods = loss_periods
        self.min_loss_s = min_loss_s
        self.state = "up"          # "up", "lost", "mismatch"
        self.silent_since = None   # monotonic time of the last heartbeat before the loss
        self.last_tick = None      # newest heartbeat tick seen while up
        self.events = []           # ("lost" | "back" | "mismatch", dict) in order
        self._gap = 0.0            # longest gap seen between two heartbeats, s
        self._seen = None          # heartbeat_time of the newest heartbeat looked at
        self._alive_at = None      # monotonic time of the last answer to a loss probe
        self._period_s = None
        self._stop = threading.Event()
        self._thread = None

    @property
    def client(self):
        return self.session.client

    # ---- life ----
    def start(self):
        c = self.client
        try:
            self._period_s = float(c.get("node.hb_period_ms")) / 1000.0
        except FlexarmError:
            self._period_s = 0.1
        self._seen = c.heartbeat_time
        if c.heartbeat is not None:
            self.last_tick = c.heartbeat["Tick"]
        self._thread = threading.Thread(target=self._run, name="console-link", daemon=True)
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def loss_s(self):
        """Seconds without a heartbeat after which the node counts as lost."""
        return max(self.min_loss_s, self.loss_periods * max(self._period_s or 0.0, self._gap))

    # ---- what commands see ----
    def refusal(self):
        """The one-line reason a command cannot go to the node now, or None."""
        if self.state == "lost":
            return (f"node {self.client.node_id} lost (no heartbeat for "
                    f"{time.monotonic() - self.silent_since:.1f} s): not sent; "
                    "the console reconnects when its heartbeat returns")
        if self.state == "mismatch":
            return f"node {self.client.node_id} came back with another parameter schema: reconnect the console"
        return None

    # ---- the watch ----
    def _run(self):
        while not self._stop.wait(POLL_S):
            try:
                self._check()
            except Exception as exc:  # noqa: BLE001 - the watch must never end the console
                self.session.out(f"console: heartbeat watch error: {exc!r}")

    def _check(self):
        c = self.client
        t, hb = c.heartbeat_time, c.heartbeat
        now = time.monotonic()
        fresh = t is not None and t != self._seen
        if fresh:
            if self._seen is not None and self.state == "up":
                self._gap = max(self._gap, t - self._seen)
            self._seen = t
        if self.state == "up":
            if fresh:
                self.last_tick = hb["Tick"]
                return
            alive = max(t or 0.0, self._alive_at or 0.0)
            if t is not None and now - alive > self.loss_s() and not self._answers():
                now = time.monotonic()
                self.state = "lost"
                self.silent_since = t
                info = {"node_id": c.node_id, "silent_s": round(now - t, 3), "last_tick": self.last_tick}
                self.events.append(("lost", info))
                self.session.out(f"node {c.node_id} lost: no heartbeat for {now - t:.1f} s (last tick "
                                 f"{self.last_tick}); commands are refused until it is back")
        elif self.state == "lost" and fresh:
            self._back(hb, now)

    def _answers(self):
        """True when the node answers a request (or a command uses the client now: its
        own requests see a loss); a slow node's gap then counts as a heartbeat interval."""
        if not self.session.lock.acquire(blocking=False):
            return True
        try:
            self.client.node_ticks(timeout=max(PROBE_S, self.client.timeout))
        except (NodeAbsent, NodeTimeout):
            return False
        finally:
            self.session.lock.release()
        now = time.monotonic()
        if self.client.heartbeat_time is not None:
            self._gap = max(self._gap, now - self.client.heartbeat_time)
        self._alive_at = now
        return True

    def _back(self, hb, now):
        c = self.client
        away = now - self.silent_since
        tick = hb["Tick"]
        restarted = self.last_tick is not None and tick < self.last_tick
        with self.session.lock:
            try:
                info = c.discover()
            except NodeError as exc:
                self.state = "mismatch"
                self.events.append(("mismatch", {"node_id": c.node_id, "error": str(exc)}))
                self.session.out(f"node {c.node_id} back after {away:.1f} s, but refused: {exc}")
                return
            except (NodeAbsent, NodeTimeout):
                return      # not answering yet: looked at again with the next heartbeat
        if restarted:
            how = f"restarted: tick counter began again at {tick}"
        else:
            how = f"not restarted: tick {tick} follows {self.last_tick}"
        event = {"node_id": c.node_id, "away_s": round(away, 3), "restarted": restarted, "tick": tick,
                 "last_tick": self.last_tick, "state": info.state, "faults": info.faults}
        self.state = "up"
        self.last_tick = tick
        self._seen = c.heartbeat_time
        self.events.append(("back", event))
        self.session.out(f"node {c.node_id} back after {away:.1f} s ({how}, state {info.state}, "
                         f"faults {', '.join(info.faults) or 'none'})")
