"""Retargeting real clips of both shipped skeletons onto SMPL-22 (needs ../shared/data)."""

import numpy as np
import pytest

from pgt2m_engine.motion.clip_ops import facing_angle, ground_height
from pgt2m_engine.rig.importers import import_motion
from pgt2m_engine.motion.skeleton import JOINT_INDEX

BANDAI_WALK = "dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh"
BANDAI_WAVE = "dataset/Bandai-Namco-Research-Motiondataset-2/data/dataset-2_wave-left-hand_normal_001.bvh"
CMU_JUMP = "All_BVH/subjects/001/001_01.bvh"  # "playground - forward jumps, turn around"
CMU_WALK = "All_BVH/subjects/002/002_01.bvh"


def check_canonical_start(clip):
    pos = clip.positions()
    assert clip.fps == 20.0
    np.testing.assert_allclose(pos[0, 0, :2], 0.0, atol=1e-6)  # at the origin
    assert abs(np.degrees(facing_angle(pos[:1])[0]) + 90) < 1e-6  # facing -Y
    lw, rw = pos[0, JOINT_INDEX["left_wrist"]], pos[0, JOINT_INDEX["right_wrist"]]
    assert lw[0] > rw[0]  # left hand on the +X side
    assert abs(ground_height(pos)) < 1e-6  # soles on z = 0
    return pos


@pytest.mark.data
@pytest.mark.parametrize("rel, mean_cm, max_cm", [(BANDAI_WALK, 6, 12), (CMU_WALK, 9, 16), (CMU_JUMP, 9, 16)])
def test_real_clips_retarget(raw_bvh, rel, mean_cm, max_cm):
    result = import_motion(raw_bvh / rel).retarget
    # error against the uniformly scaled source: what differing body proportions leave
    assert result.error_mean < mean_cm / 100 and result.error_max < max_cm / 100
    # against the source pose with canonical bone lengths: only the two 3-child joints' layout differs
    assert result.bone_error_max < 0.06
    assert result.unit == "cm"
    check_canonical_start(result.clip)


@pytest.mark.data
def test_walk_goes_forward_and_wave_uses_the_left_hand(raw_bvh):
    walk = import_motion(raw_bvh / BANDAI_WALK).retarget.clip.positions()
    assert walk[-1, 0, 1] < -3.0 and abs(walk[-1, 0, 0]) < 1.5  # forward is -Y
    # a walking pelvis stays at standing height, feet touch the ground repeatedly
    assert 0.85 < np.median(walk[:, 0, 2]) < 1.1
    wave = import_motion(raw_bvh / BANDAI_WAVE).retarget.clip.positions()
    lw, rw = wave[:, JOINT_INDEX["left_wrist"], 2], wave[:, JOINT_INDEX["right_wrist"], 2]
    assert lw.max() > wave[:, JOINT_INDEX["head"], 2].max() - 0.1  # the left hand goes up near the head
    assert lw.max() - rw.max() > 0.3


CMU_NAMING = __import__("pgt2m_engine.corpus.paths", fromlist=["cache_dir"]).cache_dir() / "testdata" / "cmu-01_01.bvh"


@pytest.mark.skipif(not CMU_NAMING.is_file(), reason=f"{CMU_NAMING} not fetched (scripts/fetch-test-data.sh needs apt-get)")
def test_untuned_cmu_motionbuilder_naming():
    # CMU 01_01 in cgspeed's naming (Debian assimp-testmodels): a skeleton no map was tuned on,
    # with zero-offset Neck/LeftShoulder joints and a non-standard unit
    result = import_motion(CMU_NAMING).retarget
    assert result.map_name == "cmu-motionbuilder"
    assert result.error_mean < 0.12 and result.error_max < 0.25
    assert result.unit.endswith("cm") and 5.0 < float(result.unit.split()[0]) < 6.5  # ~5.67 cm per unit
    pos = check_canonical_start(result.clip)
    assert pos[:, 0, 2].max() > pos[0, 0, 2] + 0.15  # the forward jumps leave the ground


@pytest.mark.data
@pytest.mark.skipif(not CMU_NAMING.is_file(), reason=f"{CMU_NAMING} not fetched (scripts/fetch-test-data.sh needs apt-get)")
def test_one_capture_on_two_skeletons_gives_one_motion(raw_bvh):
    # CMU 01_01 exists both on the iClone rig (shared data) and in cgspeed's naming: two unrelated
    # skeletons and maps must land on the same canonical motion
    from pgt2m_engine.motion.rotations import qrot, yaw_quat

    def body_frame(pos):
        return qrot(yaw_quat(-np.pi / 2 - facing_angle(pos))[:, None], pos - pos[:, :1])

    a = import_motion(CMU_NAMING).retarget.clip.positions()
    b = import_motion(raw_bvh / CMU_JUMP).retarget.clip.positions()
    assert len(a) == len(b)
    assert np.linalg.norm(body_frame(a) - body_frame(b), axis=-1).mean() < 0.07  # measured 0.047 m
