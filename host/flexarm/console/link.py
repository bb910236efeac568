"""flexarm.console.link: the interactive console's watch on its node. When the heartbeats stop
(the node was killed, lost power, or its bus went away) it says so once; when they come back
it reconnects by itself (discover again: schema, state, faults, between two commands) and
says so, naming a restart (the heartbeat's tick went back) and the faults the node came up
with. It only reads the heartbeats the client already receives; its one request, the
discover on return, waits for the command that runs (Session.lock)."""
import threading
import time

from flexarm.client.node import NodeAbsent, NodeError

# a heartbeat is due every node.hb_period_ms (100 ms default); a lockstep node under
# emulation is slower, so the node counts as lost after this long without one
LOST_AFTER_S = 5.0


class LinkMonitor:
    def __init__(self, session, lost_after_s=LOST_AFTER_S, poll_s=0.2, clock=time.monotonic):
        self.session, self.lost_after_s, self.poll_s, self.clock = session, lost_after_s, poll_s, clock
        self.lost_since = None           # clock time of the last heartbeat, while lost
        self.last_tick = None            # newest heartbeat tick seen while connected
        self.events = []                 # (kind, message): 'lost', 'back', 'restarted'
        self._stop = threading.Event()
        self._thread = None

    # ---- one observation (the thread calls it every poll_s; tests call it directly) ----
    def check(self):
        c = self.session.client
        if c is None or c.heartbeat_time is None:
            return
        now = self.clock()
        age = now - c.heartbeat_time
        if self.lost_since is None:
            if age > self.lost_after_s:
                self.lost_since = c.heartbeat_time
                self._say("lost", f"node {c.node_id} lost: no heartbeat for {age:.1f} s "
                                  "(waiting for it; commands fail until it is back)")
                return
            tick = c.heartbeat["Tick"]
            if self.last_tick is not None and tick < self.last_tick:
                self._reconnect(f"node {c.node_id} restarted (heartbeat tick {tick} after "
                                f"{self.last_tick})", "restarted")
            self.last_tick = c.heartbeat["Tick"]
            return
        if age <= self.lost_after_s and c.heartbeat_time > self.lost_since:
            gap = c.heartbeat_time - self.lost_since
            tick = c.heartbeat["Tick"]
            restarted = self.last_tick is not None and tick < self.last_tick
            self.lost_since = None
            self._reconnect(f"node {c.node_id} back after {gap:.1f} s without heartbeat"
                            f"{' (it restarted: tick ' + str(tick) + ')' if restarted else ''}",
                            "restarted" if restarted else "back")
            self.last_tick = tick

    def _reconnect(self, what, kind):
        c = self.session.client
        with self.session.lock:          # between two commands
            try:
                info = c.discover()
            except (NodeAbsent, NodeError) as exc:
                self._say(kind, f"{what}; reconnect failed: {exc}")
                return
        faults = ", ".join(info.faults) or "none"
        hint = "; `clear` to move again" if info.state == "fault" else ""
        self._say(kind, f"{what}; reconnected: state {info.state}, faults {faults}{hint}")

    def _say(self, kind, msg):
        self.events.append((kind, msg))
        self.session.out(msg)

    # ---- the thread ----
    def start(self):
        self._thread = threading.Thread(target=self._run, name="flexarm-console-link", daemon=True)
        self._thread.start()
        return self

    def _run(self):
        while not self._stop.wait(self.poll_s):
            try:
                self.check()
            except Exception as exc:  # noqa: BLE001 - the watch must not end the console
                self.session.out(f"link watch: {exc}")

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
