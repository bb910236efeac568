"""The host-side client of a flexarm firmware node on CAN, and the connection options.

`Client` (flexarm.client.node) talks to one node over any python-can bus: heartbeat and
status, parameters by name (get/set/save/load/defaults with the node's status codes),
motion requests, trace upload. `flexarm.client.connect` holds the command-line connection
options shared by console, param, move, capture and identify, and opens the node (a real
bus, or the in-process SIL rig with --sil).
May import: flexarm_protocol, python-can; `connect` imports flexarm.sil and sim_plant only
for --sil. Never the console, CLI or experiments.
"""
from flexarm.client.node import Client, NodeInfo
from flexarm.errors import AdapterError, FlexarmError, MoveTooLate, NodeAbsent, NodeError, NodeTimeout

__all__ = ["AdapterError", "Client", "FlexarmError", "MoveTooLate", "NodeAbsent", "NodeError", "NodeInfo", "NodeTimeout"]
