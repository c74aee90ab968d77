"""Operators: thin wrappers that check input, call ``state``/``bake`` and report in one line.

Bad input never raises out of an operator: it ends in ``self.report({'ERROR'}, ...)`` and
``{'CANCELLED'}``, which is what a user (and ``bpy.ops`` in a script) sees.
"""

import random

import bpy
from bpy.props import IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from pgt2m_engine.clip import load_clip, save_clip
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.generate import Settings
from pgt2m_engine.text.split import clean_prompt

from . import bake, preferences, previews, state

POLL_SECONDS = 0.2


def _settings(context):
    return context.scene.pgt2m


def _one_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__


def _sub_action(op, context):
    """The sub-action the operator's ``sub_action`` index names, or None after reporting."""
    subs = _settings(context).sub_actions
    if not 0 <= op.sub_action < len(subs):
        op.report({"ERROR"}, f"no sub-action {op.sub_action}: press Split first ({len(subs)} sub-actions)")
        return None
    return subs[op.sub_action]


def fill_candidates(settings, index: int) -> None:
    """Replace sub-action ``index``'s candidate poses (and draw their thumbnails)."""
    sub = settings.sub_actions[index]
    guides = state.SESSION.candidates(sub.text, settings.seed, index, sub.draw, sub.cluster)
    sub.candidates.clear()
    for g in guides:
        item = sub.candidates.add()
        item.pose_id, item.cluster, item.source, item.text = g.pose_id, g.cluster, g.source, g.text
        previews.pose_icon(g.pose_id, g.pose)


def _redraw_sidebars() -> None:
    wm = bpy.context.window_manager
    for window in wm.windows if wm else ():
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class PGT2M_OT_split(bpy.types.Operator):
    """Split the prompt into sub-actions and offer guide poses for each"""

    bl_idname = "pgt2m.split"
    bl_label = "Split"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        settings = _settings(context)
        try:
            subs = state.SESSION.split(settings.prompt)
            settings.sub_actions.clear()
            for s in subs:
                item = settings.sub_actions.add()
                item.text, item.seconds, item.warning = s.text, s.seconds, s.warning or ""
            settings.split_prompt = settings.prompt
            settings.active_sub_action = 0
            for i in range(len(subs)):
                fill_candidates(settings, i)
        except Pgt2mError as exc:
            self.report({"ERROR"}, _one_line(exc))
            return {"CANCELLED"}
        for s in subs:
            if s.warning:
                self.report({"WARNING"}, s.warning)
        self.report({"INFO"}, f"{len(subs)} sub-action{'s' * (len(subs) != 1)}: " + " | ".join(s.text for s in subs))
        return {"FINISHED"}


class _SubActionOperator:
    sub_action: IntProperty(name="Sub-action", default=0, min=0)


class PGT2M_OT_another_pose(_SubActionOperator, bpy.types.Operator):
    """Offer other guide poses from the same cluster"""

    bl_idname = "pgt2m.another_pose"
    bl_label = "Another Pose"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        sub.draw += 1
        return _refill(self, context)


class PGT2M_OT_other_clusters(_SubActionOperator, bpy.types.Operator):
    """Offer guide poses from the next-nearest cluster of the pose memory"""

    bl_idname = "pgt2m.other_clusters"
    bl_label = "Other Clusters"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        sub.cluster = (sub.cluster + 1) % state.CLUSTER_CHOICES
        return _refill(self, context)


def _refill(op, context):
    try:
        fill_candidates(_settings(context), op.sub_action)
    except Pgt2mError as exc:
        op.report({"ERROR"}, _one_line(exc))
        return {"CANCELLED"}
    return {"FINISHED"}


class PGT2M_OT_pick_pose(_SubActionOperator, bpy.types.Operator):
    """Guide this sub-action with this pose (candidate -1 clears the pick)"""

    bl_idname = "pgt2m.pick_pose"
    bl_label = "Pick Pose"
    bl_options = {"REGISTER", "UNDO"}

    candidate: IntProperty(name="Candidate", default=0, min=-1)

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        if self.candidate == -1:
            sub.pick, sub.pick_source = -1, ""
            return {"FINISHED"}
        if not 0 <= self.candidate < len(sub.candidates):
            self.report({"ERROR"}, f"sub-action {self.sub_action} has {len(sub.candidates)} candidate poses, not {self.candidate + 1}")
            return {"CANCELLED"}
        cand = sub.candidates[self.candidate]
        sub.pick, sub.pick_source = cand.pose_id, cand.source
        return {"FINISHED"}


class PGT2M_OT_use_current_pose(_SubActionOperator, bpy.types.Operator):
    """Use the active armature's pose as this sub-action's guide and save it to your poses"""

    bl_idname = "pgt2m.use_current_pose"
    bl_label = "Use Current Pose"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            what = "nothing is active" if obj is None else f"'{obj.name}' is a {obj.type.lower()}, not an armature"
            self.report({"ERROR"}, f"select an SMPL-22 armature (or a Rigify, Mixamo or mapped rig) in the pose to use ({what})")
            return {"CANCELLED"}
        try:
            rotations = bake.read_pose(obj, context.evaluated_depsgraph_get())
            pose_id = state.SESSION.add_user_pose(sub.text, rotations, f"blender:{obj.name}")
            previews.pose_icon(pose_id, state.SESSION.guide(pose_id).pose)
        except (bake.BakeError, Pgt2mError) as exc:
            self.report({"ERROR"}, _one_line(exc))
            return {"CANCELLED"}
        sub.pick, sub.pick_source = pose_id, "user"
        self.report({"INFO"}, f"pose of '{obj.name}' saved as pose {pose_id} for '{sub.text}'")
        return {"FINISHED"}


def _generation_settings(settings) -> tuple[Settings, list[str]]:
    """Engine settings from the scene's, with the picks that still apply, and notes for the user."""
    notes = []
    picks = {i: s.pick for i, s in enumerate(settings.sub_actions) if s.pick >= 0} if settings.use_picks else {}
    if picks and settings.split_prompt.strip() != settings.prompt.strip():
        notes.append("the prompt changed since Split: picked poses are not used (press Split again)")
        picks = {}
    split_current = settings.split_prompt.strip() == settings.prompt.strip()
    durations = [s.seconds for s in settings.sub_actions] if split_current and len(settings.sub_actions) else None
    return Settings(seconds=settings.seconds, seed=settings.seed, steps=settings.steps,
                    guidance=settings.guidance, picks=picks, durations=durations), notes


def _finish(job: state.GenerationJob) -> tuple[str, str]:
    """Keep a finished job's clip for Bake/Save; returns (report level, one-line message)."""
    out = job.outcome
    if out.cancelled:
        return "WARNING", "generation cancelled"
    if out.error is not None:
        return "ERROR", out.error
    state.SESSION.last = out.result
    gs = job.settings
    state.SESSION.last_settings = {"seconds": gs.seconds, "steps": gs.steps, "guidance": gs.guidance,
                                   "sampler": gs.sampler, "picks": {str(k): v for k, v in gs.picks.items()}}
    clip = out.result.clip
    warned = f"; warning: {out.result.warnings[0]}" if out.result.warnings else ""
    return ("WARNING" if warned else "INFO",
            f"generated {clip.seconds:.1f} s ({len(clip.sub_actions)} sub-actions) in {out.seconds:.1f} s: press Bake{warned}")


def _poll_job():
    """Timer on the main thread: redraw the progress, apply the result once the worker is done."""
    job = state.current_job
    if job is None:
        return None
    _redraw_sidebars()
    if not job.done:
        return POLL_SECONDS
    state.current_job = None
    scene = bpy.data.scenes.get(job.scene_name)
    level, message = _finish(job)
    if scene is not None:
        scene.pgt2m.status = message
    print(f"PG-T2M {level.lower()}: {message}")  # a timer has no operator to report through
    return None


class PGT2M_OT_generate(bpy.types.Operator):
    """Generate a motion from the prompt (in the background; Bake puts it on an armature)"""

    bl_idname = "pgt2m.generate"
    bl_label = "Generate"

    def execute(self, context):
        settings = _settings(context)
        if state.current_job is not None:
            self.report({"ERROR"}, "a generation is already running: wait or press Cancel")
            return {"CANCELLED"}
        try:
            clean_prompt(settings.prompt)
            engine_settings, notes = _generation_settings(settings)
            engine_settings.check()
        except Pgt2mError as exc:
            self.report({"ERROR"}, _one_line(exc))
            return {"CANCELLED"}
        for note in notes:
            self.report({"WARNING"}, note)
        job = state.GenerationJob(state.SESSION, settings.prompt, engine_settings, context.scene.name)
        if bpy.app.background:
            # No event loop runs timers in background mode: scripts and tests get the result now.
            job.run()
            level, message = _finish(job)
            settings.status = message
            self.report({level}, message)
            return {"FINISHED"} if job.outcome.result is not None else {"CANCELLED"}
        state.current_job = job
        settings.status = "generating..."
        job.start()
        bpy.app.timers.register(_poll_job, first_interval=POLL_SECONDS)
        return {"FINISHED"}


class PGT2M_OT_cancel(bpy.types.Operator):
    """Stop the running generation"""

    bl_idname = "pgt2m.cancel"
    bl_label = "Cancel"

    def execute(self, context):
        if state.current_job is None:
            self.report({"WARNING"}, "no generation is running")
            return {"CANCELLED"}
        state.current_job.cancel()
        return {"FINISHED"}


class PGT2M_OT_random_seed(bpy.types.Operator):
    """Pick a random seed"""

    bl_idname = "pgt2m.random_seed"
    bl_label = "Random Seed"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        _settings(context).seed = random.randrange(0, 2**31 - 1)
        return {"FINISHED"}


def _bake_target(context):
    """(armature or None to create one, note for the user, error or None) from the selection.

    A selected non-armature (Blender's default Cube) is not an error: the motion goes onto a new
    SMPL armature and the user is told. A rig that is neither SMPL nor mappable is refused.
    """
    obj = context.active_object
    if obj is None or not obj.select_get():
        return None, None, None
    if obj.type == "MESH" and obj.parent is not None and obj.parent.type == "ARMATURE":
        obj = obj.parent  # the mannequin or a skinned character: bake onto its rig
    if obj.type != "ARMATURE":
        return None, f"'{obj.name}' is a {obj.type.lower()}, not an armature: baking onto a new SMPL armature", None
    try:
        bake.rig_bone_map(obj)
    except bake.BakeError as exc:
        return None, None, _one_line(exc)
    return obj, None, None


class PGT2M_OT_bake(bpy.types.Operator):
    """Bake the generated motion (or a clip file) onto the selected SMPL armature, or a new one"""

    bl_idname = "pgt2m.bake"
    bl_label = "Bake"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Clip file", subtype="FILE_PATH",
                             description="A .npz clip to bake instead of the last generated motion")

    def execute(self, context):
        settings = {}
        if self.filepath:
            try:
                clip = load_clip(bpy.path.abspath(self.filepath))
            except Pgt2mError as exc:
                self.report({"ERROR"}, _one_line(exc))
                return {"CANCELLED"}
        elif state.SESSION.last is not None:
            clip, settings = state.SESSION.last.clip, state.SESSION.last_settings
        else:
            self.report({"ERROR"}, "nothing to bake: press Generate first (or give a clip file)")
            return {"CANCELLED"}
        target, note, problem = _bake_target(context)
        if problem:
            self.report({"ERROR"}, problem)
            return {"CANCELLED"}
        if note:
            self.report({"WARNING"}, note)
        created = target is None
        if created:
            target = bake.create_smpl_armature(context, clip.rest_offsets, mannequin=False)
            level, body_note = bake.add_body(context, target, preferences.smpl_dir(context))
            self.report({level}, body_note)
        result = bake.bake_clip(target, clip, context.scene, settings)
        for note in result.notes:
            self.report({"WARNING"}, note)
        made = f" onto new armature '{target.name}'" if created else f" onto '{target.name}'"
        self.report({"INFO"}, f"baked '{result.action.name}'{made}, frames {result.frame_start}-{result.frame_end}")
        return {"FINISHED"}


def active_rig(context):
    """The active armature, or the armature a selected skinned mesh (the body) belongs to."""
    obj = context.active_object
    if obj is not None and obj.type == "MESH" and obj.parent is not None and obj.parent.type == "ARMATURE":
        obj = obj.parent
    return obj if obj is not None and obj.type == "ARMATURE" else None


def restore_settings(settings, stored: dict) -> list[str]:
    """Put a baked action's generation settings back into the scene's, so Generate repeats it.

    Returns notes for what could not be restored. The sub-actions come back as Split made them
    (``split_prompt`` set, so the picks apply); their candidate lists are refilled by the caller.
    """
    notes = []
    settings.prompt, settings.seconds, settings.seed = stored["prompt"], stored["seconds"], stored["seed"]
    missing = [k for k in ("guidance", "steps") if stored[k] is None]
    if stored["guidance"] is not None:
        settings.guidance = float(stored["guidance"])
    if stored["steps"] is not None:
        settings.steps = int(stored["steps"])
    if missing:
        notes.append(f"the action does not store {' and '.join(missing)} (baked from a clip file): kept the panel's")
    if stored["sampler"] not in (None, Settings().sampler):
        notes.append(f"the action was generated with the {stored['sampler']} sampler; the panel uses {Settings().sampler}")
    settings.sub_actions.clear()
    for i, text in enumerate(stored["sub_actions"]):
        sub = settings.sub_actions.add()
        sub.text = text
        sub.pick = stored["picks"].get(i, -1)
        sub.pick_source = stored["pick_sources"].get(i, "")
    settings.split_prompt = settings.prompt
    settings.active_sub_action = 0
    settings.use_picks = True
    return notes


class PGT2M_OT_load_from_action(bpy.types.Operator):
    """Restore the prompt, settings, sub-actions and picked poses stored on the armature's baked action"""

    bl_idname = "pgt2m.load_from_action"
    bl_label = "Load Settings from Action"
    bl_options = {"REGISTER", "UNDO"}

    action: StringProperty(name="Action", description="A baked action's name (empty: the active armature's action)")

    def execute(self, context):
        if self.action:
            action = bpy.data.actions.get(self.action)
            if action is None:
                self.report({"ERROR"}, f"no action named '{self.action}'")
                return {"CANCELLED"}
        else:
            rig = active_rig(context)
            action = rig.animation_data.action if rig is not None and rig.animation_data else None
            if action is None:
                self.report({"ERROR"}, "select an armature with a PG-T2M baked action (or name the action)")
                return {"CANCELLED"}
        try:
            stored = bake.stored_generation(action)
        except bake.BakeError as exc:
            self.report({"ERROR"}, _one_line(exc))
            return {"CANCELLED"}
        if stored is None:
            self.report({"ERROR"}, f"action '{action.name}' was not baked by PG-T2M: it stores no generation settings")
            return {"CANCELLED"}
        settings = _settings(context)
        notes = restore_settings(settings, stored)
        try:  # the thumbnails, as after Split; a failure here leaves the restored settings usable
            for i, sub in enumerate(settings.sub_actions):
                fill_candidates(settings, i)
                if sub.pick >= 0:
                    previews.pose_icon(sub.pick, state.SESSION.guide(sub.pick).pose)
        except Pgt2mError as exc:
            notes.append(f"guide poses not shown: {_one_line(exc)}")
        for note in notes:
            self.report({"WARNING"}, note)
        self.report({"INFO"}, f"settings of '{action.name}' loaded: press Generate to repeat it")
        return {"FINISHED"}


class PGT2M_OT_save_clip(bpy.types.Operator, ExportHelper):
    """Save the generated motion as a PG-T2M clip (.npz)"""

    bl_idname = "pgt2m.save_clip"
    bl_label = "Save Clip"

    filename_ext = ".npz"
    filter_glob: StringProperty(default="*.npz", options={"HIDDEN"})

    def execute(self, context):
        if state.SESSION.last is None:
            self.report({"ERROR"}, "nothing to save: press Generate first")
            return {"CANCELLED"}
        path = bpy.path.abspath(self.filepath)
        try:
            save_clip(state.SESSION.last.clip, path)
        except (Pgt2mError, OSError) as exc:
            self.report({"ERROR"}, f"{path}: {_one_line(exc)}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"saved {path}")
        return {"FINISHED"}


CLASSES = (
    PGT2M_OT_split, PGT2M_OT_another_pose, PGT2M_OT_other_clusters, PGT2M_OT_pick_pose,
    PGT2M_OT_use_current_pose, PGT2M_OT_generate, PGT2M_OT_cancel, PGT2M_OT_random_seed,
    PGT2M_OT_bake, PGT2M_OT_save_clip, PGT2M_OT_load_from_action,
)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    if state.current_job is not None:
        state.current_job.cancel()
        state.current_job = None
    if bpy.app.timers.is_registered(_poll_job):
        bpy.app.timers.unregister(_poll_job)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
