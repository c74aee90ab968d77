"""The "images" pose source: BlazePose landmarks -> SMPL-22 fit (synthetic landmarks), and
mediapipe on a real photograph that a registry package ships (scikit-image's astronaut)."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from pgt2m_engine.cli.memory_images import register_add_images
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.motion.kinematics import rest_positions
from pgt2m_engine.memory.images import (
    LANDMARK_INDEX, NoPersonError, PoseDetector, add_images, pose_from_landmarks, to_world,
)
from pgt2m_engine.memory.overlay import read_user_poses
from pgt2m_engine.memory.pose import encode_pose, pose_positions
from pgt2m_engine.render.png import write_png
from pgt2m_engine.render.raster import LEFT_COLOR, RIGHT_COLOR, render_pose
from pgt2m_engine.motion.skeleton import JOINT_INDEX, PARENTS, REST_OFFSETS

J = JOINT_INDEX
REST = rest_positions(REST_OFFSETS, PARENTS)
REST_POSE_POSITIONS = pose_positions(encode_pose(np.tile([1.0, 0.0, 0.0, 0.0], (22, 1))))


def synthetic_landmarks(joints: np.ndarray) -> dict[str, np.ndarray]:
    """BlazePose-like landmarks (our frame) for SMPL joints ``(22, 3)`` facing -Y."""
    lm = {n: joints[J[n]] for n in ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
                                      "right_wrist", "left_knee", "right_knee", "left_ankle", "right_ankle")}
    lm["left_foot_index"], lm["right_foot_index"] = joints[J["left_foot"]], joints[J["right_foot"]]
    hip_mid = (joints[J["left_hip"]] + joints[J["right_hip"]]) / 2
    lm["left_hip"] = hip_mid + 1.6 * (joints[J["left_hip"]] - hip_mid)  # BlazePose's hips sit wider
    lm["right_hip"] = hip_mid + 1.6 * (joints[J["right_hip"]] - hip_mid)
    lm["left_ear"] = joints[J["head"]] + (0.07, 0.0, 0.0)
    lm["right_ear"] = joints[J["head"]] - (0.07, 0.0, 0.0)
    lm["nose"] = joints[J["head"]] + (0.0, -0.1, 0.0)
    return lm


def to_camera(lm: dict[str, np.ndarray], hidden: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """``(33, 3)`` landmarks in BlazePose's camera axes, hip-centred, and their visibility."""
    points, vis = np.zeros((33, 3)), np.ones(33)
    for name, p in lm.items():
        points[LANDMARK_INDEX[name]] = p
    for name in hidden:
        vis[LANDMARK_INDEX[name]] = 0.1
    points -= (points[LANDMARK_INDEX["left_hip"]] + points[LANDMARK_INDEX["right_hip"]]) / 2
    back = np.linalg.inv(to_world(np.eye(3)))  # rows of to_world(eye) are the images of the axes
    return points @ back, vis


def test_camera_axes_become_ours():
    # BlazePose: x right in the image, y down, z away from the camera -> X, -Z, +Y.
    assert np.allclose(to_world(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])), [[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert np.isclose(np.linalg.det(to_world(np.eye(3))), 1.0)  # a rotation: left stays left


def test_rest_pose_landmarks_give_the_rest_pose():
    fit = pose_from_landmarks(*to_camera(synthetic_landmarks(REST)))
    assert fit.pose.shape == (132,) and fit.positions.shape == (22, 3) and fit.landmarks.shape == (33, 3)
    assert fit.guessed == ()
    assert np.abs(fit.positions - REST_POSE_POSITIONS).max() < 0.01


def test_raised_left_arm_is_left_and_up_whichever_way_the_body_faces():
    joints = REST.copy()
    joints[J["left_elbow"]] = joints[J["left_shoulder"]] + (0.0, 0.0, 0.25)
    joints[J["left_wrist"]] = joints[J["left_elbow"]] + (0.0, 0.0, 0.24)
    fit = pose_from_landmarks(*to_camera(synthetic_landmarks(joints)))
    p = fit.positions
    assert p[J["left_wrist"], 2] > p[J["head"], 2] + 0.2
    assert p[J["left_wrist"], 0] > 0.1 and p[J["right_wrist"], 0] < -0.4  # left on +X; right arm still out
    # turned 90 degrees to the camera: the same pose (heading removed)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    turned = pose_from_landmarks(*to_camera({n: v @ turn.T for n, v in synthetic_landmarks(joints).items()}))
    assert np.abs(turned.positions - p).max() < 1e-4


def test_hidden_legs_and_arm_hang_straight_down():
    joints = REST.copy()
    lm = synthetic_landmarks(joints)
    lm["left_knee"] = lm["left_knee"] + (0.5, -0.3, 0.6)  # a wild guess, to be ignored
    hidden = ("left_knee", "left_ankle", "left_foot_index", "right_knee", "right_ankle", "right_foot_index",
              "left_elbow", "left_wrist")
    fit = pose_from_landmarks(*to_camera(lm, hidden))
    p = fit.positions
    assert set(fit.guessed) == {"left_knee", "left_ankle", "left_foot", "right_knee", "right_ankle", "right_foot",
                                "left_elbow", "left_wrist"}
    assert np.abs(p[[J["left_knee"], J["left_ankle"]], :2] - p[J["left_hip"], :2]).max() < 1e-6
    assert np.abs(p[[J["left_elbow"], J["left_wrist"]], :2] - p[J["left_shoulder"], :2]).max() < 1e-6
    assert p[J["left_wrist"], 2] < p[J["left_shoulder"], 2] - 0.4
    assert p[J["left_foot"], 1] < p[J["left_ankle"], 1] - 0.1  # the foot rests flat, pointing forward (-Y)
    assert np.abs(p[J["right_wrist"]] - REST_POSE_POSITIONS[J["right_wrist"]]).max() < 0.01


def test_missing_mediapipe_says_which_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # makes `import mediapipe` raise ImportError
    with pytest.raises(Pgt2mError, match=r"pip install 'pgt2m\[images\]'"):
        PoseDetector()


# --- mediapipe on a real photograph -------------------------------------------------------------


@pytest.fixture(scope="module")
def photo() -> Path:
    """scikit-image's astronaut (Eileen Collins, NASA, public domain): a portrait, legs out of frame."""
    data = pytest.importorskip("skimage.data", reason="scikit-image, which ships the test photograph, is not installed")
    path = Path(data.__file__).parent / "astronaut.png"
    if not path.is_file():
        pytest.skip(f"{path} is not in this scikit-image")
    return path


@pytest.fixture(scope="module")
def detector():
    pytest.importorskip("mediapipe", reason="the images extra (mediapipe) is not installed")
    with PoseDetector() as d:
        yield d


@pytest.fixture(scope="module")
def encoder():
    pytest.importorskip("onnxruntime")
    pytest.importorskip("tokenizers")
    from pgt2m_engine.text.encoder import get_encoder

    return get_encoder()


def test_photo_pose_has_left_and_right_on_their_sides(detector, photo):
    fit = detector.detect(photo)
    assert fit.pose.shape == (132,) and np.isfinite(fit.pose).all()
    lm = fit.landmarks  # she faces the camera: her left is on the image's right, +X
    assert lm[LANDMARK_INDEX["left_wrist"], 0] > lm[LANDMARK_INDEX["right_wrist"], 0] + 0.1
    assert lm[LANDMARK_INDEX["nose"], 2] > lm[LANDMARK_INDEX["left_hip"], 2] + 0.3  # Z up
    p = fit.positions
    assert p[J["left_wrist"], 0] > p[J["right_wrist"], 0] + 0.2
    assert p[J["left_elbow"], 0] > 0 > p[J["right_elbow"], 0]
    assert p[J["head"], 2] == p[:, 2].max()
    assert {"left_knee", "right_knee"} <= set(fit.guessed)  # a portrait: the legs are guessed (hanging)
    assert p[J["left_wrist"], 2] < p[J["left_shoulder"], 2] - 0.3  # arms down, as in the photo

    thumb = render_pose(p, size=(128, 128), view="front")  # front view: the body's left on the right
    assert thumb.shape == (128, 128, 4)
    cols = np.arange(128)[None, :].repeat(128, axis=0)
    r, b = thumb[..., 0].astype(int), thumb[..., 2].astype(int)
    left, right = b > r + 80, r > b + 80  # the left side is drawn blue, the right orange (shaded)
    assert LEFT_COLOR[2] > LEFT_COLOR[0] + 80 and RIGHT_COLOR[0] > RIGHT_COLOR[2] + 80
    assert left.sum() > 50 and right.sum() > 50
    assert cols[left].mean() > cols[right].mean() + 5


def test_blank_image_has_no_person(detector, tmp_path):
    write_png(tmp_path / "blank.png", np.full((240, 320, 4), 255, np.uint8))
    with pytest.raises(NoPersonError, match="no person found in blank.png"):
        detector.detect(tmp_path / "blank.png")
    (tmp_path / "broken.png").write_bytes(b"not an image")
    with pytest.raises(Pgt2mError, match="broken.png: not a readable image"):
        detector.detect(tmp_path / "broken.png")


def test_add_images_files_captioned_poses_in_the_overlay(detector, photo, encoder, tmp_path, monkeypatch, capsys):
    env_overlay = tmp_path / "env_user_poses.npz"
    monkeypatch.setenv("PGT2M_USER_POSES", str(env_overlay))  # never the real ~/.config
    images = tmp_path / "photos"
    images.mkdir()
    shutil.copy(photo, images / "astronaut.png")
    (images / "astronaut.txt").write_text("a person stands with arms down\nignored second line\n", encoding="utf-8")
    write_png(images / "empty.png", np.full((120, 160, 4), 255, np.uint8))
    (images / "empty.txt").write_text("a person waves\n", encoding="utf-8")
    shutil.copy(photo, images / "uncaptioned.PNG")
    (images / "notes.md").write_text("not an image", encoding="utf-8")
    overlay = tmp_path / "user_poses.npz"

    results = add_images(images, user_poses=overlay)
    assert [(r.file, r.index) for r in results] == [("astronaut.png", 0), ("empty.png", None), ("uncaptioned.PNG", None)]
    assert results[0].text == "a person stands with arms down"
    assert "no person found in empty.png" in results[1].reason
    assert "no caption file uncaptioned.txt and no text given" in results[2].reason
    stored = read_user_poses(overlay, encoder.encoder_id)
    assert stored.texts == ["a person stands with arms down"] and stored.sources == ["image:astronaut.png"]
    assert np.allclose(stored.poses[0], detector.detect(photo).pose, atol=1e-6)
    assert np.allclose(stored.embeddings[0], encoder.encode(["a person stands with arms down"])[0], atol=1e-6)
    assert not env_overlay.exists()

    # the command line: --text for the uncaptioned image, the default overlay ($PGT2M_USER_POSES)
    parser = argparse.ArgumentParser()
    register_add_images(parser.add_subparsers())
    args = parser.parse_args(["add-images", str(images), "--text", "a person stands"])
    assert args.func(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith('astronaut.png: pose 0 "a person stands with arms down" (not visible, guessed: ')
    assert "left leg" in lines[0] and "right leg" in lines[0]
    assert lines[1] == "empty.png: skipped (no person found in empty.png)"
    assert lines[2].startswith('uncaptioned.PNG: pose 1 "a person stands"')
    assert read_user_poses(env_overlay, encoder.encoder_id).sources == ["image:astronaut.png", "image:uncaptioned.PNG"]


def test_add_images_bad_input(detector, encoder, tmp_path):
    with pytest.raises(Pgt2mError, match="not a directory"):
        add_images(tmp_path / "missing", text="a person waves", user_poses=tmp_path / "u.npz")
    with pytest.raises(Pgt2mError, match="no .jpg/.jpeg/.png images"):
        add_images(tmp_path, text="a person waves", user_poses=tmp_path / "u.npz")
    write_png(tmp_path / "empty.png", np.full((64, 64, 4), 255, np.uint8))
    parser = argparse.ArgumentParser()
    register_add_images(parser.add_subparsers())
    args = parser.parse_args(["add-images", str(tmp_path), "--text", "a person waves", "--user-poses", str(tmp_path / "u.npz")])
    with pytest.raises(Pgt2mError, match="no pose added"):
        args.func(args)
    assert not (tmp_path / "u.npz").exists()
