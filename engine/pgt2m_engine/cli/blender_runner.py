"""Running a module of the add-on (``pgt2m_blender``) in a Python that has bpy, from the engine's
command line: the engine never imports bpy itself (benchmarks, FBX/glTF export)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from ..errors import Pgt2mError

# The checkout this engine runs from (engine/pgt2m_engine/cli/ -> repo): the add-on and .venv-bpy live there.
REPO = Path(__file__).resolve().parents[3]


def bpy_python(given: Path | None) -> Path:
    """The interpreter with bpy: ``given``, else the checkout's .venv-bpy."""
    default = REPO / ".venv-bpy" / "bin" / "python"
    path = given if given is not None else default
    if not path.is_file():
        if given is not None:
            raise Pgt2mError(f"--python {given}: no such file (give a Python that has the bpy module)")
        raise Pgt2mError(f"no Python with bpy: {default} does not exist; pass --python PATH "
                         "(e.g. after python3 -m venv .venv-bpy && .venv-bpy/bin/pip install bpy==4.5.15)")
    return path


def run_addon(python_arg: Path | None, module: str, what: str, *args: str) -> dict:
    """Run ``python -m pgt2m_blender.MODULE ARGS`` in a Python with bpy; its last stdout line is
    a JSON object (bpy may print lines of its own before it). One-line errors say what failed."""
    python = bpy_python(python_arg)
    if not (REPO / "pgt2m_blender" / f"{module}.py").is_file():
        raise Pgt2mError(f"the add-on is not beside this engine ({REPO / 'pgt2m_blender'}): {what} runs from a checkout")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([str(python), "-m", f"pgt2m_blender.{module}", *args], env=env, cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        last = lines[-1] if lines else f"exit status {proc.returncode}"
        if "No module named 'bpy'" in proc.stderr:
            raise Pgt2mError(f"{python} has no bpy module: pass --python PATH to a Python with bpy installed")
        raise Pgt2mError(f"{what} failed in {python}: {last.split('error: ', 1)[-1]}")
    return _result(proc.stdout, python, what)


def _result(stdout: str, python: Path, what: str) -> dict:
    """The JSON object on the last line of the add-on module's output; one line where there is
    none (``--python`` named a program that is not a Python with bpy)."""
    lines = stdout.strip().splitlines()
    try:
        result = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError:
        result = None
    if not isinstance(result, dict):
        said = f"it printed {lines[-1][:60]!r}" if lines else "it printed nothing"
        raise Pgt2mError(f"{what}: {python} gave no result ({said}); pass --python PATH to a Python with the bpy module")
    return result
