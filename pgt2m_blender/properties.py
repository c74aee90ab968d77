"""Scene settings at ``bpy.context.scene.pgt2m`` (the scripting contract) and the sub-action list."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from pgt2m_engine.defaults import GUIDANCE as DEFAULT_GUIDANCE, STEPS as DEFAULT_STEPS, MAX_SECONDS
from pgt2m_engine.defaults import POSE_STRENGTH as DEFAULT_POSE_STRENGTH, TURN_STRENGTH as DEFAULT_TURN_STRENGTH
from pgt2m_engine.defaults import MAX_SEAT_HEIGHT, MAX_SEED, SEAT_HEIGHT as DEFAULT_SEAT_HEIGHT
from pgt2m_engine.settings import BASE_GUIDANCE, BASE_STEPS, DEFAULT_BASE

from . import preferences

_SECONDS_KEY = "seconds_set"  # ID property holding Seconds once it was set in this scene


def _get_seconds(self) -> float:
    # Until set, a scene shows (and generates) the preferences' default duration, so new scenes
    # and files start with it without a handler writing into every scene.
    value = self.get(_SECONDS_KEY)
    return float(value) if value is not None else preferences.default_seconds()


def _set_seconds(self, value: float) -> None:
    self[_SECONDS_KEY] = float(value)


def _base_changed(self, context) -> None:
    # each base samples with its own defaults (the engine's table); the user may change them after
    self.steps, self.guidance = BASE_STEPS[self.base], BASE_GUIDANCE[self.base]


class PGT2M_Candidate(bpy.types.PropertyGroup):
    """One guide pose offered for a sub-action (shown as a thumbnail)."""

    pose_id: IntProperty(name="Pose", default=-1)
    cluster: IntProperty(name="Cluster", default=-1)
    source: StringProperty(name="Source")
    text: StringProperty(name="Filed under", description="The text the pose was filed under in the memory")


class PGT2M_SubAction(bpy.types.PropertyGroup):
    """A sub-action of the split prompt, its candidate poses and the user's pick."""

    text: StringProperty(name="Sub-action")
    pick: IntProperty(name="Picked pose", default=-1, description="Pose id of the picked guide, -1: drawn at generation")
    pick_source: StringProperty(name="Picked from")
    seconds: FloatProperty(name="Seconds", default=1.0, min=0.05, soft_max=10.0, step=10, unit="TIME_ABSOLUTE",
                           description="How long this sub-action lasts (Split proposes its typical length in the training "
                           "data; all are scaled to fill the clip, and one done 'while' another shares its frames)")
    start: FloatProperty(name="Start", default=0.0, min=0.0, step=10, unit="TIME_ABSOLUTE",
                         description="When this sub-action starts (used with 'Use these times'; Split lays the "
                         "sub-actions out over Seconds)")
    simultaneous: BoolProperty(name="Simultaneous", default=False,
                               description="Happens during another sub-action ('while ...') rather than after it")
    warning: StringProperty(name="Warning", description="Set when the model was not trained on anything like this sub-action")
    turn_note: StringProperty(name="Turn", description="How far this sub-action turns the body: as its words say "
                              "('turns around'), else as its texts do in the training data (empty where the model decides)")
    draw: IntProperty(name="Draw", default=0, min=0, description="How often 'another pose' was pressed")
    cluster: IntProperty(name="Cluster rank", default=0, min=0, description="Which nearest cluster the candidates come from")
    candidates: CollectionProperty(type=PGT2M_Candidate)


class PGT2M_Settings(bpy.types.PropertyGroup):
    """What the panel edits; operators read it, so scripts can set it too."""

    prompt: StringProperty(name="Prompt", description="What the person does, e.g. 'a person walks forward, then waves'")
    # min 0 (not 1): a script setting 0 must get the operator's error report, not a silent clamp.
    seconds: FloatProperty(name="Seconds", min=0.0, soft_min=1.0, max=MAX_SECONDS, step=50, get=_get_seconds,
                           set=_set_seconds, unit="TIME_ABSOLUTE",
                           description="Length of the motion (until set: the Default duration preference)")
    seed: IntProperty(name="Seed", default=0, min=0, max=MAX_SEED, description="Same prompt, settings and seed give the same motion")
    base: EnumProperty(name="Model", default=DEFAULT_BASE, update=_base_changed,
                       items=[("diffusion", "Diffusion", "The pose-guided diffusion model (the default)"),
                              ("masked", "Masked tokens", "The MoMask-style masked-token model (docs/masked.md): "
                               "Steps are its unmasking iterations")],
                       description="Which base model generates (both are pose-guided)")
    guidance: FloatProperty(name="Guidance", default=DEFAULT_GUIDANCE, min=0.0, soft_max=8.0,
                            description="How strongly the motion follows the text (classifier-free guidance)")
    steps: IntProperty(name="Steps", default=DEFAULT_STEPS, min=1, max=1000, soft_max=100,
                       description="Denoising steps: more is slower and slightly smoother")
    pose_strength: FloatProperty(name="Pose strength", default=DEFAULT_POSE_STRENGTH, min=0.0, max=1.0, subtype="FACTOR",
                                 description="How exactly each sub-action's guide pose appears at its frame (0: the pose "
                                 "only conditions the model)")
    turn_strength: FloatProperty(name="Turn strength", default=DEFAULT_TURN_STRENGTH, min=0.0, max=1.0, subtype="FACTOR",
                                 description="How exactly each sub-action turns as far as its words or the training data "
                                 "say (0: the model decides)")
    seat_height: FloatProperty(name="Seat height", default=DEFAULT_SEAT_HEIGHT, min=0.0, max=MAX_SEAT_HEIGHT, subtype="DISTANCE",
                               unit="LENGTH", description="What a sitting character sits on (0.45 m: a chair; 0: the floor)")
    sub_actions: CollectionProperty(type=PGT2M_SubAction)
    active_sub_action: IntProperty(name="Active sub-action", default=0)
    split_prompt: StringProperty(name="Split prompt", description="The prompt the sub-action list was made from")
    use_picks: BoolProperty(name="Use picked poses", default=True,
                            description="Guide the generation with the picked poses (else all are drawn from the memory)")
    bake_in_place: BoolProperty(name="In place", default=False,
                                description="Bake without travel on the ground: the root stays over its start (height kept)")
    bake_scale_root: BoolProperty(name="Scale root to legs", default=True,
                                  description="On a mapped rig, scale the root's path by its leg length over SMPL's, "
                                  "so the feet do not slide on a bigger or smaller character")
    use_times: BoolProperty(name="Use these times", default=False,
                            description="Generate each sub-action at its own start and duration (a timeline; the "
                            "clip lasts until the last one ends) instead of scaling the durations to fill Seconds")
    loop: BoolProperty(name="Loop", default=False,
                       description="A cycle: the last frame runs into the first; the bake adds Cycles modifiers, so it "
                       "repeats seamlessly (the root's travel carries on from cycle to cycle)")
    continue_from_pose: BoolProperty(name="Continue from current pose", default=False,
                                     description="Start from the rig's pose at the scene's start frame, moving as the rig "
                                     "arrives there, so the new motion chains onto the one before without a pop")
    use_keys: BoolProperty(name="Use my keys", default=False,
                           description="The poses keyed on the rig within the clip's frames are kept at their frames: "
                           "the motion fills in between them (in-betweening), following the prompt")
    path_object: PointerProperty(name="Path", type=bpy.types.Object, poll=lambda self, obj: obj.type == "CURVE",
                                 description="A curve the character walks along (on the ground; the prompt sets the speed)")
    status: StringProperty(name="Status")
    clip_path: StringProperty(name="Last saved clip", subtype="FILE_PATH", options={"HIDDEN"},
                              description="Where Save Clip last wrote: Bake Clip File starts there")
    result_id: IntProperty(name="Generation", default=0, options={"HIDDEN"},
                           description="Which kept generation Bake and Save use (undo restores the earlier one)")


CLASSES = (PGT2M_Candidate, PGT2M_SubAction, PGT2M_Settings)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.pgt2m = PointerProperty(type=PGT2M_Settings)


def unregister() -> None:
    del bpy.types.Scene.pgt2m
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
