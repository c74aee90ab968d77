"""``pgt2m eval picks``: does a picked guide pose appear in the motion? The mean joint distance,
at the guide's frame, between the generated body pose and the guide (both heading-free with the
pelvis fixed, so the root's place and heading do not count)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..generate import Generator, Settings
from ..memory.pose import decode_pose
from ..memory.sources import body_shape


@dataclass(frozen=True)
class PickDistance:
    prompt: str
    sub_action: int
    pose_id: int
    frame: int
    distance_cm: float


def pick_distance(gen: Generator, prompt: str, sub_action: int, pose_id: int, settings: Settings) -> PickDistance:
    """Generate ``prompt`` with ``pose_id`` picked for ``sub_action`` and measure at its frame."""
    settings = Settings(**{**settings.__dict__, "picks": {sub_action: pose_id}})
    result = gen.generate(prompt, settings)
    frame = result.guide_frames[sub_action]
    if frame is None:
        raise ValueError(f"{prompt!r}: the picked pose {pose_id} was not imposed (no room in sub-action {sub_action + 1})")
    got = body_shape(result.clip.rotations[frame : frame + 1])[0]
    want = body_shape(decode_pose(gen.retriever.guide(pose_id).pose)[None])[0]
    return PickDistance(prompt, sub_action, pose_id, frame, float(np.linalg.norm(got - want, axis=-1).mean() * 100))


def sample_picks(gen: Generator, prompts: list[str], n: int, seed: int = 0) -> list[tuple[str, int, int]]:
    """``n`` (prompt, sub-action, pose id) picks: for each prompt in turn, a sub-action and one
    of the candidate poses the panel would offer for it."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        prompt = prompts[k % len(prompts)]
        subs = gen.plan(prompt)
        i = int(rng.integers(len(subs)))
        group = gen.candidates(subs[i].text, rng, top_clusters=1, per_cluster=6)[0]
        out.append((prompt, i, group[int(rng.integers(len(group)))].pose_id))
    return out
