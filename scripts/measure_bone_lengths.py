"""Measure the canonical skeleton's bone lengths from the real skeletons in ../shared/data.

Prints the values frozen in engine/pgt2m_engine/motion/skeleton.py (see docs/skeleton.md):
each source skeleton's bone lengths (median over frames of a few clips, metres) are
normalised to unit total length and averaged, then scaled to the mean of the two totals.
Chains whose joints the two rigs place differently (spine pelvis->neck, collar->shoulder)
keep SMPL's split of the chain and take only the chain's total from the data.

    python scripts/measure_bone_lengths.py [RAW_DIR]
"""

import glob
import sys

import numpy as np

from pgt2m_engine.rig.bvh import read_bvh
from pgt2m_engine.rig.importers import choose_map
from pgt2m_engine.rig.joint_map import mapped_positions
from pgt2m_engine.rig.to_smpl import bone_lengths, to_z_up
from pgt2m_engine.motion.skeleton import JOINT_INDEX, JOINT_NAMES

SMPL_SPLITS = {  # SMPL neutral T-pose lengths (m) of the bones in each chain
    ("spine1", "spine2", "spine3", "neck"): (0.109, 0.135, 0.056, 0.213),
    ("left_collar", "left_shoulder"): (0.081, 0.095),
}


def main(raw: str) -> None:
    sets = {
        "bandai": sorted(glob.glob(f"{raw}/dataset/*/data/*_normal_00[12].bvh"))[:12],
        "cmu": sorted(glob.glob(f"{raw}/All_BVH/subjects/*/*.bvh"))[:12],
    }
    normed, totals = [], []
    for name, files in sets.items():
        lengths = []
        for f in files:
            m = read_bvh(f)
            pos = to_z_up(mapped_positions(m, choose_map(m, f)[0].resolve(m)), "Y") * 0.01  # both rigs are in cm
            lengths.append(bone_lengths(pos))
        med = np.median(lengths, axis=0)
        med = (med + med[[JOINT_INDEX[n.replace("left_", "#").replace("right_", "left_").replace("#", "right_")] for n in JOINT_NAMES]]) / 2
        totals.append(med.sum())
        normed.append(med / med.sum())
        print(f"{name}: {len(files)} clips, total bone length {med.sum():.3f} m")
    avg = np.mean(normed, axis=0) * np.mean(totals)
    for chain, smpl in SMPL_SPLITS.items():
        idx = [JOINT_INDEX[n] for n in chain]
        avg[idx] = np.array(smpl) / sum(smpl) * avg[idx].sum()
    for n in JOINT_NAMES[1:]:
        if not n.startswith("right_"):
            print(f"{n:14s} {avg[JOINT_INDEX[n]]:.4f}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else str(__import__("pathlib").Path.home() / ".cache/pgt2m/raw"))
