"""Build the extension zip, install it into a fresh Blender user folder, enable it and drive it.

The install runs in a child Python that sees only bpy and what Blender itself ships (numpy,
requests, ...): so the engine must come from the zip, and spaCy and onnxruntime from its wheels.
"""

from __future__ import annotations

import importlib.util
import json
import os
import platform
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from blender_helpers import require_bpy

require_bpy()

REPO = Path(__file__).resolve().parents[1]
# What Blender bundles in its own Python, mirrored by the bpy wheel's dependencies.
BLENDER_SHIPPED = ("bpy", "numpy", "numpy.libs", "requests", "certifi", "urllib3", "idna", "charset_normalizer",
                   "Cython", "zstandard", "cattrs", "cattr", "attr", "attrs")  # cattrs/attrs: Blender 5.1+
MODULE = "bl_ext.user_default.pgt2m"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (sys.platform == "linux" and platform.machine() == "x86_64"),
                       reason="the test builds the linux-x64 package"),
]


def _build_module():
    spec = importlib.util.spec_from_file_location("build_extension", REPO / "scripts" / "build_extension.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    be = _build_module()
    out = tmp_path_factory.mktemp("dist")
    try:
        (zip_path,) = be.build(["linux-x64"], out)
    except be.BuildError as exc:
        if "pip download failed" in str(exc):
            pytest.skip(f"wheels cannot be downloaded here: {exc}")
        raise
    return zip_path


@pytest.fixture(scope="module")
def blender_only_path(tmp_path_factory) -> Path:
    """A folder with links to bpy and Blender's own packages only."""
    import numpy

    # bpy.__file__ names Blender's script module, not the wheel's folder; numpy sits beside it.
    site = Path(numpy.__file__).resolve().parents[1]
    assert (site / "bpy").is_dir(), f"bpy and numpy are not installed side by side in {site}"
    folder = tmp_path_factory.mktemp("blender_site")
    for name in BLENDER_SHIPPED:
        if (site / name).exists():
            (folder / name).symlink_to(site / name)
    return folder


CHILD = textwrap.dedent('''
    import json, os, sys
    import bpy  # first: it puts Blender's script modules (addon_utils) on the path
    import addon_utils
    import numpy as np
    zip_path, module = sys.argv[1], sys.argv[2]
    out = {}
    out["install"] = sorted(bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True))
    out["enabled"] = list(addon_utils.check(module))
    import pgt2m_engine, spacy, onnxruntime
    out["files"] = {m.__name__: m.__file__ for m in (pgt2m_engine, spacy, onnxruntime)}
    from pgt2m_engine import places
    from pgt2m_engine.memory.overlay import user_poses_path
    out["assets"], out["user_poses"] = str(places.folder("assets")), str(user_poses_path())
    out["environ"] = sorted(k for k in os.environ if k.startswith("PGT2M_"))
    scene = bpy.context.scene
    scene.render.fps = 20
    s = scene.pgt2m
    s.prompt, s.seconds, s.steps = "a person walks forward, then waves with the right hand", 2.0, 3
    out["ops"] = [sorted(bpy.ops.pgt2m.split()), sorted(bpy.ops.pgt2m.generate()), sorted(bpy.ops.pgt2m.bake())]
    out["sub_actions"] = [x.text for x in s.sub_actions]
    from pgt2m_engine.text import split
    out["spacy_used"] = split._spacy_pipeline() is not None
    addon = sys.modules[module]
    bake, state = sys.modules[module + ".bake"], sys.modules[module + ".state"]
    clip = state.SESSION.last.clip
    arm = bpy.context.active_object
    err = 0.0
    for i in (0, 13, clip.num_frames - 1):
        scene.frame_set(scene.frame_start + i)
        got = bake.world_joint_positions(arm, bpy.context.evaluated_depsgraph_get())
        err = max(err, float(np.abs(got - clip.positions()[i]).max()))
    out["max_error_m"] = err
    ext = os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions")
    out["bytes"] = {
        name: sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(os.path.join(ext, sub)) for f in fs)
        for name, sub in (("addon", os.path.join("user_default", "pgt2m")), ("wheels", ".local"))
    }
    # Measured before disabling, which removes the unpacked wheels again.
    # Disable before exit: the bpy module hangs or crashes at exit with Python classes registered.
    bpy.ops.preferences.addon_disable(module=module)
    print("RESULT " + json.dumps(out))
''')


def test_install_enable_generate_and_bake(package, blender_only_path, tmp_path):
    resources = tmp_path / "blender_user"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PGT2M_", "PYTHON"))}
    env.update(BLENDER_USER_RESOURCES=str(resources), PYTHONPATH=str(blender_only_path))
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    # -S: no site-packages of this venv, so nothing but the zip can provide the engine's imports.
    proc = subprocess.run([sys.executable, "-S", str(script), str(package), MODULE], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = json.loads(lines[0][len("RESULT "):])
    assert out["install"] == ["FINISHED"] and out["enabled"] == [True, True]
    ext_site = resources / "extensions" / ".local"
    installed = resources / "extensions" / "user_default" / "pgt2m"
    # the engine is the extension's own code, beside the add-on; the third-party modules are wheels
    assert Path(out["files"].pop("pgt2m_engine")) == installed / "pgt2m_engine" / "__init__.py"
    for name, path in out["files"].items():
        assert Path(path).is_relative_to(ext_site), f"{name} came from {path}, not the extension's wheels"
    assert Path(out["assets"]) == installed / "assets"
    # the user's files go to Blender's folder for this extension; nothing was put in os.environ
    assert Path(out["user_poses"]).is_relative_to(resources / "extensions") and out["environ"] == []
    assert out["ops"] == [["FINISHED"]] * 3 and out["spacy_used"]
    assert out["sub_actions"] == ["a person walks forward", "a person waves with the right hand"]
    assert out["max_error_m"] < 1e-3
    mib = {k: v / 2**20 for k, v in out["bytes"].items()}
    print(f"\nzip {package.name}: {package.stat().st_size / 2**20:.1f} MiB; installed: {mib['addon']:.1f} MiB "
          f"(add-on, assets, the zip's wheels) + {mib['wheels']:.1f} MiB unpacked wheels")
