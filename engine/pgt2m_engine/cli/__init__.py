"""The ``pgt2m`` command line: one module per group of subcommands, each with ``register``."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
import traceback

from .. import __version__
from ..errors import Pgt2mError

# Modules under pgt2m_engine.cli that add subcommands; each defines register(subparsers).
COMMAND_MODULES = (
    "demo_commands", "generate_commands", "split_commands", "embed_commands", "memory_commands", "clip_commands",
    "preview_commands", "data_commands", "train_commands", "eval_commands", "bench_commands",
)


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (the README's contract), not the usage block."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


EXIT_STATUSES = ("exit status: 0 done; 2 bad input or usage (one line on stderr naming the file or option); "
                 "130 interrupted (Ctrl-C); 1 internal error (a bug: please report it)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pgt2m", description="Pose-guided text-to-motion for animators.", epilog=EXIT_STATUSES)
    parser.add_argument("--version", action="version", version=f"pgt2m {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; Ctrl-C at any moment (start-up included) exits 130 with one line, and
    SIGTERM unwinds like it, so every half-written temporary file is removed."""
    try:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, _terminated)
        return _run(argv)
    except KeyboardInterrupt:
        print("pgt2m: interrupted", file=sys.stderr)
        return 130


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so ``finally`` blocks run."""


def _terminated(signum, frame) -> None:
    raise _Terminated()


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # bare `pgt2m`: what it can do
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except Pgt2mError as exc:
        print(f"pgt2m: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output that cannot be written, a folder given as a file, ...
        print(f"pgt2m: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 -- anything else is a bug: one line, the traceback on request
        if args.debug:
            traceback.print_exc()
        where = traceback.extract_tb(exc.__traceback__)[-1]
        print(f"pgt2m: internal error: {exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              f"(at {where.filename.rsplit('/', 1)[-1]}:{where.lineno}; a bug: rerun with --debug and report the output)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
