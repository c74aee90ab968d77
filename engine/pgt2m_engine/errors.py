"""The one exception family shown to users: its message is a single line naming the problem."""


class Pgt2mError(Exception):
    """Bad input or a missing resource; the CLI prints the message and exits non-zero."""
