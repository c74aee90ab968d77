"""Counts a sub-action states: performances repeated, steps that end in standing still."""

from __future__ import annotations

import numpy as np
import pytest

from pgt2m_engine.text.counts import StatedCount, stated_count
from pgt2m_engine.text.postures import STILL_TEXT, stands_still


@pytest.mark.parametrize("text, count", [
    ("a person kicks twice", StatedCount(2, False)),
    ("a person waves three times", StatedCount(3, False)),
    ("kicks 3 times with the right leg", StatedCount(3, False)),
    ("a person does two jumps", StatedCount(2, False)),
    ("a person takes three steps forward", StatedCount(3, True)),
    ("a person takes a step back", StatedCount(1, True)),
    ("a person walks forward", None),
    ("a person turns around twice", None),  # a turn's amount (text/stated_turns.py)
    ("a person kicks once", None),  # one performance: nothing to repeat
    ("a person walks two meters", None),
    ("a person takes 40 steps", None),  # no count a short clip can show
])
def test_stated_counts(text, count):
    assert stated_count(text) == count


@pytest.mark.parametrize("text, still", [
    ("a person stands still", True), ("a person waits", True), ("a person stays in place", True),
    ("a person stands up", False), ("a person stands on one leg", False), ("a person walks", False),
])
def test_standing_still(text, still):
    assert stands_still(text) is still


def test_counted_steps_end_in_standing_still_and_performances_repeat():
    """Laid out by the shipped assets: three steps take three steps' time and the body stands
    still after; a counted kick after a walk keeps two kicks' time and the walk takes the rest."""
    from pgt2m_engine.generate import STEP_SECONDS, Generator, Settings

    gen = Generator()
    tl = gen.timeline("a person takes three steps forward", Settings(seconds=5.0))
    assert [e.text for e in tl.entries] == ["a person takes three steps forward", STILL_TEXT]
    assert tl.entries[0].end == pytest.approx(3 * STEP_SECONDS, abs=0.05) and tl.entries[1].end == pytest.approx(5.0)
    twice = gen.plan("a person kicks twice")[0].seconds
    assert twice == pytest.approx(2 * gen.plan("a person kicks")[0].seconds, rel=0.15)  # two kicks' time
    tl = gen.timeline("a person walks forward, then kicks twice", Settings(seconds=12.0))
    kick = tl.entries[1]
    assert kick.end - kick.start == pytest.approx(twice, abs=0.1) and tl.entries[0].end == pytest.approx(12.0 - twice, abs=0.1)
    # the still body is the generator's own doing: no coverage warning for it
    assert all(p.warning is None for p in gen.plan(STILL_TEXT))


def test_a_counted_kick_is_guided_once_per_kick_and_a_still_body_stays_put():
    from pgt2m_engine.corpus.observed import kicks
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    r = gen.generate("a person takes two steps forward", Settings(seconds=4.0, seed=0, steps=4))
    p = r.clip.positions()
    rest = round(r.timeline.entries[1].start * 20)
    speed = np.linalg.norm(np.diff(p[rest + 10 :, 0, :2], axis=0), axis=-1) * 20
    assert speed.mean() < 0.05  # standing, not walking on
    r = gen.generate("a person kicks twice", Settings(seconds=5.0, seed=1, steps=4))
    assert kicks(r.clip.positions()).count == 2


def test_the_panels_plan_lays_out_as_generate_does():
    """The add-on lays Split's plans out in proportion (operators._laid_out): with the clip's
    seconds the plans already hold the counted layout, still body included."""
    from pgt2m_engine.control.spans import layout_spans
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    for prompt in ("a person takes three steps forward", "a person walks forward, then kicks twice"):
        plans = gen.plan(prompt, 6.0)
        spans = layout_spans([p.seconds for p in plans], [p.simultaneous_with for p in plans], 120)
        tl = gen.timeline(prompt, Settings(seconds=6.0))
        assert [p.text for p in plans] == [e.text for e in tl.entries]
        assert spans == tl.spans(20.0)
