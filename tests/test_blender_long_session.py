"""A long Blender session: 100 generate + bake cycles stay bounded and keep every action; a bake
that fails half-way leaves the scene as it was."""

from __future__ import annotations

import resource

import numpy as np
import pytest

from blender_helpers import addon, empty_scene, require_bpy, wavy_clip  # noqa: F401 (addon: autouse fixture)

bpy = require_bpy()

from pgt2m_blender import actions, armature, bake, state  # noqa: E402
from pgt2m_engine.generate import Settings  # noqa: E402

CYCLES = 100


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 2**20


@pytest.mark.slow
def test_hundred_generate_and_bake_cycles(capsys):
    scene = empty_scene(bpy, fps=30)
    rig = armature.create_smpl_armature(bpy.context)
    gen = state.SESSION.generator()
    blocks = lambda: {k: len(getattr(bpy.data, k)) for k in ("objects", "meshes", "armatures", "materials", "images")}  # noqa: E731
    rss, first_blocks = [], None
    for k in range(CYCLES):
        clip = gen.generate("a person walks forward, then waves", Settings(seconds=1.0, seed=k, steps=2)).clip
        bake.bake_clip(rig, clip, scene)
        if k == 9:
            first_blocks = blocks()
        if k in (9, CYCLES - 1):
            rss.append(_rss_mb())
    assert len(bpy.data.actions) == CYCLES  # every earlier action kept (fake user, muted NLA track)
    assert all(a.use_fake_user for a in bpy.data.actions if a != rig.animation_data.action)
    assert blocks() == first_blocks  # nothing else piles up
    orphans = [a.name for a in bpy.data.actions if a.users == 0]
    assert not orphans
    growth = rss[1] - rss[0]
    with capsys.disabled():
        print(f"\n{CYCLES} generate + bake cycles: RSS {rss[0]:.0f} MB after 10, {rss[1]:.0f} MB after {CYCLES} "
              f"(+{growth:.1f} MB, {growth / (CYCLES - 10) * 1000:.0f} kB a cycle, the kept actions included)")
    assert growth < 100


def test_a_bake_that_fails_half_way_changes_nothing(monkeypatch):
    scene = empty_scene(bpy, fps=20)
    rig = armature.create_smpl_armature(bpy.context)
    first = bake.bake_clip(rig, wavy_clip(frames=21), scene).action
    before = (set(bpy.data.actions), rig.animation_data.action, len(rig.animation_data.nla_tracks),
              scene.frame_start, scene.frame_end, first.use_fake_user)
    calls = {"n": 0}
    write_keys = actions.write_keys

    def failing(*args):
        calls["n"] += 1
        if calls["n"] == 30:
            raise RuntimeError("disk on fire")
        return write_keys(*args)

    monkeypatch.setattr(actions, "write_keys", failing)
    with pytest.raises(RuntimeError, match="disk on fire"):
        bake.bake_clip(rig, wavy_clip(frames=41), scene)
    after = (set(bpy.data.actions), rig.animation_data.action, len(rig.animation_data.nla_tracks),
             scene.frame_start, scene.frame_end, first.use_fake_user)
    assert after == before
    clip = wavy_clip(frames=21)
    scene.frame_set(scene.frame_start + 10)  # the first bake still plays
    got = bake.world_joint_positions(rig, bpy.context.evaluated_depsgraph_get())
    np.testing.assert_allclose(got, clip.positions()[10], atol=1e-3)
