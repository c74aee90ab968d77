"""The rig mapping panel: which bone of the active armature stands for each SMPL joint.

One source of truth: the JSON bone map in the armature's ``pgt2m.bone_map`` custom property,
which the bake reads. The 22 slots (``obj.pgt2m_bones.<joint>``) read and write it through
getters and setters, so a script editing the JSON and a user editing a slot see the same map.
Auto-fill runs the engine's mapper; Mirror copies each left slot to the right side by name;
presets are joint-map JSON files (the format ``pgt2m import --map`` reads).
"""

from __future__ import annotations

import json

import bpy
from bpy.props import PointerProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from pgt2m_engine.atomic import write_text
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.limits import read_json
from pgt2m_engine.rig.rig_names import mirror_name
from pgt2m_engine.motion.skeleton import JOINT_NAMES

from . import bake, errors, onto_rig, rigs
from .armature import is_smpl_armature
from .record import PROP_KEY


def stored_map(obj: bpy.types.Object) -> dict:
    """The armature's stored bone map: joint -> bone name, or a point between bones for a joint
    the rig lacks (empty when none or unreadable: the bake reports that)."""
    record = obj.get(PROP_KEY)
    try:
        data = json.loads(record.get("bone_map") or "{}") if record is not None else {}
    except (TypeError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def store_map(obj: bpy.types.Object, bone_map: dict, rig: str | None = None) -> None:
    """Write ``bone_map`` (in SMPL joint order, empty slots left out) as the armature's stored
    map, and ``rig``, the label of where it came from, when given."""
    if obj.get(PROP_KEY) is None:
        obj[PROP_KEY] = {}
    record = obj[PROP_KEY]
    record["bone_map"] = json.dumps({j: bone_map[j] for j in JOINT_NAMES if bone_map.get(j)}, indent=1)
    if rig is not None:
        record["rig"] = rig


def mirrored(bone_map: dict[str, str], bone_names: list[str]) -> tuple[dict[str, str], list[str]]:
    """``bone_map`` with each left joint's bone mirrored onto the right joint, and the left
    joints whose mirror bone the rig lacks."""
    names, out, missing = frozenset(bone_names), dict(bone_map), []
    for joint in JOINT_NAMES:
        if joint.startswith("left_") and isinstance(bone_map.get(joint), str) and bone_map[joint]:
            other = mirror_name(bone_map[joint], names)
            if other is None:
                missing.append(joint)
            else:
                out["right_" + joint.removeprefix("left_")] = other
    return out, missing


def _slot(joint: str) -> StringProperty:
    def get(self) -> str:
        spec = stored_map(self.id_data).get(joint, "")
        return spec if isinstance(spec, str) else ""  # a point between bones: no bone of its own

    def set_(self, value: str) -> None:
        bone_map = stored_map(self.id_data)
        bone_map[joint] = value
        store_map(self.id_data, bone_map)

    return StringProperty(name=joint.replace("_", " "), get=get, set=set_,
                          description=f"The bone that receives SMPL's {joint.replace('_', ' ')}")


PGT2M_BoneMap = type("PGT2M_BoneMap", (bpy.types.PropertyGroup,), {
    "__annotations__": {joint: _slot(joint) for joint in JOINT_NAMES},
    "__doc__": "The 22 slots of the rig mapping panel, stored in the armature's pgt2m.bone_map",
})


def _armature(op, context) -> bpy.types.Object | None:
    obj = rigs.active_rig(context)
    if obj is None:
        op.report({"ERROR"}, "select an armature to map")
    return obj


class PGT2M_OT_map_auto_fill(bpy.types.Operator):
    """Fill the slots from the bone names and the skeleton's shape"""

    bl_idname = "pgt2m.map_auto_fill"
    bl_label = "Auto-fill"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = _armature(self, context)
        if obj is None:
            return {"CANCELLED"}
        try:
            auto, bone_map = bake.detect_bone_map(obj)
        except errors.BakeError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        store_map(obj, bone_map, rig=f"auto (confidence {auto.confidence:.2f})")
        for line in auto.warnings:
            self.report({"WARNING"}, line)
        self.report({"INFO"}, f"mapped 22 joints onto '{obj.name}' (confidence {auto.confidence:.2f}"
                              + (f"; {len(auto.guesses)} by position: check them)" if auto.guesses else ")"))
        return {"FINISHED"}


class PGT2M_OT_map_mirror(bpy.types.Operator):
    """Copy each left slot to the right side (the bone with the other side's name)"""

    bl_idname = "pgt2m.map_mirror"
    bl_label = "Mirror Left to Right"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = _armature(self, context)
        if obj is None:
            return {"CANCELLED"}
        bone_map, missing = mirrored(stored_map(obj), [b.name for b in obj.data.bones])
        store_map(obj, bone_map)
        if missing:
            self.report({"WARNING"}, f"no right-side bone found for {', '.join(missing)}")
        return {"FINISHED"}


class PGT2M_OT_map_clear(bpy.types.Operator):
    """Empty every slot (the next bake auto-fills them again)"""

    bl_idname = "pgt2m.map_clear"
    bl_label = "Clear"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = _armature(self, context)
        if obj is None:
            return {"CANCELLED"}
        for key in ("bone_map", "rig"):
            if obj.get(PROP_KEY) is not None and key in obj[PROP_KEY]:
                del obj[PROP_KEY][key]
        return {"FINISHED"}


class PGT2M_OT_map_save(bpy.types.Operator, ExportHelper):
    """Save the mapping as a preset (joint-map JSON, also usable with pgt2m import --map)"""

    bl_idname = "pgt2m.map_save"
    bl_label = "Save Preset"
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        obj = _armature(self, context)
        if obj is None:
            return {"CANCELLED"}
        bone_map = stored_map(obj)
        missing = [j for j in JOINT_NAMES if j not in bone_map]
        if missing:
            self.report({"ERROR"}, f"the mapping lacks {', '.join(missing[:4])}{'...' if len(missing) > 4 else ''}: fill every slot first")
            return {"CANCELLED"}
        try:
            write_text(self.filepath, json.dumps({"name": obj.name, "up_axis": "Z", "joints": bone_map}, indent=2) + "\n")
        except OSError as exc:
            self.report({"ERROR"}, f"{self.filepath}: cannot write ({exc.strerror or exc})")
            return {"CANCELLED"}
        self.report({"INFO"}, f"saved the mapping of '{obj.name}' to {self.filepath}")
        return {"FINISHED"}


class PGT2M_OT_map_load(bpy.types.Operator, ImportHelper):
    """Load a mapping preset (joint-map JSON) onto the active armature"""

    bl_idname = "pgt2m.map_load"
    bl_label = "Load Preset"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        obj = _armature(self, context)
        if obj is None:
            return {"CANCELLED"}
        try:
            data = read_json(self.filepath, "mapping preset")
        except Pgt2mError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        joints = data.get("joints") if isinstance(data, dict) else None
        if not isinstance(joints, dict):
            self.report({"ERROR"}, f"{self.filepath}: a mapping preset needs a 'joints' object")
            return {"CANCELLED"}
        names = [b.name for b in obj.data.bones]
        entries = {j: b for j, b in joints.items() if j in JOINT_NAMES}
        problem = onto_rig.check_bone_map(entries, names)
        if problem and "lacks:" in problem:
            self.report({"ERROR"}, f"'{obj.name}': {problem}: this preset is for another rig")
            return {"CANCELLED"}
        if problem:
            self.report({"ERROR"}, f"{self.filepath}: {problem}")
            return {"CANCELLED"}
        store_map(obj, entries, rig=f"preset {bpy.path.basename(self.filepath)}")
        self.report({"INFO"}, f"loaded {len(entries)} slots onto '{obj.name}'")
        return {"FINISHED"}


class PGT2M_PT_mapping(bpy.types.Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PG-T2M"
    bl_label = "Rig Mapping"
    bl_idname = "PGT2M_PT_mapping"
    bl_parent_id = "PGT2M_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        obj = rigs.active_rig(context)
        if obj is None:
            layout.label(text="Select an armature to map its bones")
            return
        if is_smpl_armature(obj) and not stored_map(obj):
            layout.label(text="SMPL-22 armature: no mapping needed", icon="CHECKMARK")
            return
        row = layout.row(align=True)
        row.operator(PGT2M_OT_map_auto_fill.bl_idname, icon="AUTO")
        row.operator(PGT2M_OT_map_mirror.bl_idname, text="Mirror L>R", icon="MOD_MIRROR")
        row.operator(PGT2M_OT_map_clear.bl_idname, text="", icon="X")
        row = layout.row(align=True)
        row.operator(PGT2M_OT_map_load.bl_idname, icon="IMPORT")
        row.operator(PGT2M_OT_map_save.bl_idname, icon="EXPORT")
        record = obj.get(PROP_KEY)
        if record is not None and record.get("rig"):
            layout.label(text=f"Mapping: {record['rig']}")
        col = layout.column(align=True)
        for joint in JOINT_NAMES:
            col.prop_search(obj.pgt2m_bones, joint, obj.data, "bones", text=joint.replace("_", " "))


CLASSES = (PGT2M_BoneMap, PGT2M_OT_map_auto_fill, PGT2M_OT_map_mirror, PGT2M_OT_map_clear, PGT2M_OT_map_save,
           PGT2M_OT_map_load, PGT2M_PT_mapping)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.pgt2m_bones = PointerProperty(type=PGT2M_BoneMap)


def unregister() -> None:
    del bpy.types.Object.pgt2m_bones
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
