"""What the animator's scene gives a generation besides the prompt, read on the main thread into
the engine's :class:`~pgt2m_engine.control.constraints.Constraints`: the rig's pose at the start frame (a
clip that continues the previous one), the poses the animator keyed (in-betweening), a curve
the root walks along.

Everything is taken in the rig's armature space, the clip's world frame when it is baked, and on
a mapped rig through its bone map with the root path's leg-length scaling undone, so a key read
here and baked back lands where it was.
"""

from __future__ import annotations

import bpy
import numpy as np

from pgt2m_engine.motion.clip import GENERATED_FPS
from pgt2m_engine.control.trajectory import ConstraintError, GroundPath
from pgt2m_engine.control.constraints import Constraints
from pgt2m_engine.control.keys import Key
from pgt2m_engine.motion.skeleton import JOINT_NAMES, REST_OFFSETS

from . import actions, bake, onto_rig


def _to_clip(obj: bpy.types.Object, points: np.ndarray, scale_root: bool) -> np.ndarray:
    """Armature-space points ``(N, 3)`` where the pelvis head would be -> clip positions ``(N, 3)``."""
    bone_map = bake.rig_bone_map(obj)
    if bone_map is None:
        return points
    rest_head = np.array(tuple(obj.data.bones[bone_map["pelvis"]].head_local))
    pts = bake.joint_points(obj, bone_map)
    return np.array([onto_rig.clip_root(p - rest_head, REST_OFFSETS, pts, scale_root) for p in points])


def pose_key(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph, frame: int, scale_root: bool) -> Key:
    """The rig's evaluated pose and root position now, as a key at clip ``frame``."""
    bone_map = bake.rig_bone_map(obj)
    pelvis = JOINT_NAMES[0] if bone_map is None else bone_map["pelvis"]
    head = np.array(tuple(obj.evaluated_get(depsgraph).pose.bones[pelvis].head))
    return Key(frame, bake.read_pose(obj, depsgraph), _to_clip(obj, head[None], scale_root)[0])


def keyed_frames(obj: bpy.types.Object) -> list[float]:
    """Scene frames where the rig's active action has a key on any bone, in order."""
    frames = set()
    for fc in actions.action_fcurves(obj):
        if fc.data_path.startswith("pose.bones"):
            co = np.empty(2 * len(fc.keyframe_points), np.float64)
            fc.keyframe_points.foreach_get("co", co)
            frames.update(co[0::2].tolist())
    return sorted(frames)


def rig_keys(context: bpy.types.Context, obj: bpy.types.Object, seconds: float, scale_root: bool) -> list[Key]:
    """The rig's keyed poses between the scene's start frame and ``seconds`` later, as keys on
    the clip's 20 fps frames (the scene's current frame is restored)."""
    scene = context.scene
    fps = bake.scene_fps(scene)
    start, current = scene.frame_start, (scene.frame_current, scene.frame_subframe)
    keys, taken = [], set()
    try:
        for f in keyed_frames(obj):
            at = round((f - start) * GENERATED_FPS / fps)
            if not 0 <= at < round(seconds * GENERATED_FPS) or at in taken:
                continue
            scene.frame_set(int(np.floor(f)), subframe=float(f - np.floor(f)))
            keys.append(pose_key(obj, context.evaluated_depsgraph_get(), at, scale_root))
            taken.add(at)
    finally:
        scene.frame_set(current[0], subframe=current[1])
    return keys


def curve_path(context: bpy.types.Context, curve: bpy.types.Object, obj: bpy.types.Object | None, scale_root: bool) -> GroundPath:
    """A curve object's evaluated points, in order, as a ground path in the rig's space (the
    world, without a rig)."""
    depsgraph = context.evaluated_depsgraph_get()
    ev = curve.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        co = np.empty(3 * len(mesh.vertices), np.float64)
        mesh.vertices.foreach_get("co", co)
    finally:
        ev.to_mesh_clear()
    if len(co) < 6:
        raise ConstraintError(f"curve '{curve.name}' has fewer than two points: draw a path with at least two")
    world = np.array(curve.matrix_world) @ np.c_[co.reshape(-1, 3), np.ones(len(co) // 3)].T
    if obj is None:
        return GroundPath(world[:2].T)
    local = (np.linalg.inv(np.array(obj.matrix_world)) @ world)[:3].T
    return GroundPath(_to_clip(obj, local, scale_root)[:, :2])


def scene_constraints(context: bpy.types.Context, settings, obj: bpy.types.Object | None) -> tuple[Constraints, list[str]]:
    """Constraints from the panel's switches (Continue, Use my keys, Path) and notes for the user."""
    keys, notes = [], []
    wants_rig = settings.continue_from_pose or settings.use_keys
    if wants_rig and obj is None:
        raise ConstraintError("'Continue from current pose' and 'Use my keys' need the rig: select its armature")
    if settings.use_keys:
        keys = rig_keys(context, obj, settings.seconds, settings.bake_scale_root)
        notes.append(f"{len(keys)} keyed poses of '{obj.name}' used" if keys else
                     f"'{obj.name}' has no keys in the clip's frames: nothing to pass through")
    before = None
    if settings.continue_from_pose:
        start, before = start_and_before(context, obj, settings.bake_scale_root)
        keys = [start] + [k for k in keys if k.frame != 0]
        if before is None and actions.action_fcurves(obj):
            notes.append(f"'{obj.name}' has no keys before the start frame in its action: the clip starts from "
                         "its pose, not its motion")
    path = curve_path(context, settings.path_object, obj, settings.bake_scale_root) if settings.path_object else None
    return Constraints(keys, path, before), notes


def start_and_before(context: bpy.types.Context, obj: bpy.types.Object, scale_root: bool) -> tuple[Key, Key | None]:
    """The rig's pose at the scene's start frame as the clip's start key, and its pose one
    generated frame (1/20 s) earlier, so the clip goes on at the velocity the rig arrives with;
    None where the rig's action has no key before the start frame (no action, or the clip baked
    there before, whose first key Blender holds backwards: that would read as standing still).
    The scene's current frame is restored."""
    scene = context.scene
    current = (scene.frame_current, scene.frame_subframe)
    earlier = scene.frame_start - bake.scene_fps(scene) / GENERATED_FPS
    moving = any(f < scene.frame_start for f in keyed_frames(obj))
    before = None
    try:
        scene.frame_set(scene.frame_start)
        start = pose_key(obj, context.evaluated_depsgraph_get(), 0, scale_root)
        if moving:
            scene.frame_set(int(np.floor(earlier)), subframe=float(earlier - np.floor(earlier)))
            before = pose_key(obj, context.evaluated_depsgraph_get(), -1, scale_root)
    finally:
        scene.frame_set(current[0], subframe=current[1])
    return start, before
