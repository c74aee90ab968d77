"""What holds the body up (support.py): floating frames lowered onto the floor, a sit onto the
seat, a jump left in the air, and no pop made doing it."""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.motion.clip import MotionClip
from pgt2m_engine.motion.kinematics import velocity_changes
from pgt2m_engine.motion.rotations import quat_from_axis_angle
from pgt2m_engine.motion.skeleton import JOINT_INDEX, REST_OFFSETS
from pgt2m_engine.motion.support import EDGE_TOUCH, PELVIS_ABOVE_SEAT, TOUCH, clearance, seatedness, supported, unsupported

FPS = 20.0
STAND = -REST_OFFSETS[JOINT_INDEX["left_hip"], 2] - REST_OFFSETS[JOINT_INDEX["left_knee"], 2] - REST_OFFSETS[JOINT_INDEX["left_ankle"], 2] + 0.08


def _clip(heights: np.ndarray, hip: float = 0.0, knee: float = 0.0, forward: float = 0.0) -> MotionClip:
    """A body at root ``heights (F,)`` with both hips and knees bent about X (radians: a
    negative hip swings the thigh forward, a positive knee folds the shin back) and the pelvis
    ``forward`` m along -Y."""
    F = len(heights)
    rot = np.zeros((F, 22, 4))
    rot[..., 0] = 1.0
    for side in ("left", "right"):
        rot[:, JOINT_INDEX[f"{side}_hip"]] = quat_from_axis_angle(np.array([hip, 0.0, 0.0]))
        rot[:, JOINT_INDEX[f"{side}_knee"]] = quat_from_axis_angle(np.array([knee, 0.0, 0.0]))
    root = np.zeros((F, 3))
    root[:, 1] = -forward
    root[:, 2] = heights
    return MotionClip(rot, root, FPS)


def _on_floor(clip: MotionClip) -> MotionClip:
    root = clip.root_translation.copy()
    root[:, 2] -= clearance(clip.positions()).min()
    return MotionClip(clip.rotations, root, FPS)


def test_a_body_held_up_by_a_platform_comes_down_to_the_floor_without_a_pop():
    ramp = np.r_[np.zeros(20), np.linspace(0, 1.4, 20), np.full(40, 1.4), np.linspace(1.4, 0, 20), np.zeros(20)]
    clip = _on_floor(_clip(ramp))
    out = supported(clip, seat_height=None)
    lowest = clearance(out.positions())
    assert lowest.max() <= TOUCH + 1e-6
    # lowering follows the clearance itself, so the motion gets no velocity change it did not have
    assert velocity_changes(out.positions(), FPS).max() <= velocity_changes(clip.positions(), FPS).max() + 0.6


def test_a_jump_with_take_off_and_landing_stays_in_the_air():
    t = np.arange(10) / FPS
    hop = 1.2 * t * (t[-1] - t)  # 10 frames = 0.5 s in the air
    clip = _on_floor(_clip(np.r_[np.zeros(20), hop / hop.max() * 0.3, np.zeros(20)]))
    assert not unsupported(clearance(clip.positions()), FPS).any()
    np.testing.assert_array_equal(supported(clip).root_translation, clip.root_translation)


def test_floating_at_the_first_frame_has_no_take_off_and_comes_down():
    clip = _on_floor(_clip(np.r_[np.full(5, 0.2), np.zeros(30)]))
    assert clearance(supported(clip, None).positions())[0] <= EDGE_TOUCH + 1e-6


@pytest.mark.parametrize("seat", [0.45, 0.75])
def test_a_seated_pose_in_the_air_sits_on_the_seat(seat):
    sit = _clip(np.full(60, 1.5), hip=-np.pi / 2, knee=np.pi / 2, forward=-0.3)
    assert seatedness(sit.positions()).min() == 1.0
    out = supported(sit, seat_height=seat).positions()
    pelvis = out[:, JOINT_INDEX["pelvis"], 2]
    if pelvis.min() - PELVIS_ABOVE_SEAT > seat + 0.01:  # the shins reach the floor first: as low as they let it
        assert clearance(out).min() == pytest.approx(0.0, abs=1e-6)
    else:
        np.testing.assert_allclose(pelvis - PELVIS_ABOVE_SEAT, seat, atol=1e-6)
    assert clearance(out).min() >= -1e-6  # never into the floor


def test_a_body_lying_on_its_back_is_not_sitting_and_stays_on_the_floor():
    sit = _clip(np.full(20, 1.0), hip=-np.pi / 2, knee=np.pi / 2, forward=-0.3)
    lying = MotionClip(sit.rotations.copy(), sit.root_translation, FPS)
    lying.rotations[:, 0] = quat_from_axis_angle(np.array([np.pi / 2, 0.0, 0.0]))  # torso tipped back, level
    lying = _on_floor(lying)
    assert seatedness(lying.positions()).max() == 0.0
    np.testing.assert_allclose(supported(lying).root_translation, lying.root_translation)


def test_a_squat_keeps_its_pelvis_over_its_feet_and_is_not_a_sit():
    p = _clip(np.full(10, 0.6), hip=-np.pi / 2, knee=np.pi / 2).positions()
    assert seatedness(p).min() == 1.0  # thighs level, feet ahead of the pelvis: seated
    # the same thighs with the feet drawn in under the pelvis: a squat, balanced over the feet
    for ankle in ("left_ankle", "right_ankle"):
        p[:, JOINT_INDEX[ankle], 1] = p[:, JOINT_INDEX["pelvis"], 1]
    assert seatedness(p).max() == 0.0


@pytest.mark.parametrize("text, holds", [
    ("a person sits down", True), ("sits on a chair", True), ("lies down on the floor", True), ("kneels", True),
    ("a person squats down", True), ("sits up", False), ("stands up", False), ("walks forward", False),
    ("squats", False),  # a squat is a movement, up and down again
    ("gets up from sitting", False), ("sits back up", False), ("does sit-ups", False), ("lays the box on the table", False),
    ("stands up after lying on the floor", False), ("lie down", True),
])
def test_postures_that_a_sub_action_ends_in(text, holds):
    from pgt2m_engine.text.postures import holds_posture

    assert holds_posture(text) is holds


def test_a_seated_pose_on_a_chair_has_its_feet_on_the_floor():
    """The corpus's sitting dangles its legs from playground equipment: on a 0.45 m seat, the
    shins turn at the knees until the feet reach the floor, the thighs and the body unchanged."""
    from pgt2m_engine.memory.pose import encode_pose, pose_positions, seated_on
    from pgt2m_engine.motion.rotations import quat_from_axis_angle
    from pgt2m_engine.motion.skeleton import JOINT_INDEX as J

    rot = np.zeros((22, 4))
    rot[:, 0] = 1.0
    for side in ("left", "right"):  # thighs level, shins straight on: a body sitting high up with its legs out
        rot[J[f"{side}_hip"]] = quat_from_axis_angle(np.array([-np.pi / 2, 0.0, 0.0]))
    dangling = encode_pose(rot)
    before = pose_positions(dangling)
    pelvis = 0.45 + 0.10
    after = pose_positions(seated_on(dangling, pelvis))
    assert after[J["pelvis"], 2] == pytest.approx(pelvis, abs=0.02)  # the lowest sole on the floor under the seat
    np.testing.assert_allclose(after[[J["left_knee"], J["right_knee"]]] - after[J["pelvis"]],
                               before[[J["left_knee"], J["right_knee"]]] - before[J["pelvis"]], atol=1e-6)
