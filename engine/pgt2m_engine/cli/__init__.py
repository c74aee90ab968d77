"""The ``pgt2m`` command line: one module per group of subcommands, each with ``register``."""

from __future__ import annotations

import argparse
import importlib
import sys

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


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pgt2m", description="Pose-guided text-to-motion for animators.")
    parser.add_argument("--version", action="version", version=f"pgt2m {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except Pgt2mError as exc:
        print(f"pgt2m: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output that cannot be written, a folder given as a file, ...
        print(f"pgt2m: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pgt2m: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
