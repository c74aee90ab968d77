"""Joint maps: how a source skeleton's joints stand in for the 22 canonical joints.

A map is JSON (never pickle): ``{"name", "up_axis", "joints": {smpl_name: spec}}``, where a spec
is one candidate or a list of candidates tried in order, and a candidate is

- ``"SourceJoint"``: that joint's position;
- ``{"joint": "SourceJoint", "requires": [names]}``: the same, usable only if all ``requires`` exist;
- ``{"between": [A, B], "t": 0.25}``: the point ``t`` of the way from A to B (for a source spine
  with fewer joints than SMPL's);
- ``{"end_site": "SourceJoint"}``: the End Site of that joint (toes on rigs without toe joints).

In a list, a joint with a zero OFFSET (it sits on its parent) is passed over for the next
candidate, so one map serves rigs that do and do not put their neck and collar joints on the
chest joint.

Shipped maps live in ``pgt2m_engine/rig/maps/``; a user passes their own file for another rig.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .bvh.reader import BvhMotion
from ..errors import Pgt2mError
from ..limits import read_json
from ..motion.rotations import qrot
from ..motion.skeleton import JOINT_NAMES


class JointMapError(Pgt2mError, ValueError):
    """A map that is malformed or does not fit the skeleton it is applied to."""


@dataclass(frozen=True)
class JointMap:
    name: str
    up_axis: str
    joints: dict
    source: str  # where the map came from, for messages

    def resolve(self, motion: BvhMotion) -> list[dict]:
        """Pick, for each canonical joint, the first candidate the skeleton can satisfy.

        Returns 22 normalised specs ``{"kind": "joint"|"between"|"end_site", ...}``, or raises
        :class:`JointMapError` naming the joints that cannot be mapped.
        """
        names = set(motion.names)
        out, missing = [], []
        for smpl in JOINT_NAMES:
            spec = self.joints.get(smpl)
            cands = spec if isinstance(spec, list) else [spec]
            normal = [parse_entry(x, self.source, smpl) for x in cands if x is not None]
            # among alternatives, a joint sitting exactly on its parent (zero OFFSET, as cgspeed's
            # Neck and LeftShoulder) cannot stand for a distinct joint: prefer the next candidate
            chosen = next((c for k, c in enumerate(normal) if _usable(c, names, motion) and (k == len(normal) - 1 or not _coincides(c, motion))), None)
            if chosen is None:
                missing.append(smpl)
            out.append(chosen)
        if missing:
            raise JointMapError(f"map {self.name!r} cannot place {', '.join(missing)} on this skeleton")
        used: dict[str, str] = {}
        for smpl, c in zip(JOINT_NAMES, out):
            if c["kind"] != "joint":
                continue
            if c["joint"] in used:
                raise JointMapError(f"map {self.name!r} puts both {used[c['joint']]} and {smpl} on joint {c['joint']!r}: "
                                    "each canonical joint needs its own source joint (or a 'between' point)")
            used[c["joint"]] = smpl
        return out

    def to_json(self, description: str = "") -> dict:
        """The map as a JSON object that :func:`load_map` reads back."""
        out = {"name": self.name, "up_axis": self.up_axis, "joints": dict(self.joints)}
        return {**out, "description": description} if description else out

    def matches(self, motion: BvhMotion) -> bool:
        try:
            self.resolve(motion)
        except JointMapError:
            return False
        return True


def parse_entry(c: object, source: str, smpl: str) -> dict:
    """One candidate of a map entry as ``{"kind": "joint"|"between"|"end_site", ...}``, or a
    :class:`JointMapError` naming ``source`` and the SMPL joint ``smpl``."""
    if isinstance(c, str):
        return {"kind": "joint", "joint": c, "requires": []}
    if isinstance(c, dict):
        if isinstance(c.get("joint"), str):
            requires = c.get("requires", [])
            if isinstance(requires, list) and all(isinstance(r, str) for r in requires):
                return {"kind": "joint", "joint": c["joint"], "requires": list(requires)}
        between, t = c.get("between"), c.get("t", 0.5)
        if (isinstance(between, list) and len(between) == 2 and all(isinstance(b, str) for b in between)
                and isinstance(t, (int, float)) and not isinstance(t, bool) and 0.0 <= t <= 1.0):
            return {"kind": "between", "a": between[0], "b": between[1], "t": float(t), "requires": []}
        if isinstance(c.get("end_site"), str):
            return {"kind": "end_site", "joint": c["end_site"], "requires": []}
    raise JointMapError(f"{source}: entry for {smpl!r} is not a joint name, {{'joint': NAME, 'requires': [NAMES]}}, "
                        f"{{'between': [A, B], 't': 0..1}} or {{'end_site': NAME}}: {str(c)[:80]}")


def _usable(c: dict, names: set[str], motion: BvhMotion) -> bool:
    if not all(r in names for r in c["requires"]):
        return False
    if c["kind"] == "between":
        return c["a"] in names and c["b"] in names
    if c["kind"] == "end_site":
        return c["joint"] in names and motion.index(c["joint"]) in motion.end_sites
    return c["joint"] in names


def _coincides(c: dict, motion: BvhMotion) -> bool:
    if c["kind"] != "joint":
        return False
    j = motion.index(c["joint"])
    return motion.parents[j] >= 0 and float(np.linalg.norm(motion.offsets[j])) < 1e-6


def mapped_positions(motion: BvhMotion, specs: list[dict]) -> np.ndarray:
    """World positions ``(F, 22, 3)`` of the canonical joints, in the source's units and axes."""
    pos, glob = motion.world_transforms()
    out = np.empty((pos.shape[0], len(specs), 3))
    for k, c in enumerate(specs):
        if c["kind"] == "joint":
            out[:, k] = pos[:, motion.index(c["joint"])]
        elif c["kind"] == "between":
            a, b = pos[:, motion.index(c["a"])], pos[:, motion.index(c["b"])]
            out[:, k] = a + c["t"] * (b - a)
        else:
            j = motion.index(c["joint"])
            out[:, k] = pos[:, j] + qrot(glob[:, j], np.broadcast_to(motion.end_sites[j], pos[:, j].shape))
    return out


def parse_map(data: dict, source: str) -> JointMap:
    """Check a decoded map and build a :class:`JointMap`."""
    if not isinstance(data, dict) or not isinstance(data.get("joints"), dict):
        raise JointMapError(f"{source}: a joint map needs a 'joints' object")
    for smpl, spec in data["joints"].items():  # every entry checked now, not when a skeleton needs it
        for c in spec if isinstance(spec, list) else [spec]:
            parse_entry(c, source, smpl)
    if "name" in data and not isinstance(data["name"], str):
        raise JointMapError(f"{source}: 'name' must be a string")
    unknown = sorted(set(data["joints"]) - set(JOINT_NAMES))
    if unknown:
        raise JointMapError(f"{source}: unknown canonical joint names {unknown}")
    absent = [n for n in JOINT_NAMES if n not in data["joints"]]
    if absent:
        raise JointMapError(f"{source}: no entry for {', '.join(absent)}")
    up = str(data.get("up_axis", "Y")).upper()
    if up not in ("Y", "Z"):
        raise JointMapError(f"{source}: up_axis must be 'Y' or 'Z', got {up!r}")
    return JointMap(name=str(data.get("name", Path(source).stem)), up_axis=up, joints=data["joints"], source=source)


def load_map(path: str | os.PathLike) -> JointMap:
    """Read a user's joint map from JSON."""
    try:
        data = read_json(path, "joint map")
    except Pgt2mError as exc:
        raise JointMapError(str(exc)) from None
    return parse_map(data, str(path))


def shipped_maps() -> list[JointMap]:
    """The maps that come with the engine."""
    folder = resources.files("pgt2m_engine") / "rig" / "maps"
    return [parse_map(json.loads(f.read_text(encoding="utf-8")), f"maps/{f.name}") for f in sorted(folder.iterdir(), key=lambda f: f.name) if f.name.endswith(".json")]
