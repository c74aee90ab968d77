"""The cause of the Split crash in distribution builds of Blender, reproduced without Blender: a
library already in the global symbol scope that defines ``encode`` (libcodec2, which such a
Blender loads through ffmpeg) captures srsly's own calls to its ``encode``. The add-on's
:func:`~pgt2m_blender.native.isolate_clashing_symbols` must keep srsly on its own symbols."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("srsly", reason="spaCy's srsly is not installed (the 'text' extra)")
CC = shutil.which("cc") or shutil.which("gcc")

# A stand-in for libcodec2: its ``encode`` has another signature and kills the process if called.
CLASH_C = "#include <signal.h>\nint encode(void) { raise(SIGSEGV); return 0; }\n"

SCRIPT = """
import ctypes, sys
ctypes.CDLL(sys.argv[1], mode=ctypes.RTLD_GLOBAL)
if sys.argv[2] == "isolated":
    from pgt2m_blender.native import isolate_clashing_symbols
    isolate_clashing_symbols()
import srsly
print(srsly.json_dumps({"walks": 1}))
"""


@pytest.fixture(scope="module")
def clash_lib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler to build the clashing library")
    d = tmp_path_factory.mktemp("clash")
    (d / "clash.c").write_text(CLASH_C)
    subprocess.run([CC, "-shared", "-fPIC", "-o", str(d / "libclash.so"), str(d / "clash.c")], check=True)
    return d / "libclash.so"


def _run(lib, mode: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SCRIPT, str(lib), mode], capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ELF symbol interposition is Linux's")
def test_srsly_crashes_on_a_global_encode_unless_isolated(clash_lib):
    plain = _run(clash_lib, "plain")
    assert plain.returncode < 0, "the clash no longer reproduces: srsly may have hidden its symbols"
    isolated = _run(clash_lib, "isolated")
    assert isolated.returncode == 0, isolated.stderr
    assert isolated.stdout.strip() == '{"walks":1}'
