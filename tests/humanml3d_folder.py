"""A folder laid out like HumanML3D made from the six real sample clips in ../shared/data
(HumanML3D's captions are not there): hand-written captions in its ``texts/`` format, two of them
for a sub-range of each clip, and its split files."""

from __future__ import annotations

import shutil
from pathlib import Path

from pgt2m_engine.corpus.paths import shared_data_dir

SAMPLES_DIR = shared_data_dir() / "humanml3d-format" / "new_joints"
SAMPLES = sorted(SAMPLES_DIR.glob("*.npy")) if SAMPLES_DIR.is_dir() else []
ACTIONS = ["walks forward", "waves with the right hand", "turns around", "jumps in place", "kicks with the left leg", "sits down"]


def make_humanml3d_folder(root: Path) -> list[str]:
    """Write the folder at ``root``; returns the clip ids (four train, one val, one test)."""
    (root / "new_joints").mkdir(parents=True)
    (root / "texts").mkdir()
    for i, path in enumerate(SAMPLES):
        shutil.copy(path, root / "new_joints" / path.name)
        here, then, brief = (ACTIONS[(i + k) % len(ACTIONS)] for k in range(3))
        (root / "texts" / f"{path.stem}.txt").write_text(
            f"a person {here}.#a/DET person/NOUN {here}#0.0#0.0\nsomeone {here}#x#0.0#0.0\n"
            f"a person {then} slowly.#x#0.0#2.5\na man {then}#x#0.0#2.5\n"  # 50 frames: a sample of its own
            f"the person {brief}#x#1.0#1.5\n")  # 10 frames: shorter than a sample, dropped
    ids = [p.stem for p in SAMPLES]
    for name, part in (("train", ids[:4]), ("val", ids[4:5]), ("test", ids[5:])):
        (root / f"{name}.txt").write_text("\n".join(part) + "\n")
    return ids
