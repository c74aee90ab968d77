"""Actions and F-curves across Blender 4.2 (``action.fcurves``), 4.4/4.5 (slotted actions beside
the legacy list) and 5.0 (slotted only).

Every difference is detected by feature (``hasattr``), never by version number, so point releases
that back-port an API keep working.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import bpy
import numpy as np


@dataclass
class ActionChannels:
    """Where new F-curves of one action go, and the slot to assign with it (None before 4.4)."""

    action: bpy.types.Action
    slot: Any  # bpy.types.ActionSlot on 4.4+; the type does not exist on 4.2
    fcurves: Any  # ActionFCurves (4.2) or ActionChannelbagFCurves (4.4+)
    channelbag: Any

    def fcurve(self, data_path: str, index: int, group: str) -> bpy.types.FCurve:
        """A new F-curve in ``group`` (created on first use)."""
        if self.channelbag is None:
            return self.fcurves.new(data_path, index=index, action_group=group)
        fc = self.fcurves.new(data_path, index=index)
        grp = self.channelbag.groups.get(group) or self.channelbag.groups.new(group)
        fc.group = grp
        return fc


def is_slotted(action: bpy.types.Action) -> bool:
    """True where the action has slots (Blender 4.4 on); then its keys live in channelbags."""
    return hasattr(action, "slots")


def new_action_for(obj: bpy.types.Object, name: str) -> ActionChannels:
    """A new, empty action for ``obj`` and the F-curve collection to fill."""
    action = bpy.data.actions.new(name)
    if not is_slotted(action):
        return ActionChannels(action, None, action.fcurves, None)
    slot = action.slots.new(id_type="OBJECT", name=obj.name)
    from bpy_extras import anim_utils

    ensure = getattr(anim_utils, "action_ensure_channelbag_for_slot", None)  # 5.0
    if ensure is not None:
        bag = ensure(action, slot)
    else:  # 4.4 / 4.5: one layer with one keyframe strip, as keying in the UI makes
        layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
        strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
        bag = strip.channelbag(slot, ensure=True)
    return ActionChannels(action, slot, bag.fcurves, bag)


def assign_action(obj: bpy.types.Object, channels: ActionChannels) -> None:
    """Make the action (and its slot) the object's active one."""
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = channels.action
    # Assigning only auto-picks a slot named after the object; the object may have been renamed.
    if channels.slot is not None and hasattr(ad, "action_slot") and ad.action_slot != channels.slot:
        ad.action_slot = channels.slot


def action_fcurves(obj: bpy.types.Object) -> list[bpy.types.FCurve]:
    """The F-curves animating ``obj`` through its active action (slot-aware), for reading."""
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return []
    action = ad.action
    if not is_slotted(action):
        return list(action.fcurves)
    slot = getattr(ad, "action_slot", None)
    if slot is None:
        return []
    from bpy_extras import anim_utils

    bag = anim_utils.action_get_channelbag_for_slot(action, slot)
    return list(bag.fcurves) if bag is not None else []


def keep_existing_action(obj: bpy.types.Object) -> str | None:
    """Push the object's current action into a muted NLA track and give it a fake user.

    Returns a one-line message for the user, or None when there was no action. The track is
    muted so the old motion does not blend under the new one; the fake user keeps the action
    even if the user later deletes the track.
    """
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return None
    old = ad.action
    old_slot = getattr(ad, "action_slot", None)
    old.use_fake_user = True
    start = int(np.floor(old.frame_range[0]))
    track = ad.nla_tracks.new()
    track.name = f"[kept] {old.name}"[:63]
    strip = track.strips.new(old.name[:63], start, old)
    if old_slot is not None and hasattr(strip, "action_slot") and strip.action_slot != old_slot:
        strip.action_slot = old_slot
    track.mute = True
    ad.action = None
    return f"previous action '{old.name}' kept in muted NLA track '{track.name}'"


def write_keys(fc: bpy.types.FCurve, frames: np.ndarray, values: np.ndarray) -> None:
    """Fill an empty F-curve with one key per frame in a single bulk call.

    ``keyframe_points.add`` + ``foreach_set("co")`` is 16-26x faster than ``keyframe_insert``
    per key (docs/blender.md, "Blender facts the code relies on"); ``update()`` then computes the handles once.
    """
    n = len(frames)
    co = np.empty(2 * n, dtype=np.float32)
    co[0::2] = frames
    co[1::2] = values
    fc.keyframe_points.add(n)
    fc.keyframe_points.foreach_set("co", co)
    fc.update()
