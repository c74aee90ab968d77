"""The physical measures of docs/results.md (evaluation/physics.py) on motions whose answers are known."""

from __future__ import annotations

import numpy as np

from pgt2m_engine.evaluation.physics import frame0_feet, longest_float, physics_report, toe_skating
from pgt2m_engine.motion.kinematics import rest_positions
from pgt2m_engine.motion.skeleton import PARENTS, REST_OFFSETS

FPS = 20.0


def _standing(frames: int) -> np.ndarray:
    """``(F, 22, 3)`` the rest pose standing still, soles on the floor."""
    pos = rest_positions(REST_OFFSETS, PARENTS)
    pos = pos - np.array([0.0, 0.0, pos[:, 2].min() - 0.035])  # toe joints 3.5 cm up, as in the skeleton
    return np.repeat(pos[None], frames, axis=0)


def test_a_sliding_planted_toe_skates_and_a_still_one_does_not():
    still = _standing(40)
    assert toe_skating(still, FPS) == (0, 2 * 39)
    sliding = still.copy()
    sliding[..., 0] += np.linspace(0.0, 1.0, 40)[:, None]  # 0.5 m/s over the floor
    assert toe_skating(sliding, FPS) == (2 * 39, 2 * 39)


def test_pops_floating_and_frame0_feet():
    p = _standing(60)
    p[30:, 15] += np.array([0.0, 0.0, 0.5])  # the head jumps 0.5 m in one frame: 10 m/s
    p[40:55] += np.array([0.0, 0.0, 0.4])  # 0.75 s with the whole body 0.4 m up
    p[:1] += np.array([0.0, 0.0, 0.05])
    report = physics_report([(p, FPS), (_standing(30), FPS)])
    assert report.pop_max >= 10.0 - 1e-9 and report.clips == 2
    assert longest_float(p, FPS) == 15 / FPS and report.floating_over_0_6s == 1
    assert frame0_feet(p) > 0.03 and report.frame0_over_3cm == 1
