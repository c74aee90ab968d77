"""HumanML3D new_joints -> canonical clips (the six real samples in ../shared/data)."""

import numpy as np
import pytest

from pgt2m_engine.corpus.paths import shared_data_dir
from pgt2m_engine.humanml3d import HumanML3DError, import_new_joints, read_index, read_split

H3D = shared_data_dir() / "humanml3d-format"
SAMPLES = sorted((H3D / "new_joints").glob("*.npy")) if H3D.is_dir() else []


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason=f"HumanML3D samples not found under {H3D}")
@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
def test_round_trip_reproduces_joint_positions(path):
    result = import_new_joints(path, keep_proportions=True)
    assert result.error_max < 1e-4  # FK of the recovered rotations vs the file's joints (m)
    assert result.clip.num_frames == np.load(path).shape[0]
    canonical = import_new_joints(path)
    assert canonical.error_mean < 0.08  # onto the canonical proportions


@pytest.mark.data
@pytest.mark.skipif(not SAMPLES, reason=f"HumanML3D samples not found under {H3D}")
def test_index_and_splits():
    rows = read_index(H3D)
    assert {"source_path", "start_frame", "end_frame", "new_name"} <= set(rows[0])
    assert len(read_split(H3D, "test")) > 1000


def test_bad_new_joints(tmp_path):
    bad = tmp_path / "x.npy"
    np.save(bad, np.zeros((10, 21, 3)))
    with pytest.raises(HumanML3DError, match="shape"):
        import_new_joints(bad)
