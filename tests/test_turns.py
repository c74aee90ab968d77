"""The action statistics (how far a sub-action turns and how long one performance lasts, from the
corpus), the steering that makes a generated sub-action turn that far, and the layout durations."""

import numpy as np
import pytest

from pgt2m_engine.assets import assets_dir, current_encoder_id, verify_file
from pgt2m_engine.motion.clip_ops import facing_angle
from pgt2m_engine.control.trajectory import TurnTarget, steer_turns, trajectory
from pgt2m_engine.motion.features import FEATURE_DIM
from pgt2m_engine.memory.action_stats import (STATS_ASSET, ActionStats, ActionStatsError, agreed_turn, load_action_stats,
                                              performances, save_action_stats)

HAS_MODEL = (assets_dir() / "model" / "denoiser.onnx").is_file()
needs_model = pytest.mark.skipif(not HAS_MODEL, reason="no shipped model in assets/model (run pgt2m export-model)")


def test_occurrences_that_agree_give_their_turn_and_mixed_ones_none():
    rng = np.random.default_rng(0)
    left = np.radians(90 + rng.normal(0, 5, 20))
    assert np.degrees(agreed_turn(left)) == pytest.approx(90, abs=3)
    # a quarter of the occurrences wander off: still agreed, and the outliers do not pull it
    assert np.degrees(agreed_turn(np.concatenate([left, np.radians([0, -90, 180, 10, 170])]))) == pytest.approx(90, abs=3)
    walks = np.radians(np.concatenate([np.zeros(10), np.full(5, 90.0), np.full(5, -90.0)]))  # straight and turning walks
    assert agreed_turn(walks) is None
    assert agreed_turn(np.radians([90.0, 91.0, 89.0])) is None  # too few to go by
    # a turn of 159 degrees and its mirror end facing nearly the same way, but agree on no direction
    assert agreed_turn(np.radians([-159.0, -159.0, 159.0, 159.0])) is None


def test_the_sub_action_that_turns_furthest_decides_a_shared_span():
    from pgt2m_engine.plans import SubActionPlan, turn_targets_of

    # "waves while turning left, then bows": the wave and the turn share frames 0-60
    plans = [SubActionPlan("x", 1.0, None, None, turn) for turn in (0.0, 93.0, -1.0, None)]
    targets = turn_targets_of([(0, 60), (0, 60), (60, 100), (100, 120)], plans)
    assert [(t.start, t.stop, round(np.degrees(t.turn), 3)) for t in targets] == [(0, 60, 93.0), (60, 100, -1.0)]


@pytest.mark.parametrize("text, degrees, either_way", [
    ("a person turns around", 180.0, True),
    ("someone slowly turns round to the left", 180.0, False),
    ("a person turns 90 degrees to the right", -90.0, False),
    ("a man rotates 45.5 degrees counter-clockwise", 45.5, False),
    ("a person turns a quarter turn left", 90.0, False),
    ("a person turns halfway around", 180.0, True),
    ("a dancer spins twice clockwise", -720.0, False),
    ("a person spins three times", 1080.0, True),
    ("a person turns in a full circle", 360.0, True),
    ("a person pivots 90 degrees on the left foot", 90.0, True),  # the foot's side, not the turn's
    ("a person turns around, right arm raised", 180.0, True),  # the comma ends the turn's words
    ("a person turns a quarter of the way around", 90.0, True),
    ("a person turns around twice", 360.0, True),
    ("a person turns 90\u00b0 left", 90.0, False),
    ("a person turns forty five degrees to the right", -45.0, False),
    ("a person does a 180", 180.0, True),
    ("a person makes a quarter turn to the left", 90.0, False),
    ("a person turns counter clockwise by 90 degrees", 90.0, False),
    ("a person spins once", 360.0, True),
    ("a person turns 90 degrees to the left.", 90.0, False),  # a mark after the direction keeps it
    ("a person turns 90 degrees left twice", 180.0, False),
    ("a person turns in place 180 degrees", 180.0, True),
    ("a person makes a three-quarter turn", 270.0, True),
    ("a person turns around 1.5 times", 270.0, True),
    ("a person turns right 45 degrees and left 90 degrees", -45.0, False),  # the first turn is this one's
    ("a person turns one hundred eighty degrees", 180.0, True),
    ("a person turns 90 degrees ccw", 90.0, False),
])
def test_turns_the_words_state(text, degrees, either_way):
    from pgt2m_engine.text.stated_turns import StatedTurn, stated_turn

    assert stated_turn(text) == StatedTurn(degrees, either_way)


@pytest.mark.parametrize("text, degrees, either_way", [
    ("a person walks in a circle", 360.0, True),
    ("a person jogs around in circles", 360.0, True),
    ("someone runs in two big circles clockwise", -720.0, False),
    ("a person walks slowly in a counterclockwise circle", 360.0, False),
    ("a person is walking forward in a circle to the right", -360.0, False),
    ("a person walks clockwise in a circle", -360.0, False),
    ("a person walks to the left in a circle", 360.0, False),
    ("a person walks in a circle twice", 720.0, True),
    ("a person hops in a circle on the left foot", 360.0, True),  # the foot's side, not the circle's
    ("A PERSON JOGS IN A CIRCLE", 360.0, True),
])
def test_moving_in_a_circle_turns_once_round_per_circle_as_it_goes(text, degrees, either_way):
    from pgt2m_engine.text.stated_turns import StatedTurn, stated_turn

    assert stated_turn(text) == StatedTurn(degrees, either_way, circling=True)


@pytest.mark.parametrize("text, model_text", [
    ("a person jogs in a circle", "a person jogs"),
    ("someone runs in two big circles clockwise and then stops", "someone runs and then stops"),
    ("A person walks in a counter-clockwise circle.", "A person walks."),
    ("a person walks in a circle, then jogs in circles to the left", "a person walks, then jogs"),
    ("a person moves the arms in circles", "a person moves the arms in circles"),
    ("a person hops in a circle on the left foot", "a person hops on the left foot"),
    ("a person walks in a circle twice", "a person walks"),
    ("\u0130a person walks in a circle clockwise", "\u0130a person walks"),  # a letter whose lower case is longer
    ("a person turns one hundred eighty degrees", "a person turns one hundred eighty degrees"),
])
def test_the_denoiser_reads_the_text_without_the_circles_the_turn_draws(text, model_text):
    from pgt2m_engine.text.stated_turns import without_circles

    assert without_circles(text) == model_text


@pytest.mark.parametrize("text", [
    "a person moves the arms in circles",  # the arms go round, not the body
    "a person waves the hand in a circle",
    "a person stands in a circle",  # no way round
    "a person walks in the circle of friends",  # a place
    "a person draws a circle",
])
def test_circles_that_are_no_path(text):
    from pgt2m_engine.text.stated_turns import stated_turn

    assert stated_turn(text) is None


@pytest.mark.parametrize("text", [
    "a person turns left",  # a direction alone: how far is the action statistics' to say
    "someone turns the head to the left",  # the head turns, not the body
    "a person walks around",  # not a turning verb
    "a person looks around",
    "a person turns 99999 degrees",  # no turn a clip can show
    "a person waves",
    "a person turns left around the corner",  # a place, not an amount
    "a person takes a turn around the room",
    "a person turns the belly around",
    "a person does a dance",
    "a person turns 3",  # a bare number is an angle only as people write them: multiples of 45
    "a person turns to the right in 45 seconds",  # a count of something else
    "a person turns the full body to the left",
    "a person turns on the light",
    "a person turns his head 90 degrees left",
    "a person rotates the arm 90 degrees",
])
def test_words_that_state_no_body_turn(text):
    from pgt2m_engine.text.stated_turns import stated_turn

    assert stated_turn(text) is None


def test_a_turn_said_without_a_direction_goes_the_way_the_seed_draws():
    from pgt2m_engine.plans import SubActionPlan, turn_targets_of

    around = [SubActionPlan("a person turns around", 1.0, None, None, 180.0, turn_stated=True, turn_either_way=True)]
    signs = {seed: np.sign(turn_targets_of([(0, 40)], around, seed)[0].turn) for seed in range(12)}
    assert set(signs.values()) == {-1.0, 1.0}
    assert all(np.sign(turn_targets_of([(0, 40)], around, seed)[0].turn) == s for seed, s in signs.items())
    left = [SubActionPlan("a person turns around to the left", 1.0, None, None, 180.0, turn_stated=True)]
    assert {np.degrees(turn_targets_of([(0, 40)], left, seed)[0].turn) for seed in range(12)} == {180.0}


def _model(texts_turns, seconds=None):
    texts = list(texts_turns)
    emb = np.eye(len(texts), 8, dtype=np.float32)
    occ_text = np.concatenate([[i] * len(t) for i, t in enumerate(texts_turns.values())]).astype(np.int32)
    occ_turn = np.radians(np.concatenate(list(texts_turns.values()))).astype(np.float32)
    occ_seconds = np.concatenate(list(seconds.values())).astype(np.float32) if seconds else np.full(len(occ_text), 2.0, np.float32)
    return ActionStats("test-encoder", np.array(texts), emb.astype(np.float16), occ_text, occ_turn, occ_seconds)


def test_the_nearest_texts_decide_and_unknown_texts_get_none(tmp_path):
    model = _model({"turns left": [90.0, 92, 88, 91], "waves": [0.0, 1, -1, 0], "walks": [0.0, 90, -90, 0, 0, 90]})
    q = np.zeros((4, 8), np.float32)
    q[0, 0] = 1.0  # exactly "turns left"
    q[1, 1] = 1.0
    q[2, 2] = 1.0
    q[3, 3] = 1.0  # like none of them
    got = model.turn_of(q)
    assert np.degrees(got[0]) == pytest.approx(90.5, abs=0.1) and abs(np.degrees(got[1])) < 1
    assert got[2] is None and got[3] is None
    path = save_action_stats(model, tmp_path / "t.npz")
    again = load_action_stats(path, "test-encoder")
    assert list(again.text) == list(model.text) and np.allclose(again.occ_turn, model.occ_turn)
    assert np.allclose(again.occ_seconds, model.occ_seconds)


def test_durations_are_the_median_performance_of_the_nearest_texts_even_for_unknown_ones():
    model = _model({"kicks": [0.0] * 3, "walks": [0.0] * 2}, seconds={"kicks": [4.0, 3.5, 5.0], "walks": [6.0, 8.0]})
    q = np.zeros((3, 8), np.float32)
    q[0, 0], q[1, 1], q[2, :2] = 1.0, 1.0, [0.3, 0.2]  # the last is like neither, nearer "kicks"
    assert model.seconds_of(q) == [4.0, 7.0, 4.0]


def test_performances_count_returns_to_rest_and_moving_on_counts_once():
    t = np.linspace(0, 3 * 2 * np.pi, 240)
    kicks = (1 - np.cos(t)) / 2  # leaves neutral and comes back three times
    still = np.zeros((240, 2))
    assert performances(kicks, still, 20.0) == 3
    assert performances(np.minimum(kicks, 0.5) + kicks * 0.01, still, 20.0) == 3  # peaks of any height
    assert performances(0.5 + 0.1 * kicks, still, 20.0) == 1  # never back below REST of the peak: one
    walking = np.stack([np.linspace(0, 12, 240), np.zeros(240)], axis=1)  # 1 m/s
    assert performances(kicks, walking, 20.0) == 1
    assert performances(np.zeros(10), still[:10], 20.0) == 1


def test_bad_action_stats_files_are_one_line_errors(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ActionStatsError, match="corrupted"):
        load_action_stats(tmp_path / "junk.npz")
    with pytest.raises(ActionStatsError, match="no such"):
        load_action_stats(tmp_path / "missing.npz")
    path = save_action_stats(_model({"a": [0.0] * 4}), tmp_path / "t.npz")
    with pytest.raises(Exception, match="encoder"):
        load_action_stats(path, "another-encoder")
    bad = _model({"a": [0.0] * 4}, seconds={"a": [1.0, 2.0, 0.0, 1.0]})
    with pytest.raises(ActionStatsError, match="do not fit"):
        load_action_stats(save_action_stats(bad, tmp_path / "zero.npz"))


def test_the_shipped_action_stats_know_left_right_that_walking_varies_and_one_kick_is_short():
    from pgt2m_engine.text.encoder import get_encoder

    model = load_action_stats(verify_file(STATS_ASSET), current_encoder_id())
    left, right, walks, bows = model.turn_of(get_encoder().encode(
        ["a person turns left", "a person turns right", "a person walks", "a person bows"]))
    assert 60 <= np.degrees(left) <= 120 and -120 <= np.degrees(right) <= -60
    assert walks is None  # said of straight walks and of walks that turn
    assert abs(np.degrees(bows)) < 15
    kick, walk = model.seconds_of(get_encoder().encode(["a person kicks", "a person walks forward"]))
    assert 2.0 < kick < 6.0 < 11.9  # one kick, not the 12 s clip of three
    assert 2.0 < walk < 8.0


def test_steering_makes_each_span_turn_its_target_and_leaves_other_frames():
    rng = np.random.default_rng(1)
    f = rng.normal(0, 0.02, (100, FEATURE_DIM)).astype(np.float32)
    targets = [TurnTarget(10, 50, np.pi / 2), TurnTarget(50, 100, -0.3)]
    out = steer_turns(f, targets)
    _, h = trajectory(out)
    assert h[49] - h[10] == pytest.approx(np.pi / 2, abs=1e-5) and h[99] - h[50] == pytest.approx(-0.3, abs=1e-5)
    np.testing.assert_array_equal(out[:10], f[:10])
    np.testing.assert_array_equal(np.delete(out, 3, axis=1), np.delete(f, 3, axis=1))  # only the heading changes
    half = steer_turns(f, targets[:1], 0.5)
    _, h0 = trajectory(f)
    _, h1 = trajectory(half)
    assert h1[49] - h1[10] == pytest.approx((h0[49] - h0[10] + np.pi / 2) / 2, abs=1e-5)


def test_a_circling_turn_follows_the_ground_covered_and_closes_the_path():
    """Constant curvature: a circle whatever the speed, where spreading the turn evenly in time
    over a walk that speeds up would draw a spiral."""
    f = np.zeros((101, FEATURE_DIM), np.float32)
    f[:, 2] = np.linspace(0.02, 0.1, 101)  # forward, faster and faster (m/frame)
    f[:, 3] = 0.01 * np.sin(np.arange(101))  # the model's own wobble, replaced
    root, h = trajectory(steer_turns(f, [TurnTarget(0, 101, 2 * np.pi, circling=True)]))
    assert h[100] - h[0] == pytest.approx(2 * np.pi, abs=1e-5)
    assert np.linalg.norm(root[100, :2] - root[0, :2]) < 0.05 * np.abs(np.diff(root[:, :2], axis=0)).sum()
    _, even = trajectory(steer_turns(f, [TurnTarget(0, 101, 2 * np.pi)]))
    assert even[100] - even[0] == pytest.approx(2 * np.pi, abs=1e-5)
    still = f.copy()
    still[:, 1:3] = 0.0  # on the spot: as any other turn
    np.testing.assert_array_equal(steer_turns(still, [TurnTarget(0, 101, np.pi, circling=True)]),
                                  steer_turns(still, [TurnTarget(0, 101, np.pi)]))


@needs_model
def test_walking_in_a_circle_comes_back_round_to_its_start():
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    (plan,) = gen.plan("a person walks in a circle")
    assert (abs(plan.turn), plan.turn_stated, plan.turn_circling) == (360.0, True, True)
    np.testing.assert_array_equal(gen.embed(["a person walks in a circle"]), gen.encoder.encode(["a person walks"]))
    p = gen.generate("a person walks in a circle", Settings(seconds=8.0, steps=3)).clip.positions()
    assert abs(np.degrees(np.unwrap(facing_angle(p)))[-1] - np.degrees(np.unwrap(facing_angle(p)))[0]) > 330
    assert np.linalg.norm(p[-1, 0, :2] - p[0, 0, :2]) < 1.0


@needs_model
def test_a_generated_turn_ends_where_the_statistics_say_and_strength_zero_leaves_it_to_the_model():
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    r = gen.generate("a person turns left", Settings(seconds=5.0, steps=3))
    want = r.clip.generation["turns"][0]
    h = np.degrees(np.unwrap(facing_angle(r.clip.positions())))
    assert 60 <= want <= 120 and h[-1] - h[0] == pytest.approx(want, abs=1.0)
    free = gen.generate("a person turns left", Settings(seconds=5.0, steps=3, turn_strength=0.0))
    assert free.clip.generation["turns"] == [None] and free.clip.generation["turn_strength"] == 0.0
    walks, turns = gen.plan("a person walks and turns left")  # what a panel shows before generating
    assert walks.turn is None and turns.turn == pytest.approx(want, abs=0.1) and not turns.turn_stated


@needs_model
def test_a_stated_turn_outranks_the_action_statistics():
    """The corpus's one "turns around" clip turns round and back; the words say half a turn."""
    from pgt2m_engine.generate import Generator, Settings

    gen = Generator()
    (plan,) = gen.plan("a person turns around")
    assert (plan.turn, plan.turn_stated, plan.turn_either_way) == (180.0, True, True)
    r = gen.generate("a person turns around", Settings(seconds=4.0, steps=3))
    (got,) = r.clip.generation["turns"]
    h = np.degrees(np.unwrap(facing_angle(r.clip.positions())))
    # the facing read off the hips and shoulders follows the steered root heading within a few degrees
    assert abs(got) == 180.0 and h[-1] - h[0] == pytest.approx(got, abs=3.0)
    r = gen.generate("a person turns 45 degrees to the right", Settings(seconds=3.0, steps=3))
    assert r.clip.generation["turns"] == [-45.0]


@needs_model
def test_assets_without_action_stats_generate_with_a_warning(tmp_path):
    """A model folder exported before the action statistics existed still works: the model
    decides turns, the memory's cluster medians durations."""
    import json
    import shutil

    from pgt2m_engine import places
    from pgt2m_engine.generate import Generator, Settings

    root = tmp_path / "old-model"
    shutil.copytree(assets_dir(), root, ignore=shutil.ignore_patterns("evaluator"))
    (root / STATS_ASSET).unlink()
    manifest = json.loads((root / "manifest.json").read_text())
    del manifest["files"][STATS_ASSET]
    (root / "manifest.json").write_text(json.dumps(manifest))
    with places.using("assets", root):
        r = Generator().generate("a person turns left", Settings(seconds=2.0, steps=2))
    assert r.clip.generation["turns"] == [None] and any("no action statistics" in w for w in r.warnings)


def test_what_backs_an_action_is_counted_by_source_clip_and_reported_when_thin(tmp_path):
    from dataclasses import replace

    from pgt2m_engine.memory.coverage import Coverage

    model = _model({"sits down": [0.0] * 4, "walks": [0.0] * 8})
    # "sits down": four spans of one clip (and its mirror), captured 1.4 m up; "walks": eight clips on the floor
    model = replace(model, clips=np.array(["cmu/001_08"] + [f"walk/{i}" for i in range(8)]),
                    occ_clip=np.r_[[0] * 4, np.arange(1, 9)].astype(np.int32),
                    occ_lifted=np.r_[[1.4] * 4, [0.0] * 8].astype(np.float16))
    again = load_action_stats(save_action_stats(model, tmp_path / "b.npz"), "test-encoder")
    q = np.zeros((2, 8), np.float32)
    q[0, 0], q[1, 1] = 1.0, 1.0
    centres = np.eye(2, 8, dtype=np.float32)  # one pose-memory cluster per action
    sits, walks = again.backing(q, centres)
    assert sits.clips == ["cmu/001_08"] and sits.raised == 1.0 and sits.lifted == pytest.approx(1.4, abs=0.01)
    assert len(walks.clips) == 8 and not walks.thin
    known = Coverage("a person sits down", "sits down", 0.9)
    assert known.warning(sits) == ("'a person sits down': only 1 training clip (cmu/001_08), all captured up on a support "
                                   "about 1.4 m above the floor (lowered onto the floor here) in the training data; "
                                   "expect a rough motion")
    assert known.warning(walks) is None and known.warning(None) is None
    unknown = Coverage("a person lies down", "sits down", 0.5)
    assert unknown.warning(sits).startswith("'a person lies down' is not in the training data; nearest: 'sits down' "
                                            "(similarity 0.50), from 1 training clip (cmu/001_08)")
    # files made before corpus v2 carry no clips: nothing to say about them
    assert _model({"a": [0.0] * 4}).backing(q[:1], centres) == [None]
