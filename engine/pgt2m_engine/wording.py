"""How the engine's numbers read to a user: the words the CLI's report and the add-on's panel
share."""

from __future__ import annotations

TURN_MENTION_MIN = 10.0  # degrees: a smaller net turn keeps the heading, nothing worth a line


def describe_turn(turn: float | None, either_way: bool = False) -> str:
    """How a net turn (degrees, counter-clockwise positive) reads to a user: "93 degrees left"; empty
    where none is steered or it is below :data:`TURN_MENTION_MIN`."""
    if turn is None or abs(turn) < TURN_MENTION_MIN:
        return ""
    return f"{abs(turn):.0f} degrees {'either way' if either_way else 'left' if turn > 0 else 'right'}"
