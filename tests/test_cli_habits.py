"""The command line behaves like its neighbours: help everywhere, --version, exit statuses."""

from __future__ import annotations

import argparse
import json

import pytest

from pgt2m_engine import __version__, cli


def _parsers(parser: argparse.ArgumentParser, path: str = "pgt2m"):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _parsers(child, f"{path} {name}")


def test_every_option_and_command_has_help():
    missing = [f"{path} {a.option_strings or a.dest}" for path, p in _parsers(cli.build_parser()) for a in p._actions
               if not a.help and not isinstance(a, argparse._SubParsersAction)]
    assert missing == []
    for path, p in _parsers(cli.build_parser()):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                assert all(c.help for c in a._choices_actions), path


def test_bare_command_prints_help_and_exit_statuses(capsys):
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    assert "COMMAND" in out and "generate" in out and "130 interrupted" in out and "1 internal error" in out


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"pgt2m {__version__}"


def test_an_internal_error_is_one_line_with_exit_1(monkeypatch, capsys, tmp_path):
    from pgt2m_engine.cli import clip_commands

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(clip_commands, "load_clip", broken)
    assert cli.main(["export", str(tmp_path / "c.npz"), "--bvh", str(tmp_path / "c.bvh")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("pgt2m: internal error: ZeroDivisionError: boom") and err.count("\n") == 1
    assert cli.main(["--debug", "export", str(tmp_path / "c.npz"), "--bvh", str(tmp_path / "c.bvh")]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_json_from_import_export_and_preview(tmp_path, capsys):
    from test_render import walking_clip

    from pgt2m_engine.rig.bvh.writer import write_bvh
    from pgt2m_engine.motion.clip import save_clip

    clip = save_clip(walking_clip(10), tmp_path / "w.npz")
    assert cli.main(["export", str(clip), "--bvh", str(tmp_path / "w.bvh"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["written"] == {"bvh": str(tmp_path / "w.bvh")} and out["frames"] == 10
    assert cli.main(["import", str(tmp_path / "w.bvh"), "--out", str(tmp_path / "back.npz"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["written"] == {"clip": str(tmp_path / "back.npz")} and out["frames"] >= 1 and "error_mean_m" in out
    assert cli.main(["preview", str(clip), "--out", str(tmp_path / "w.png"), "--frames", "4", "--size", "32x32", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"written": {"png": str(tmp_path / "w.png")}, "frames": 4, "seconds": 0.5, "warnings": []}
    del write_bvh


def test_prompts_from_standard_input_split_only_at_newlines(monkeypatch, capsys):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("a person walks\u2028 forward\na person\x0c bows\n"))
    from pgt2m_engine.cli.split_commands import read_prompt_file

    assert read_prompt_file("-") == ["a person walks\u2028 forward", "a person\x0c bows"]
