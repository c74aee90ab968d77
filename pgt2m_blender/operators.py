"""Operators: thin wrappers that check input, call ``state``/``bake`` and report in one line.

Bad input never raises out of an operator: it ends in ``self.report({'ERROR'}, ...)`` and
``{'CANCELLED'}``, which is what a user (and ``bpy.ops`` in a script) sees.
"""

import random

import bpy
from bpy.props import IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from pgt2m_engine.motion.clip import GENERATED_FPS, load_clip, save_clip
from pgt2m_engine import defaults
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.wording import describe_turn
from pgt2m_engine.control.spans import layout_spans
from pgt2m_engine.text.split import clean_prompt

from . import armature, bake, errors, preferences, previews, record, restore, rig_keys, rigs, state
from .engine_settings import generation_settings, sub_action_timeline
from .jobs import JobOperator, StatusReports


class _JobOperator(JobOperator):
    def apply_job(self, job: state.Job, scene) -> tuple[str, str]:
        return finish_job(job, scene)


def _settings(context):
    return context.scene.pgt2m


def _one_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__


def _sub_action(op, context):
    """The sub-action the operator's ``sub_action`` index names, or None after reporting."""
    subs = _settings(context).sub_actions
    if not 0 <= op.sub_action < len(subs):
        op.fail(f"no sub-action {op.sub_action}: press Split first ({len(subs)} sub-actions)")
        return None
    return subs[op.sub_action]


def apply_candidates(settings, found: state.Candidates) -> None:
    """Put a job's candidate poses (and their drawn thumbnails) into sub-action ``found.index``."""
    if not 0 <= found.index < len(settings.sub_actions):
        return  # the list changed while the job ran
    sub = settings.sub_actions[found.index]
    sub.candidates.clear()
    for g, pixels in zip(found.guides, found.pixels):
        item = sub.candidates.add()
        item.pose_id, item.cluster, item.source, item.text = g.pose_id, g.cluster, g.source, g.text
        previews.pose_icon(g.pose_id, g.pose, pixels)


def apply_split(settings, result: state.SplitResult) -> str:
    """Put a split job's sub-actions (when it split) and candidates into the scene; returns the
    one-line report."""
    if result.plans is not None:
        settings.sub_actions.clear()
        spans = _laid_out(result.plans, settings.seconds)
        for p, (a, b) in zip(result.plans, spans):
            item = settings.sub_actions.add()
            item.text, item.warning, item.simultaneous = p.text, p.warning or "", p.simultaneous_with is not None
            item.turn_note = turn_note(p.turn, p.turn_stated, p.turn_either_way)
            item.start, item.seconds = a / GENERATED_FPS, (b - a) / GENERATED_FPS
        settings.active_sub_action = 0
    for found in result.candidates:
        apply_candidates(settings, found)
    for pose_id, guide, pixels in result.picks:
        previews.pose_icon(pose_id, guide.pose, pixels)
    if result.plans is None:
        return "new candidate poses"
    warnings = [p.warning for p in result.plans if p.warning]
    subs = " | ".join(p.text for p in result.plans)
    return f"{len(result.plans)} sub-action{'s' * (len(result.plans) != 1)}: {subs}" + (f"; warning: {warnings[0]}" if warnings else "")


def turn_note(turn: float | None, stated: bool = False, either_way: bool = False) -> str:
    """The panel's line for a sub-action's turn (degrees, counter-clockwise positive; ``stated``:
    the prompt's words say it, with ``either_way`` only its size); empty where the model decides
    or the turn is too small to mention."""
    words = describe_turn(turn, either_way)
    return f"Turns {words}, {'as the prompt says' if stated else 'as in the training data'}" if words else ""


def _laid_out(plans, seconds: float) -> list[tuple[int, int]]:
    """The plans' frames when their typical durations fill ``seconds`` (as Generate lays them out)."""
    n = max(len(plans), round(max(seconds, defaults.MIN_SECONDS) * GENERATED_FPS))
    return layout_spans([p.seconds for p in plans], [p.simultaneous_with for p in plans], n)


def _has_sub_actions(context) -> bool:
    """Poll helper: sub-actions exist (else the reason is shown on the greyed-out button)."""
    if len(context.scene.pgt2m.sub_actions) > 0:
        return True
    bpy.types.Operator.poll_message_set("press Split first")
    return False


def _idle() -> bool:
    """Poll helper: no background job is running."""
    if state.current_job is None:
        return True
    bpy.types.Operator.poll_message_set(f"a {state.current_job.noun} is running: wait or press Cancel")
    return False


class PGT2M_OT_split(_JobOperator, bpy.types.Operator):
    """Split the prompt into sub-actions and offer guide poses for each (the first one loads the
    engine, in the background)"""

    bl_idname = "pgt2m.split"
    bl_label = "Split"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _idle()

    def execute(self, context):
        settings = _settings(context)
        try:
            clean_prompt(settings.prompt)  # a bad prompt is reported at once, before any loading
        except Pgt2mError as exc:
            return self.fail(_one_line(exc))
        job = state.SplitJob(state.SESSION, settings.seed, prompt=settings.prompt, scene_name=context.scene.name,
                             seconds=max(settings.seconds, defaults.MIN_SECONDS))
        return self.run_job(context, job)


class _SubActionOperator:
    sub_action: IntProperty(name="Sub-action", default=0, min=0)

    def refill(self, context) -> set[str]:
        """Fetch this sub-action's candidates anew (its draw or cluster changed)."""
        settings = _settings(context)
        sub = settings.sub_actions[self.sub_action]
        job = state.SplitJob(state.SESSION, settings.seed, requests=[(self.sub_action, sub.text, sub.draw, sub.cluster)],
                             scene_name=context.scene.name)
        return self.run_job(context, job)


class _NewCandidates(_SubActionOperator, _JobOperator):
    """Offer this sub-action other candidate poses: a subclass says how (``next_candidates``)."""

    bl_options = {"UNDO"}  # no redo panel: a click is the whole choice

    @classmethod
    def poll(cls, context):
        return _idle() and _has_sub_actions(context)

    def next_candidates(self, sub) -> None:
        """Change the sub-action's draw or cluster so that refilling fetches other poses."""
        raise NotImplementedError

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        self.next_candidates(sub)
        return self.refill(context)


class PGT2M_OT_another_pose(_NewCandidates, bpy.types.Operator):
    """Offer other guide poses from the same cluster"""

    bl_idname = "pgt2m.another_pose"
    bl_label = "Another Pose"

    def next_candidates(self, sub) -> None:
        sub.draw += 1


class PGT2M_OT_other_clusters(_NewCandidates, bpy.types.Operator):
    """Offer guide poses from the next-nearest cluster of the pose memory"""

    bl_idname = "pgt2m.other_clusters"
    bl_label = "Other Clusters"

    def next_candidates(self, sub) -> None:
        sub.cluster = (sub.cluster + 1) % state.CLUSTER_CHOICES


class PGT2M_OT_pick_pose(_SubActionOperator, StatusReports, bpy.types.Operator):
    """Guide this sub-action with this pose (candidate -1 clears the pick)"""

    bl_idname = "pgt2m.pick_pose"
    bl_label = "Pick Pose"
    bl_options = {"UNDO"}  # no redo panel: a click is the whole choice

    candidate: IntProperty(name="Candidate", default=0, min=-1)

    @classmethod
    def poll(cls, context):
        return _has_sub_actions(context)

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        if self.candidate == -1:
            sub.pick, sub.pick_source = -1, ""
            return {"FINISHED"}
        if not 0 <= self.candidate < len(sub.candidates):
            return self.fail(f"sub-action {self.sub_action} has {len(sub.candidates)} candidate poses, not {self.candidate + 1}")
        cand = sub.candidates[self.candidate]
        sub.pick, sub.pick_source = cand.pose_id, cand.source
        return {"FINISHED"}


class PGT2M_OT_use_current_pose(_SubActionOperator, StatusReports, bpy.types.Operator):
    """Use the active armature's pose as this sub-action's guide and save it to your poses"""

    bl_idname = "pgt2m.use_current_pose"
    bl_label = "Use Current Pose"
    bl_options = {"UNDO"}  # no redo panel: a click is the whole choice

    @classmethod
    def poll(cls, context):
        if rigs.active_rig(context) is None:
            cls.poll_message_set("select an armature (SMPL-22, Rigify, Mixamo or mapped), or its body, in the pose to use")
            return False
        return _idle() and _has_sub_actions(context)

    def execute(self, context):
        sub = _sub_action(self, context)
        if sub is None:
            return {"CANCELLED"}
        obj = rigs.active_rig(context)  # the armature, or the one a selected body belongs to
        if obj is None:
            active = context.active_object
            what = "nothing is active" if active is None else f"'{active.name}' is a {active.type.lower()}, not an armature"
            return self.fail(f"select an SMPL-22 armature (or a Rigify, Mixamo or mapped rig) in the pose to use ({what})")
        try:
            rotations = bake.read_pose(obj, context.evaluated_depsgraph_get())
            pose_id = state.SESSION.add_user_pose(sub.text, rotations, f"blender:{obj.name}")
            previews.pose_icon(pose_id, state.SESSION.guide(pose_id).pose)
        except (errors.BakeError, Pgt2mError) as exc:
            return self.fail(_one_line(exc))
        sub.pick, sub.pick_source = pose_id, "user"
        self.report({"INFO"}, f"pose of '{obj.name}' saved as pose {pose_id} for '{sub.text}'")
        return {"FINISHED"}


def scene_result(scene):
    """(result, settings to record) of the generation this scene shows, or None. Undoing a
    Generate brings the scene's earlier ``result_id`` back, and with it the earlier motion."""
    return state.SESSION.result(scene.pgt2m.result_id) if scene is not None else None


def _finish_generation(job: state.GenerationJob, scene) -> tuple[str, str]:
    """Keep a finished generation's clip for Bake/Save; returns (report level, one-line message)."""
    result = job.outcome.result
    gs = job.settings
    rid = state.SESSION.keep(result, {"seconds": gs.seconds, "picks": {str(k): v for k, v in gs.picks.items()}})
    if scene is not None:
        scene.pgt2m.result_id = rid
    clip = result.clip
    warned = f"; warning: {result.warnings[0]}" if result.warnings else ""
    what = (f"regenerated sub-action {job.regenerate[1] + 1} (seed {gs.seed})" if job.regenerate is not None
            else f"generated {clip.seconds:.1f} s ({len(clip.sub_actions)} sub-actions)")
    return "WARNING" if warned else "INFO", f"{what} in {job.outcome.seconds:.1f} s: press Bake{warned}"


def _finish_split(job: state.SplitJob, scene) -> tuple[str, str]:
    if scene is None:
        return "WARNING", "the scene was removed while splitting"
    message = apply_split(scene.pgt2m, job.outcome.result)
    if job.prompt is not None:  # the list now belongs to this prompt (set only once it arrived)
        scene.pgt2m.split_prompt = job.prompt
    return ("WARNING" if "warning:" in message else "INFO"), message


def finish_job(job: state.Job, scene) -> tuple[str, str]:
    """Apply a finished job to ``scene`` on the main thread; returns (report level, message)."""
    out = job.outcome
    if out.cancelled:
        return "WARNING", f"{job.noun} cancelled"
    if out.error is not None:
        return "ERROR", out.error
    return (_finish_generation if isinstance(job, state.GenerationJob) else _finish_split)(job, scene)


class PGT2M_OT_generate(_JobOperator, bpy.types.Operator):
    """Generate a motion from the prompt (in the background; Bake puts it on an armature)"""

    bl_idname = "pgt2m.generate"
    bl_label = "Generate"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _idle()

    def execute(self, context):
        settings = _settings(context)
        try:
            clean_prompt(settings.prompt)
            engine_settings, notes = generation_settings(settings, context.scene)
            engine_settings.check()
            timeline = None
            if settings.use_times:
                if not len(settings.sub_actions) or settings.split_prompt.strip() != settings.prompt.strip():
                    raise Pgt2mError("'Use these times' needs the sub-actions of this prompt: press Split")
                timeline = sub_action_timeline(settings)
            constraints, more = rig_keys.scene_constraints(context, settings, rigs.active_rig(context))
        except (Pgt2mError, errors.BakeError) as exc:
            return self.fail(_one_line(exc))
        for note in notes + more:
            self.report({"WARNING" if note in notes else "INFO"}, note)
        job = state.GenerationJob(state.SESSION, settings.prompt, engine_settings, context.scene.name, constraints,
                                  timeline=timeline)
        return self.run_job(context, job)


class PGT2M_OT_regenerate_sub_action(_SubActionOperator, _JobOperator, bpy.types.Operator):
    """Generate this sub-action's frames anew (a new seed), keeping the rest of the motion as it is"""

    bl_idname = "pgt2m.regenerate_sub_action"
    bl_label = "Regenerate This Part"
    bl_options = {"UNDO"}  # undo brings the earlier seed and motion back

    @classmethod
    def poll(cls, context):
        if scene_result(context.scene) is None:
            cls.poll_message_set("generate a motion first")
            return False
        return _idle() and _has_sub_actions(context)

    def execute(self, context):
        settings = _settings(context)
        kept = scene_result(context.scene)
        if kept is None or not 0 <= self.sub_action < len(kept[0].spans):
            return self.fail("no generated motion with that sub-action: press Generate first")
        settings.seed = random.randint(0, defaults.MAX_SEED)
        engine_settings, _ = generation_settings(settings)
        job = state.GenerationJob(state.SESSION, settings.prompt, engine_settings, context.scene.name,
                                  regenerate=(kept[0], self.sub_action))
        return self.run_job(context, job)


class PGT2M_OT_cancel(bpy.types.Operator):
    """Stop the running generation"""

    bl_idname = "pgt2m.cancel"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        return not _idle()

    def execute(self, context):
        state.current_job.cancel()
        return {"FINISHED"}


class PGT2M_OT_random_seed(bpy.types.Operator):
    """Pick a random seed"""

    bl_idname = "pgt2m.random_seed"
    bl_label = "Random Seed"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        _settings(context).seed = random.randint(0, defaults.MAX_SEED)
        return {"FINISHED"}


class _Bake(StatusReports):
    """Bake the generation the scene shows, or the clip at ``filepath``."""

    @classmethod
    def poll(cls, context):
        return _idle()

    def execute(self, context):
        settings = {}
        if self.filepath:
            try:
                clip = load_clip(bpy.path.abspath(self.filepath))
            except Pgt2mError as exc:
                return self.fail(_one_line(exc))
        elif (kept := scene_result(context.scene)) is not None:
            clip, settings = kept[0].clip, kept[1]
        else:
            return self.fail("nothing to bake: press Generate first (or Bake Clip File)")
        target, note, problem = rigs.bake_target(context)
        if problem:
            return self.fail(problem)
        if note:
            self.report({"WARNING"}, note)
        created = target is None
        if created:
            target = armature.create_smpl_armature(context, clip.rest_offsets, mannequin=False)
            level, body_note = armature.add_body(context, target, preferences.smpl_dir(context))
            self.report({level}, body_note)
        s = _settings(context)
        result = bake.bake_clip(target, clip, context.scene, settings, in_place=s.bake_in_place, scale_root=s.bake_scale_root)
        for note in result.notes:
            self.report({"WARNING"}, note)
        made = f" onto new armature '{target.name}'" if created else f" onto '{target.name}'"
        message = f"baked '{result.action.name}'{made}, frames {result.frame_start}-{result.frame_end}"
        s.status = message
        self.report({"INFO"}, message)
        return {"FINISHED"}


class PGT2M_OT_bake(_Bake, bpy.types.Operator):
    """Bake the generated motion (or a clip file) onto the selected SMPL armature, or a new one"""

    bl_idname = "pgt2m.bake"
    bl_label = "Bake"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Clip file", subtype="FILE_PATH",
                             description="A .npz clip to bake instead of the last generated motion")


class PGT2M_OT_bake_file(_Bake, bpy.types.Operator, ImportHelper):
    """Bake a saved PG-T2M clip (.npz) onto the selected armature, or a new one"""

    bl_idname = "pgt2m.bake_file"
    bl_label = "Bake Clip File"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".npz"
    filter_glob: StringProperty(default="*.npz", options={"HIDDEN"})

    def execute(self, context):
        if not self.filepath.endswith(".npz"):
            return self.fail(f"choose a .npz clip to bake ({self.filepath or 'no file chosen'})")
        return super().execute(context)

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = _settings(context).clip_path  # the clip saved last, if any
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class PGT2M_OT_make_override(StatusReports, bpy.types.Operator):
    """Make the active linked rig a library override, so a bake onto it is kept when the file is saved"""

    bl_idname = "pgt2m.make_override"
    bl_label = "Make Library Override"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if rigs.linked_from(context.active_object) is None:
            cls.poll_message_set("the active object is not linked from a library")
            return False
        return True

    def execute(self, context):
        name = context.active_object.name
        if bpy.ops.object.make_override_library() != {"FINISHED"}:
            return self.fail(f"'{name}' could not be made a library override: try Object > Library Override > Make")
        rig = rigs.active_rig(context)
        self.report({"INFO"}, f"'{name}' is now a library override: press Bake" if rig is not None
                    else f"'{name}' is now a library override: select its armature and press Bake")
        return {"FINISHED"}


class PGT2M_OT_load_from_action(_JobOperator, bpy.types.Operator):
    """Restore the prompt, settings, sub-actions and picked poses stored on the armature's baked action"""

    bl_idname = "pgt2m.load_from_action"
    bl_label = "Load Settings from Action"
    bl_options = {"REGISTER", "UNDO"}

    action: StringProperty(name="Action", description="A baked action's name (empty: the active armature's action)")

    @classmethod
    def poll(cls, context):
        return _idle()

    def execute(self, context):
        if self.action:
            action = bpy.data.actions.get(self.action)
            if action is None:
                return self.fail(f"no action named '{self.action}'")
        else:
            rig = rigs.active_rig(context)
            action = rig.animation_data.action if rig is not None and rig.animation_data else None
            if action is None:
                return self.fail("select an armature with a PG-T2M baked action (or name the action)")
        try:
            stored = record.stored_generation(action)
        except errors.BakeError as exc:
            return self.fail(_one_line(exc))
        if stored is None:
            return self.fail(f"action '{action.name}' was not baked by PG-T2M: it stores no generation settings")
        settings = _settings(context)
        notes = restore.restore_settings(settings, stored)
        for note in notes:
            self.report({"WARNING"}, note)
        self.report({"INFO"}, f"settings of '{action.name}' loaded: press Generate to repeat it")
        # the thumbnails, as after Split (in the background); the restored settings are usable at once
        requests = [(i, sub.text, sub.draw, sub.cluster) for i, sub in enumerate(settings.sub_actions)]
        picks = [sub.pick for sub in settings.sub_actions if sub.pick >= 0]
        outcome = self.run_job(context, state.SplitJob(state.SESSION, settings.seed, requests=requests, picks=picks,
                                                       scene_name=context.scene.name))
        return outcome if outcome == {"RUNNING_MODAL"} else {"FINISHED"}  # the settings are loaded either way


class PGT2M_OT_save_clip(StatusReports, bpy.types.Operator, ExportHelper):
    """Save the generated motion as a PG-T2M clip (.npz)"""

    bl_idname = "pgt2m.save_clip"
    bl_label = "Save Clip"

    filename_ext = ".npz"
    filter_glob: StringProperty(default="*.npz", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        if scene_result(context.scene) is None:
            cls.poll_message_set("nothing to save: press Generate first")
            return False
        return True

    def execute(self, context):
        kept = scene_result(context.scene)
        if kept is None:
            return self.fail("nothing to save: press Generate first")
        path = bpy.path.abspath(self.filepath)
        try:
            save_clip(kept[0].clip, path)
        except (Pgt2mError, OSError) as exc:
            return self.fail(f"{path}: {_one_line(exc)}")
        _settings(context).clip_path = path  # Bake Clip File offers it next
        message = f"saved {path}"
        _settings(context).status = message
        self.report({"INFO"}, message)
        return {"FINISHED"}

    def invoke(self, context, event):
        if not self.filepath:  # named after the motion, in the blend file's folder (else the browser's)
            folder = bpy.path.abspath("//") if bpy.data.filepath else ""
            self.filepath = folder + bpy.path.clean_name(record.action_name_for(scene_result(context.scene)[0].clip)) + ".npz"
        return ExportHelper.invoke(self, context, event)


CLASSES = (
    PGT2M_OT_split, PGT2M_OT_another_pose, PGT2M_OT_other_clusters, PGT2M_OT_pick_pose,
    PGT2M_OT_use_current_pose, PGT2M_OT_generate, PGT2M_OT_regenerate_sub_action, PGT2M_OT_cancel, PGT2M_OT_random_seed,
    PGT2M_OT_bake, PGT2M_OT_bake_file, PGT2M_OT_make_override, PGT2M_OT_save_clip, PGT2M_OT_load_from_action,
)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    if state.current_job is not None:
        state.current_job.cancel()
        state.current_job = None
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
