"""flexarm host side: C core binding, client library, tuning console, SIL/HIL runners."""

__version__ = "0.1.0"
