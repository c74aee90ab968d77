"""``pgt2m eval realism``: could the motion pass for motion capture, and does it take the side,
the count and the picked pose the user asked for? (docs/realism.md)

Every prompt is generated for 5 s with seeds 0..n-1. The physical measures
(:mod:`.physics`) run over all of them and over real test clips; the checks:

- grounded: no clip with the lowest point 0.3 m up for more than 0.6 s, frame-0 feet within 3 cm;
- a sit ends with the pelvis at the seat height (+- 10 cm, the pelvis joint
  :data:`support.PELVIS_ABOVE_SEAT` above the seat); a jump clears 0.2 m;
- sides: the kick lifts the named ankle highest, the punch thrusts the named wrist furthest;
- counts: "takes three steps forward" takes 2-4 steps, "kicks twice" kicks twice;
- picks: "a person waves" with a left-hand wave pose picked waves the left hand over most of the
  clip (left wrist above its shoulder, right below), and with a right-hand pose the right; a
  kick with a left-leg pose picked kicks with the left leg, and with a right-leg pose the right.

Real sentences: human-written KIT-ML descriptions of the corpus's actions
(``real_sentences.json``), each with the check its words ask for.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from typing import Callable

import numpy as np

from .. import defaults
from ..motion.clip import GENERATED_FPS
from ..corpus.build import Corpus
from ..corpus.observed import SIDES, ankle_rise, kicks, steps, wrist_reach
from ..generate import Generator, Settings
from ..memory.pose import pose_positions
from ..motion.skeleton import FOOT_JOINTS, JOINT_INDEX, SOLE_HEIGHT
from ..motion.support import PELVIS_ABOVE_SEAT
from .physics import PhysicsReport, physics_report

_J = JOINT_INDEX
SECONDS = 5.0
SEAT_TOLERANCE = 0.10  # m
JUMP_CLEARANCE = 0.2  # m
Positions = np.ndarray

# the eight ordinary prompts of the physical measures, plus the prompts each check below names
PHYSICS_PROMPTS = (
    "a person walks forward", "a person runs forward", "a person walks backwards", "a person waves with the right hand",
    "a person kicks", "a person bows", "a person turns around", "a person jogs, then waves with the left hand",
)


def seat_error(p: Positions, seat_height: float) -> float:
    """How far (m) the pelvis ends from sitting on a seat at ``seat_height`` (mean of the last 0.5 s)."""
    pelvis = p[-10:, _J["pelvis"], 2].mean() - PELVIS_ABOVE_SEAT
    return float(abs(pelvis - seat_height))


def jump_clearance(p: Positions) -> float:
    """The highest both soles get off the floor (m)."""
    return float((p[:, FOOT_JOINTS, 2] - SOLE_HEIGHT).min(axis=1).max())


def kicking_side(p: Positions) -> str:
    """The leg whose ankle rises highest above its lowest."""
    return SIDES[int(np.argmax([r.max() for r in ankle_rise(p)]))]


def punching_side(p: Positions) -> str:
    """The arm whose wrist gets furthest ahead of the chest (along the way the hips face)."""
    return SIDES[int(np.argmax([r.max() for r in wrist_reach(p)]))]


def waving_share(p: Positions, side: str) -> float:
    """Share of frames with ``side``'s wrist above its shoulder and the other wrist below its own."""
    other = SIDES[1 - SIDES.index(side)]
    up = p[:, _J[f"{side}_wrist"], 2] > p[:, _J[f"{side}_shoulder"], 2]
    down = p[:, _J[f"{other}_wrist"], 2] < p[:, _J[f"{other}_shoulder"], 2]
    return float((up & down).mean())


@dataclass(frozen=True)
class Check:
    """One prompt, what is measured and when a seed passes (``need`` of the seeds must)."""

    name: str
    prompt: str
    what: str
    measure: Callable[[Positions], float | str]
    passes: Callable[[float | str], bool]
    need: int = 3  # of 3 seeds
    pick: str = ""  # "wave-left" ...: a pose of that kind is picked for the first sub-action


def _side_checks(seat: float) -> list[Check]:
    out = [
        Check("sits on the seat", "a person sits down", f"pelvis at the end {PELVIS_ABOVE_SEAT:g} m over a {seat:g} m seat",
              lambda p: seat_error(p, seat), lambda v: v <= SEAT_TOLERANCE),
        Check("walks, then sits on the seat", "a person walks forward, then sits down", "pelvis at the end over the seat",
              lambda p: seat_error(p, seat), lambda v: v <= SEAT_TOLERANCE),
        Check("jump clears 0.2 m", "a person jumps", "highest both soles get", jump_clearance, lambda v: v >= JUMP_CLEARANCE),
        Check("three steps forward", "a person takes three steps forward", "footfalls", lambda p: steps(p),
              lambda v: 2 <= v <= 4, need=2),
        Check("kicks twice", "a person kicks twice", "kicks", lambda p: kicks(p).count, lambda v: v == 2, need=2),
    ]
    for side in SIDES:
        out.append(Check(f"kick with the {side} leg", f"a person kicks with the {side} leg", "leg raised highest",
                         kicking_side, lambda v, s=side: v == s))
        out.append(Check(f"punch with the {side} fist", f"a person punches with the {side} fist", "wrist thrust furthest",
                         punching_side, lambda v, s=side: v == s))
        out.append(Check(f"picked {side}-hand wave pose", "a person waves", f"share of frames with only the {side} wrist up",
                         lambda p, s=side: waving_share(p, s), lambda v: v > 0.5, pick=f"wave-{side}"))
        out.append(Check(f"picked {side}-leg kick pose", "a person kicks", "leg raised highest",
                         kicking_side, lambda v, s=side: v == s, pick=f"kick-{side}"))
    return out


def picked_pose(gen: Generator, kind: str) -> int:
    """A pose id of ``kind`` ("wave-left", "kick-right", ...) from the memory's candidates for
    the action: the one that shows it most plainly (that limb highest, the other lowest)."""
    action, side = kind.split("-")
    other = SIDES[1 - SIDES.index(side)]
    text = "a person waves" if action == "wave" else "a person kicks"
    rng = np.random.default_rng(0)
    pool = [g for group in gen.candidates(text, rng, 6, 24) for g in group]
    pool += [g for group in gen.candidates(f"{text} with the {side} {'hand' if action == 'wave' else 'leg'}", rng, 6, 24) for g in group]

    def score(pose: np.ndarray) -> float:
        p = pose_positions(pose)
        if action == "wave":
            return (p[_J[f"{side}_wrist"], 2] - p[_J[f"{side}_shoulder"], 2]) - max(p[_J[f"{other}_wrist"], 2] - p[_J[f"{other}_shoulder"], 2], 0)
        return p[_J[f"{side}_ankle"], 2] - p[_J[f"{other}_ankle"], 2]

    return max(pool, key=lambda g: score(g.pose)).pose_id


def real_sentences() -> list[dict]:
    """The KIT-ML probe sentences: ``{"text", "check", "value"}`` each."""
    text = (resources.files("pgt2m_engine") / "evaluation" / "real_sentences.json").read_text(encoding="utf-8")
    return json.loads(text)["sentences"]


def real_sentence_passes(check: str, value: str, p: Positions) -> bool:
    """Does ``p`` do what a real sentence's ``check`` asks (``value``: its side or count)?"""
    if check == "kick-side":
        return kicking_side(p) == value
    if check == "punch-side":
        return punching_side(p) == value
    if check == "wave-side":
        return waving_share(p, value) > 0.25
    if check == "steps":
        return abs(steps(p) - int(value)) <= 1
    if check == "jump":
        return jump_clearance(p) >= JUMP_CLEARANCE
    raise ValueError(f"unknown check {check!r}")


def sentence_passed(item: dict) -> bool:
    """A real sentence passes when it does what it asks on 2 of 3 seeds (``passed`` of ``of``)."""
    return item["passed"] * 3 >= 2 * item["of"]


@dataclass
class RealismResult:
    physics: PhysicsReport
    real: PhysicsReport
    checks: list[dict] = field(default_factory=list)
    sentences: list[dict] = field(default_factory=list)


def run_realism(gen: Generator, seeds: int = 3, seat_height: float = defaults.SEAT_HEIGHT, corpus: Corpus | None = None) -> RealismResult:
    """Generate every prompt with ``seeds`` seeds and measure (see the module's docstring)."""
    clips: list[tuple[Positions, float]] = []

    def make(prompt: str, seed: int, pick: str = "") -> Positions:
        picks = {0: picked_pose(gen, pick)} if pick else {}
        clip = gen.generate(prompt, Settings(seconds=SECONDS, seed=seed, picks=picks, seat_height=seat_height)).clip
        pos = clip.positions()
        clips.append((pos, clip.fps))
        return pos

    for prompt in PHYSICS_PROMPTS:
        for s in range(seeds):
            make(prompt, s)
    checks = []
    for c in _side_checks(seat_height):
        values = [c.measure(make(c.prompt, s, c.pick)) for s in range(seeds)]
        passed = sum(bool(c.passes(v)) for v in values)
        checks.append({"name": c.name, "prompt": c.prompt, "what": c.what, "values": values, "passed": passed,
                       "need": c.need, "of": seeds, "ok": passed >= min(c.need, seeds)})
    sentences = []
    for item in real_sentences():
        values = [real_sentence_passes(item["check"], item["value"], make(item["text"], s)) for s in range(seeds)]
        sentences.append(item | {"passed": sum(values), "of": seeds})
    corpus = corpus or Corpus()
    test = [s for s in corpus.samples if s["split"] == "test" and s["kind"] == "single" and not s["mirror"]]
    real = physics_report([(corpus.materialize(s).positions(), GENERATED_FPS) for s in test])
    return RealismResult(physics_report(clips), real, checks, sentences)



def format_realism(result: RealismResult) -> str:
    """Markdown: the physical measures (real test clips and the generations), the checks, and
    the real sentences by kind."""
    g, r = result.physics, result.real
    lines = [
        "| measure (20 fps) | real test clips | generated |", "|---|---|---|",
        f"| foot skating (share of toe-contact frames sliding > 0.25 m/s) | {r.skating:.3f} | {g.skating:.3f} |",
        f"| pops: 99.9th percentile of joint velocity change | {r.pop_p999:.2f} m/s | {g.pop_p999:.2f} m/s |",
        f"| largest joint velocity change | {r.pop_max:.1f} m/s | {g.pop_max:.1f} m/s |",
        f"| clips with frame-0 feet > 3 cm up | {r.frame0_over_3cm} of {r.clips} | {g.frame0_over_3cm} of {g.clips} |",
        f"| clips floating (lowest point >= 0.3 m up) > 0.6 s | {r.floating_over_0_6s} of {r.clips} | {g.floating_over_0_6s} of {g.clips} |",
        "", "| check | prompt | measure | values | passed | met |", "|---|---|---|---|---|---|",
    ]
    for c in result.checks:
        values = ", ".join(v if isinstance(v, str) else f"{v:.2f}" if isinstance(v, float) else str(v) for v in c["values"])
        lines.append(f"| {c['name']} | {c['prompt']} | {c['what']} | {values} | {c['passed']}/{c['of']} (need {c['need']}) | "
                     f"{'yes' if c['ok'] else 'NO'} |")
    kinds: dict[str, list[dict]] = {}
    for s in result.sentences:
        kinds.setdefault(f"{s['check']} {s['value']}".strip(), []).append(s)
    lines += ["", "| real sentences (KIT-ML) | sentences | passing on 2 of 3 seeds |", "|---|---|---|"]
    for kind, items in kinds.items():
        lines.append(f"| {kind} | {len(items)} | {sum(sentence_passed(i) for i in items)} |")
    total = sum(sentence_passed(i) for i in result.sentences)
    lines.append(f"| all | {len(result.sentences)} | {total} |")
    return "\n".join(lines)
