"""The panel's base-model choice (pgt2m_blender: properties, panel, engine_settings, state)."""

from __future__ import annotations

import pytest

from blender_helpers import addon, prompt_scene, require_bpy  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from pgt2m_blender import engine_settings, state  # noqa: E402
from pgt2m_engine.settings import BASE_GUIDANCE, BASE_STEPS  # noqa: E402


@pytest.fixture
def scene(tmp_path, monkeypatch):
    state.current_job = None
    return prompt_scene(bpy, monkeypatch, tmp_path / "user_poses.npz", prompt="a person walks forward")


def test_choosing_a_base_sets_its_sampling_defaults_and_reaches_the_engine(scene):
    s = scene.pgt2m
    assert s.base == "diffusion"
    s.base = "masked"
    assert (s.steps, s.guidance) == (BASE_STEPS["masked"], pytest.approx(BASE_GUIDANCE["masked"]))
    settings, _ = engine_settings.generation_settings(s)
    assert settings.base == "masked" and settings.steps == BASE_STEPS["masked"]
    s.base = "diffusion"
    assert (s.steps, s.guidance) == (BASE_STEPS["diffusion"], pytest.approx(BASE_GUIDANCE["diffusion"]))


def test_the_session_reloads_its_generator_when_the_base_changes():
    session = state.Session()
    session._generator = object()  # a loaded generator
    session.use_base("diffusion")
    assert session._generator is not None
    session.use_base("masked")
    assert session._generator is None and session.base == "masked"
