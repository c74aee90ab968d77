"""Batch generation: JSON Lines prompts with per-line settings, distinct seeds, shards, BVH and
previews beside each clip, ONNX Runtime threads."""

import json

import numpy as np
import pytest

from pgt2m_engine.assets import assets_dir
from pgt2m_engine.batch import parse_shard, read_jobs, shard
from pgt2m_engine.cli import main
from pgt2m_engine.motion.clip import load_clip
from pgt2m_engine.errors import Pgt2mError
from pgt2m_engine.generate import Settings

needs_model = pytest.mark.skipif(not (assets_dir() / "model" / "denoiser.onnx").is_file(), reason="no shipped model")


def jsonl(tmp_path, *lines):
    path = tmp_path / "p.jsonl"
    path.write_text("\n".join(json.dumps(x) if isinstance(x, dict) else x for x in lines) + "\n")
    return path


def test_jobs_get_their_lines_settings_and_distinct_seeds(tmp_path):
    path = jsonl(tmp_path, {"prompt": "a person kicks", "variations": 3}, {"prompt": "a person kicks"},
                 {"prompt": "a person bows", "seed": 40, "variations": 2, "seconds": 3, "fps": 30})
    jobs = read_jobs(str(path), Settings(seed=7, seconds=2.0))
    assert [j.name for j in jobs] == ["0000-0", "0000-1", "0000-2", "0001", "0002-0", "0002-1"]
    assert [j.settings.seed for j in jobs] == [7, 8, 9, 10, 40, 41]  # a repeated prompt is not the same clip
    assert [(j.settings.seconds, j.settings.fps) for j in jobs] == [(2.0, 20.0)] * 4 + [(3.0, 30.0)] * 2
    plain = tmp_path / "p.txt"
    plain.write_text("a person kicks\n\na person kicks\n")
    assert [(j.name, j.settings.seed, j.line) for j in read_jobs(str(plain), Settings(seed=3))] == [("0000", 3, 1), ("0001", 4, 3)]


def test_shards_split_the_jobs_without_overlap(tmp_path):
    path = jsonl(tmp_path, *({"prompt": f"a person walks {k} steps"} for k in range(7)))
    jobs = read_jobs(str(path), Settings())
    parts = [shard(jobs, i, 3) for i in range(3)]
    assert sorted(j.name for p in parts for j in p) == sorted(j.name for j in jobs)
    assert parse_shard("2/8") == (2, 8) and parse_shard(None) == (0, 1)
    for bad in ("8/8", "x", "1/0"):
        with pytest.raises(Pgt2mError, match="--shard"):
            parse_shard(bad)


@pytest.mark.parametrize("line, problem", [
    ('{"prompt": "a person walks", "speed": 2}', "unknown keys ['speed']"),
    ('{"prompt": "a person walks", "seconds": "long"}', '"seconds" must be a number'),
    ('{"prompt": "a person walks", "seed": 1.5}', '"seed" must be a int'),
    ('{"prompt": "a person walks", "variations": 0}', '"variations" must be 1..'),
    ('{"prompt": "a person walks", "seconds": 500}', "out of range"),
    ('{"prompt": "a person walks", "fps": 29}', "fps must be one of"),
    ('{"seconds": 2}', 'a "prompt" string'),
    ("not json", "not JSON"),
])
def test_bad_lines_are_one_line_naming_the_line(tmp_path, capsys, line, problem):
    path = jsonl(tmp_path, {"prompt": "a person waves"}, line)
    assert main(["generate", "--prompts", str(path), "--out-dir", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert f"p.jsonl:2: " in err and problem in err and err.count("\n") == 1, err
    assert not (tmp_path / "d").exists()


@needs_model
def test_batch_writes_clips_bvh_previews_per_shard_with_distinct_motion(tmp_path, capsys):
    path = jsonl(tmp_path, {"prompt": "a person kicks", "variations": 2, "seconds": 2},
                 {"prompt": "a person kicks", "seconds": 2, "fps": 30})
    out = tmp_path / "d"
    base = ["generate", "--prompts", str(path), "--out-dir", str(out), "--steps", "2", "--bvh", "--preview", "--threads", "1"]
    assert main(base + ["--shard", "0/2"]) == 0 and main(base + ["--shard", "1/2"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}{s}" for n in ("0000-0", "0000-1", "0001")
                                                          for s in (".npz", ".bvh", ".png"))
    clips = [load_clip(out / f"{n}.npz") for n in ("0000-0", "0000-1", "0001")]
    assert [c.seed for c in clips] == [0, 1, 2] and clips[2].fps == 30.0
    a, b = clips[0].positions(), clips[1].positions()
    assert a.shape == b.shape and np.abs(a - b).max() > 0.01  # the same prompt, two seeds: two motions
    assert (out / "0001.bvh").read_text().startswith("HIERARCHY")
    assert capsys.readouterr().out.count("wrote ") == 3


def test_bare_outputs_and_shard_belong_to_the_batch_form(tmp_path, capsys):
    assert main(["generate", "a person walks", "--out", str(tmp_path / "a.npz"), "--bvh"]) == 2
    assert "batch form" in capsys.readouterr().err
    path = jsonl(tmp_path, {"prompt": "a person waves"})
    assert main(["generate", "--prompts", str(path), "--out-dir", str(tmp_path), "--bvh", str(tmp_path / "x.bvh")]) == 2
    assert "without a file" in capsys.readouterr().err


def test_prompts_on_standard_input_are_capped_before_they_fill_memory():
    """``--prompts -`` fed from an endless source (``< /dev/zero``) stops at the text limit."""
    import subprocess
    import sys

    from pgt2m_engine.limits import MAX_TEXT_BYTES

    run = subprocess.run([sys.executable, "-m", "pgt2m_engine", "generate", "--prompts", "-", "--out-dir", "unused"],
                         input=b"\0" * (MAX_TEXT_BYTES + 1), capture_output=True, timeout=120)
    assert run.returncode == 2
    assert run.stderr.decode().strip() == (f"pgt2m: error: standard input: the prompts file is longer than the limit of "
                                           f"4 MiB ({MAX_TEXT_BYTES:,} bytes)")
