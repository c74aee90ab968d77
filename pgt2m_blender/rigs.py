"""Which armature an operator works on: the active rig, or the rig a bake goes onto."""

from . import bake, errors


def active_rig(context):
    """The active armature, or the armature a selected skinned mesh (the body) belongs to."""
    obj = context.active_object
    if obj is not None and obj.type == "MESH" and obj.parent is not None and obj.parent.type == "ARMATURE":
        obj = obj.parent
    return obj if obj is not None and obj.type == "ARMATURE" else None


def linked_from(obj):
    """The library file ``obj`` is linked from, or None when it is local or a library override:
    only those keep a new action when the file is saved (the action sits on the object, so
    linked armature data is no obstacle)."""
    return obj.library.filepath if obj is not None and obj.library is not None else None


def bake_target(context):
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
    library = linked_from(obj)
    if library is not None:
        return None, None, (f"'{obj.name}' is linked from {library}: a bake onto it would be lost on save; "
                            "press Make Library Override (or Object > Library Override > Make), then Bake")
    try:
        bake.rig_bone_map(obj)
    except errors.BakeError as exc:
        return None, None, str(exc)  # BakeError messages are one line
    return obj, None, None
