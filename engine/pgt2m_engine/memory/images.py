"""Guide poses from photographs: BlazePose 3D landmarks -> SMPL-22 joints -> IK -> ``d_p``.

MediaPipe's BlazePose (the optional ``images`` extra, mediapipe 0.10.21, the last release with
``mp.solutions.pose``) finds one person in an image and gives 33 world landmarks in metres,
centred between the hips, in camera axes: x to the image's right, y down, z away from the camera
(a nearer point has a smaller z; checked on photographs). That is a right-handed frame, turned
into ours (Z up, the camera looking along +Y as Blender's front view does) by a proper rotation,
so the person's own left (BlazePose's ``left_*`` landmarks) stays their left, on +X when they
face the camera.

The SMPL joints are built from the landmarks (:func:`smpl_joints`); the IK fit
(:func:`ik.solve_rotations` on the canonical rest offsets) only uses bone directions, so the
photo's body proportions do not matter. Limitations: up is the camera's up (a tilted camera
gives a leaning pose); no spine curvature, hand or head twist can be read from landmarks, so the
spine is straight and wrists and head keep their rest orientation.

Joints BlazePose reports with visibility below ``VISIBLE`` (out of frame or occluded) are
guesses, so they are not used. In a leg or arm, from the first such joint on, the limb hangs
straight down in the world from its last visible joint, i.e. in the rest pose's leg shape (an arm
hangs rather than keeping the rest T-pose: a raised arm is an action a guide pose must not
invent); a hidden foot or head takes its rest orientation relative to the shin or neck. Rest
relative to a leaning pelvis would swing hidden legs out with the lean.
"""

from __future__ import annotations

import os
import sys
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import Pgt2mError
from ..motion.ik import solve_rotations
from ..limits import MAX_TEXT_BYTES, read_text
from ..motion.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS, REST_OFFSETS
from .pose import encode_pose, pose_positions
from ..text.stated_turns import without_circles

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
VISIBLE = 0.5  # BlazePose visibility below this is a guess (MediaPipe's own drawing uses 0.5)

LANDMARK_NAMES: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
    "left_foot_index", "right_foot_index",
)
LANDMARK_INDEX = {n: i for i, n in enumerate(LANDMARK_NAMES)}

# SMPL joints taken straight from one landmark.
_DIRECT = {
    "left_shoulder": "left_shoulder", "right_shoulder": "right_shoulder",
    "left_elbow": "left_elbow", "right_elbow": "right_elbow",
    "left_wrist": "left_wrist", "right_wrist": "right_wrist",
    "left_knee": "left_knee", "right_knee": "right_knee",
    "left_ankle": "left_ankle", "right_ankle": "right_ankle",
    "left_foot": "left_foot_index", "right_foot": "right_foot_index",
}
# Limbs as chains from a base joint: from the first hidden joint after the base, they hang down.
_LIMBS: tuple[tuple[str, ...], ...] = (
    ("left_hip", "left_knee", "left_ankle", "left_foot"),
    ("right_hip", "right_knee", "right_ankle", "right_foot"),
    ("left_shoulder", "left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow", "right_wrist"),
)
# Hidden or hanging joints whose parent then takes its rest rotation (a flat foot, an upright head).
_REST_PARENT = {"left_foot": "left_ankle", "right_foot": "right_ankle", "head": "neck"}

# Canonical heights (above the pelvis, in the rest pose) that place the spine joints along the
# hip-to-shoulder line; the SMPL pelvis sits _HIP_DROP above the hip joints.
_REST = {n: REST_OFFSETS[JOINT_INDEX[n]] for n in JOINT_NAMES}
_HIP_DROP = -_REST["left_hip"][2]
_HIP_HALF_WIDTH = _REST["left_hip"][0]
_SPINE_HEIGHT = {
    "spine1": _REST["spine1"][2],
    "spine2": _REST["spine1"][2] + _REST["spine2"][2],
    "spine3": _REST["spine1"][2] + _REST["spine2"][2] + _REST["spine3"][2],
}
_SHOULDER_HEIGHT = _SPINE_HEIGHT["spine3"] + _REST["left_collar"][2] + _REST["left_shoulder"][2]

# BlazePose camera axes (x right, y down, z away from the camera) -> ours: X = x, Y = z, Z = -y.
_FROM_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


class NoPersonError(Pgt2mError):
    """BlazePose found no person in an image."""


@dataclass(frozen=True)
class ImagePose:
    """One person's pose read from an image.

    ``pose (132,)``: the guide pose ``d_p``. ``positions (22, 3)``: its joints on the canonical
    skeleton (facing -Y, lowest sole on z = 0), what a thumbnail draws. ``visibility (22,)``: how
    sure BlazePose was of the landmarks each joint was built from, in [0, 1]. ``landmarks (33, 3)``:
    BlazePose's world landmarks in our frame (metres, Z up, centred between the hips, the camera
    looking along +Y). ``guessed``: the joints placed by the fallback for hidden joints (module doc).
    """

    pose: np.ndarray
    positions: np.ndarray
    visibility: np.ndarray
    landmarks: np.ndarray
    guessed: tuple[str, ...]


def to_world(camera_points: np.ndarray) -> np.ndarray:
    """BlazePose world landmarks ``(..., 3)`` (x right, y down, z away from the camera) in our frame."""
    return np.asarray(camera_points, dtype=np.float64) @ _FROM_CAMERA.T


def smpl_joints(landmarks: np.ndarray, visibility: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SMPL-22 joint positions from BlazePose landmarks in our frame.

    Args:
        landmarks: ``(33, 3)`` world landmarks (metres, Z up).
        visibility: ``(33,)`` their visibility in [0, 1].

    Returns:
        ``positions (22, 3)`` and ``visibility (22,)`` (the least visibility among each joint's sources).
    """
    lm = {n: landmarks[i] for n, i in LANDMARK_INDEX.items()}
    vis = {n: float(visibility[i]) for n, i in LANDMARK_INDEX.items()}
    hip_mid = (lm["left_hip"] + lm["right_hip"]) / 2
    shoulder_mid = (lm["left_shoulder"] + lm["right_shoulder"]) / 2
    trunk = shoulder_mid - hip_mid
    up = trunk / max(np.linalg.norm(trunk), 1e-9)
    scale = np.linalg.norm(trunk) / (_HIP_DROP + _SHOULDER_HEIGHT)  # this body's metres per canonical metre

    shoulders = lm["left_shoulder"] - lm["right_shoulder"]
    across = _unit(shoulders - up * np.dot(shoulders, up))

    out: dict[str, np.ndarray] = {}
    out["pelvis"] = hip_mid + up * _HIP_DROP * scale
    # BlazePose hip landmarks sit wider than SMPL's hip joints: keep their line, at SMPL's width.
    # Hidden hips (a portrait) are a guess: then the pelvis turns with the shoulders.
    hips_seen = min(vis["left_hip"], vis["right_hip"]) >= VISIBLE
    hip_across = _unit(lm["left_hip"] - lm["right_hip"]) if hips_seen else across
    out["left_hip"] = hip_mid + hip_across * _HIP_HALF_WIDTH * scale
    out["right_hip"] = hip_mid - hip_across * _HIP_HALF_WIDTH * scale
    shoulder_line = shoulder_mid - out["pelvis"]
    for name, height in _SPINE_HEIGHT.items():
        out[name] = out["pelvis"] + shoulder_line * height / _SHOULDER_HEIGHT
    # Neck and collars: the canonical offsets from spine3, in the upper torso's own frame, so a
    # shrug shows as the collar-to-shoulder bones turning up.
    torso = np.stack([across, np.cross(up, across), up], axis=1)  # columns: rest X, Y, Z
    for name in ("neck", "left_collar", "right_collar"):
        out[name] = out["spine3"] + torso @ _REST[name] * scale
    out["head"] = (lm["left_ear"] + lm["right_ear"]) / 2  # SMPL's head joint is at the skull base, between the ears
    for joint, landmark in _DIRECT.items():
        out[joint] = lm[landmark]

    torso_vis = min(vis[n] for n in ("left_hip", "right_hip", "left_shoulder", "right_shoulder"))
    joint_vis = {n: torso_vis for n in ("spine1", "spine2", "spine3", "neck", "left_collar", "right_collar")}
    joint_vis.update({n: min(vis["left_hip"], vis["right_hip"]) for n in ("pelvis", "left_hip", "right_hip")})
    joint_vis["head"] = max(vis["nose"], vis["left_ear"], vis["right_ear"])
    joint_vis.update({joint: vis[landmark] for joint, landmark in _DIRECT.items()})
    return np.stack([out[n] for n in JOINT_NAMES]), np.array([joint_vis[n] for n in JOINT_NAMES])


def pose_from_landmarks(camera_landmarks: np.ndarray, visibility: np.ndarray) -> ImagePose:
    """Fit the canonical skeleton to BlazePose world landmarks.

    Args:
        camera_landmarks: ``(33, 3)`` ``pose_world_landmarks`` in BlazePose's camera axes.
        visibility: ``(33,)`` their visibility.
    """
    landmarks = to_world(camera_landmarks)
    target, joint_vis = smpl_joints(landmarks, np.asarray(visibility, dtype=np.float64))
    guessed = [n for n in _REST_PARENT if joint_vis[JOINT_INDEX[n]] < VISIBLE]
    for chain in _LIMBS:
        hidden = [k for k in range(1, len(chain)) if joint_vis[JOINT_INDEX[chain[k]]] < VISIBLE]
        for name in chain[hidden[0]:] if hidden else ():
            j = JOINT_INDEX[name]
            target[j] = target[PARENTS[j]] - (0.0, 0.0, np.linalg.norm(REST_OFFSETS[j]))
            guessed.append(name)
    rotations = solve_rotations(target[None], REST_OFFSETS, PARENTS)[0]
    for name, parent in _REST_PARENT.items():
        if name in guessed:
            rotations[JOINT_INDEX[parent]] = (1.0, 0.0, 0.0, 0.0)
    pose = encode_pose(rotations)
    return ImagePose(pose, pose_positions(pose), joint_vis, landmarks, tuple(n for n in JOINT_NAMES if n in guessed))


class PoseDetector:
    """BlazePose (full model) on still images; reuse one for many images, then ``close()``."""

    def __init__(self) -> None:
        # The native libraries log setup chatter and a non-square-image notice to stderr, bypassing Python.
        with _native_stderr_muted():
            try:
                import cv2
                import mediapipe as mp
            except ImportError as exc:
                raise Pgt2mError(
                    f"reading poses from images needs {exc.name}: install the images extra: pip install 'pgt2m[images]'"
                ) from None
            self._cv2 = cv2
            with warnings.catch_warnings():  # mediapipe's own use of a protobuf API that protobuf 6 deprecates
                warnings.simplefilter("ignore", DeprecationWarning)
                try:
                    self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1)
                except AttributeError as exc:  # seen with protobuf 7, which dropped FieldDescriptor.label
                    raise Pgt2mError(f"mediapipe cannot start with this protobuf ({exc}): install protobuf<7") from None
            self._pose.process(np.zeros((64, 64, 3), np.uint8))  # its graph opens (and logs) in threads: wait for it

    def close(self) -> None:
        self._pose.close()

    def __enter__(self) -> "PoseDetector":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read_rgb(self, path: Path) -> np.ndarray:
        """The image at ``path`` as ``(H, W, 3)`` uint8 RGB (grey and RGBA images converted)."""
        # imdecode from bytes: cv2.imread cannot open non-ASCII paths on Windows
        try:
            data = np.fromfile(path, dtype=np.uint8)
        except OSError as exc:
            raise Pgt2mError(f"{path}: cannot read it ({exc.strerror or exc})") from None
        bgr = self._cv2.imdecode(data, self._cv2.IMREAD_COLOR) if data.size else None
        if bgr is None:
            raise Pgt2mError(f"{path.name}: not a readable image")
        return self._cv2.cvtColor(bgr, self._cv2.COLOR_BGR2RGB)

    def detect(self, path: str | os.PathLike) -> ImagePose:
        """The pose of the person in the image at ``path``; raises NoPersonError if there is none."""
        path = Path(path)
        rgb = self.read_rgb(path)
        with _native_stderr_muted():
            found = self._pose.process(rgb).pose_world_landmarks
        if found is None:
            raise NoPersonError(f"no person found in {path.name}")
        marks = found.landmark
        return pose_from_landmarks(np.array([[m.x, m.y, m.z] for m in marks]), np.array([m.visibility for m in marks]))


@contextmanager
def _native_stderr_muted() -> Iterator[None]:
    """Send file descriptor 2 to the null device meanwhile (Python exceptions still propagate)."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all (a windowed app): nothing to mute
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-9)


@dataclass(frozen=True)
class AddedImage:
    """What ``add_images`` did with one image: filed ``fit`` under ``text`` as overlay pose
    ``index``, or skipped it for ``reason``."""

    file: str
    text: str | None = None
    index: int | None = None
    fit: ImagePose | None = None
    reason: str | None = None


def caption_for(image: Path) -> str | None:
    """The first line of the caption file ``<image stem>.txt`` beside ``image``, if there is one."""
    caption = image.with_suffix(".txt")
    if not caption.is_file():
        return None
    lines = read_text(caption, MAX_TEXT_BYTES, "caption file").splitlines()  # the gate: no FIFO, a size cap
    return lines[0].strip() if lines else ""


def add_images(
    directory: str | os.PathLike, text: str | None = None, user_poses: str | os.PathLike | None = None
) -> list[AddedImage]:
    """File the pose of each image in ``directory`` in the user overlay, in file-name order.

    Each image (.jpg, .jpeg, .png) goes under its caption file's first line, else under ``text``;
    one with neither, no person, or unreadable is skipped with the reason. ``user_poses``: the
    overlay file (default :func:`overlay.user_poses_path`). Raises Pgt2mError if ``directory``
    holds no image, or mediapipe or the text encoder is missing.
    """
    from ..text.encoder import get_encoder
    from .overlay import add_user_pose, user_poses_path

    directory = Path(directory)
    if not directory.is_dir():
        raise Pgt2mError(f"{directory}: not a directory")
    images = sorted(p for p in directory.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not images:
        raise Pgt2mError(f"{directory}: no {'/'.join(IMAGE_SUFFIXES)} images in it")
    text = text.strip() if text else None
    encoder = get_encoder()  # before the slow detection, so a missing encoder fails at once
    target = Path(user_poses) if user_poses is not None else user_poses_path()
    results = []
    with PoseDetector() as detector:
        for image in images:
            try:
                key = caption_for(image) or text
                if not key:
                    raise Pgt2mError(f"no caption file {image.with_suffix('.txt').name} and no text given")
                fit = detector.detect(image)
            except Pgt2mError as exc:  # no text, no person, unreadable: this image only
                results.append(AddedImage(image.name, reason=str(exc)))
                continue
            embedding = encoder.encode([without_circles(key)])[0]  # filed as generation reads its text
            index = add_user_pose(target, key, embedding, fit.pose, f"image:{image.name}", encoder.encoder_id)
            results.append(AddedImage(image.name, key, index, fit))
    return results
