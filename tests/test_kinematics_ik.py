import numpy as np

from pgt2m_engine.motion.ik import solve_rotations
from pgt2m_engine.motion.kinematics import forward_kinematics, rest_positions
from pgt2m_engine.motion.rotations import quat_from_axis_angle
from pgt2m_engine.motion.skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS, SOLE_HEIGHT, FOOT_JOINTS


def test_rest_pose_is_the_conventions_t_pose():
    p = rest_positions(REST_OFFSETS, PARENTS)
    # left side is +X, arms horizontal, legs straight down, soles on the ground
    assert p[JOINT_INDEX["left_wrist"], 0] > 0.5 and p[JOINT_INDEX["right_wrist"], 0] < -0.5
    assert np.isclose(p[JOINT_INDEX["left_wrist"], 2], p[JOINT_INDEX["left_shoulder"], 2])
    assert np.allclose(p[JOINT_INDEX["left_ankle"], :2], p[JOINT_INDEX["left_hip"], :2])
    np.testing.assert_allclose(p[FOOT_JOINTS, 2], SOLE_HEIGHT, atol=0.005)
    # toes point forward, -Y
    assert p[JOINT_INDEX["left_foot"], 1] < p[JOINT_INDEX["left_ankle"], 1]
    # mirror symmetric
    np.testing.assert_allclose(p[JOINT_INDEX["left_elbow"]] * [-1, 1, 1], p[JOINT_INDEX["right_elbow"]])


def test_fk_identity_is_rest():
    q = np.zeros((1, 22, 4)); q[..., 0] = 1
    pos, _ = forward_kinematics(q, rest_positions(REST_OFFSETS, PARENTS)[None, 0], REST_OFFSETS, PARENTS)
    np.testing.assert_allclose(pos[0], rest_positions(REST_OFFSETS, PARENTS), atol=1e-12)


def test_ik_reproduces_fk_of_random_poses():
    rng = np.random.default_rng(1)
    q = quat_from_axis_angle(rng.normal(size=(40, 22, 3)) * 0.7)
    root = rng.normal(size=(40, 3))
    pos, _ = forward_kinematics(q, root, REST_OFFSETS, PARENTS)
    rot = solve_rotations(pos)
    pos2, _ = forward_kinematics(rot, root, REST_OFFSETS, PARENTS)
    np.testing.assert_allclose(pos2, pos, atol=1e-9)


def test_ik_bends_knee_as_a_hinge():
    # a pure knee bend about X must come back as a knee rotation about X, not a hip twist
    q = np.zeros((1, 22, 4)); q[..., 0] = 1
    q[0, JOINT_INDEX["left_knee"]] = quat_from_axis_angle(np.array([1.2, 0, 0]))
    pos, _ = forward_kinematics(q, np.array([[0, 0, 1.0]]), REST_OFFSETS, PARENTS)
    rot = solve_rotations(pos)
    knee = rot[0, JOINT_INDEX["left_knee"]]
    assert abs(knee[2]) < 1e-6 and abs(knee[3]) < 1e-6
    np.testing.assert_allclose(np.abs(rot[0, JOINT_INDEX["left_hip"]]), [1, 0, 0, 0], atol=1e-6)
