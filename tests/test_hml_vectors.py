"""HumanML3D 263-dim feature vectors: reproduce the six real samples, invariants, the CLI.

Errors reached on the six samples of ../shared/data/humanml3d-format (max |ours - file| per
feature group, float32 output):

================================================  ======= ======= ======= ========= ========
comparison                                        root    ric     rot     local_vel contacts
================================================  ======= ======= ======= ========= ========
new_joints (T frames) -> first T-1 rows, rows
more than 81 frames before the end                1.8e-07 1.2e-06 7.8e-06 1.9e-06   0
same, all T-1 rows (end: see below)               1.9e-03 1.0e-02 3.1e-02 6.3e-03   0
source's last frame restored -> all T rows        6.8e-07 1.7e-06 7.8e-06 2.5e-06   0
================================================  ======= ======= ======= ========= ========

Why the end is looser: ``new_joints`` holds frames 0..T-1 of the processed motion, one fewer
than the source the vectors were made from. The root frame comes from a forward direction
smoothed over +-80 frames with 'nearest' edges, so within 80 frames of the end the smoothing
now sees the edge one frame earlier: the root frame turns by a few hundredths of a radian, moving
everything expressed in it (6D rotations most, being unit vectors; positions by that angle
times their ~0.5 m reach). The missing frame can be rebuilt from the file's last row (its joint
velocities), and then every row matches to float32 precision. Contacts match exactly (the
closest squared step is 2.3e-6 m^2 from the 0.002 threshold, far above the ~1e-7 error).
"""

import numpy as np
import pytest

from pgt2m_engine.cli import main
from pgt2m_engine.motion.clip import MotionClip, load_clip, save_clip
from pgt2m_engine.corpus.paths import shared_data_dir
from pgt2m_engine.evaluation.hml_vectors import (
    FEATURE_GROUPS, HML263_DIM, HML263Error, TARGET_BONE_LENGTHS, gaussian_filter_nearest, hml263_from_clip,
    hml263_from_joints, preprocess_joints, to_humanml3d_frame)
from pgt2m_engine.rig.humanml3d import import_new_joints
from pgt2m_engine.motion.kinematics import forward_kinematics
from pgt2m_engine.rig.to_smpl import to_z_up
from pgt2m_engine.motion.rotations import qconj, qmul, qrot, quat_from_axis_angle, yaw_quat
from pgt2m_engine.motion.skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS

# found and skipped as in test_humanml3d.py
H3D = shared_data_dir() / "humanml3d-format"
SAMPLES = sorted((H3D / "new_joints").glob("*.npy")) if H3D.is_dir() else []
needs_samples = pytest.mark.skipif(not SAMPLES, reason=f"HumanML3D samples not found under {H3D}")

SMOOTHING_RADIUS = 80  # int(4.0 * sigma 20 + 0.5) frames

# Tolerances per group, each a little above what the six samples reach (module docstring).
TOL_EXACT = {"root": 2e-6, "ric": 5e-6, "rot": 2e-5, "local_vel": 5e-6, "contacts": 0.0}
TOL_NEAR_END = {"root": 5e-3, "ric": 2e-2, "rot": 5e-2, "local_vel": 1e-2, "contacts": 0.0}


def _group_errors(ours: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    err = np.abs(ours.astype(np.float64) - ref.astype(np.float64))
    return {k: float(err[:, s].max()) if len(err) else 0.0 for k, s in FEATURE_GROUPS.items()}


def _check(errors: dict[str, float], tol: dict[str, float]) -> None:
    bad = {k: f"{e:.2e} > {tol[k]:.0e}" for k, e in errors.items() if e > tol[k]}
    assert not bad, bad


def _restore_last_source_frame(joints: np.ndarray, vecs: np.ndarray) -> np.ndarray:
    """``new_joints`` ``(T, 22, 3)`` plus the source's frame ``T``, rebuilt from the last row of
    ``new_joint_vecs`` ``(T, 263)``: its joint velocities, in the root frame recovered as
    HumanML3D's ``recover_root_rot_pos`` does (summed half-angle yaw rates)."""
    half_angle = np.sum(vecs[:-1, 0].astype(np.float64))
    root_rot = np.array([np.cos(half_angle), 0.0, np.sin(half_angle), 0.0])
    step = qrot(qconj(root_rot), vecs[-1, FEATURE_GROUPS["local_vel"]].astype(np.float64).reshape(22, 3))
    return np.concatenate([joints, (joints[-1] + step)[None]], axis=0)


def test_layout_and_target_skeleton():
    assert sum(s.stop - s.start for s in FEATURE_GROUPS.values()) == HML263_DIM == 263
    assert FEATURE_GROUPS["contacts"].stop == HML263_DIM
    assert TARGET_BONE_LENGTHS[0] == 0 and np.all(TARGET_BONE_LENGTHS[1:] > 0.05)


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
@pytest.mark.data
@needs_samples
def test_reproduces_new_joint_vecs(path):
    joints = np.load(path)
    vecs = np.load(H3D / "new_joint_vecs" / path.name)
    ours = hml263_from_joints(joints)
    assert ours.shape == (len(joints) - 1, HML263_DIM) and ours.dtype == np.float32
    ref = vecs[: len(ours)]
    far = max(len(ours) - SMOOTHING_RADIUS - 1, 0)  # rows whose smoothing window misses the lost frame
    _check(_group_errors(ours[:far], ref[:far]), TOL_EXACT)
    _check(_group_errors(ours, ref), TOL_NEAR_END)
    # with the source's last frame rebuilt, every row of the file is reproduced
    full = hml263_from_joints(_restore_last_source_frame(joints, vecs))
    assert full.shape == vecs.shape
    _check(_group_errors(full, vecs), TOL_EXACT)


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
@pytest.mark.data
@needs_samples
def test_samples_already_on_target_skeleton(path):
    joints = np.load(path).astype(np.float64)
    lengths = np.linalg.norm(joints[:, 1:] - joints[:, PARENTS[1:]], axis=-1)
    assert np.abs(lengths - TARGET_BONE_LENGTHS[1:]).max() < 3e-6


@pytest.mark.data
@needs_samples
def test_imported_clip_gives_the_same_vectors():
    # HumanML3D file -> our Z-up clip (humanml3d.py) -> back to HumanML3D's frame: same vectors
    path = min(SAMPLES, key=lambda p: len(np.load(p)))
    clip = import_new_joints(path, keep_proportions=True).clip
    _check(_group_errors(hml263_from_clip(clip), hml263_from_joints(np.load(path))), TOL_EXACT)


def test_gaussian_filter_matches_scipy():
    scipy_ndimage = pytest.importorskip("scipy.ndimage")
    x = np.random.default_rng(1).normal(size=(37, 3))  # shorter than the kernel: edges matter
    for sigma in (20.0, 2.5):
        np.testing.assert_allclose(gaussian_filter_nearest(x, sigma),
                                   scipy_ndimage.gaussian_filter1d(x, sigma, axis=0, mode="nearest"), atol=1e-12)


def test_axis_conversion_inverts_the_import_turn():
    p = np.random.default_rng(2).normal(size=(4, 3))
    np.testing.assert_allclose(to_z_up(to_humanml3d_frame(p), "Y"), p, atol=1e-12)
    np.testing.assert_allclose(to_humanml3d_frame([0.0, -1.0, 0.0]), [0.0, 0.0, 1.0], atol=1e-12)  # our facing


def _walk_clip(fps: float = 30.0, frames: int = 45) -> MotionClip:
    """A walk-like clip on the canonical skeleton: legs and arms swing, the body moves along its
    facing (-Y) at 1.2 m/s and turns a little."""
    t = np.arange(frames) / fps
    swing = 0.5 * np.sin(2 * np.pi * t)
    aa = np.zeros((frames, 22, 3))
    for name, sign in (("left_hip", 1), ("right_hip", -1), ("left_shoulder", -1), ("right_shoulder", 1)):
        aa[:, JOINT_INDEX[name], 0] = sign * swing
    aa[:, JOINT_INDEX["left_knee"], 0] = -0.4 * (1 + np.sin(2 * np.pi * t))
    aa[:, JOINT_INDEX["right_knee"], 0] = -0.4 * (1 - np.sin(2 * np.pi * t))
    aa[:, JOINT_INDEX["left_shoulder"], 1] = aa[:, JOINT_INDEX["right_shoulder"], 1] = 1.2  # arms down-ish
    rot = quat_from_axis_angle(aa)
    heading = 0.2 * t  # radians about +Z, counter-clockwise seen from above
    rot[:, 0] = yaw_quat(heading)
    # the path follows the heading: velocity 1.2 m/s along the turned -Y
    root = np.stack([6.0 * (1 - np.cos(heading)), -6.0 * np.sin(heading), np.full(frames, REST_OFFSETS[0, 2])], -1)
    return MotionClip(rot, root, fps)


def _transformed(clip: MotionClip, yaw: float, shift, scale: float = 1.0) -> MotionClip:
    rot = clip.rotations.copy()
    rot[:, 0] = qmul(yaw_quat(yaw), rot[:, 0])
    root = qrot(yaw_quat(yaw), clip.root_translation) * scale + np.asarray(shift)
    return MotionClip(rot, root, clip.fps, rest_offsets=clip.rest_offsets * scale)


def test_clip_vectors_shape_facing_and_floor():
    clip = _walk_clip()
    vec = hml263_from_clip(clip)
    frames_20 = int(np.floor((clip.num_frames - 1) * 20 / 30 + 1e-6)) + 1  # resampled to 20 fps
    assert vec.shape == (frames_20 - 1, HML263_DIM) and np.all(np.isfinite(vec))
    # heading, place, height offset and body size are normalised away
    other = hml263_from_clip(_transformed(clip, yaw=1.9, shift=(3.0, -2.0, 0.4), scale=1.3))
    _check(_group_errors(other, vec), TOL_EXACT)
    # it walks the way it faces: forward (+Z) root velocity in its own frame, none sideways
    root = vec[:, FEATURE_GROUPS["root"]]
    assert np.all(root[:, 2] > 0.03) and np.abs(root[:, 1]).max() < 0.2 * root[:, 2].min()
    # a left turn: the stored rate is that of the root rotation undoing the heading, so negative
    # (row 0 adds the jump from HumanML3D's identity root rotation of frame 0)
    assert np.all(root[:, 0] < 0)
    # preprocessing: on the floor, frame 0's root at the origin, frame 0 facing +Z
    pos = preprocess_joints(to_humanml3d_frame(forward_kinematics(clip.rotations, clip.root_translation,
                                                                  clip.rest_offsets, PARENTS)[0]))
    assert abs(pos[..., 1].min()) < 1e-9 and np.abs(pos[0, 0, [0, 2]]).max() < 1e-9
    across = pos[0, 2] - pos[0, 1] + pos[0, 17] - pos[0, 16]  # right minus left: facing +Z means -X
    assert across[0] < 0 and abs(across[2]) < 1e-9 * max(1.0, abs(across[0]))


def test_bad_joints():
    with pytest.raises(HML263Error, match="shape"):
        hml263_from_joints(np.zeros((10, 21, 3)))
    with pytest.raises(HML263Error, match="at least 2 frames"):
        hml263_from_joints(np.zeros((1, 22, 3)))


def test_cli_writes_one_npy_per_clip(tmp_path, capsys):
    clip_path = save_clip(_walk_clip(fps=20.0, frames=12), tmp_path / "walk.npz")
    out = tmp_path / "vecs"
    assert main(["eval", "hml263", str(clip_path), "--out", str(out)]) == 0
    assert "walk.npy" in capsys.readouterr().out
    written = np.load(out / "walk.npy")
    assert written.shape == (11, HML263_DIM)
    np.testing.assert_array_equal(written, hml263_from_clip(load_clip(clip_path)))
    assert sorted(p.name for p in out.iterdir()) == ["walk.npy"]  # no temporary left
    # a bad input: one-line error, nothing written
    (tmp_path / "bad.npz").write_bytes(b"not a clip")
    assert main(["eval", "hml263", str(clip_path), str(tmp_path / "bad.npz"), "--out", str(tmp_path / "v2")]) == 2
    assert "bad.npz" in capsys.readouterr().err and not (tmp_path / "v2").exists()
