"""The automatic joint mapper on every naming fixture and on real files: the table in docs/joint-maps.md.

    .venv/bin/python scripts/joint_map_table.py

Columns: the naming; where its test skeleton comes from (tests/data/rigs/SOURCES.md); joints;
whether the map was inferred without guesses; the retarget error with the inferred map and with
the hand-written one (mean joint distance to the uniformly scaled source, docs/skeleton.md); and
how far the two maps' motions are apart (mean over frames and joints).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pgt2m_engine.rig.auto_map import auto_map_bvh
from pgt2m_engine.rig.bvh.reader import read_bvh
from pgt2m_engine.corpus.paths import cache_dir
from pgt2m_engine.rig.joint_map import load_map, shipped_maps
from pgt2m_engine.rig.to_smpl import retarget_bvh

RIGS = Path(__file__).resolve().parents[1] / "tests" / "data" / "rigs"
REAL = [  # (naming, source, file under the cache folder, shipped map)
    ("Bandai-Namco (real)", "shared data, dataset-1 walk", "raw/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh", "bandai-namco"),
    ("CMU on iClone CC (real)", "shared data, subject 001 trial 01", "raw/All_BVH/subjects/001/001_01.bvh", "cmu-iclone"),
    ("CMU cgspeed/MotionBuilder (real)", "Debian assimp-testmodels 01_01.bvh", "testdata/cmu-01_01.bvh", "cmu-motionbuilder"),
]


def sources() -> dict[str, str]:
    out = {}
    for line in (RIGS / "SOURCES.md").read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and len(cells) >= 4 and (RIGS / f"{cells[0]}.bvh").is_file():
            out[cells[0]] = cells[3]
    return out


def row(naming: str, source: str, path: Path, hand) -> str:
    motion = read_bvh(path)
    try:
        auto = auto_map_bvh(motion, name=path.stem)
    except Exception as exc:  # the table reports a failure instead of stopping
        return f"| {naming} | {source} | {len(motion.names)} | no: {exc} | | | |"
    ra, rh = retarget_bvh(motion, auto.joint_map), retarget_bvh(motion, hand)
    diff = np.linalg.norm(ra.clip.positions() - rh.clip.positions(), axis=-1).mean()
    mapped = "yes" if not auto.guesses else f"yes, {len(auto.guesses)} guesses"
    return (f"| {naming} | {source} | {len(motion.names)} | {mapped} | {ra.error_mean * 100:.1f} cm | "
            f"{rh.error_mean * 100:.1f} cm | {diff * 100:.2f} cm |")


def main() -> int:
    print("| naming | test skeleton from | joints | mapped automatically | error, inferred map | error, hand-written map | motion vs hand-written map |")
    print("|---|---|---|---|---|---|---|")
    src = sources()
    for bvh in sorted(RIGS.glob("*.bvh")):
        print(row(bvh.stem, src.get(bvh.stem, ""), bvh, load_map(RIGS / f"{bvh.stem}.map.json")))
    shipped = {m.name: m for m in shipped_maps()}
    for naming, source, rel, map_name in REAL:
        path = cache_dir() / rel
        if path.is_file():
            print(row(naming, source, path, shipped[map_name]))
        else:
            print(f"{naming}: {path} absent", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
