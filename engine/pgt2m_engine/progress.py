"""A minimal progress bar on stderr (no dependency), quiet when stderr is not a terminal."""

from __future__ import annotations

import sys
import time
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


def progress(items: Iterable[T], total: int, label: str, every: float = 0.2) -> Iterator[T]:
    """Yield ``items`` while drawing ``label [#####.....] n/total rate/s``.

    On a non-terminal stderr (CI logs) it prints one line at the end instead of redrawing.
    """
    tty = sys.stderr.isatty()
    start = last = time.monotonic()
    n = 0
    for n, item in enumerate(items, 1):
        yield item
        now = time.monotonic()
        if tty and (now - last >= every or n == total):
            last = now
            filled = int(30 * n / max(total, 1))
            rate = n / max(now - start, 1e-9)
            sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (30 - filled)}] {n}/{total} {rate:.1f}/s")
            sys.stderr.flush()
    elapsed = time.monotonic() - start
    sys.stderr.write(("\n" if tty else "") + f"{label}: {n}/{total} in {elapsed:.1f} s\n")
