"""Find the 22 SMPL joints on any humanoid skeleton, for import (BVH) and bake (armatures).

The structure comes first, from the rest pose: the two feet are the deepest low leaves, the
head the deepest high one, the hands the deepest most-lateral ones; the hips are where the feet
and head chains meet (or a pelvis-named joint just above), and each limb is the chain from where
it branches off to its end. Along each chain the SMPL joints are then chosen in order by a small
dynamic programme whose cost combines what the names say (:mod:`rig_names`) with how far along
the chain each joint sits compared with the SMPL body (arc length over height, which A- and
T-poses share). SMPL joints a sparse rig lacks become ``between`` points on their neighbours'
segment, or an ``end_site`` past the last joint, as in the shipped maps.

The result is an ordinary :class:`~pgt2m_engine.rig.joint_map.JointMap` (``--write-map`` saves it for
editing) with a confidence and the list of guesses made.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .bvh.reader import BvhMotion
from .joint_map import JointMap, JointMapError, parse_map
from ..motion.kinematics import rest_positions
from .rig_names import NameInfo, parse_name
from ..motion.rotations import qrot
from ..motion.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS, REST_OFFSETS

LEG = ("hip", "knee", "ankle", "foot")
ARM = ("collar", "shoulder", "elbow", "wrist")
MIDLINE = ("spine1", "spine2", "spine3", "neck", "head")
# the part a name must say for each SMPL joint (sides dropped)
WANTED = {"hip": "thigh", "knee": "shin", "ankle": "foot", "foot": "toe", "collar": "collar", "shoulder": "upperarm",
          "elbow": "forearm", "wrist": "hand", "spine1": "spine", "spine2": "spine", "spine3": "spine", "neck": "neck",
          "head": "head"}
NAME_SILENT, NAME_OTHER, EXTRA, SKIP, GEOMETRY, ANCHOR = 0.6, 1.6, 0.4, 1.0, 4.0, 0.5
_AMBIGUOUS_COST = 0.15  # a word that names two parts ("Shoulder"): order along the chain decides


@dataclass(frozen=True)
class Skeleton:
    """A rig as the mapper sees it.

    names: ``n`` joint names; parents: ``(n,)``, -1 for roots; rest: ``(n, 3)`` rest-pose joint
    positions in one frame; ends: joint index -> ``(3,)`` position of its End Site (BVH) or bone
    tail (Blender); up, forward: unit vectors of that frame's up and the character's facing,
    used where names do not say which side is which."""

    names: list[str]
    parents: np.ndarray
    rest: np.ndarray
    ends: dict[int, np.ndarray]
    up: np.ndarray
    forward: np.ndarray


@dataclass(frozen=True)
class AutoMap:
    """``joint_map``: the map found; ``confidence``: 0..1 (1: every joint named as expected);
    ``guesses``: one line per SMPL joint placed without a name to confirm it; ``warnings``:
    ambiguous choices (two candidates for one joint)."""

    joint_map: JointMap
    confidence: float
    guesses: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """What an import prints: the confidence, then each guess and warning."""
        return ([f"joint map inferred from the skeleton (confidence {self.confidence:.2f})"]
                + [f"  guess: {g}" for g in self.guesses] + [f"  warning: {w} (check with --write-map)" for w in self.warnings])


def skeleton_of_bvh(motion: BvhMotion, up_axis: str = "Y", frame: int | None = None) -> Skeleton:
    """A BVH hierarchy's pose: the OFFSETs' rest pose (``frame=None``) or one frame's (files whose
    zero pose is not a standing figure, as Bandai-Namco's). BVH files face +Z with Y up by
    convention; ``up_axis="Z"`` for files made Z up."""
    if frame is None:
        pos = rest_positions(motion.offsets, motion.parents)
        ends = {j: pos[j] + np.asarray(off, float) for j, off in motion.end_sites.items()}
    else:
        one = replace(motion, rotations=motion.rotations[frame:frame + 1], translations=motion.translations[frame:frame + 1])
        world, glob = one.world_transforms()
        pos = world[0]
        js = list(motion.end_sites)
        tips = pos[js] + qrot(glob[0, js], np.array([motion.end_sites[j] for j in js], float).reshape(-1, 3))
        ends = dict(zip(js, tips))
    up = np.array([0.0, 1.0, 0.0]) if up_axis == "Y" else np.array([0.0, 0.0, 1.0])
    forward = np.array([0.0, 0.0, 1.0]) if up_axis == "Y" else np.array([0.0, -1.0, 0.0])
    return Skeleton(list(motion.names), np.asarray(motion.parents), pos, ends, up, forward)


def auto_map_bvh(motion: BvhMotion, name: str = "auto", up_axis: str = "Y") -> AutoMap:
    """:func:`auto_map` on the rest pose, or on the first frame when the rest pose is not an
    upright figure (the mapper's chains need heads up and feet down)."""
    try:
        return auto_map(skeleton_of_bvh(motion, up_axis), name)
    except JointMapError as first:
        try:
            return auto_map(skeleton_of_bvh(motion, up_axis, frame=0), name)
        except JointMapError:
            raise first from None


class _Tree:
    """Parent/child walks over a skeleton."""

    def __init__(self, parents: np.ndarray):
        self.parents = parents
        self.children: list[list[int]] = [[] for _ in parents]
        for j, p in enumerate(parents):
            if p >= 0:
                self.children[p].append(j)
        self.depth = np.zeros(len(parents), int)
        for j in range(len(parents)):  # any order: a rig's re-linked deform bones need not be sorted
            p = parents[j]
            while p >= 0:
                self.depth[j] += 1
                p = parents[p]

    def ancestors(self, j: int) -> list[int]:
        """``j`` and its ancestors, ``j`` first."""
        out = [j]
        while self.parents[out[-1]] >= 0:
            out.append(int(self.parents[out[-1]]))
        return out

    def lca(self, *joints: int) -> int:
        common = set(self.ancestors(joints[0]))
        for j in joints[1:]:
            common &= set(self.ancestors(j))
        if not common:
            raise JointMapError("the legs, arms and head are not joined in one hierarchy")
        return max(common, key=lambda a: self.depth[a])

    def path(self, top: int, bottom: int) -> list[int]:
        """Joints strictly below ``top`` down to ``bottom``, top first."""
        up = self.ancestors(bottom)
        return list(reversed(up[: up.index(top)]))

    def leaves(self) -> list[int]:
        return [j for j, c in enumerate(self.children) if not c]


def _smpl_arcs() -> dict[str, float]:
    """Arc length of each SMPL joint from its chain's start, over the body's arc height (see
    :meth:`_Mapper._arc_height`)."""
    rest = rest_positions(REST_OFFSETS, PARENTS)
    arcs = {}
    for chain, start, names in (("leg", "pelvis", [f"left_{j}" for j in LEG]), ("arm", "spine3", [f"left_{j}" for j in ARM]),
                                ("mid", "pelvis", list(MIDLINE))):
        prev, total = rest[JOINT_INDEX[start]], 0.0
        for name in names:
            total += float(np.linalg.norm(rest[JOINT_INDEX[name]] - prev))
            prev = rest[JOINT_INDEX[name]]
            arcs[name.removeprefix("left_")] = total
    height = arcs["head"] + arcs["foot"]
    return {k: v / height for k, v in arcs.items()}


SMPL_ARCS = _smpl_arcs()


def _name_cost(target: str, info: NameInfo) -> float:
    want = WANTED[target]
    if not info.parts:
        cost = NAME_SILENT
    elif want in info.parts:
        cost = 0.0 if len(info.parts) == 1 else _AMBIGUOUS_COST
    else:
        cost = NAME_OTHER
    return cost + (EXTRA if info.extra else 0.0)


def _assign(chain: list[int], arcs: np.ndarray, targets: tuple[str, ...], infos: list[NameInfo],
            anchors: dict[str, int] | None = None) -> list[int | None]:
    """Ordered assignment of ``targets`` to distinct joints of ``chain`` (or None: the rig lacks
    it), minimising name and arc-length costs. ``arcs (len(chain),)``: each joint's arc length
    from the chain's start over body height; ``anchors``: target -> the joint structure says it
    is (SMPL's spine3 is where the arms branch), which costs the others ``ANCHOR`` more."""
    anchors = anchors or {}
    m, k = len(chain), len(targets)
    inf = float("inf")
    # best[t][i]: cost of placing targets[:t] using chain[:i]
    best = np.full((k + 1, m + 1), inf)
    best[0, :] = 0.0
    choice = np.zeros((k + 1, m + 1), int)  # -1: target skipped, else the joint index used
    for t in range(1, k + 1):
        target = targets[t - 1]
        for i in range(m + 1):
            best[t, i], choice[t, i] = best[t - 1, i] + SKIP, -1
            for c in range(i):
                cost = (best[t - 1, c] + _name_cost(target, infos[chain[c]])
                        + GEOMETRY * abs(arcs[c] - SMPL_ARCS[target])
                        + (ANCHOR if anchors.get(target, chain[c]) != chain[c] else 0.0))
                if cost < best[t, i]:
                    best[t, i], choice[t, i] = cost, c
            if i > 0 and best[t, i - 1] < best[t, i]:
                best[t, i], choice[t, i] = best[t, i - 1], choice[t, i - 1]
    out: list[int | None] = [None] * k
    i = m
    for t in range(k, 0, -1):
        c = choice[t, i]
        if c >= 0:
            out[t - 1] = chain[c]
            i = c
    return out


class _Mapper:
    def __init__(self, skel: Skeleton):
        self.skel = skel
        self.tree = _Tree(skel.parents)
        self.infos = [parse_name(n) for n in skel.names]
        self.up = self._up_axis()
        self.left = self._left_axis()
        heights = skel.rest @ self.up
        self.floor, self.top = float(heights.min()), float(heights.max())
        self.height = max(self.top - self.floor, 1e-9)
        self.guesses: list[str] = []
        self.warnings: list[str] = []
        self.confirmed: set[str] = set()  # SMPL joints whose rig joint is named for their part

    def _named(self, part: str) -> list[int]:
        return [j for j, i in enumerate(self.infos) if i.parts == (part,) and not i.extra]

    def _up_axis(self) -> np.ndarray:
        """The hint, unless named head and feet say another axis is up."""
        heads, feet = self._named("head"), self._named("foot") + self._named("toe")
        if heads and feet:
            d = self.skel.rest[heads].mean(0) - self.skel.rest[feet].mean(0)
            axis = int(np.argmax(np.abs(d)))
            up = np.zeros(3)
            up[axis] = np.sign(d[axis])
            return up
        return np.asarray(self.skel.up, float)

    def _left_axis(self) -> np.ndarray:
        """Character's left: from sided names where there are any, else up x forward."""
        fwd = np.asarray(self.skel.forward, float)
        fwd = fwd - (fwd @ self.up) * self.up
        if np.linalg.norm(fwd) < 1e-6:  # names said another axis is up than the hint: any horizontal one
            fwd = np.cross(self.up, [1.0, 0.0, 0.0]) if abs(self.up[0]) < 0.9 else np.cross(self.up, [0.0, 1.0, 0.0])
        left = np.cross(self.up, fwd)
        left /= np.linalg.norm(left)
        lefts = [j for j, i in enumerate(self.infos) if i.side == "left"]
        rights = [j for j, i in enumerate(self.infos) if i.side == "right"]
        if lefts and rights:
            across = self.skel.rest[lefts].mean(0) - self.skel.rest[rights].mean(0)
            across -= (across @ self.up) * self.up
            if np.linalg.norm(across) > 1e-9:
                left = across / np.linalg.norm(across)
        return left

    def _side_of(self, j: int, centre: float) -> str | None:
        side = self.infos[j].side
        if side:
            return side
        x = float(self.skel.rest[j] @ self.left) - centre
        return "left" if x > 0 else "right" if x < 0 else None

    def _deepest(self, joints: list[int]) -> int | None:
        return max(joints, key=lambda j: (self.tree.depth[j], -j)) if joints else None

    def _through(self, leaf: int, part: str) -> bool:
        """Whether a joint named for ``part`` is the leaf or one of its four nearest ancestors."""
        return any(self.infos[a].parts == (part,) for a in self.tree.ancestors(leaf)[:5])

    def _ends(self) -> dict[str, int]:
        """The leaf ending each limb and the head's."""
        rest, leaves = self.skel.rest, self.tree.leaves()
        h = (rest @ self.up - self.floor) / self.height
        # the head: high and on the midline (a T-pose's wrists are nearly as high), which is the
        # median across the joints of a symmetric body
        centre = float(np.median(rest @ self.left))
        off_centre = np.abs(rest @ self.left - centre) / self.height
        head = self._deepest([j for j in range(len(rest)) if h[j] > 0.85 and off_centre[j] < 0.1])
        if head is None:
            head = int(np.argmax(h))
        ends = {"head": head}
        lateral = {j: float(rest[j] @ self.left) - centre for j in leaves}
        for side, sign in (("left", 1.0), ("right", -1.0)):
            low = [j for j in leaves if h[j] < 0.15 and self._side_of(j, centre) == side]
            # through a toe-named joint where there is one (not a toe digit off the metatarsals), then
            # the deepest (IK helpers hang off the root), then the toe rather than the heel
            forward = rest @ np.cross(self.left, self.up)
            ends[f"{side}_foot"] = max(low, key=lambda j: (self._through(j, "toe"), self.tree.depth[j], forward[j])) if low else None
            # the fingertips: through a hand-named joint, else the deepest leaves off the midline
            # (twist and IK bones end sooner), whether the arms are out (T-pose) or down
            arm = [j for j in leaves if h[j] > 0.2 and sign * lateral[j] > 0.05 * self.height]
            ends[f"{side}_hand"] = max(arm, key=lambda j: (self._through(j, "hand"), self.tree.depth[j], sign * lateral[j])) if arm else None
        missing = [part for part in ("head", "left_foot", "right_foot", "left_hand", "right_hand") if ends.get(part) is None]
        if missing:
            raise JointMapError(f"no {', '.join(p.replace('_', ' ') for p in missing)} found in the skeleton "
                                "(a humanoid needs a head above two arms and two legs)")
        return ends

    def _pelvis(self, ends: dict[str, int]) -> int:
        """Where legs and spine meet, or a pelvis-named joint at most two joints above it."""
        meet = self.tree.lca(ends["left_foot"], ends["right_foot"], ends["head"])
        for a in self.tree.ancestors(meet)[:3]:
            near = np.linalg.norm(self.skel.rest[a] - self.skel.rest[meet]) < 0.12 * self.height
            if self.infos[a].parts == ("pelvis",) and near:
                return a
        return meet

    def _arcs(self, start: int, chain: list[int]) -> np.ndarray:
        """Arc length of each chain joint from ``start``, unnormalised."""
        pts = self.skel.rest[[start, *chain]]
        return np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))

    def _arc_height(self, pelvis: int, ends: dict[str, int]) -> float:
        """Pelvis-to-head plus mean pelvis-to-foot arc length: a body size that, unlike height,
        does not change with the pose."""
        head = self._arcs(pelvis, self.tree.path(pelvis, ends["head"]))
        legs = [self._arcs(pelvis, self.tree.path(pelvis, ends[f"{s}_foot"]))[-1] for s in ("left", "right")]
        return max(float(head[-1]) + float(np.mean(legs)), 1e-9)

    def _chain(self, start: int, end: int, targets: tuple[str, ...], names: tuple[str, ...], label: str,
               anchors: dict[str, int] | None = None) -> dict:
        """SMPL specs for one chain: ``names`` are the SMPL joint names of ``targets``."""
        # a joint on its parent (zero OFFSET, as cgspeed's LowerBack and LeftShoulder) cannot stand
        # for a distinct SMPL joint
        chain = [j for j in self.tree.path(start, end)
                 if np.linalg.norm(self.skel.rest[j] - self.skel.rest[self.skel.parents[j]]) > 1e-4 * self.height]
        chosen = _assign(chain, self._arcs(start, chain) / self.arc_height, targets, self.infos, anchors)
        self._taken, self._ends_used = {c for c in chosen if c is not None}, set()
        specs: dict = {}
        for k, (target, smpl, j) in enumerate(zip(targets, names, chosen)):
            if j is not None:
                specs[smpl] = self.skel.names[j]
                if WANTED[target] in self.infos[j].parts:
                    self.confirmed.add(smpl)
                else:
                    self.guesses.append(f"{smpl}: {self.skel.names[j]!r} (by its place on the {label})")
                self._warn_rivals(smpl, target, j, chain, chosen, k)
                continue
            specs[smpl] = self._synthesise(smpl, target, k, start, chain, chosen, targets)
        return specs

    def _warn_rivals(self, smpl: str, target: str, j: int, chain: list[int], chosen: list, k: int) -> None:
        """Two joints named for the same part between the neighbours' choices: say which was taken."""
        lo = chain.index(chosen[k - 1]) + 1 if k > 0 and chosen[k - 1] is not None else 0
        hi = next((chain.index(c) for c in chosen[k + 1:] if c is not None), len(chain))
        # segments of one bone (Rigify's DEF-thigh.L and DEF-thigh.L.001) are not rivals
        words = [t for t in self.infos[j].tokens if not t.isdigit()]
        rivals = [c for c in chain[lo:hi] if c != j and self.infos[c].parts == (WANTED[target],) and not self.infos[c].extra
                  and [t for t in self.infos[c].tokens if not t.isdigit()] != words]
        if rivals and not self.infos[j].extra:
            self.warnings.append(f"{smpl}: candidates {self.skel.names[j]!r} and {self.skel.names[rivals[0]]!r}; "
                                 f"chose {self.skel.names[j]!r}")

    def _synthesise(self, smpl: str, target: str, k: int, start: int, chain: list[int], chosen: list,
                    targets: tuple) -> dict | str:
        """A joint the rig lacks: a point between its neighbours, or the End Site past the last."""
        before = next((chosen[i] for i in range(k - 1, -1, -1) if chosen[i] is not None), start)
        after_k = next((i for i in range(k + 1, len(chosen)) if chosen[i] is not None), None)
        if after_k is not None:
            after = chosen[after_k]
            a_arc = SMPL_ARCS[targets[chosen.index(before)]] if before in chosen else 0.0
            t = (SMPL_ARCS[target] - a_arc) / max(SMPL_ARCS[targets[after_k]] - a_arc, 1e-9)
            t = float(np.clip(round(t, 2), 0.05, 0.95))
            self.guesses.append(f"{smpl}: placed {t:.2f} of the way from {self.skel.names[before]!r} to "
                                f"{self.skel.names[after]!r} (the rig has no {target} joint)")
            return {"between": [self.skel.names[before], self.skel.names[after]], "t": t}
        # past the chain's last choice: its end point, then joints after it, each used once
        if before in self.skel.ends and before not in self._ends_used:
            self._ends_used.add(before)
            self.guesses.append(f"{smpl}: the end of {self.skel.names[before]!r} (the rig has no {target} joint)")
            return {"end_site": self.skel.names[before]}
        spare = [c for c in chain[chain.index(before) + 1:] if c not in self._taken] if before in chain else []
        if spare:
            self._taken.add(spare[0])
            self.guesses.append(f"{smpl}: {self.skel.names[spare[0]]!r}, the joint after {self.skel.names[before]!r}")
            return self.skel.names[spare[0]]
        raise JointMapError(f"no {target} joint (nor an end site to place it on) after {self.skel.names[before]!r}")

    def _check_upright(self, joints: dict) -> None:
        """Head above hips above ankles, else this pose cannot be read (see :func:`auto_map_bvh`)."""
        index = {n: j for j, n in enumerate(self.skel.names)}
        h = {k: float(self.skel.rest[index[joints[k]]] @ self.up) for k in ("head", "pelvis", "left_ankle", "right_ankle")
             if isinstance(joints[k], str)}
        if not h.get("head", np.inf) > h["pelvis"] > max(h.get("left_ankle", -np.inf), h.get("right_ankle", -np.inf)):
            raise JointMapError("the skeleton's pose is not upright (head above hips above feet)")

    def run(self, name: str) -> AutoMap:
        ends = self._ends()
        pelvis = self._pelvis(ends)
        self.arc_height = self._arc_height(pelvis, ends)
        joints: dict = {"pelvis": self.skel.names[pelvis]}
        self.confirmed.add("pelvis")  # where legs and spine meet: the structure says so, whatever its name
        legs_from = self.tree.lca(ends["left_foot"], ends["right_foot"])
        arms_from = self.tree.lca(ends["left_hand"], ends["right_hand"])
        joints.update(self._chain(pelvis, ends["head"], MIDLINE, MIDLINE, "spine", {"spine3": arms_from}))
        for side in ("left", "right"):
            joints.update(self._chain(legs_from, ends[f"{side}_foot"], LEG, tuple(f"{side}_{j}" for j in LEG), f"{side} leg"))
            joints.update(self._chain(arms_from, ends[f"{side}_hand"], ARM, tuple(f"{side}_{j}" for j in ARM), f"{side} arm"))
        self._check_upright(joints)
        up_axis = "Z" if abs(self.up[2]) > 0.5 else "Y"
        joint_map = parse_map({"name": name, "up_axis": up_axis, "joints": {j: joints[j] for j in JOINT_NAMES}}, f"auto:{name}")
        confidence = round(len(self.confirmed) / len(JOINT_NAMES), 2)
        return AutoMap(joint_map, confidence, self.guesses, self.warnings)


def auto_map(skeleton: Skeleton, name: str = "auto") -> AutoMap:
    """Map ``skeleton``'s joints onto SMPL-22, or raise :class:`JointMapError` with one line naming
    the body parts not found."""
    if len(skeleton.names) < 5:
        raise JointMapError(f"only {len(skeleton.names)} joints: a humanoid needs at least a spine, two arms and two legs")
    return _Mapper(skeleton).run(name)
