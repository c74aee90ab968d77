"""Shared fixtures: the shared real data (skipped when absent) and small synthetic BVH files."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pgt2m_engine.corpus.paths import shared_data_dir

REPO = Path(__file__).resolve().parents[1]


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
