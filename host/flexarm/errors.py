"""flexarm's exceptions: one hierarchy under FlexarmError.

    FlexarmError
      NodeAbsent       the node is not there: the CAN channel cannot be opened, no node
                       answers discovery
        AdapterError   the CAN adapter itself cannot be opened (the message names it)
      NodeTimeout      a wait on the node ran out of time (no answer, no heartbeat, a trace not
                       done, joints still moving, the arm not at rest); also a TimeoutError
      NodeError        the node answered with a non-zero status code (.status, .status_name)
        MoveTooLate    a synchronised start came after its start tick (.earliest)

Bad input from the user is flexarm_protocol.cli.UsageError (one line, exit 2), raised where
the input is read; anything else reaching a command line is an internal error (traceback,
exit 1). `flexarm.client` re-exports these.
"""
from flexarm_protocol import codec as protocol


class FlexarmError(Exception):
    """Base of flexarm's own exceptions."""


class NodeAbsent(FlexarmError):
    """No node: the channel cannot be opened or nothing answered."""


class AdapterError(NodeAbsent):
    """The CAN adapter could not be opened (the message names it and python-can's reason)."""


class NodeTimeout(FlexarmError, TimeoutError):
    """A wait on the node ran out of time (what and how long: the message)."""


class NodeError(FlexarmError):
    """The node refused a request: .status (int), .status_name, .request."""

    def __init__(self, request, status, value=None):
        self.request = request
        self.status = status
        self.value = value          # the answer's Value field (request-specific), if any
        self.status_name = protocol.STATUS_NAMES.get(status, f"status {status}")
        super().__init__(f"{request}: {self.status_name} (status {status})")


class MoveTooLate(NodeError):
    """A synchronised start (Client.move_at) or a staged move came after its start tick:
    .earliest = the earliest start tick the node still accepted when it answered."""

    def __init__(self, request, earliest):
        super().__init__(request, protocol.STATUS_LATE, earliest)
        self.earliest = earliest
