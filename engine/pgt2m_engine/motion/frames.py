"""Per-frame helpers shared by the motion core, cleanup and evaluation."""

from __future__ import annotations

import numpy as np


def runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and stops (exclusive) of the runs of True in ``flags (F,)``."""
    d = np.diff(np.concatenate([[0], np.asarray(flags).astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)
