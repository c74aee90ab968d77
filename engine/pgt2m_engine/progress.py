"""The progress and cancel hook of a generation: ``on_step(done, total) -> bool``, called before
the first denoising step (``done`` 0) and after each one; returning False stops the generation
with :class:`GenerationCancelled`. The add-on's progress bar and Cancel button use it."""

from __future__ import annotations

from collections.abc import Callable

OnStep = Callable[[int, int], bool]


class GenerationCancelled(Exception):
    """An ``on_step`` hook returned False: the generation stopped and has no result."""


def report_step(on_step: OnStep | None, done: int, total: int) -> None:
    """Tell ``on_step`` how far sampling is; raises :class:`GenerationCancelled` when it says stop."""
    if on_step is not None and not on_step(done, total):
        raise GenerationCancelled(f"cancelled after {done} of {total} denoising steps")
