"""Exceptions shared by the flexarm command line and library."""


class UsageError(Exception):
    """Bad input from the user: the CLI prints it as one line and exits 2."""
