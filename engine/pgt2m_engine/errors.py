"""The one exception family shown to users: its message is a single line naming the problem."""


class Pgt2mError(Exception):
    """Bad input or a missing resource; the CLI prints the message and exits non-zero."""


def needs_extra(exc: ImportError, what: str, extra: str = "text") -> Pgt2mError:
    """The one-line error for an optional dependency that is not installed (``exc`` from its import)."""
    return Pgt2mError(f"{what} needs {exc.name}, which is not installed: pip install 'pgt2m[{extra}]'")
