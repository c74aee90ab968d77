"""Measures of controlled generation (``pgt2m eval control``): pops at seams, errors at keyed
frames, distance to a path.

A *pop* is a jump in joint velocity: at frame ``t`` the largest, over the joints, of
``|p(t+1) - 2 p(t) + p(t-1)| * fps`` (m/s gained or lost in one frame). A seam (where two
windows meet, where a clip continues another, where a loop wraps) has no pop when its largest
jump is within the 99th percentile of the same quantity over every frame of the corpus.
"""

from __future__ import annotations

import numpy as np

from ..motion.clip import MotionClip
from ..motion.clip_ops import facing_angle
from ..control.trajectory import GroundPath
from ..corpus.build import Corpus
from ..motion.kinematics import forward_kinematics, velocity_changes
from ..control.keys import Key
from ..sampling.windows import plan_windows
from ..motion.skeleton import PARENTS

SEAM_REACH = 3  # frames either side of a seam whose jumps count as the seam's


def velocity_jumps(positions: np.ndarray, fps: float) -> np.ndarray:
    """``(F - 2,)`` largest joint velocity jump (m/s) at frames 1..F-2 of ``positions (F, J, 3)``."""
    return velocity_changes(positions, fps).max(axis=1)


def corpus_jump_percentile(corpus: Corpus | None = None, q: float = 99.0, words: tuple[str, ...] = ()) -> float:
    """The ``q``-th percentile of :func:`velocity_jumps` over every corpus clip's frames, or with
    ``words`` over the single-action samples whose first caption holds one of them."""
    corpus = corpus or Corpus()
    if words:
        clips = (corpus.materialize(s) for s in corpus.samples
                 if s["kind"] == "single" and not s["mirror"] and any(w in s["captions"][0] for w in words))
    else:
        clips = (corpus.clip(clip_id) for clip_id in corpus.clip_ids())
    jumps = [velocity_jumps(c.positions(), c.fps) for c in clips if c.num_frames > 2]
    return float(np.percentile(np.concatenate(jumps), q))


def seam_jump(positions: np.ndarray, fps: float, seam: int) -> float:
    """The largest velocity jump within ``SEAM_REACH`` frames of frame ``seam``."""
    jumps = velocity_jumps(positions, fps)
    lo, hi = max(seam - 1 - SEAM_REACH, 0), min(seam - 1 + SEAM_REACH + 1, len(jumps))
    return float(jumps[lo:hi].max())


def window_seams(n_frames: int, max_frames: int) -> list[int]:
    """The frames where the windows covering ``n_frames`` start or end (inside the motion)."""
    windows = plan_windows(n_frames, max_frames)
    return sorted({int(w.frames[0]) for w in windows[1:]} | {int(w.frames[-1]) for w in windows[:-1]})


def near_seams(n_frames: int, seams: list[int]) -> np.ndarray:
    """``(n_frames - 2,)``, aligned with :func:`velocity_jumps`: True for the jumps
    :func:`seam_jump` counts as a seam's."""
    near = np.zeros(n_frames - 2, bool)
    for e in seams:
        near[max(e - 1 - SEAM_REACH, 0) : e + SEAM_REACH] = True
    return near


def loop_positions(clip: MotionClip, cycles: int = 2) -> np.ndarray:
    """Joint positions ``(cycles * (F - 1) + 1, 22, 3)`` of a loop clip (its last frame is the
    next cycle's first, moved by the cycle's offset) played ``cycles`` times."""
    pos = clip.positions()
    offset = pos[-1, 0] - pos[0, 0]
    offset[2] = 0.0
    parts = [pos[:-1] + k * offset for k in range(cycles)] + [pos[-1:] + (cycles - 1) * offset]
    return np.concatenate(parts)


def key_errors(clip: MotionClip, keys: list[Key]) -> dict[str, float]:
    """Worst, over the keys, of the mean joint error (pose keys with a position), the root error
    (keys with a position) and the heading error in degrees (keys with both), at the key's frame."""
    pos = clip.positions()
    joint, root, heading = [0.0], [0.0], [0.0]
    for key in keys:
        f = key.frame
        if key.root is not None:
            root.append(float(np.linalg.norm(clip.root_translation[f] - key.root)))
        if key.rotations is not None and key.root is not None:
            want, _ = forward_kinematics(key.rotations[None], key.root[None], clip.rest_offsets, PARENTS)
            joint.append(float(np.linalg.norm(pos[f] - want[0], axis=-1).mean()))
            d = facing_angle(pos[f : f + 1])[0] - facing_angle(want)[0]
            heading.append(float(np.degrees(abs((d + np.pi) % (2 * np.pi) - np.pi))))
    return {"joint_m": max(joint), "root_m": max(root), "heading_deg": max(heading)}


def path_distance(clip: MotionClip, path: GroundPath) -> float:
    """Mean distance (m) of the pelvis's ground position from the path's polyline."""
    p = clip.root_translation[:, None, :2]
    a, b = path.points[None, :-1], path.points[None, 1:]
    d = b - a
    t = np.clip(((p - a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    return float(np.linalg.norm(a + t[..., None] * d - p, axis=-1).min(axis=1).mean())


# one S, 10 m across and 3 m wide (11.9 m of arc): an 8 s walk at the corpus's ~1.3 m/s fits on it
S_PATH = GroundPath(np.stack([np.linspace(0.0, 10.0, 101), -1.5 * np.sin(np.linspace(0.0, 2 * np.pi, 101))], axis=1))
TIMELINE_40S = ((  # (text, start, end): five sub-actions over 40 s
    "a person walks forward", 0, 10), ("a person waves with the right hand", 10, 16), ("a person jogs in a circle", 16, 26),
    ("a person bows", 26, 32), ("a person kicks with the right leg", 32, 40))
# the same with a jog the corpus has (it has no circles: the stated turn draws this one)
TIMELINE_40S_STRAIGHT = TIMELINE_40S[:2] + (("a person jogs forward", 16, 26),) + TIMELINE_40S[3:]


def run_control(gen, seeds: tuple[int, ...] = (0, 1, 2), corpus: Corpus | None = None) -> list[dict]:
    """Every measure of ``docs/timeline.md`` over ``seeds``: one row each, with the worst value
    over the seeds, its target and whether it is met. ``gen``: a :class:`~pgt2m_engine.generate.Generator`."""
    from ..control.constraints import Constraints
    from ..generate import Settings
    from ..control.keys import key_from_clip, start_from
    from ..control.timeline import Timeline, TimelineEntry

    corpus = corpus or Corpus()
    p99 = corpus_jump_percentile(corpus)
    rows: list[dict] = []

    def row(what: str, values: list[float], target: float | None, unit: str) -> None:
        """A measured row; without a target, one shown for comparison."""
        rows.append({"what": what, "worst": max(values), "mean": float(np.mean(values)), "target": target, "unit": unit,
                     "ok": target is None or max(values) <= target})

    timeline, straight = (Timeline(tuple(TimelineEntry(t, a, b) for t, a, b in tl), 40.0)
                          for tl in (TIMELINE_40S, TIMELINE_40S_STRAIGHT))
    seams, elsewhere, straight_seams, fits, cont, loops = [], [], [], [], [], []
    for seed in seeds:
        r = gen.generate_timeline(timeline, Settings(seed=seed))
        pos = r.clip.positions()
        edges = window_seams(r.clip.num_frames, gen.model.max_frames)
        seams.append(max(seam_jump(pos, r.clip.fps, e) for e in edges))
        elsewhere.append(float(velocity_jumps(pos, r.clip.fps)[~near_seams(len(pos), edges)].max()))
        pos = gen.generate_timeline(straight, Settings(seed=seed)).clip.positions()
        straight_seams.append(max(seam_jump(pos, r.clip.fps, e) for e in edges))
        first = gen.generate("a person walks forward", Settings(seconds=6.0, seed=seed)).clip
        start, before = start_from(first)
        nxt = gen.generate("a person waves with the right hand", Settings(seconds=5.0, seed=seed),
                           Constraints([start], before=before)).clip
        both = np.concatenate([first.positions()[:-1], nxt.positions()])
        cont.append(seam_jump(both, first.fps, first.num_frames - 1))
        walk = gen.generate("a person walks forward", Settings(seconds=8.0, seed=seed), Constraints(path=S_PATH)).clip
        fits.append(path_distance(walk, S_PATH))
        for prompt in ("a person walks forward", "a person waves with the right hand"):
            clip = gen.generate(prompt, Settings(seconds=4.0, seed=seed, loop=True)).clip
            loops.append(seam_jump(loop_positions(clip), clip.fps, clip.num_frames - 1))
    row("velocity jump where windows meet (40 s timeline)", seams, p99, "m/s")
    row("velocity jump of the same clips away from window seams (for comparison)", elsewhere, None, "m/s")
    row("velocity jump where windows meet, the same timeline jogging forward", straight_seams, p99, "m/s")
    row("velocity jump where a clip continues another", cont, p99, "m/s")
    row("velocity jump at a loop's seam (walk, wave)", loops, p99, "m/s")
    row("mean distance to an S-shaped path (8 s walk)", fits, 0.10, "m")

    # in-betweening: two poses 3 s apart from real test clips, the clip's caption as the prompt
    errors: dict[str, list[float]] = {"joint_m": [], "root_m": [], "heading_deg": []}
    samples = [s for s in corpus.samples if s["split"] == "test" and s["kind"] == "single" and not s["mirror"] and s["frames"] > 60]
    count = 3 * len(seeds)
    for k in range(count):  # spread over the (sorted) test clips: different actions
        sample = samples[k * len(samples) // count]
        real = corpus.materialize(sample)
        keys = [key_from_clip(real, 0, 0), key_from_clip(real, 60, 60)]
        r = gen.generate(sample["captions"][0], Settings(seconds=4.0, seed=seeds[k % len(seeds)]), Constraints(keys))
        for name, value in key_errors(r.clip, keys).items():
            errors[name].append(value)
    row("keyed pose, mean joint error (in-between of test-clip poses)", errors["joint_m"], 0.02, "m")
    row("keyed root position error", errors["root_m"], 0.05, "m")
    row("keyed heading error", errors["heading_deg"], 5.0, "deg")
    row("corpus 99th percentile of frame-to-frame velocity jumps", [p99], None, "m/s")
    # the 40 s timeline jogs from 16 to 26 s
    row("the same, over the corpus's jog and run clips only", [corpus_jump_percentile(corpus, words=("jog", "run"))], None, "m/s")
    return rows


def format_rows(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    lines = ["| measure | worst | mean | target | met |", "|---|---|---|---|---|"]
    for r in rows:
        target = "" if r["target"] is None else f"<= {r['target']:.3g} {r['unit']}"
        lines.append(f"| {r['what']} | {r['worst']:.3g} {r['unit']} | {r['mean']:.3g} {r['unit']} | {target} | "
                     f"{'yes' if r['ok'] else 'no'} |")
    return "\n".join(lines)
