"""The N-panel (View3D sidebar, tab "PG-T2M"): settings, sub-actions with guide thumbnails, output.

``draw()`` only reads state: thumbnails are drawn by the operators that fetch the poses, and the
engine is never loaded from here (drawing happens many times a second).
"""

import bpy

from . import operators as ops, previews, record, rigs, state, ui_text

CATEGORY = "PG-T2M"
THUMB_SCALE = 4.0  # template_icon scale: ~80 px wide in the sidebar at default UI scale


class PGT2M_UL_sub_actions(bpy.types.UIList):
    """One row per sub-action: its text, and the picked pose's thumbnail once there is a pick."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        text = f"{index + 1}. {item.text}"
        icon_id = previews.cached_icon(item.pick) if item.pick >= 0 else 0
        if icon_id:
            layout.label(text=text, icon_value=icon_id)
        else:
            layout.label(text=text, icon="PINNED" if item.pick >= 0 else "DOT")


class _SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY


class PGT2M_PT_main(_SidebarPanel, bpy.types.Panel):
    bl_label = "PG-T2M"
    bl_idname = "PGT2M_PT_main"

    def draw(self, context):
        layout = self.layout
        s = context.scene.pgt2m
        layout.label(text="Prompt")
        layout.prop(s, "prompt", text="")
        col = layout.column(align=True)
        col.prop(s, "seconds")
        row = col.row(align=True)
        row.prop(s, "seed")
        row.operator(ops.PGT2M_OT_random_seed.bl_idname, text="", icon="FILE_REFRESH")
        col.prop(s, "base")
        col.prop(s, "guidance")
        col.prop(s, "steps", text="Iterations" if s.base == "masked" else "Steps")
        col.prop(s, "pose_strength")
        col.prop(s, "turn_strength")
        col.prop(s, "seat_height")
        layout.operator(ops.PGT2M_OT_split.bl_idname, icon="TEXT")
        rig = rigs.active_rig(context)
        action = rig.animation_data.action if rig is not None and rig.animation_data else None
        if action is not None and action.get(record.PROP_KEY) is not None:
            layout.operator(ops.PGT2M_OT_load_from_action.bl_idname, text=f"Load from '{action.name}'", icon="IMPORT")
        job = state.current_job
        if job is None:
            layout.operator(ops.PGT2M_OT_generate.bl_idname, icon="PLAY")
        else:
            row = layout.row(align=True)
            row.progress(factor=job.progress, type="BAR", text=f"{job.text} {round(100 * job.progress)}%")
            row.operator(ops.PGT2M_OT_cancel.bl_idname, text="", icon="CANCEL")
        if s.status:
            ui_text.draw_lines(layout, s.status, context.region.width if context.region else 0)


class PGT2M_PT_guides(_SidebarPanel, bpy.types.Panel):
    bl_label = "Guide Poses"
    bl_idname = "PGT2M_PT_guides"
    bl_parent_id = "PGT2M_PT_main"

    def draw(self, context):
        layout = self.layout
        s = context.scene.pgt2m
        if not s.sub_actions:
            layout.label(text="Press Split to list the sub-actions")
            return
        layout.template_list("PGT2M_UL_sub_actions", "", s, "sub_actions", s, "active_sub_action", rows=3)
        if s.split_prompt.strip() != s.prompt.strip():
            layout.label(text="Prompt changed: Split again to use picks", icon="ERROR")
        layout.prop(s, "use_picks")
        i = s.active_sub_action
        if not 0 <= i < len(s.sub_actions):
            return
        sub = s.sub_actions[i]
        row = layout.row(align=True)
        if s.use_times:
            row.prop(sub, "start")
        else:
            start = _start_seconds(context.scene, i)
            if start is not None:
                row.label(text=f"Starts {start:.1f} s")
        row.prop(sub, "seconds", text="Duration")
        if sub.turn_note:
            layout.label(text=sub.turn_note, icon="FORCE_VORTEX")
        if sub.warning:
            layout.label(text=sub.warning, icon="ERROR")
        grid = layout.grid_flow(columns=3, even_columns=True, even_rows=True, align=True)
        for j, cand in enumerate(sub.candidates):
            cell = grid.column(align=True)
            cell.template_icon(icon_value=previews.cached_icon(cand.pose_id), scale=THUMB_SCALE)
            picked = cand.pose_id == sub.pick
            op = cell.operator(ops.PGT2M_OT_pick_pose.bl_idname, text="Picked" if picked else "Pick", depress=picked)
            op.sub_action, op.candidate = i, j
        row = layout.row(align=True)
        for idname, text, icon in ((ops.PGT2M_OT_another_pose.bl_idname, "Another", "FILE_REFRESH"),
                                   (ops.PGT2M_OT_other_clusters.bl_idname, "Clusters", "OUTLINER_OB_GROUP_INSTANCE"),
                                   (ops.PGT2M_OT_use_current_pose.bl_idname, "Current", "ARMATURE_DATA")):
            row.operator(idname, text=text, icon=icon).sub_action = i
        if sub.pick >= 0:
            op = layout.operator(ops.PGT2M_OT_pick_pose.bl_idname, text=f"Clear pick (pose {sub.pick}, {sub.pick_source})", icon="X")
            op.sub_action, op.candidate = i, -1
        layout.operator(ops.PGT2M_OT_regenerate_sub_action.bl_idname, icon="FILE_REFRESH").sub_action = i


def _start_seconds(scene, index: int) -> float | None:
    """When sub-action ``index`` started in the generation the scene shows (durations scaled to
    fill the clip), while the list is the one it used; else None."""
    kept = ops.scene_result(scene)
    last = kept[0] if kept is not None else None
    if last is not None and [e.text for e in last.timeline.entries] == [sub.text for sub in scene.pgt2m.sub_actions]:
        return last.timeline.entries[index].start
    return None


class PGT2M_PT_control(_SidebarPanel, bpy.types.Panel):
    bl_label = "Timing & Constraints"
    bl_idname = "PGT2M_PT_control"
    bl_parent_id = "PGT2M_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        s = context.scene.pgt2m
        col = layout.column(align=True)
        col.prop(s, "use_times")
        col.prop(s, "continue_from_pose")
        col.prop(s, "use_keys")
        col.prop(s, "loop")
        layout.prop(s, "path_object")


class PGT2M_PT_output(_SidebarPanel, bpy.types.Panel):
    bl_label = "Bake & Export"
    bl_idname = "PGT2M_PT_output"
    bl_parent_id = "PGT2M_PT_main"

    def draw(self, context):
        layout = self.layout
        rig = rigs.active_rig(context)
        if rigs.linked_from(rig) is not None:
            layout.label(text=f"'{rig.name}' is linked: a bake needs an override", icon="LIBRARY_DATA_DIRECT")
            layout.operator(ops.PGT2M_OT_make_override.bl_idname, icon="LIBRARY_DATA_OVERRIDE")
        col = layout.column(align=True)
        col.enabled = ops.scene_result(context.scene) is not None
        col.operator(ops.PGT2M_OT_bake.bl_idname, icon="ACTION")
        row = col.row(align=True)
        row.prop(context.scene.pgt2m, "bake_in_place", toggle=True)
        row.prop(context.scene.pgt2m, "bake_scale_root", toggle=True)
        col.operator(ops.PGT2M_OT_save_clip.bl_idname, icon="FILE_TICK")
        layout.operator(ops.PGT2M_OT_bake_file.bl_idname, text="Bake Clip File...", icon="FILE_FOLDER")
        row = layout.row(align=True)
        obj = context.active_object
        row.enabled = obj is not None and obj.type == "ARMATURE"
        row.operator("export_anim.bvh", text="BVH", icon="EXPORT")
        row.operator("export_scene.fbx", text="FBX", icon="EXPORT")


CLASSES = (PGT2M_UL_sub_actions, PGT2M_PT_main, PGT2M_PT_guides, PGT2M_PT_control, PGT2M_PT_output)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
