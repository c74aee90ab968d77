"""``pgt2m eval probes``: does the motion do what the prompt says? Kinematic checks on generations.

Each probe generates its prompt(s) with a few seeds and measures joint positions; a probe
passes when the check holds for most seeds. Numbers are reported whatever the verdict.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..cleanup import foot_skate
from ..clip import MotionClip
from ..clip_ops import facing_angle
from ..features import foot_contacts
from ..generate import Generator, Settings
from ..skeleton import FOOT_JOINTS, JOINT_INDEX, SOLE_HEIGHT

J = JOINT_INDEX


@dataclass
class ProbeResult:
    name: str
    prompt: str
    values: list[float]
    threshold: str
    passed: int
    total: int

    @property
    def ok(self) -> bool:
        return self.passed * 2 > self.total


def forward_distance(pos: np.ndarray) -> float:
    """Ground distance travelled along the starting facing direction (-Y), metres."""
    return float(pos[0, 0, 1] - pos[-1, 0, 1])


def ground_speed(pos: np.ndarray, fps: float) -> float:
    return float(np.linalg.norm(np.diff(pos[:, 0, :2], axis=0), axis=1).mean() * fps)


def heading_change(pos: np.ndarray) -> float:
    """Degrees turned, counter-clockwise seen from above positive."""
    h = np.unwrap(facing_angle(pos))
    return float(np.degrees(h[-1] - h[0]))


def _gen(gen: Generator, prompt: str, seed: int, seconds: float, steps: int) -> MotionClip:
    return gen.generate(prompt, Settings(seconds=seconds, seed=seed, steps=steps)).clip


def _single(name: str, prompt: str, threshold: str, measure: Callable[[np.ndarray, float], float],
            ok: Callable[[float], bool], seconds: float = 5.0) -> tuple:
    """A probe of one prompt: ``measure`` a number, ``ok`` judges it."""

    def check(ps: list[np.ndarray], fps: float) -> tuple[float, bool]:
        v = measure(ps[0], fps)
        return v, ok(v)

    return name, [prompt], threshold, seconds, check


PROBES = [
    _single("walk forward", "a person walks forward", ">= 1 m in 5 s", lambda p, f: forward_distance(p), lambda v: v >= 1.0),
    ("run faster than walk", ["a person runs forward", "a person walks forward"], "run speed > walk speed", 5.0,
     lambda ps, fps: (ground_speed(ps[0], fps) - ground_speed(ps[1], fps), ground_speed(ps[0], fps) > ground_speed(ps[1], fps))),
    ("raise right hand", ["a person raises the right hand"], "right wrist > head, left wrist < head", 5.0,
     lambda ps, fps: (float((ps[0][:, J["right_wrist"], 2] - ps[0][:, J["head"], 2]).max()),
                      bool((ps[0][:, J["right_wrist"], 2] > ps[0][:, J["head"], 2]).any()
                           and not (ps[0][:, J["left_wrist"], 2] > ps[0][:, J["head"], 2]).any()))),
    _single("wave left hand", "a person waves with the left hand", "left wrist above left shoulder",
            lambda p, f: float((p[:, J["left_wrist"], 2] - p[:, J["left_shoulder"], 2]).max()), lambda v: v > 0.0),
    _single("kick", "a person kicks", "a foot >= 0.35 m up",
            lambda p, f: float(p[:, FOOT_JOINTS, 2].max()), lambda v: v >= 0.35),
    _single("turn left", "a person walks and turns left", ">= 45 deg counter-clockwise",
            lambda p, f: heading_change(p), lambda v: v >= 45.0),
    _single("bow", "a person bows", "head drops >= 0.2 m",
            lambda p, f: float(p[0, J["head"], 2] - p[:, J["head"], 2].min()), lambda v: v >= 0.2),
    ("style changes speed", ["an elderly person walks forward", "an energetic person walks forward"], "elderly slower", 5.0,
     lambda ps, fps: (ground_speed(ps[1], fps) - ground_speed(ps[0], fps), ground_speed(ps[0], fps) < ground_speed(ps[1], fps))),
    ("two actions in order", ["a person walks forward, then waves with the right hand"], "walks in 1st half, right wrist up in 2nd", 8.0,
     lambda ps, fps: _two_actions(ps[0])),
]


def _two_actions(p: np.ndarray) -> tuple[float, bool]:
    half = len(p) // 2
    walked = forward_distance(p[:half])
    waved = float((p[half:, J["right_wrist"], 2] - p[half:, J["right_shoulder"], 2]).max())
    return walked, walked >= 0.5 and waved > 0.0


def run_probes(gen: Generator, seeds: tuple[int, ...] = (0, 1, 2), steps: int = 20) -> list[ProbeResult]:
    """Every kinematic probe plus the physical and determinism checks."""
    results = []
    cache: dict[tuple[str, int, float], MotionClip] = {}

    def clip(prompt: str, seed: int, seconds: float) -> MotionClip:
        key = (prompt, seed, seconds)
        if key not in cache:
            cache[key] = _gen(gen, prompt, seed, seconds, steps)
        return cache[key]

    for name, prompts, threshold, seconds, check in PROBES:
        values, passed = [], 0
        for s in seeds:
            v, ok = check([clip(p, s, seconds).positions() for p in prompts], 20.0)
            values.append(v)
            passed += ok
        results.append(ProbeResult(name, " | ".join(prompts), values, threshold, passed, len(seeds)))
    clips = list(cache.values())
    pen = [float(max(0.0, -(c.positions()[:, FOOT_JOINTS, 2] - SOLE_HEIGHT).min())) for c in clips]
    results.append(ProbeResult("no ground penetration", "all generations", pen, "<= 0.02 m", sum(v <= 0.02 for v in pen), len(pen)))
    skate = [foot_skate(c.positions(), foot_contacts(c.positions()).astype(bool)) for c in clips]
    results.append(ProbeResult("feet do not slide", "all generations", skate, "<= 0.10 m/s in contact", sum(v <= 0.1 for v in skate), len(skate)))
    a = _gen(gen, "a person walks forward", 7, 4.0, steps).positions()
    b = _gen(gen, "a person walks forward", 7, 4.0, steps).positions()
    c = _gen(gen, "a person walks forward", 8, 4.0, steps).positions()
    same, other = float(np.abs(a - b).max()), float(np.abs(a - c).mean())
    results.append(ProbeResult("same seed, same motion", "a person walks forward", [same], "max diff < 1e-4 m", int(same < 1e-4), 1))
    results.append(ProbeResult("other seed, other motion", "a person walks forward", [other], "mean diff > 0.02 m", int(other > 0.02), 1))
    return results


def format_table(results: list[ProbeResult]) -> str:
    """A Markdown table of the probe results."""
    lines = ["| probe | prompt | check | values | passed |", "|---|---|---|---|---|"]
    for r in results:
        vals = ", ".join(f"{v:.3g}" for v in r.values[:6]) + (" ..." if len(r.values) > 6 else "")
        lines.append(f"| {r.name} | {r.prompt} | {r.threshold} | {vals} | {r.passed}/{r.total} {'PASS' if r.ok else 'FAIL'} |")
    return "\n".join(lines)
