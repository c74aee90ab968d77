"""``pgt2m bench bake``: the engine's CLI runs the add-on's bake bench in a Python that has bpy.

Runs under any venv (the engine never imports bpy); the measuring test needs .venv-bpy.
"""

from __future__ import annotations

import json

import pytest

from pgt2m_engine.cli import bench_commands, blender_runner, main


def test_bench_bake_without_a_bpy_python_says_what_is_missing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(blender_runner, "REPO", tmp_path)  # a checkout without .venv-bpy
    assert main(["bench", "bake"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ".venv-bpy/bin/python does not exist" in err and "--python" in err
    assert main(["bench", "bake", "--python", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err


def test_bench_bake_runs_in_the_bpy_venv(capsys):
    python = bench_commands.REPO / ".venv-bpy" / "bin" / "python"
    if not python.is_file():
        pytest.skip(f"{python} not found (a venv with the bpy wheel)")
    assert main(["bench", "bake", "--seconds", "1", "--repeat", "1", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frames"] == 29 and r["keys"] == 29 * (22 * 4 + 3)  # 1 s at 30 fps, keys on or before the end
    assert r["bulk_ms"] > 0 and r["keyframe_insert_ms"] > 0 and r["blender"]
    assert main(["bench", "bake", "--seconds", "0"]) == 2
    assert "out of range" in capsys.readouterr().err
