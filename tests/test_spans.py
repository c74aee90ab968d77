"""Which frames each sub-action owns: layout from durations and per-frame weights."""

import numpy as np
import pytest

from pgt2m_engine.control.spans import SpanError, frame_weights, layout_spans


def test_sequential_sub_actions_share_the_frames_by_duration():
    assert layout_spans([2.0, 6.0], [None, None], 80) == [(0, 20), (20, 80)]
    assert layout_spans([1.0, 1.0, 1.0], [None, None, None], 90) == [(0, 30), (30, 60), (60, 90)]


def test_simultaneous_sub_actions_share_their_governors_span():
    # "walks forward while waving, then sits down": the wave happens during the walk
    spans = layout_spans([3.0, 9.0, 3.0], [None, 0, None], 60)
    assert spans == [(0, 30), (0, 30), (30, 60)]


def test_every_sequential_sub_action_gets_a_frame():
    spans = layout_spans([100.0, 0.01, 0.01], [None, None, None], 5)
    assert [b - a for a, b in spans] == [3, 1, 1] and spans[-1][1] == 5


@pytest.mark.parametrize("bad", [[0.0, 1.0], [float("nan"), 1.0], [-1.0, 2.0]])
def test_bad_durations_are_refused(bad):
    with pytest.raises(SpanError, match="positive"):
        layout_spans(bad, [None, None], 40)


def test_frame_weights_average_overlapping_sub_actions():
    w = frame_weights([(0, 10), (5, 10)], 12, 4)
    assert w.shape == (12, 4)
    np.testing.assert_allclose(w[0], [1, 0, 0, 0])
    np.testing.assert_allclose(w[7], [0.5, 0.5, 0, 0])
    np.testing.assert_allclose(w[11], 0)  # no span covers it: padding
    assert frame_weights([(0, 4)] * 6, 4, 4).sum(axis=1).tolist() == [1.0] * 4  # past the slots: left out
