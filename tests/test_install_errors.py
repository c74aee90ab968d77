"""What an install that lacks a part says: one line naming the part and the fix, never 'a bug'."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

SCRIPT = """
import sys
if sys.argv[1] == "no-onnxruntime":
    sys.modules["onnxruntime"] = None  # what an install without the 'text' extra has
from pgt2m_engine.cli import main
sys.exit(main(["generate", "a person walks", "--out", sys.argv[2]]))
"""


def _generate(mode: str, tmp_path: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    import os

    return subprocess.run([sys.executable, "-c", SCRIPT, mode, str(tmp_path / "walk.npz")], capture_output=True,
                          text=True, timeout=300, cwd=REPO, env={**os.environ, **(env or {})})


def test_without_the_text_extra_generate_names_the_extra(tmp_path):
    run = _generate("no-onnxruntime", tmp_path)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs onnxruntime" in lines[0] and "pgt2m[text]" in lines[0] and "bug" not in lines[0]


def test_without_a_model_generate_says_where_one_comes_from(tmp_path):
    run = _generate("plain", tmp_path, {"PGT2M_ASSETS": str(tmp_path / "none")})
    assert run.returncode == 2, run.stderr
    line = run.stderr.strip().splitlines()[-1]
    assert "asset manifest not found" in line and "PGT2M_ASSETS" in line and "export-model" in line
    assert not (tmp_path / "walk.npz").exists()
