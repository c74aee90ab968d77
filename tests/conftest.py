"""Shared fixtures: the shared real data (skipped when absent) and small synthetic BVH files."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from pgt2m_engine.corpus.paths import shared_data_dir

REPO = Path(__file__).resolve().parents[1]
_EXIT_STATUS = pytest.StashKey[int]()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not (d / "bandai-namco-bvh.tar.xz").is_file():
        pytest.skip(f"real data not found at {d} (set PGT2M_SHARED_DATA or put ../shared/data beside the repo)")
    return d


@pytest.fixture(scope="session")
def raw_bvh(shared_data: Path) -> Path:
    """The shared BVH archives unpacked into the user cache (once)."""
    from pgt2m_engine.corpus.paths import unpacked_raw

    return unpacked_raw(shared_data)


def pytest_configure(config: pytest.Config) -> None:
    os.environ.setdefault("PGT2M_TEST", "1")


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    session.config.stash[_EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """Leave a process that imported bpy without running bpy's C++ teardown: bpy 4.5's exit
    handlers can wait forever on its own file-closing thread (glibc ``pthread_cond_destroy``
    under ``GlobalState::~GlobalState``), which once held CI for 90 minutes after all tests
    had passed. Everything pytest reports is written by now."""
    if "bpy" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config.stash.get(_EXIT_STATUS, 1))
