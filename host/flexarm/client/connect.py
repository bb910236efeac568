"""flexarm.client.connect: the connection options shared by console, param, move, capture and
identify, and opening the node through flexarm.client (python-can only).

A live bus, configured as python-can configures one:

    --interface NAME   python-can interface (socketcan, pcan, kvaser, slcan, gs_usb, virtual, ...)
    --channel CH       its channel (can0, vcan0, PCAN_USBBUS1, /dev/ttyACM0@115200, ...)
    --bitrate BIT/S    for adapters python-can sets the bit rate of (socketcan: `ip link`)
    --bus-kwargs K=V   further keyword arguments of the interface's bus class
    --can-config FILE  python-can configuration file read instead of python-can's defaults

Options not given come from python-can's own configuration (`can.util.load_config`): the
environment (CAN_INTERFACE, CAN_CHANNEL, CAN_BITRATE, CAN_CONFIG), then the [default]
section of its configuration files (on Linux ~/can.conf, /etc/can.conf, ~/.can, ~/.canrc;
on Windows can.ini in the working directory, then %APPDATA%/can.ini). An interface
configured nowhere is socketcan.

--sil MODEL [--plant KEY=VALUE ...]: the C firmware node and the emulator in this process
on a python-can virtual bus (flexarm.sil.rig), for trying the tools without a CAN adapter.
"""
import logging

import can
import can.util

from flexarm.client.node import Client
from flexarm.errors import AdapterError, NodeAbsent
from flexarm_protocol.cli import UsageError


# python-can logs an interface it cannot open (e.g. "Could not access SocketCAN device")
# before raising; the raised error is reported as the command's one line, so the log
# record is dropped here (no handler output on stderr)
logging.getLogger("can").addHandler(logging.NullHandler())
logging.getLogger("can").propagate = False

DEFAULT_INTERFACE = "socketcan"
_BUS_OPTIONS = ("interface", "channel", "bitrate")


def add_connection_arguments(p, default_channel=None):
    """The connection options; default_channel is used when neither the options nor
    python-can's configuration name a channel (flexarm param: vcan0)."""
    g = p.add_argument_group(
        "connection", "a CAN bus as python-can opens one (options not given come from CAN_INTERFACE, "
                      "CAN_CHANNEL, CAN_BITRATE or python-can's configuration file, e.g. ~/.canrc), "
                      "or --sil")
    g.add_argument("--interface", help="python-can interface (socketcan, pcan, kvaser, slcan, virtual, ...; "
                                       f"default: python-can's configuration, else {DEFAULT_INTERFACE})")
    g.add_argument("--channel", help="channel of the node's bus (can0, vcan0, PCAN_USBBUS1, ...)"
                                     + (f"; default {default_channel}" if default_channel else ""))
    g.add_argument("--bitrate", type=int, metavar="BIT/S",
                   help="bit rate, for adapters python-can configures (socketcan takes it from `ip link`)")
    g.add_argument("--bus-kwargs", nargs="+", default=[], metavar="KEY=VALUE",
                   help="further arguments of the python-can bus (e.g. tty_baudrate=115200)")
    g.add_argument("--can-config", metavar="FILE",
                   help="python-can configuration file ([default] section) instead of ~/.canrc etc.")
    g.add_argument("--node-id", type=int, default=1, help="node id (default 1)")
    g.add_argument("--timeout", type=float, default=1.0, help="answer timeout (s, default 1)")
    g.add_argument("--sil", metavar="MODEL", help="run firmware + plant in-process (one_link|two_link)")
    g.add_argument("--plant", action="append", default=[], metavar="KEY=VALUE",
                   help="with --sil: plant configuration (e.g. elbow_deg=90)")
    p.set_defaults(default_channel=default_channel)


def _given(args):
    """The bus options given on the command line (name -> value)."""
    given = {k: getattr(args, k, None) for k in _BUS_OPTIONS}
    given = {k: v for k, v in given.items() if v is not None}
    for item in getattr(args, "bus_kwargs", None) or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--bus-kwargs {item!r}: expected KEY=VALUE")
        given[key.strip()] = can.util.cast_from_string(value.strip())
    return given


def bus_config(args):
    """python-can's bus configuration for the connection options: the options given, then
    python-can's environment variables and configuration file (can.util.load_config);
    interface socketcan and the command's default channel where none names them.
    UsageError (one line) for an unknown interface, a missing channel or a bad file."""
    given = _given(args)
    path = getattr(args, "can_config", None)
    if path is not None:
        try:
            open(path).close()
        except OSError as exc:
            raise UsageError(f"--can-config {path}: {exc.strerror}") from None
    if "interface" in given and given["interface"] not in can.VALID_INTERFACES:
        raise UsageError(f"unknown python-can interface {given['interface']!r} "
                         f"(known: {', '.join(sorted(can.VALID_INTERFACES))})")
    try:
        cfg = can.util.load_config(path=path, config=given)
    except NotImplementedError:
        # only python-can's own configuration (no interface given here) names none: a
        # configuration without an interface; an unknown one is reported as such
        file_cfg = {**can.util.load_file_config(path), **can.util.load_environment_config()}
        named = file_cfg.get("interface") or file_cfg.get("bustype")
        if named:
            raise UsageError(f"unknown python-can interface {named!r} in python-can's configuration "
                             "(CAN_INTERFACE or the configuration file)") from None
        cfg = can.util.load_config(path=path, config={**given, "interface": DEFAULT_INTERFACE})
    except (ValueError, TypeError) as exc:
        raise UsageError(f"python-can configuration: {exc}") from None
    if cfg.get("channel") is None:
        default = getattr(args, "default_channel", None)
        if default is None:
            raise UsageError("no CAN channel: give --channel (or CAN_CHANNEL, or channel = in "
                             "python-can's configuration file, e.g. ~/.canrc) or --sil MODEL")
        cfg["channel"] = default
    return {k: v for k, v in cfg.items() if v is not None}


def adapter_name(cfg):
    """'socketcan can0' / 'pcan PCAN_USBBUS1 at 500000 bit/s': the adapter, as the user named it."""
    name = f"{cfg['interface']} {cfg['channel']}"
    if cfg.get("bitrate"):
        name += f" at {cfg['bitrate']} bit/s"
    return name


def open_bus(cfg, **extra):
    """can.Bus for the configuration of bus_config (plus extra, e.g. can_filters);
    AdapterError with one line naming the adapter when python-can cannot open it."""
    try:
        return can.Bus(**{**cfg, **extra})
    except Exception as exc:  # noqa: BLE001 - any interface's failure to open is the same one line
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise AdapterError(f"cannot open CAN adapter {adapter_name(cfg)}: {reason}") from None


class Connection:
    def __init__(self, client, bus_factory, rig=None, channel=None, adapter=None):
        self.client, self.bus_factory, self.rig, self.channel = client, bus_factory, rig, channel
        self.adapter = adapter or channel       # 'socketcan can0', 'sil two_link'

    def close(self):
        self.client.close()
        if self.rig:
            self.rig.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def connect(args, discover=True):
    """Open the node named by the connection options. UsageError (bad options), AdapterError
    (the adapter cannot be opened) and NodeAbsent (nothing answered), each with one line."""
    if args.timeout <= 0:
        raise UsageError("--timeout must be > 0")
    rig = None
    if args.sil:
        bus_given = [f"--{k.replace('_', '-')}" for k in (*_BUS_OPTIONS, "can_config")
                     if getattr(args, k, None) is not None] + (["--bus-kwargs"] if args.bus_kwargs else [])
        if bus_given:
            raise UsageError(f"--sil runs its own bus: give --sil MODEL or {', '.join(bus_given)}, not both")
        import sim_plant                 # the emulator only for --sil (start-up time)
        from flexarm.sil.rig import SilRig
        if args.sil not in sim_plant.MODELS:
            raise UsageError(f"unknown plant model {args.sil!r} (known: {', '.join(sim_plant.MODELS)})")
        rig = SilRig(args.sil, sim_plant.parse_config(args.plant), timeout=max(args.timeout, 2.0)).start()
        client = rig.client()
        factory = rig.bus
        channel = rig.channel
        adapter = f"sil {args.sil}"
    else:
        cfg = bus_config(args)
        client = Client(node_id=args.node_id, timeout=args.timeout,
                        bus_opener=lambda **extra: open_bus(cfg, **extra))
        channel = cfg["channel"]
        adapter = adapter_name(cfg)

        def factory():
            return open_bus(cfg)
    conn = Connection(client, factory, rig, channel, adapter)
    if discover:
        try:
            conn.info = client.discover()
        except Exception:
            conn.close()
            raise
    return conn


__all__ = ["add_connection_arguments", "adapter_name", "bus_config", "connect", "open_bus",
           "AdapterError", "Connection", "NodeAbsent"]
