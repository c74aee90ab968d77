"""What the generator knows of each sub-action before sampling (:class:`SubActionPlan`), and the
turn targets the sampling loop steers each span to."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control.trajectory import TurnTarget
from .text.counts import StatedCount


@dataclass(frozen=True)
class SubActionPlan:
    """A sub-action as the generator sees it before sampling: its text, the duration model's
    proposal (seconds of one performance; scaled to fill the clip), which sub-action it happens
    during, a warning when the model was not trained on anything like it, and its net turn
    (degrees, counter-clockwise positive; None where the model decides): the one its words state
    (``turn_stated``; with ``turn_either_way`` only its size was said; ``turn_circling``: moving
    in a circle), else the action statistics'; the count its words state (``count``)."""

    text: str
    seconds: float
    simultaneous_with: int | None
    warning: str | None
    turn: float | None = None
    turn_stated: bool = False
    turn_either_way: bool = False
    turn_circling: bool = False
    count: StatedCount | None = None  # how many times (or steps) its words say


def impositions(plan: SubActionPlan, seconds: float, picked: bool, still: bool) -> int:
    """How many times a sub-action's guide pose is imposed over its ``seconds``: never for a body
    standing still (its stillness is imposed instead), once in each performance its words count
    ("kicks twice": the model does not repeat a kick on its own), and a picked pose once in each
    performance the span has room for, so that it decides the whole span, not one moment of it."""
    if still:
        return 0
    counted = plan.count.times if plan.count is not None and not plan.count.of_steps else 1
    return max(counted, round(seconds / plan.seconds)) if picked else counted


# the seed's own random stream for the directions of turns said without one: drawing them from
# the sampling noise's stream would change every motion of that seed
TURN_DIRECTION_STREAM = 1


def turn_targets_of(spans: list[tuple[int, int]], plans: list[SubActionPlan], seed: int = 0) -> list[TurnTarget]:
    """One turn target per span from the sub-actions' planned turns (where the model decides:
    none). Sub-actions done "while" another share its span; of those, the one that turns
    furthest decides: "turns left while waving" turns, though waving alone keeps its heading.
    A turn said without a direction ("turns around") goes the way ``seed`` draws: left for some
    seeds, right for others, the same for the same seed."""
    directions = np.random.default_rng([seed, TURN_DIRECTION_STREAM]).choice([-1.0, 1.0], len(plans))
    best: dict[tuple[int, int], tuple[float, bool]] = {}
    for span, plan, direction in zip(spans, plans, directions):
        if plan.turn is not None and abs(plan.turn) >= abs(best.get(span, (0.0,))[0]):
            best[span] = (direction * abs(plan.turn) if plan.turn_either_way else plan.turn, plan.turn_circling)
    return [TurnTarget(a, b, float(np.radians(t)), circling) for (a, b), (t, circling) in best.items()]
