"""Errors of the HIL environment (flexarm.hil.env): setting it up failed, or a timeout hit."""

from flexarm.errors import FlexarmError

# Exit statuses used by the HIL runner when the command itself did not decide one.
EXIT_SETUP_FAILED = 125   # neither the native nor the VM path could bring up vcan0
EXIT_TIMEOUT = 124        # boot or command timeout (as timeout(1))


class HilSetupError(FlexarmError, RuntimeError):
    """The vcan environment could not be brought up; the message says why."""


class HilTimeout(FlexarmError, RuntimeError):
    """The VM did not boot in time (boot=True) or the command overran its timeout."""

    def __init__(self, message, boot=False):
        super().__init__(message)
        self.boot = boot
