"""The ``pgt2m`` command line: one module per group of subcommands, each with ``register``."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import signal
import sys
import tempfile
import threading
import traceback
import warnings
from collections.abc import Callable, Iterator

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
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where a shell ignores it
                signal.signal(signal.SIGINT, _interrupted)
        if "--debug" in (sys.argv[1:] if argv is None else argv):  # everything shown, as it comes
            return _run(argv, str)
        with _library_output() as chatter:
            return _run(argv, chatter)
    except KeyboardInterrupt:
        print("pgt2m: interrupted", file=sys.stderr)
        return 130


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so ``finally`` blocks run."""


def _terminated(signum, frame) -> None:
    raise _Terminated()


def _interrupted(signum, frame) -> None:
    # a second Ctrl-C while the first unwinds (or while Python waits for threads at exit) would
    # print a KeyboardInterrupt traceback after "interrupted": from the first one on, ignore them
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt()


@contextlib.contextmanager
def _library_output() -> Iterator[Callable[[], str]]:
    """While a command runs, what libraries print (numpy warnings; onnxruntime, OpenCV and other
    C code writing to file descriptor 2) is held back, and the command's own stderr lines still
    go out. Yields a function giving the first held-back line, to fold into an error line."""
    first: list[str] = []  # only the first is kept: a long run may warn at every step
    with warnings.catch_warnings(), _fd2_held() as held:
        warnings.simplefilter("default")
        warnings.showwarning = lambda message, *args, **kwargs: first or first.append(str(message))
        yield lambda: _first_line(first + held())


@contextlib.contextmanager
def _fd2_held() -> Iterator[Callable[[], list[str]]]:
    """File descriptor 2 into a temporary file, ``sys.stderr`` onto a copy of the real one;
    nothing to do where ``sys.stderr`` is not descriptor 2 (a test capturing it)."""
    try:
        real = sys.stderr.fileno() == 2
    except (AttributeError, OSError, ValueError):
        real = False
    if not real:
        yield list
        return
    sys.stderr.flush()
    saved_fd, stream = os.dup(2), sys.stderr
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        sys.stderr = open(saved_fd, "w", buffering=1, encoding=stream.encoding, errors=stream.errors, closefd=False)
        try:
            yield lambda: held.seek(0) or held.read(_HELD_BYTES).decode("utf-8", "replace").splitlines()
        finally:
            sys.stderr.flush()
            sys.stderr = stream
            os.dup2(saved_fd, 2)
            os.close(saved_fd)


_HELD_BYTES = 1 << 16
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _first_line(lines: list[str]) -> str:
    """`` (also: LINE)`` for the first non-empty line, colour codes removed; else nothing."""
    line = next((_ANSI.sub("", ln).strip() for ln in lines if _ANSI.sub("", ln).strip()), "")
    return f" (also: {_one_line(line)[:200]})" if line else ""


def _one_line(text: str) -> str:
    """A message on one line: a newline inside it (say, in a file name) is written ``\\n``."""
    return text.replace("\r", "\\r").replace("\n", "\\n")


def _run(argv: list[str] | None, chatter: Callable[[], str]) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # bare `pgt2m`: what it can do
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except Pgt2mError as exc:
        print(f"pgt2m: error: {_one_line(str(exc))}{chatter()}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output that cannot be written, a folder given as a file, ...
        print(f"pgt2m: error: {_one_line(str(exc.filename or ''))}: {exc.strerror or exc}{chatter()}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 -- anything else is a bug: one line, the traceback on request
        if args.debug:
            traceback.print_exc()
        where = traceback.extract_tb(exc.__traceback__)[-1]
        print(f"pgt2m: internal error: {exc.__class__.__name__}: {_one_line(str(exc).splitlines()[0]) if str(exc) else ''} "
              f"(at {where.filename.rsplit('/', 1)[-1]}:{where.lineno}; a bug: rerun with --debug and report the output)"
              f"{chatter()}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
