"""Samplers: shared interface, schedule, and that an exact x0 predictor recovers x0."""

import numpy as np
import pytest

from pgt2m_engine.sampling import SAMPLERS, cosine_alphas_cumprod


def test_cosine_schedule_is_monotone_from_clean_to_noise():
    a = cosine_alphas_cumprod()
    assert a.shape == (1000,) and np.all(np.diff(a) < 0) and a[0] > 0.999 and a[-1] < 1e-4


@pytest.mark.parametrize("name, steps", [("ddim", 10), ("ddim", 1), ("ddpm", 50), ("ddpm", 1000)])
def test_oracle_predictor_recovers_x0(name, steps):
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=(1, 30, 140)).astype(np.float32)
    s = SAMPLERS[name]()
    s.set_timesteps(steps)
    assert s.timesteps[0] == 999 and len(s.timesteps) == steps and (steps == 1 or s.timesteps[-1] == 0)
    x = rng.standard_normal(x0.shape).astype(np.float32)
    for t in s.timesteps:
        x = s.step(x0, int(t), x, rng)
    np.testing.assert_allclose(x, x0, atol=1e-4)


@pytest.mark.parametrize("name", list(SAMPLERS))
def test_add_noise_matches_the_schedule(name):
    s = SAMPLERS[name]()
    x0, noise = np.ones((2, 3, 4)), np.zeros((2, 3, 4))
    out = s.add_noise(x0, noise, np.array([0, 999]))
    np.testing.assert_allclose(out[:, 0, 0], np.sqrt(s.alphas_cumprod[[0, 999]]))


def test_bad_step_counts():
    with pytest.raises(ValueError):
        SAMPLERS["ddim"]().set_timesteps(0)


@pytest.mark.parametrize("name", list(SAMPLERS))
def test_one_step_keeps_the_forward_marginal(name):
    # x_t ~ q(x_t | x0) and an exact x0 prediction: the next sample must follow q(x_prev | x0),
    # i.e. mean sqrt(abar_prev) x0 and variance 1 - abar_prev (checked by Monte Carlo)
    rng = np.random.default_rng(1)
    s = SAMPLERS[name]()
    s.set_timesteps(10)
    t, t_prev = int(s.timesteps[3]), int(s.timesteps[4])
    x0 = np.full((200_000, 1), 0.7)
    x_t = s.add_noise(x0, rng.standard_normal(x0.shape), np.full(len(x0), t))
    x_prev = s.step(x0, t, x_t, rng)
    a_p = s.alphas_cumprod[t_prev]
    assert abs(x_prev.mean() - np.sqrt(a_p) * 0.7) < 0.01
    assert abs(x_prev.var() - (1 - a_p)) < 0.01



def _smooth_motion(n: int = 60) -> np.ndarray:
    t = np.arange(n)[:, None] / 20.0
    return np.sin(2 * np.pi * 0.8 * t + np.arange(140)[None] * 0.1)[None].astype(np.float32)  # (1, n, 140)


def test_imputation_hits_the_target_and_keeps_the_motions_velocity_around_it():
    """A displacement, not a pull: the guide's frame is its pose, and the frames around move by a
    smooth offset with the motion's own velocities, rather than stopping at the pose."""
    from pgt2m_engine.motion.features import ROTATION_FEATURES
    from pgt2m_engine.sampling.guidance import FALLOFF_FRAMES, REACH, PoseTarget, impute

    x0 = _smooth_motion()
    target = PoseTarget(30, np.full(132, 2.0, np.float32))
    out = impute(x0, [target])[0]
    np.testing.assert_allclose(out[30, ROTATION_FEATURES], 2.0, atol=1e-6)
    assert np.array_equal(out[:, :4], x0[0, :, :4]) and np.array_equal(out[:, 136:], x0[0, :, 136:])
    # every frame moves by the guide frame's difference times a Gaussian: the motion's own
    # velocities plus a smooth offset (a pull would have held the neighbours at the pose)
    bump = np.exp(-0.5 * ((np.arange(60) - 30) / FALLOFF_FRAMES) ** 2)
    bump[np.abs(np.arange(60) - 30) > REACH * FALLOFF_FRAMES] = 0.0
    gap = 2.0 - x0[0, 30, ROTATION_FEATURES]
    np.testing.assert_allclose(out[:, ROTATION_FEATURES] - x0[0, :, ROTATION_FEATURES], bump[:, None] * gap[None], atol=1e-5)
    assert np.array_equal(impute(x0, [PoseTarget(30, target.values, strength=0.0)]), x0)


def test_overlapping_targets_each_hit_their_own_frame_and_blend_in_between():
    from pgt2m_engine.sampling.guidance import PoseTarget, impute

    x0 = np.zeros((1, 40, 140), np.float32)
    out = impute(x0, [PoseTarget(f, np.full(132, float(f), np.float32)) for f in range(10, 20)])[0]
    np.testing.assert_allclose(out[10:20, 4], np.arange(10, 20), atol=1e-5)  # keys on every frame: each exact
    a = impute(x0, [PoseTarget(10, np.full(132, 1.0, np.float32)), PoseTarget(16, np.full(132, -1.0, np.float32))])[0, :, 4]
    assert a[10] == pytest.approx(1.0) and a[16] == pytest.approx(-1.0)
    assert np.all(np.diff(a[10:17]) < 0)  # from one to the other without overshooting back
    # on one frame the later target wins (a key after a guide pose)
    b = impute(x0, [PoseTarget(5, np.full(132, 1.0, np.float32)), PoseTarget(5, np.full(132, 3.0, np.float32))])[0, 5, 4]
    assert b == pytest.approx(3.0)


def test_guide_frames_keep_apart_from_each_other_and_from_keys():
    from pgt2m_engine.sampling.guidance import spread_frames

    # two sub-actions done at once share a span and would put their poses two frames apart
    assert spread_frames([50, 52], [(0, 100), (0, 100)], [], 8) == [50, 58]
    assert spread_frames([50, 52], [(0, 100), (0, 100)], [], 8, first={1}) == [44, 52]  # a pick stays put
    assert spread_frames([3], [(0, 40)], [0], 8) == [8]  # away from the start key
    assert spread_frames([5, 6], [(0, 10), (0, 10)], [], 8) == [5, None]  # no room: not imputed
    assert spread_frames([20], [(0, 40)], [], 8) == [20]


def test_a_weak_target_has_a_small_say_where_it_overlaps_a_strong_one():
    from pgt2m_engine.sampling.guidance import PoseTarget, impute

    x0 = np.zeros((1, 40, 140), np.float32)
    key = PoseTarget(10, np.full(132, 1.0, np.float32))
    alone = impute(x0, [key])[0, :, 4]
    faint = impute(x0, [key, PoseTarget(18, np.full(132, -1.0, np.float32), strength=1e-6)])[0, :, 4]
    np.testing.assert_allclose(faint, alone, atol=1e-4)  # as good as no second target
    half = impute(x0, [PoseTarget(20, np.full(132, 2.0, np.float32), strength=0.5)])[0, :, 4]
    assert half[20] == pytest.approx(1.0) and half[22] == pytest.approx(np.exp(-0.5 * (2 / 3) ** 2), rel=1e-5)


def test_a_posture_is_held_from_its_guide_frame_to_the_end_of_its_span_clear_of_keys():
    from pgt2m_engine.sampling.guidance import HOLD_EVERY, held_frames

    got = held_frames([30, 70], [(0, 50), (50, 100)], [True, False], taken=[40], gap=4)
    assert [i for i, _ in got] == [0] * len(got)
    frames = [f for _, f in got]
    assert frames[0] == 30 + HOLD_EVERY and frames[-1] >= 50 - HOLD_EVERY and all(f < 50 for f in frames)
    assert all(abs(f - 40) >= 4 for f in frames)
    assert held_frames([None], [(0, 50)], [True], [], 4) == []


def test_a_schedule_record_round_trips_and_none_is_the_default():
    from pgt2m_engine.sampling.schedule import DEFAULT_SCHEDULE, Schedule

    assert Schedule.from_record(None) is DEFAULT_SCHEDULE
    assert Schedule.from_record(DEFAULT_SCHEDULE.as_record()) == DEFAULT_SCHEDULE
    np.testing.assert_array_equal(DEFAULT_SCHEDULE.alphas_cumprod(), cosine_alphas_cumprod())
    short = Schedule(200)
    s = SAMPLERS["ddim"](short)
    s.set_timesteps(4)
    assert s.timesteps[0] == 199 and len(s.alphas_cumprod) == 200


@pytest.mark.parametrize("record, problem", [
    ({"kind": "linear", "train_timesteps": 1000, "offset": 0.008}, "kind"),
    ([1, 2], "kind"),
    ({"kind": "cosine", "train_timesteps": 0, "offset": 0.008}, "train_timesteps"),
    ({"kind": "cosine", "train_timesteps": True, "offset": 0.008}, "train_timesteps"),
    ({"kind": "cosine", "train_timesteps": 1000, "offset": "x"}, "offset"),
    ({"kind": "cosine", "train_timesteps": 1000}, "offset"),
])
def test_bad_schedule_records_are_one_line_errors(record, problem):
    from pgt2m_engine.sampling.schedule import Schedule, ScheduleError

    with pytest.raises(ScheduleError, match=problem) as err:
        Schedule.from_record(record)
    assert "\n" not in str(err.value)


def test_targets_two_frames_apart_hold_their_pose_on_the_frames_between():
    """A held posture (a target on every second frame): the frames between are the pose too, not
    short of it by the falloff (a seated foot shook by 9 cm at 10 Hz)."""
    from pgt2m_engine.sampling.guidance import HOLD_EVERY, PoseTarget, impute

    x0 = np.zeros((1, 60, 140), np.float32)
    out = impute(x0, [PoseTarget(f, np.ones(132, np.float32)) for f in range(10, 41, HOLD_EVERY)])[0, :, 4]
    np.testing.assert_allclose(out[10:41], 1.0, atol=0.005)


def test_a_still_body_is_held_on_every_second_frame_of_its_span_clear_of_keys():
    from pgt2m_engine.sampling.guidance import HOLD_EVERY, still_frames

    got = still_frames([(0, 20), (20, 40)], [False, True], taken=[30], gap=4)
    assert got[0] == 20 and all(b - a == HOLD_EVERY for a, b in zip(got, got[1:]) if b < 26)
    assert all(20 <= f < 40 and abs(f - 30) >= 4 for f in got)


def test_a_target_with_a_wider_falloff_is_settled_into_more_slowly():
    from pgt2m_engine.sampling.guidance import FALLOFF_FRAMES, PoseTarget, impute

    x0 = np.zeros((1, 80, 140), np.float32)
    quick = impute(x0, [PoseTarget(40, np.ones(132, np.float32))])[0, :, 4]
    slow = impute(x0, [PoseTarget(40, np.ones(132, np.float32), falloff=2 * FALLOFF_FRAMES)])[0, :, 4]
    assert quick[40] == slow[40] == pytest.approx(1.0)
    assert np.abs(np.diff(slow)).max() < 0.6 * np.abs(np.diff(quick)).max()
    assert slow[40 - 2 * int(FALLOFF_FRAMES)] == pytest.approx(quick[40 - int(FALLOFF_FRAMES)], rel=1e-5)


def test_a_guide_imposed_several_times_goes_at_its_phase_in_each_part_of_the_span():
    from pgt2m_engine.sampling.guidance import phase_frames

    owners, frames = phase_frames([(0, 41), (41, 61)], [0.25, 0.5], [2, 1])
    assert owners == [0, 0, 1] and frames == [5, 25, 51]
    assert phase_frames([(0, 20)], [0.5], [0]) == ([], [])  # a still body: never imposed
