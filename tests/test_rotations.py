import numpy as np
import pytest

from pgt2m_engine.motion import rotations as R

rng = np.random.default_rng(0)
Q = R.qnormalize(rng.normal(size=(200, 4)))


def same_rotation(a, b, tol=1e-9):
    return np.max(1 - np.abs(np.sum(R.qnormalize(a) * R.qnormalize(b), axis=-1))) < tol


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_round_trip(order):
    angles = rng.uniform(-85, 85, size=(100, 3))
    q = R.quat_from_euler(angles, order)
    np.testing.assert_allclose(R.euler_from_quat(q, order), angles, atol=1e-8)


def test_euler_is_intrinsic_in_channel_order():
    # BVH "Zrotation Xrotation Yrotation": R = Rz @ Rx @ Ry
    q = R.quat_from_euler(np.array([30.0, 40.0, 50.0]), "ZXY")
    m = R.matrix_from_quat(q)
    rz, rx, ry = (R.matrix_from_quat(R.quat_from_axis_angle(np.radians(a) * ax)) for a, ax in
                  ((30, np.array([0, 0, 1.0])), (40, np.array([1.0, 0, 0])), (50, np.array([0, 1.0, 0]))))
    np.testing.assert_allclose(m, rz @ rx @ ry, atol=1e-12)


def test_matrix_sixd_axis_angle_round_trips():
    assert same_rotation(R.quat_from_matrix(R.matrix_from_quat(Q)), Q)
    assert same_rotation(R.quat_from_sixd(R.sixd_from_quat(Q)), Q)
    assert same_rotation(R.quat_from_axis_angle(R.axis_angle_from_quat(Q)), Q)


def test_qrot_matches_matrix():
    v = rng.normal(size=(200, 3))
    np.testing.assert_allclose(R.qrot(Q, v), np.einsum("nij,nj->ni", R.matrix_from_quat(Q), v), atol=1e-12)


def test_quat_between_and_frames():
    u, v = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    q = R.quat_between(u, v)
    got = R.qrot(q, u / np.linalg.norm(u, axis=1, keepdims=True))
    np.testing.assert_allclose(got, v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-9)
    # opposite vectors still give a valid half-turn
    q = R.quat_between(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]))
    np.testing.assert_allclose(R.qrot(q, np.array([1.0, 0, 0])), [-1, 0, 0], atol=1e-9)
    rot = R.qnormalize(rng.normal(size=(50, 4)))
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    assert same_rotation(R.quat_from_frames(a, b, R.qrot(rot, a), R.qrot(rot, b)), rot, 1e-9)


def test_slerp_endpoints_and_midpoint():
    a = R.quat_from_axis_angle(np.array([0, 0, 0.0]))
    b = R.quat_from_axis_angle(np.array([0, 0, np.pi / 2]))
    assert same_rotation(R.qslerp(a, b, 0.0), a) and same_rotation(R.qslerp(a, b, 1.0), b)
    assert same_rotation(R.qslerp(a, -b, 0.5), R.quat_from_axis_angle(np.array([0, 0, np.pi / 4])))


def test_qcontinuous_removes_sign_flips():
    seq = np.repeat(Q[:1], 10, axis=0)
    seq[3::2] *= -1
    out = R.qcontinuous(seq)
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) > 0)
