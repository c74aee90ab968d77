"""``pgt2m eval probes``: does the motion do what the prompt says? Kinematic checks on generations.

One probe per content label of the corpus (the 25 Bandai-Namco contents and the CMU groups),
plus turns, styles, speeds and the order of two and three actions. Each probe generates its
prompt(s) with a few seeds, measures a number from the joint positions, and passes when the check
holds for at least 2 of 3 seeds (a majority). ``--on-data`` runs the same measures on real
corpus clips of the probe's action, which shows that each threshold is one real motion meets.

Positions are ``(F, 22, 3)``, Z up, the body starting at the origin facing -Y (left is +X).
Foot skating is the share of in-contact frames whose foot moves faster than 0.25 m/s, with
contact decided by height alone (the sole within 5 cm of the ground), so that a sliding foot
counts: the contact flags of :func:`features.foot_contacts` also require a slow foot.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..motion.clip import GENERATED_FPS, MotionClip
from ..motion.clip_ops import face_and_ground, facing_angle
from ..control.constraints import Constraints
from ..motion.features import CONTACT_HEIGHT
from ..generate import Generator, Settings
from ..motion.skeleton import FOOT_JOINTS, JOINT_INDEX, SOLE_HEIGHT

J = JOINT_INDEX
SKATE_SPEED = 0.25  # m/s
Positions = np.ndarray


# --- measures (metres, degrees, m/s) ---

def forward_distance(p: Positions) -> float:
    """Ground distance travelled along the starting facing direction (-Y)."""
    return float(p[0, 0, 1] - p[-1, 0, 1])


def leftward_distance(p: Positions) -> float:
    """Ground distance travelled to the starting left (+X)."""
    return float(p[-1, 0, 0] - p[0, 0, 0])


def ground_speed(p: Positions, fps: float = GENERATED_FPS) -> float:
    return float(np.linalg.norm(np.diff(p[:, 0, :2], axis=0), axis=1).mean() * fps)


def heading_change(p: Positions) -> float:
    """Degrees turned from the first to the last frame, counter-clockwise seen from above positive."""
    h = np.unwrap(facing_angle(p))
    return float(np.degrees(h[-1] - h[0]))


def heading_travel(p: Positions) -> float:
    """Total degrees turned either way (a pirouette counts in full)."""
    return float(np.degrees(np.abs(np.diff(np.unwrap(facing_angle(p)))).sum()))


def circle_gap(p: Positions) -> float:
    """How far (m) the pelvis ends from where it started on the ground, after turning 300..420
    degrees along a path of at least 3 m (else infinity: no circle)."""
    path = float(np.linalg.norm(np.diff(p[:, 0, :2], axis=0), axis=1).sum())
    if not 300 <= abs(heading_change(p)) <= 420 or path < 3.0:
        return float("inf")
    return float(np.linalg.norm(p[-1, 0, :2] - p[0, 0, :2]))


def rise_above(p: Positions, joint: str, ref: str) -> float:
    """Highest ``joint`` gets above ``ref`` (m; negative: never above)."""
    return float((p[:, J[joint], 2] - p[:, J[ref], 2]).max())


def head_drop(p: Positions) -> float:
    """How far the head drops below its height at the start."""
    return float(p[0, J["head"], 2] - p[:, J["head"], 2].min())


def forward_reach(p: Positions) -> float:
    """Furthest a wrist gets in front of the pelvis, along the body's facing direction."""
    h = facing_angle(p)
    fwd = np.stack([np.cos(h), np.sin(h)], axis=-1)
    wrists = p[:, [J["left_wrist"], J["right_wrist"]], :2] - p[:, None, 0, :2]
    return float(np.einsum("fwk,fk->fw", wrists, fwd).max())


def wrist_speed(p: Positions, fps: float = GENERATED_FPS) -> float:
    """Peak speed (m/s) of either wrist relative to the pelvis, over 3-frame windows."""
    rel = p[:, [J["left_wrist"], J["right_wrist"]]] - p[:, None, 0]
    return float((np.linalg.norm(rel[3:] - rel[:-3], axis=-1) * fps / 3).max()) if len(p) > 3 else 0.0


def limb_motion(p: Positions, fps: float = GENERATED_FPS) -> float:
    """Mean speed (m/s) of the wrists and ankles relative to the pelvis: how much the body moves."""
    limbs = [J["left_wrist"], J["right_wrist"], J["left_ankle"], J["right_ankle"]]
    rel = p[:, limbs] - p[:, None, 0]
    return float(np.linalg.norm(np.diff(rel, axis=0), axis=-1).mean() * fps)


def airborne(p: Positions) -> float:
    """Highest the lowest sole gets off the ground (m): > 0 means both feet left it."""
    return float((p[:, FOOT_JOINTS, 2] - SOLE_HEIGHT).min(axis=1).max())


def foot_height(p: Positions) -> float:
    return float(p[:, FOOT_JOINTS, 2].max())


def hands_meet(p: Positions) -> float:
    """Closest the two wrists come (m)."""
    return float(np.linalg.norm(p[:, J["left_wrist"]] - p[:, J["right_wrist"]], axis=-1).min())


def foot_skating(p: Positions, fps: float = GENERATED_FPS) -> float:
    """Share of in-contact foot frames (sole within 5 cm of the ground) whose foot moves faster
    than ``SKATE_SPEED`` on the ground plane."""
    feet = p[:, FOOT_JOINTS]
    low = feet[:, :, 2] - SOLE_HEIGHT < CONTACT_HEIGHT
    speed = np.linalg.norm(np.diff(feet[:, :, :2], axis=0), axis=-1) * fps
    contact = low[1:] & low[:-1]
    return float((speed[contact] > SKATE_SPEED).mean()) if contact.any() else 0.0


def _wrist_up(side: str, ref: str) -> Callable[[Positions], float]:
    """How high ``side``'s wrist gets above ``ref`` ("shoulder": its own shoulder, or "head")."""
    return lambda p: rise_above(p, f"{side}_wrist", f"{side}_shoulder" if ref == "shoulder" else ref)


def either_wrist_up(ref: str) -> Callable[[Positions], float]:
    return lambda p: max(_wrist_up("left", ref)(p), _wrist_up("right", ref)(p))


def both_wrists_up(ref: str) -> Callable[[Positions], float]:
    return lambda p: min(_wrist_up("left", ref)(p), _wrist_up("right", ref)(p))


def only_wrist_up(side: str, ref: str) -> Callable[[Positions], float]:
    """> 0 when ``side``'s wrist gets above ``ref`` and the other one does not."""
    other = "right" if side == "left" else "left"
    return lambda p: _wrist_up(side, ref)(p) - max(_wrist_up(other, ref)(p), 0.0)


def _parts(p: Positions, n: int) -> list[Positions]:
    return np.array_split(p, n)


# --- the probes ---

@dataclass(frozen=True)
class Probe:
    """``measure`` takes the positions of each prompt's clip and returns one number; ``passes``
    judges it. ``label``: the corpus action it covers; ``data_phrase``: a training verb phrase of
    that action, which picks the real clips ``--on-data`` measures (empty: no data check)."""

    name: str
    label: str
    prompts: tuple[str, ...]
    check: str
    measure: Callable[[list[Positions]], float]
    passes: Callable[[float], bool]
    seconds: float = 5.0
    data_phrase: str = ""


def _one(name: str, label: str, prompt: str, check: str, measure: Callable[[Positions], float],
         passes: Callable[[float], bool], data_phrase: str = "", seconds: float = 5.0) -> Probe:
    return Probe(name, label, (prompt,), check, lambda ps: measure(ps[0]), passes, seconds, data_phrase)


def _faster(name: str, label: str, fast: str, slow: str) -> Probe:
    return Probe(name, label, (fast, slow), "first faster than second (m/s difference)",
                 lambda ps: ground_speed(ps[0]) - ground_speed(ps[1]), lambda v: v > 0)


def _in_order(p: Positions, checks: list[Callable[[Positions], bool]]) -> float:
    """How many of the clip's equal parts do their own action (all must, for a pass)."""
    return float(sum(c(part) for c, part in zip(checks, _parts(p, len(checks)))))


def _order(name: str, prompt: str, checks: list[Callable[[Positions], bool]], words: str, seconds: float) -> Probe:
    return Probe(name, "order", (prompt,), f"{words} (parts right of {len(checks)})",
                 lambda ps: _in_order(ps[0], checks), lambda v, n=len(checks): v == n, seconds)


WALKS = lambda p: forward_distance(p) >= 0.5  # noqa: E731
RIGHT_UP = lambda p: _wrist_up("right", "shoulder")(p) > 0  # noqa: E731
TURNS_AROUND = lambda p: abs(heading_change(p)) >= 120  # noqa: E731
KICKS = lambda p: foot_height(p) >= 0.35  # noqa: E731
BOWS = lambda p: float(p[:, J["head"], 2].max() - p[:, J["head"], 2].min()) >= 0.2  # noqa: E731

PROBES: list[Probe] = [
    # Bandai-Namco contents (25)
    _one("walk", "bandai:walk", "a person walks forward", ">= 1 m forward in 5 s", forward_distance, lambda v: v >= 1.0, "walks forward"),
    _faster("run faster than walk", "bandai:run", "a person runs forward", "a person walks forward"),
    _faster("dash faster than run", "bandai:dash", "a person sprints forward", "a person jogs forward"),
    _one("walk backwards", "bandai:walk-back", "a person walks backwards", ">= 0.5 m backwards",
         lambda p: -forward_distance(p), lambda v: v >= 0.5, "walks backwards"),
    _one("walk left", "bandai:walk-left", "a person walks to the left", ">= 0.5 m to the left",
         leftward_distance, lambda v: v >= 0.5, "walks to the left"),
    _one("walk right", "bandai:walk-right", "a person walks to the right", ">= 0.5 m to the right",
         lambda p: -leftward_distance(p), lambda v: v >= 0.5, "walks to the right"),
    _one("turn left", "bandai:walk-turn-left", "a person walks and turns left", "ends 60..120 deg left",
         heading_change, lambda v: 60 <= v <= 120, "walks and turns left"),
    _one("turn right", "bandai:walk-turn-right", "a person walks and turns right", "ends 60..120 deg right",
         lambda p: -heading_change(p), lambda v: 60 <= v <= 120, "walks and turns right"),
    _one("bow", "bandai:bow", "a person bows", "head drops >= 0.15 m", head_drop, lambda v: v >= 0.15, "bows"),
    _one("wave goodbye", "bandai:bye", "a person waves goodbye", "a wrist above its shoulder",
         either_wrist_up("shoulder"), lambda v: v > 0, "waves goodbye"),
    _one("wave bye-bye", "bandai:byebye", "a person waves bye-bye", "a wrist above its shoulder",
         either_wrist_up("shoulder"), lambda v: v > 0, "waves bye-bye"),
    _one("show the way", "bandai:guide", "a person points the way with a hand", "a wrist >= 0.3 m in front of the pelvis",
         forward_reach, lambda v: v >= 0.3, "points the way with a hand"),
    _one("respond", "bandai:respond", "a person responds with a gesture", "wrists or ankles move >= 0.15 m/s",
         limb_motion, lambda v: v >= 0.15, "responds with a gesture"),
    _one("call over", "bandai:call", "a person beckons someone with a hand", "a wrist >= 0.3 m in front of the pelvis",
         forward_reach, lambda v: v >= 0.3, "beckons someone with a hand"),
    _one("punch", "bandai:punch", "a person punches", "a wrist >= 0.3 m in front of the pelvis",
         forward_reach, lambda v: v >= 0.3, "punches"),
    _one("kick", "bandai:kick", "a person kicks", "a foot >= 0.35 m up", foot_height, lambda v: v >= 0.35, "kicks"),
    _one("slash", "bandai:slash", "a person slashes with a sword", "a wrist moves >= 2 m/s",
         wrist_speed, lambda v: v >= 2.0, "slashes with a sword"),
    _one("dance", "bandai:dance-long", "a person dances to music", "wrists and ankles move >= 0.3 m/s",
         limb_motion, lambda v: v >= 0.3, "dances to music"),
    _one("short dance", "bandai:dance-short", "a person does a short dance", "wrists and ankles move >= 0.3 m/s",
         limb_motion, lambda v: v >= 0.3, "does a short dance"),
    _one("wave both hands", "bandai:wave-both-hands", "a person waves both hands", "both wrists above their shoulders",
         both_wrists_up("shoulder"), lambda v: v > 0, "waves both hands"),
    _one("wave left hand", "bandai:wave-left-hand", "a person waves with the left hand", "left wrist above shoulder, right not",
         only_wrist_up("left", "shoulder"), lambda v: v > 0, "waves with the left hand"),
    _one("wave right hand", "bandai:wave-right-hand", "a person waves with the right hand", "right wrist above shoulder, left not",
         only_wrist_up("right", "shoulder"), lambda v: v > 0, "waves with the right hand"),
    _one("raise both hands", "bandai:raise-up-both-hands", "a person raises both hands", "both wrists above the head",
         both_wrists_up("head"), lambda v: v > 0, "raises both hands"),
    _one("raise left hand", "bandai:raise-up-left-hand", "a person raises the left hand", "left wrist above the head, right not",
         only_wrist_up("left", "head"), lambda v: v > 0, "raises the left hand"),
    _one("raise right hand", "bandai:raise-up-right-hand", "a person raises the right hand", "right wrist above the head, left not",
         only_wrist_up("right", "head"), lambda v: v > 0, "raises the right hand"),
    # CMU groups
    _one("jump forward", "cmu:playground jumps", "a person jumps forward several times", "both feet >= 5 cm off the ground",
         airborne, lambda v: v >= 0.05, "jumps forward several times, then turns around"),
    _one("jump and balance", "cmu:jump, balance", "a person jumps, then balances", "both feet >= 5 cm off the ground",
         airborne, lambda v: v >= 0.05, "jumps, then balances"),
    _one("climb", "cmu:playground climb", "a person climbs up, then jumps down", "a wrist above the head",
         either_wrist_up("head"), lambda v: v > 0, "climbs up, then jumps down"),
    _one("strike", "cmu:punch/strike", "a person strikes with the fists", "a wrist >= 0.3 m in front of the pelvis",
         forward_reach, lambda v: v >= 0.3, "strikes with the fists"),
    _one("pick up", "cmu:bend over, scoop up", "a person bends down to pick something up", "head drops >= 0.4 m",
         head_drop, lambda v: v >= 0.4, "bends down to pick something up, then stands up and raises an arm"),
    _one("swordplay", "cmu:swordplay", "a person swings a sword", "a wrist moves >= 2 m/s",
         wrist_speed, lambda v: v >= 2.0, "swings a sword"),
    _one("wash", "cmu:wash self", "a person washes itself", "the wrists come within 0.4 m",
         hands_meet, lambda v: v <= 0.4, "washes itself"),
    _one("uneven ground", "cmu:walk on uneven terrain", "a person walks over uneven ground", ">= 1 m forward",
         forward_distance, lambda v: v >= 1.0, "walks over uneven ground"),
    _one("pirouette", "cmu:dance", "a person dances and spins in a pirouette", "turns >= 180 deg in all in 8 s",
         heading_travel, lambda v: v >= 180, "dances and spins in a pirouette", seconds=8.0),
    _one("dribble", "cmu:basketball", "a person dribbles a basketball while moving forward", ">= 1 m forward",
         forward_distance, lambda v: v >= 1.0, "dribbles a basketball while moving forward"),
    _faster("brisk faster than slow walk", "cmu:slow/brisk walk", "a person walks briskly", "a person walks slowly"),
    # turns
    _one("turn around", "turn", "a person turns around", "ends 150..210 deg round",
         lambda p: abs(heading_change(p)), lambda v: 150 <= v <= 210, "turns around"),
    _one("walk in a circle", "turn", "a person walks in a circle", "turns 300..420 deg over >= 3 m, ends <= 1 m from its start",
         circle_gap, lambda v: v <= 1.0, seconds=8.0),
    _one("straight walk", "turn", "a person walks forward", "heading drifts < 20 deg in 5 s",
         lambda p: abs(heading_change(p)), lambda v: v < 20, "walks forward"),
    # styles
    _faster("energetic faster than elderly", "style", "an energetic person walks forward", "an elderly person walks forward"),
    _faster("happy faster than sad", "style", "a happy person walks forward", "a sad person walks forward"),
    # orders
    _order("walk, then wave", "a person walks forward, then waves with the right hand", [WALKS, RIGHT_UP],
           "walks in the 1st half, right wrist up in the 2nd", 8.0),
    _order("bow, then walk", "a person bows, then walks forward", [BOWS, WALKS], "bows in the 1st half, walks in the 2nd", 8.0),
    _order("walk, turn around, kick", "a person walks forward, then turns around, and then kicks",
           [WALKS, TURNS_AROUND, KICKS], "walks, turns round, kicks: one per third", 9.0),
]


@dataclass
class ProbeResult:
    name: str
    label: str
    prompt: str
    values: list[float]
    threshold: str
    passed: int
    total: int
    data: list[float] = field(default_factory=list)  # the measure on real clips (--on-data)
    data_passed: int = 0

    @property
    def ok(self) -> bool:
        return self.passed * 2 > self.total


def run_probes(gen: Generator, seeds: tuple[int, ...] = (0, 1, 2), base: Settings = Settings(),
               probes: list[Probe] = PROBES, constraints: Constraints | None = None) -> list[ProbeResult]:
    """Every probe, then the physical and determinism checks over all generations; ``base`` gives
    the sampling settings (sampler, steps, guidance), each probe its seconds and seeds, and
    ``constraints`` (e.g. a start pose) apply to every generation: does the text still decide?"""
    cache: dict[tuple[str, int, float], MotionClip] = {}

    def positions(prompt: str, seed: int, seconds: float) -> Positions:
        key = (prompt, seed, seconds)
        if key not in cache:
            cache[key] = gen.generate(prompt, replace(base, seconds=seconds, seed=seed), constraints).clip
        return cache[key].positions()

    results = []
    for probe in probes:
        values = [probe.measure([positions(p, s, probe.seconds) for p in probe.prompts]) for s in seeds]
        results.append(ProbeResult(probe.name, probe.label, " | ".join(probe.prompts), values, probe.check,
                                   sum(bool(probe.passes(v)) for v in values), len(values)))
    clips = [c.positions() for c in cache.values()]
    pen = [float(max(0.0, -(p[:, FOOT_JOINTS, 2] - SOLE_HEIGHT).min())) for p in clips]
    results.append(ProbeResult("no ground penetration", "physics", "all generations", pen, "<= 0.02 m", sum(v <= 0.02 for v in pen), len(pen)))
    skate = [foot_skating(p) for p in clips]
    results.append(ProbeResult("foot skating", "physics", "all generations", skate,
                               f"<= 10 % of contact frames faster than {SKATE_SPEED} m/s", sum(v <= 0.1 for v in skate), len(skate)))
    a, b, c = (gen.generate("a person walks forward", replace(base, seconds=4.0, seed=s), constraints).clip.positions() for s in (7, 7, 8))
    same, other = float(np.abs(a - b).max()), float(np.abs(a - c).mean())
    results.append(ProbeResult("same seed, same motion", "determinism", "a person walks forward", [same], "max diff < 1e-4 m", int(same < 1e-4), 1))
    results.append(ProbeResult("other seed, other motion", "determinism", "a person walks forward", [other], "mean diff > 0.02 m", int(other > 0.02), 1))
    return results


def measure_data(results: list[ProbeResult], corpus, probes: list[Probe] = PROBES, clips_per_probe: int = 6) -> None:
    """Fill each single-prompt probe's ``data`` with its measure on real corpus clips of its
    action (``data_phrase``; unmirrored single-action samples, test split first), each cut to the
    probe's length and placed at the origin facing -Y as generated clips are."""
    by_name = {r.name: r for r in results}
    seen: list[Positions] = []
    order = {"test": 0, "val": 1, "train": 2}
    singles = sorted((s for s in corpus.samples if s["kind"] == "single" and not s["mirror"]), key=lambda s: order[s["split"]])
    for probe in probes:
        if not probe.data_phrase or len(probe.prompts) != 1:
            continue
        chosen = [s for s in singles if probe.data_phrase in s["sub_actions"][0]["texts"]][:clips_per_probe]
        values = []
        for s in chosen:
            clip = corpus.materialize(s)
            n = min(clip.num_frames, int(probe.seconds * clip.fps))
            rot, root = face_and_ground(clip.rotations[:n], clip.root_translation[:n], clip.rest_offsets)
            seen.append(MotionClip(rot, root, clip.fps).positions())
            values.append(probe.measure([seen[-1]]))
        r = by_name[probe.name]
        r.data, r.data_passed = values, sum(bool(probe.passes(v)) for v in values)
    if "foot skating" in by_name:  # the physics rows on the same real clips: what real motion scores
        skate = by_name["foot skating"]
        skate.data = [foot_skating(p) for p in seen]
        skate.data_passed = sum(v <= 0.1 for v in skate.data)


def format_table(results: list[ProbeResult]) -> str:
    """A Markdown table of the probe results (with the real-data column when measured)."""
    with_data = any(r.data for r in results)
    head = "| probe | label | prompt | check | values | passed |" + (" real clips |" if with_data else "")
    lines = [head, "|---" * (7 if with_data else 6) + "|"]
    for r in results:
        vals = ", ".join(f"{v:.3g}" for v in r.values[:6]) + (f" ... (mean {np.mean(r.values):.3g})" if len(r.values) > 6 else "")
        row = f"| {r.name} | {r.label} | {r.prompt} | {r.threshold} | {vals} | {r.passed}/{r.total} {'PASS' if r.ok else 'FAIL'} |"
        if with_data:
            mean = f" (mean {np.mean(r.data):.3g})" if len(r.data) > 6 else ""
            row += f" {r.data_passed}/{len(r.data)}{mean} |" if r.data else " - |"
        lines.append(row)
    return "\n".join(lines)
