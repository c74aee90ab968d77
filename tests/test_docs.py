"""The docs say what the code does: the generation defaults stated in README and docs match
engine/pgt2m_engine/defaults.py."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pgt2m_engine import defaults

REPO = Path(__file__).resolve().parents[1]
# the one sentence each of these files states the defaults in
DEFAULTS_LINE = re.compile(r"defaults \(`engine/pgt2m_engine/defaults\.py`\): (\w+), (\d+) steps, guidance ([\d.]+), "
                           r"pose strength ([\d.]+), turn strength ([\d.]+), seat height ([\d.]+) m, ([\d.]+) s", re.I)


@pytest.mark.parametrize("doc", ["README.md", "docs/model.md"])
def test_documented_defaults_are_the_code_defaults(doc):
    found = DEFAULTS_LINE.findall((REPO / doc).read_text(encoding="utf-8"))
    assert found, f"{doc} does not state the generation defaults"
    for sampler, steps, guidance, strength, turn, seat, seconds in found:
        assert (sampler.lower(), int(steps), float(guidance), float(strength), float(turn), float(seat), float(seconds)) == (
            defaults.SAMPLER, defaults.STEPS, defaults.GUIDANCE, defaults.POSE_STRENGTH, defaults.TURN_STRENGTH,
            defaults.SEAT_HEIGHT, defaults.SECONDS)


def test_readme_command_line_shows_the_default_steps_and_guidance():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert f"[--steps {defaults.STEPS}]" in text and f"[--guidance {defaults.GUIDANCE:g}]" in text
    assert f"[--pose-strength {defaults.POSE_STRENGTH}]" in text and f"[--turn-strength {defaults.TURN_STRENGTH}]" in text
    # no other guidance value is claimed as the default anywhere in the docs
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        for value in re.findall(r"guidance[^.\n]{0,40}default[^\d\n]{0,10}([\d.]+)", doc.read_text(encoding="utf-8"), re.I):
            assert float(value.rstrip(".")) == defaults.GUIDANCE, f"{doc.name} says the guidance default is {value}"
