"""Foot contact cleanup: pinned feet, no ground penetration, the rest of the motion untouched."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pgt2m_engine.cleanup import (
    LEGS,
    MAX_PELVIS_DROP,
    MAX_STEP_LIFT,
    PIN_SPAN,
    detect_contacts,
    fix_feet,
    foot_skate,
    penetration,
)
from pgt2m_engine.motion.clip import MotionClip
from pgt2m_engine.motion.kinematics import rest_positions
from pgt2m_engine.motion.rotations import quat_from_axis_angle
from pgt2m_engine.motion.skeleton import FOOT_JOINTS, JOINT_INDEX, PARENTS, REST_OFFSETS, SOLE_HEIGHT

FPS = 20.0
LEG_JOINTS = [j for leg in LEGS for j in leg]
UPPER_BODY = [j for j in range(22) if j not in LEG_JOINTS]
# fix_feet may rotate hips, knees and ankles only
KEPT_ROTATIONS = [j for j in range(22) if j not in {joint for leg in LEGS for joint in leg[:3]}]
THIGH, SHIN = -REST_OFFSETS[JOINT_INDEX["left_knee"], 2], -REST_OFFSETS[JOINT_INDEX["left_ankle"], 2]


def _walk(
    seconds: float = 4.0, period: float = 1.0, swing: float = 0.35, knee: float = 1.0
) -> tuple[MotionClip, np.ndarray]:
    """A procedural walk on the canonical skeleton and its true contacts ``(F, 4)``.

    Hips swing sinusoidally about X (stance: back from -swing to +swing, leg straight; swing:
    forward with a knee bend), ankles keep the feet level and the pelvis bobs so the stance ankle
    stays on the ground. The root moves forward (-Y) at the mean stance speed, so the planted foot
    slides back and forth by a few centimetres as a generated walk does.
    """
    F = int(seconds * FPS)
    phase = 2 * np.pi * np.arange(F) / FPS / period
    rot = np.zeros((F, 22, 4))
    rot[..., 0] = 1.0
    stance = np.zeros((F, 2), dtype=bool)
    theta = np.zeros((F, 2))
    for leg, shift in enumerate((0.0, np.pi)):
        hip, kn, ank, _ = LEGS[leg]
        p = (phase + shift) % (2 * np.pi)
        stance[:, leg] = p < np.pi
        theta[:, leg] = -swing * np.cos(p)  # about +X: negative swings the foot forward (-Y)
        bend = np.where(stance[:, leg], 0.0, knee * np.sin(p - np.pi))
        x = np.zeros((F, 3))
        rot[:, hip] = quat_from_axis_angle(x + np.array([1.0, 0, 0]) * theta[:, leg, None])
        rot[:, kn] = quat_from_axis_angle(x + np.array([1.0, 0, 0]) * bend[:, None])
        rot[:, ank] = quat_from_axis_angle(x - np.array([1.0, 0, 0]) * (theta[:, leg] + bend)[:, None])
    stance_theta = np.where(stance[:, 0], theta[:, 0], theta[:, 1])
    root = np.zeros((F, 3))
    root[:, 1] = -4 * (THIGH + SHIN) * np.sin(swing) / period * np.arange(F) / FPS
    root[:, 2] = REST_OFFSETS[0, 2] - (THIGH + SHIN) * (1 - np.cos(stance_theta))
    clip = MotionClip(rotations=rot, root_translation=root, fps=FPS, text="a person walks forward", seed=7)
    return clip, np.concatenate([stance, stance], axis=1)


def _standing(frames: int = 60) -> MotionClip:
    """Feet planted on the ground, legs straight, upper body swaying and arms waving."""
    t = np.arange(frames) / FPS
    rot = np.zeros((frames, 22, 4))
    rot[..., 0] = 1.0
    wave = np.sin(2 * np.pi * 0.7 * t)[:, None]
    rot[:, JOINT_INDEX["spine1"]] = quat_from_axis_angle(wave * [0.15, 0.0, 0.1])
    rot[:, JOINT_INDEX["spine3"]] = quat_from_axis_angle(wave * [0.0, 0.2, 0.0])
    rot[:, JOINT_INDEX["left_shoulder"]] = quat_from_axis_angle(wave * [0.0, 0.8, 0.3])
    rot[:, JOINT_INDEX["right_elbow"]] = quat_from_axis_angle(wave * [0.0, 0.0, 1.0])
    rot[:, JOINT_INDEX["head"]] = quat_from_axis_angle(wave * [0.3, 0.0, 0.4])
    root = np.tile(REST_OFFSETS[0], (frames, 1))
    return MotionClip(rotations=rot, root_translation=root, fps=FPS)


def _slide_and_sink(clip: MotionClip, depth: float = 0.03) -> MotionClip:
    """Synthetic generation artefacts: smooth root jitter (the planted feet slide with the body)
    and the whole motion ``depth`` m too low."""
    t = np.arange(clip.num_frames) / clip.fps
    jitter = np.stack(
        [0.02 * np.sin(2 * np.pi * 1.3 * t + 0.4) + 0.012 * np.sin(2 * np.pi * 2.9 * t + 2.0),
         0.02 * np.sin(2 * np.pi * 1.7 * t + 1.1) + 0.012 * np.sin(2 * np.pi * 3.3 * t + 0.3),
         np.full_like(t, -depth)],
        axis=-1,
    )
    return replace(clip, root_translation=clip.root_translation + jitter)


def _far_from_contact(contacts: np.ndarray, leg: int, frames: int) -> np.ndarray:
    """Frames ``(F,)`` more than ``frames`` away from any contact of the leg's ankle or toe."""
    c = contacts[:, leg] | contacts[:, leg + 2]
    near = c.copy()
    for s in range(1, frames + 1):
        near[s:] |= c[:-s]
        near[:-s] |= c[s:]
    return ~near


def _check_fixed(damaged: MotionClip, contacts: np.ndarray, held: np.ndarray | None = None) -> dict:
    """Run fix_feet on ``damaged`` and check what every cleanup must give; return the numbers.
    ``held``: the contact frames that must stay exactly on their spot (default all of them)."""
    fixed = fix_feet(damaged, contacts)
    before, after = damaged.positions(), fixed.positions()
    numbers = {
        "skate_before": foot_skate(before, contacts),
        "skate_after": foot_skate(after, contacts),
        "penetration_before": penetration(before),
        "penetration_after": penetration(after),
        "max_root_change": float(np.abs(fixed.root_translation - damaged.root_translation).max()),
    }
    print(numbers)
    assert numbers["skate_after"] < numbers["skate_before"] / 3
    assert numbers["penetration_after"] < 1e-6
    # metadata and the upper body are untouched; the pelvis only moves by the bounded reach drop
    assert (fixed.text, fixed.seed, fixed.fps) == (damaged.text, damaged.seed, damaged.fps)
    # (MotionClip renormalises its quaternions: equal to the last bits)
    np.testing.assert_allclose(fixed.rotations[:, KEPT_ROTATIONS], damaged.rotations[:, KEPT_ROTATIONS], atol=1e-12)
    np.testing.assert_array_equal(fixed.root_translation[:, :2], damaged.root_translation[:, :2])
    assert numbers["max_root_change"] <= MAX_PELVIS_DROP + 1e-9
    shift = (fixed.root_translation - damaged.root_translation)[:, None, :]
    np.testing.assert_allclose(after[:, UPPER_BODY], (before + shift)[:, UPPER_BODY], atol=1e-9)
    # the swing leg away from any contact and above the ground (after the pelvis moved) keeps its
    # pose relative to the pelvis (within a centimetre where the other leg's knee pop was eased)
    soles = (before + shift)[:, FOOT_JOINTS, 2] - SOLE_HEIGHT
    for leg in range(2):
        far = _far_from_contact(contacts, leg, 4) & (soles[:, leg] > 0) & (soles[:, leg + 2] > 0)
        assert far.sum() >= 4
        leg_joints = list(LEGS[leg])
        np.testing.assert_allclose(after[far][:, leg_joints], (before + shift)[far][:, leg_joints], atol=1e-2)
    # forward kinematics of the new rotations holds each planted ankle on one spot, and each
    # planted toe within a millimetre (a heel-off leg at full reach may leave it a little short);
    # where a knee would pop the leg is eased and the foot may give by up to 2 cm;
    # a contact the foot travels through further than PIN_SPAN is split into steps (tested apart)
    held = contacts if held is None else held
    for k, j in enumerate(FOOT_JOINTS):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], held[:, k].astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2]):
            foot = before[start:stop][:, [FOOT_JOINTS[k % 2], FOOT_JOINTS[k % 2 + 2]], :2]
            if np.linalg.norm(foot - foot[:1], axis=-1).max() < 0.8 * PIN_SPAN:
                assert np.abs(after[start:stop, j] - after[start, j]).max() < 2e-2
    return numbers


def test_fix_feet_on_a_procedural_walk():
    clean, contacts = _walk()
    damaged = _slide_and_sink(clean)
    n = _check_fixed(damaged, contacts)
    assert n["penetration_before"] > 0.029
    assert n["skate_after"] < 0.01


@pytest.fixture(scope="module")
def corpus_walk() -> MotionClip:
    from pgt2m_engine.corpus.build import Corpus
    from pgt2m_engine.errors import Pgt2mError

    try:
        corpus = Corpus()
    except Pgt2mError as exc:
        pytest.skip(f"no built corpus ({exc})")
    sample = next((s for s in corpus.samples if s["id"] == "bandai/dataset-1_walk_normal_001"), None)
    if sample is None:
        pytest.skip("the corpus has no sample bandai/dataset-1_walk_normal_001")
    return corpus.materialize(sample)


def test_fix_feet_on_a_real_walk(corpus_walk):
    truth = detect_contacts(corpus_walk.positions())
    damaged = _slide_and_sink(corpus_walk)
    # the model's contact channel stands in as the true contacts: kinematics alone miss a sliding foot
    contacts = detect_contacts(damaged.positions(), predicted=truth.astype(np.float32))
    assert np.all(contacts[truth])
    # the sliding-foot rule also plants a few landing and lift-off frames, where a leg near full
    # reach may fall a little short: the true contact frames are the ones held exactly
    n = _check_fixed(damaged, contacts, held=truth)
    assert n["penetration_before"] > 0.029


def test_a_foot_drifting_through_a_long_contact_is_not_dragged():
    # the model's contact channel can stay on for seconds while the whole body drifts (a long
    # bow, shuffling through a turn): the legs must not be stretched towards a pin metres away
    clip = _standing(200)
    drift = np.linspace(0.0, 2.0, clip.num_frames)
    clip = replace(clip, root_translation=clip.root_translation + np.stack([drift, 0 * drift, 0 * drift], -1))
    contacts = np.ones((clip.num_frames, len(FOOT_JOINTS)), bool)
    before, after = clip.positions(), fix_feet(clip, contacts).positions()
    moved = np.linalg.norm(after - before, axis=-1)
    assert moved.max() < PIN_SPAN
    # the drift becomes steps: feet lifted a little between pins, standing still on most frames,
    # never jumping
    assert (after[:, FOOT_JOINTS, 2] - SOLE_HEIGHT).max() < MAX_STEP_LIFT + 0.005
    speed = np.linalg.norm(np.diff(after[:, FOOT_JOINTS, :2], axis=0), axis=-1) * clip.fps
    assert ((speed < 1e-6).mean(axis=0) > 0.6).all()
    assert speed.max() < 2.0


def test_clean_clip_stays_unchanged():
    clip = _standing()
    contacts = detect_contacts(clip.positions())
    assert contacts.all()
    fixed = fix_feet(clip)
    np.testing.assert_allclose(fixed.positions(), clip.positions(), atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(fixed.rotations * clip.rotations, axis=-1)), 1.0, atol=1e-9)


def test_clean_real_walk_changes_little(corpus_walk):
    contacts = detect_contacts(corpus_walk.positions())
    fixed = fix_feet(corpus_walk, contacts)
    before, after = corpus_walk.positions(), fixed.positions()
    moved = np.linalg.norm(after - before, axis=-1)
    print({"skate_before": foot_skate(before, contacts), "skate_after": foot_skate(after, contacts),
           "max_foot_move": float(moved.max()), "mean_foot_move": float(moved[:, LEG_JOINTS].mean())})
    assert foot_skate(after, contacts) <= foot_skate(before, contacts)
    assert moved.max() < 0.03 and moved[:, LEG_JOINTS].mean() < 0.005


def test_sunken_body_is_raised_smoothly():
    clip = _standing()
    frames = np.arange(clip.num_frames)
    root = clip.root_translation.copy()
    # the body sinks smoothly to 70 cm too low, knees 16 cm under the floor: legs cannot fix that
    sink = np.where((frames > 15) & (frames < 45), np.sin(np.pi * (frames - 15) / 30) ** 2, 0.0)
    root[:, 2] -= 0.7 * sink
    sunk = replace(clip, root_translation=root)
    fixed = fix_feet(sunk)
    assert penetration(sunk.positions()) > 0.5 and penetration(fixed.positions()) < 1e-6
    lift = fixed.root_translation[:, 2] - sunk.root_translation[:, 2]
    print({"max_lift": float(lift.max()), "min_lift": float(lift.min()), "max_step": float(np.abs(np.diff(lift)).max())})
    assert lift.max() > 0.15 and lift.min() >= -MAX_PELVIS_DROP
    assert np.all(lift[:10] == 0.0) and np.all(lift[50:] == 0.0)
    assert np.abs(np.diff(lift)).max() < 0.25 * lift.max()  # eased in and out, not a step
    np.testing.assert_allclose(fixed.root_translation[:, :2], sunk.root_translation[:, :2])


def _flat(frames: int) -> np.ndarray:
    """Rest-pose positions ``(F, 22, 3)`` standing still on the ground."""
    return np.tile(rest_positions(REST_OFFSETS, PARENTS), (frames, 1, 1))


def test_detect_contacts_fills_short_gaps():
    pos = _flat(60)
    ankle = FOOT_JOINTS[0]
    pos[10, ankle, 2] += 0.3  # one frame up: not in contact at 10 (high) and 11 (fast) -> 2-frame gap
    pos[30:33, ankle, 2] += 0.3  # three frames up: a 4-frame gap, a real step
    c = detect_contacts(pos)
    assert c[:30, 0].all()
    assert not c[30:34, 0].any() and c[34:, 0].all()
    assert c[:, 1:].all()


def test_detect_contacts_drops_short_contacts():
    pos = _flat(60)
    toe = FOOT_JOINTS[2]
    pos[:, toe, 2] += 0.3
    pos[10:13, toe, 2] -= 0.3  # three frames down: the first is fast -> a 2-frame contact, dropped
    pos[30:34, toe, 2] -= 0.3  # four frames down -> a 3-frame contact, kept
    c = detect_contacts(pos)[:, 2]
    assert np.array_equal(np.flatnonzero(c), [31, 32, 33])


def test_detect_contacts_trusts_the_model_near_the_ground():
    pos = _flat(40)
    ankle = FOOT_JOINTS[0]
    pos[:, ankle, 0] += 0.03 * np.arange(40)  # sliding at 0.6 m/s: kinematics say no contact
    pos[:, FOOT_JOINTS[1], 2] += 0.3  # right ankle in the air
    predicted = np.zeros((40, 4), dtype=np.float32)
    predicted[:, :2] = 0.9
    assert not detect_contacts(pos)[:, :2].any()
    c = detect_contacts(pos, predicted)
    assert c[:, 0].all()  # sliding but planted: the model is believed
    assert not c[:, 1].any()  # the model says planted but the foot is 30 cm up: not believed


def test_contact_metrics():
    pos = _flat(21)
    pos[:, FOOT_JOINTS[0], 1] += np.arange(21) * 0.01  # 0.2 m/s
    pos[:, FOOT_JOINTS[3], 2] -= 0.02
    contacts = np.zeros((21, 4), dtype=bool)
    contacts[:, 0] = True
    assert foot_skate(pos, contacts) == pytest.approx(0.2)
    assert foot_skate(pos, np.zeros_like(contacts)) == 0.0
    toe_sole = pos[0, FOOT_JOINTS[3], 2] - SOLE_HEIGHT[3]
    assert toe_sole < 0 and penetration(pos) == pytest.approx(-toe_sole)
