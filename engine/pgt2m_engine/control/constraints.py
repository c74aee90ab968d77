"""What a user fixes about a motion besides its text: keyed poses (a start pose, an animator's
keys), the velocity a continued motion arrives with, and a ground path. :class:`Constraints` is
checked once, before sampling, and applied to every x0 estimate inside the sampling loop (poses
by imputation, the root by projection).

A path file (``--path FILE.json``) is ``{"points": [[x, y], ...], "times": [t, ...]}``: world
metres, Z up as in Blender, ``times`` (seconds, optional) when the root passes each point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..motion.clip import GENERATED_FPS, MotionClip
from ..motion.clip_ops import carry_momentum
from .trajectory import START_HEADING, ConstraintError, GroundPath, Placement, RootKey, close_loop, fit_root, follow_path
from ..motion.features import HEIGHT_AND_ROTATIONS, ROTATION_FEATURES
from .keys import MAX_ROOT_SPEED, Key, check_keys, key_features, key_warnings, root_keys
from ..limits import MAX_EXTENT_M, MAX_SECONDS, read_json, shown
from ..motion.rotations import axis_angle_from_quat, qconj, qmul
from ..sampling.guidance import PoseTarget
from ..motion.skeleton import NUM_JOINTS

HEIGHT = np.array([0])
MAX_PATH_POINTS = 100_000
PATH_START_GAP = 0.3  # m between a start pose and the start of a path that is worth a warning
CARRY_FRAMES = 10  # a continued motion's velocity fades into the new clip's own over 0.5 s
# a pose before the start farther than this in 1/20 s is a cut or a jump, not motion to carry on
MAX_CARRY_STEP_M = MAX_ROOT_SPEED / GENERATED_FPS
MAX_CARRY_TURN = 0.5  # radians one joint turns in 1/20 s


def load_path(path: str) -> GroundPath:
    """A ground path from its JSON file (module docstring); one line naming the file on error."""
    data = read_json(path, "path")
    where = shown(path)
    if not isinstance(data, dict) or not isinstance(data.get("points"), list):
        raise ConstraintError(f"{where}: expected an object with \"points\": [[x, y], ...]")
    points, times = data["points"], data.get("times")
    if times is not None and not isinstance(times, list):
        raise ConstraintError(f"{where}: \"times\" must be a list of seconds, one per point")
    if len(points) > MAX_PATH_POINTS:
        raise ConstraintError(f"{where}: {len(points)} points; the limit is {MAX_PATH_POINTS}")
    if len(points) < 2:
        raise ConstraintError(f"{where}: a path needs at least two points, got {len(points)}")
    xy = _numbers(points, "points", MAX_EXTENT_M, "m from the origin", where)
    t = None if times is None else _numbers(times, "times", MAX_SECONDS, "s", where)
    try:
        return GroundPath(xy, t)
    except ConstraintError as exc:
        raise ConstraintError(f"{where}: {exc}") from None


def _numbers(value: list, field: str, limit: float, unit: str, where: str) -> np.ndarray:
    """A path file's ``points`` (``[x, y]`` pairs) or ``times`` as float64: JSON numbers (not
    booleans or text) within ``limit``, else one line naming the field."""
    pairs = field == "points"
    rows = value if pairs else [[v] for v in value]
    if not all(isinstance(r, list) and len(r) == (2 if pairs else 1)
               and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in r) for r in rows):
        raise ConstraintError(f"{where}: \"{field}\" must be {'[x, y] pairs of ' if pairs else ''}numbers")
    try:
        arr = np.array(value, dtype=np.float64)
    except OverflowError:  # a JSON integer of hundreds of digits
        arr = np.array([np.inf])
    if arr.size and not np.max(np.abs(arr)) <= limit:
        raise ConstraintError(f"{where}: \"{field}\" reaches {np.max(np.abs(arr)):g}; the limit is {limit:g} {unit}")
    return arr


@dataclass
class Constraints:
    """Keys (frames at 20 fps) and an optional ground path. With a path, the path places the
    root on the ground and keys fix the body pose and the root height only. ``before``: the pose
    one frame before a start pose (the motion the clip continues), so the clip leaves the start
    pose at the velocity that motion arrived with (``clip_ops.carry_momentum``)."""

    keys: list[Key] = field(default_factory=list)
    path: GroundPath | None = None
    before: Key | None = None

    def check(self, n_frames: int, loop: bool, in_place: bool) -> None:
        """One line for constraints that cannot apply to a clip of ``n_frames``."""
        check_keys(self.keys, n_frames)
        b = self.before
        if b is not None and (self._start is None or b.rotations is None or b.root is None
                              or np.shape(b.rotations) != (NUM_JOINTS, 4) or np.shape(b.root) != (3,)):
            raise ConstraintError("the pose before the start needs a start pose (a key at frame 0 with its position) "
                                  f"and a pose ({NUM_JOINTS}, 4) and position (3,) of its own")
        if loop and (self.keys or self.path is not None):
            raise ConstraintError("a loop cannot also have keys, a start pose or a path: it has no fixed start or end")
        if self.path is not None:
            if in_place:
                raise ConstraintError("--in-place removes the root motion that --path asks for: give one of them")
            end = (n_frames - 1) / GENERATED_FPS
            if self.path.times is not None and self.path.times[-1] > end + 1e-6:
                raise ConstraintError(f"the path's last point is at {self.path.times[-1]:g} s, after the clip ends ({end:g} s)")

    def warnings(self) -> list[str]:
        out = key_warnings(self.keys)
        if self.before is not None and self._carried is None:
            out.append("the pose before the start pose is too far from it for 1/20 s (a cut, not motion): the clip "
                       "starts from the pose alone")
        start = next((k for k in self.keys if k.frame == 0 and k.root is not None), None)
        if self.path is not None and start is not None:
            gap = float(np.linalg.norm(self.path.points[0] - start.root[:2]))
            if gap > PATH_START_GAP:
                out.append(f"the path starts {gap:.2f} m from the start pose: the root jumps to it at the first frame")
        return out

    def pose_targets(self, normalise: Callable[[np.ndarray, slice | np.ndarray], np.ndarray]) -> list[PoseTarget]:
        """Imputation targets for the keyed poses (and root heights), in the model's units."""
        out = []
        for key, values in zip(self.keys, key_features(self.keys)):
            if key.rotations is None:
                cols = HEIGHT
            elif key.root is None:
                cols = ROTATION_FEATURES
            else:
                cols = HEIGHT_AND_ROTATIONS
            out.append(PoseTarget(key.frame, normalise(values[cols], cols), cols))
        return out

    @cached_property
    def _root_keys(self) -> list[RootKey]:
        return root_keys(self.keys)

    @property
    def _start(self) -> Key | None:
        return next((k for k in self.keys if k.frame == 0 and k.rotations is not None and k.root is not None), None)

    @cached_property
    def _carried(self) -> tuple[Key, int] | None:
        """The pose before the start and the frames its velocity fades over, where there is one
        to carry: not a jump away from the start pose, and room before the next key."""
        start, before = self._start, self.before
        if before is None or start is None:
            return None
        step = float(np.linalg.norm(start.root - before.root))
        turn = float(np.linalg.norm(axis_angle_from_quat(qmul(start.rotations, qconj(before.rotations))), axis=-1).max())
        frames = min([CARRY_FRAMES] + [k.frame for k in self.keys if k.frame > 0])
        return (before, frames) if step <= MAX_CARRY_STEP_M and turn <= MAX_CARRY_TURN and frames >= 2 else None

    def carry(self, clip: MotionClip) -> MotionClip:
        """The decoded ``clip`` leaving its start pose at the velocity of the motion before it
        (unchanged where there is none to carry), faded out by the next key."""
        if self._carried is None:
            return clip
        before, frames = self._carried
        return carry_momentum(clip, before.rotations, before.root, frames)

    def fit(self, features: np.ndarray, loop: bool) -> tuple[np.ndarray, Placement, float]:
        """Denormalised ``features (N, 140)`` with the root meeting the path or keyed positions,
        where decoding starts, and how far (m) the motion runs past the path's end."""
        if self.path is not None:
            return follow_path(features, self.path, GENERATED_FPS)
        if self._root_keys:
            f, placement = fit_root(features, self._root_keys)
            return f, placement, 0.0
        return (close_loop(features) if loop else features), Placement(np.zeros(2), START_HEADING), 0.0

    def fixes_height(self) -> bool:
        """Whether keys give the root's height (then the motion is not moved onto the ground)."""
        return any(k.root is not None for k in self.keys)

    def provenance(self) -> dict:
        out = {}
        if self.keys:
            out["keys"] = len(self.keys)
        if self.path is not None:
            out["path_points"] = len(self.path.points)
        if self._carried is not None:
            out["carries_velocity"] = True
        return out
