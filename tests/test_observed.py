"""Captions that say what the motion shows (corpus/observed.py): the side that kicks or punches,
the hand that waves, and how many kicks or steps."""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.motion.clip import MotionClip
from pgt2m_engine.motion.clip_ops import mirror, on_ground
from pgt2m_engine.corpus.captions import mirror_text
from pgt2m_engine.corpus.observed import Observed, kicks, observed_phrases, punches, raised_hand
from pgt2m_engine.motion.rotations import quat_from_axis_angle
from pgt2m_engine.motion.skeleton import JOINT_INDEX

FPS = 20.0


def _kicking(side: str, times: int) -> MotionClip:
    """Standing, ``side``'s leg swung forward and up (1.3 rad at the hip) ``times`` times, 1 s apart."""
    F = int(FPS * (1 + times))
    t = np.arange(F) / FPS
    swing = np.zeros(F)
    for k in range(times):
        swing += 1.3 * np.exp(-(((t - 1.0 - k) / 0.15) ** 2))
    rot = np.zeros((F, 22, 4))
    rot[..., 0] = 1.0
    rot[:, JOINT_INDEX[f"{side}_hip"]] = quat_from_axis_angle(np.array([-1.0, 0.0, 0.0]) * swing[:, None])
    root = np.zeros((F, 3))
    root[:, 2] = 1.0
    return on_ground(MotionClip(rot, root, FPS))


@pytest.mark.parametrize("side,times", [("left", 1), ("right", 2), ("left", 3)])
def test_kicks_are_counted_on_their_side_and_mirrored_onto_the_other(side, times):
    clip = _kicking(side, times)
    assert kicks(clip.positions()) == Observed(side, times)
    other = "right" if side == "left" else "left"
    assert kicks(mirror(clip).positions()) == Observed(other, times)
    phrases = observed_phrases("kicks", clip.positions())
    assert phrases[0] == f"kicks {['once', 'twice', 'three times'][times - 1]} with the {side} leg"
    assert mirror_text(phrases[0]).endswith(f"the {other} leg")
    # a clip longer than the training crop keeps its side but says no count
    assert observed_phrases("kicks", clip.positions(), counts=False) == [f"kicks with the {side} leg"]


def test_phrases_that_already_name_a_side_or_two_verbs_are_left_alone():
    p = _kicking("left", 1).positions()
    assert observed_phrases("kicks with the right leg", p) == []
    assert observed_phrases("walks forward, then kicks", p) == []
    assert punches(p) == Observed(None, 0) and raised_hand(p) is None


@pytest.fixture(scope="module")
def corpus(shared_data):
    from pgt2m_engine.corpus.build import Corpus, build_corpus

    build_corpus(data_dir=shared_data)
    return Corpus()


@pytest.mark.data
def test_real_clips_are_captioned_with_their_side_and_count(corpus):
    kick = corpus.clip("bandai/dataset-1_kick_normal_001").positions()
    assert kicks(kick) == Observed("right", 3)
    wave = corpus.clip("bandai/dataset-2_wave-left-hand_normal_001").positions()
    assert raised_hand(wave) == "left"
    windows = [s for s in corpus.samples if s["kind"] == "window"]
    assert windows and all(s["split"] == "train" for s in windows)
    texts = {sa["texts"][0] for s in windows for sa in s["sub_actions"]}
    assert {"takes three steps forward", "kicks once with the right leg", "kicks once with the left leg"} <= texts
