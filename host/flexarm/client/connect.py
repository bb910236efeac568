"""flexarm.client.connect: the connection options shared by console, param, move, capture and
identify, and opening the node through flexarm.client (python-can only).

--channel IFACE [--interface socketcan|virtual|...]: a live bus (vcan0, can0).
--sil MODEL [--plant KEY=VALUE ...]: the C firmware node and the emulator in this process
on a python-can virtual bus (flexarm.sil.rig), for trying the tools without a CAN adapter.
"""
import logging

import can

from flexarm.client.node import Client, NodeAbsent
from flexarm_protocol.cli import UsageError


# python-can logs an interface it cannot open (e.g. "Could not access SocketCAN device")
# before raising; the raised error is reported as the command's one line, so the log
# record is dropped here (no handler output on stderr)
logging.getLogger("can").addHandler(logging.NullHandler())
logging.getLogger("can").propagate = False


def add_connection_arguments(p):
    p.add_argument("--channel", help="CAN interface of the node (vcan0, can0)")
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--node-id", type=int, default=1, help="node id (default 1)")
    p.add_argument("--timeout", type=float, default=1.0, help="answer timeout (s, default 1)")
    p.add_argument("--sil", metavar="MODEL", help="run firmware + plant in-process (one_link|two_link)")
    p.add_argument("--plant", action="append", default=[], metavar="KEY=VALUE",
                   help="with --sil: plant configuration (e.g. elbow_deg=90)")


class Connection:
    def __init__(self, client, bus_factory, rig=None, channel=None):
        self.client, self.bus_factory, self.rig, self.channel = client, bus_factory, rig, channel

    def close(self):
        self.client.close()
        if self.rig:
            self.rig.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def connect(args, discover=True):
    """Open the node named by the connection options; NodeAbsent/UsageError with one line."""
    if args.timeout <= 0:
        raise UsageError("--timeout must be > 0")
    if bool(args.channel) == bool(args.sil):
        raise UsageError("give exactly one of --channel IFACE or --sil MODEL")
    rig = None
    if args.sil:
        import sim_plant                 # the emulator only for --sil (start-up time)
        from flexarm.sil.rig import SilRig
        if args.sil not in sim_plant.MODELS:
            raise UsageError(f"unknown plant model {args.sil!r} (known: {', '.join(sim_plant.MODELS)})")
        rig = SilRig(args.sil, sim_plant.parse_config(args.plant), timeout=max(args.timeout, 2.0)).start()
        client = rig.client()
        factory = rig.bus
        channel = rig.channel
    else:
        client = Client(channel=args.channel, interface=args.interface, node_id=args.node_id,
                        timeout=args.timeout)
        channel = args.channel

        def factory():
            return can.Bus(interface=args.interface, channel=args.channel)
    conn = Connection(client, factory, rig, channel)
    if discover:
        try:
            conn.info = client.discover()
        except Exception:
            conn.close()
            raise
    return conn


__all__ = ["add_connection_arguments", "connect", "Connection", "NodeAbsent"]
