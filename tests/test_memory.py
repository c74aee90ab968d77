"""Pose memory: representation, file, retrieval, user overlay (synthetic memories + the shipped one)."""

import warnings
from dataclasses import replace

import numpy as np
import pytest

from pgt2m_engine.memory.overlay import add_user_pose, read_user_poses
from pgt2m_engine.memory.pose import POSE_DIM, decode_pose, encode_pose, heading_of, pose_positions
from pgt2m_engine.memory.retrieve import Retriever
from pgt2m_engine.memory.store import PoseMemory, PoseMemoryError, load_memory, save_memory
from pgt2m_engine.motion.rotations import qmul, quat_from_axis_angle, yaw_quat
from pgt2m_engine.motion.skeleton import JOINT_INDEX

ENC = "test-encoder@000000000000"
rng = np.random.default_rng(0)


def unit(x):
    return (x / np.linalg.norm(x, axis=-1, keepdims=True)).astype(np.float32)


def make_memory(k=4, texts_per=3, poses_per=2, d=8):
    centres = unit(rng.normal(size=(k, d)))
    key_cluster = np.repeat(np.arange(k), texts_per)
    key_emb = unit(centres[key_cluster] + 0.05 * rng.normal(size=(len(key_cluster), d)))
    n_keys = len(key_cluster)
    pose_key = np.repeat(np.arange(n_keys), poses_per)
    rots = quat_from_axis_angle(rng.normal(size=(len(pose_key), 22, 3)) * 0.3)
    return PoseMemory(
        encoder_id=ENC, centres=centres, key_emb=key_emb, key_text=np.array([f"text {i}" for i in range(n_keys)]),
        key_cluster=key_cluster, poses=encode_pose(rots), pose_key=pose_key,
        pose_source=np.array([f"clip{i % 5}@{i}" for i in range(len(pose_key))]),
        pose_clip=np.array([f"clip{i % 5}" for i in range(len(pose_key))]),
        pose_phase=np.linspace(0, 1, len(pose_key)), cluster_seconds=np.full(k, 3.0), config={"k": k},
    )


def test_pose_is_heading_invariant_and_round_trips():
    rot = quat_from_axis_angle(rng.normal(size=(22, 3)) * 0.4)
    turned = rot.copy()
    turned[0] = qmul(yaw_quat(1.3), rot[0])
    np.testing.assert_allclose(encode_pose(rot), encode_pose(turned), atol=1e-5)
    back = decode_pose(encode_pose(rot))
    assert abs(heading_of(back[0]) + np.pi / 2) < 1e-5
    np.testing.assert_allclose(encode_pose(back), encode_pose(rot), atol=1e-5)
    pos = pose_positions(encode_pose(rot))
    assert pos.shape == (22, 3) and pos[:, 2].min() > -0.01


def test_file_round_trip_and_errors(tmp_path):
    mem = make_memory()
    path = save_memory(mem, tmp_path / "m.npz")
    back = load_memory(path, encoder_id=ENC)
    assert back.k == 4 and len(back.poses) == len(mem.poses) and back.poses.dtype == np.float16
    with pytest.raises(Exception, match="text encoder"):
        load_memory(path, encoder_id="other@1")
    data = path.read_bytes()
    (tmp_path / "t.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(PoseMemoryError, match="corrupted, truncated"):
        load_memory(tmp_path / "t.npz")
    with pytest.raises(PoseMemoryError, match="no such"):
        load_memory(tmp_path / "none.npz")


def test_pose_heights_round_trip_and_older_memories_have_none(tmp_path):
    mem = make_memory()
    assert load_memory(save_memory(mem, tmp_path / "old.npz")).pose_height is None
    heights = np.linspace(0.5, 1.0, len(mem.poses)).astype(np.float32)
    heights[0] = np.nan  # unknown for this one
    back = load_memory(save_memory(replace(mem, pose_height=heights), tmp_path / "h.npz"))
    np.testing.assert_allclose(back.pose_height, heights, atol=1e-3)
    r = Retriever(back)
    assert np.isnan(r.height(0)) and r.height(len(mem.poses) - 1) == pytest.approx(1.0, abs=1e-3)
    assert np.isnan(Retriever(mem).height(1))
    with pytest.raises(PoseMemoryError, match="pose_height"):
        replace(mem, pose_height=heights[:3])


def test_empty_cluster_and_wrong_pose_shape_are_refused():
    mem = make_memory()
    with pytest.raises(PoseMemoryError, match="empty cluster"):
        replace(mem, centres=unit(rng.normal(size=(5, 8))), cluster_seconds=np.full(5, 3.0))  # a fifth cluster with no poses
    with pytest.raises(PoseMemoryError, match="poses"):
        replace(mem, poses=mem.poses[:, :100])
    with pytest.raises(PoseMemoryError, match="pose_phase"):
        replace(mem, pose_phase=np.full(len(mem.poses), 1.5))
    with pytest.raises(PoseMemoryError, match="cluster_seconds"):
        replace(mem, cluster_seconds=np.zeros(mem.k))


def test_draw_is_seeded_and_stays_in_the_cluster():
    mem = make_memory()
    r = Retriever(mem)
    q = mem.centres[[2, 0, 3]]
    a = r.draw(q, np.random.default_rng(7))
    b = r.draw(q, np.random.default_rng(7))
    assert [g.pose_id for g in a] == [g.pose_id for g in b]
    assert [g.cluster for g in a] == [2, 0, 3]
    ids = {g.pose_id for s in range(30) for g in r.draw(q[:1], np.random.default_rng(s))}
    assert len(ids) > 1 and all(mem.key_cluster[mem.pose_key[i]] == 2 for i in ids)  # random, whole cluster
    fixed = {r.draw(q[:1], np.random.default_rng(s), fixed=True)[0].pose_id for s in range(5)}
    assert len(fixed) == 1


def test_own_clip_is_excluded_in_training():
    mem = make_memory()
    r = Retriever(mem)
    pool_clips = set(mem.pose_clip[mem.cluster_poses(1)])
    for s in range(20):
        g = r.draw(mem.centres[[1]], np.random.default_rng(s), exclude_clips={sorted(pool_clips)[0]})[0]
        assert mem.pose_clip[g.pose_id] != sorted(pool_clips)[0]


def test_a_query_naming_a_side_gets_no_pose_filed_under_the_other():
    from pgt2m_engine.text.sides import side_named

    assert [side_named(t) for t in ["a person raises the Right hand", "waves the left hand", "raises both hands",
                                    "swaps from left to right", "turns left."]] == ["right", "left", None, None, "left"]
    assert [side_named(t) for t in ["a person left the room", "walks right away", "all right, waves",
                                    "right after that waves the left hand", "has left, then turns right"]] == [
        None, None, None, "left", "right"]
    mem = make_memory(k=2, texts_per=3)
    sides = np.array(["raises the left hand", "raises the right hand", "raises both hands"] * 2)
    mem = replace(mem, key_text=sides)
    r = Retriever(mem)
    texts = lambda gs: {mem.key_text[mem.pose_key[g.pose_id]] for g in gs}  # noqa: E731
    drawn = [r.draw(mem.centres[[0]], np.random.default_rng(s), texts=["a person raises the right hand"])[0] for s in range(40)]
    assert texts(drawn) == {"raises the right hand", "raises both hands"}
    assert "raises the left hand" in texts(r.draw(mem.centres[[0]], np.random.default_rng(s))[0] for s in range(40))
    group = r.candidates(mem.centres[0], np.random.default_rng(0), 1, 100, text="waves with the left hand")[0]
    assert texts(group) == {"raises the left hand", "raises both hands"}
    only_right = replace(mem, key_text=np.array(["raises the right hand"] * 6))
    assert len(Retriever(only_right).candidates(mem.centres[0], np.random.default_rng(0), 1, 100, text="left hand")[0]) == 6


def test_candidates_and_user_pick():
    mem = make_memory()
    r = Retriever(mem)
    groups = r.candidates(mem.centres[0], np.random.default_rng(0), top_clusters=3, per_cluster=4)
    assert [len(g) for g in groups] == [4, 4, 4] and groups[0][0].cluster == 0
    pick = r.guide(groups[1][2].pose_id)
    np.testing.assert_array_equal(pick.pose, groups[1][2].pose)
    assert pick.as_record()["source"] == "memory"
    with pytest.raises(PoseMemoryError, match="pose id"):
        r.guide(10_000)


def test_user_overlay_joins_the_nearest_cluster_and_damage_is_skipped(tmp_path):
    mem = make_memory()
    path = tmp_path / "user.npz"
    pose = encode_pose(quat_from_axis_angle(np.zeros((22, 3))))
    idx = add_user_pose(path, "my pose", mem.centres[3], pose, "user", ENC)
    user = read_user_poses(path, ENC)
    r = Retriever(mem, user)
    g = r.guide(len(mem.poses) + idx)
    assert g.source == "user" and g.cluster == 3 and g.text == "my pose"
    assert len(r.candidates(mem.centres[3], np.random.default_rng(0), 1, 100)[0]) == len(mem.cluster_poses(3)) + 1
    path.write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="skipped"):
        assert read_user_poses(path, ENC) is None
    with pytest.raises(PoseMemoryError, match="damaged"):
        add_user_pose(path, "x", mem.centres[0], pose, "user", ENC)  # never overwrites the user's file
    assert path.read_bytes() == b"garbage"
    with pytest.raises(PoseMemoryError, match="132"):
        add_user_pose(tmp_path / "u2.npz", "x", mem.centres[0], pose[:5], "user", ENC)


SHIPPED = __import__("pgt2m_engine.memory.default", fromlist=["x"]).default_memory_path()


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped pose memory in assets/")
def test_shipped_memory_retrieves_the_right_action():
    from pgt2m_engine.memory.default import open_retriever
    from pgt2m_engine.text.encoder import get_encoder

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = open_retriever(user_path="/nonexistent/user.npz")
    enc = get_encoder()
    # "raises the right/left hand": the drawn guides have that wrist above the other one; by cosine
    # alone 1/50 and 50/50 with the corpus-v2 memory, whose clusters mix the sides (the encoder
    # tells left from right only by ~0.01), so generation always filters by the text's side: 50/50 and 50/50
    for side, other in (("right", "left"), ("left", "right")):
        text = f"a person raises the {side} hand"
        up = [0, 0]
        for s in range(50):
            for k, texts in enumerate((None, [text])):
                pos = pose_positions(r.draw(enc.encode([text]), np.random.default_rng(s), texts=texts)[0].pose)
                up[k] += pos[JOINT_INDEX[f"{side}_wrist"], 2] > pos[JOINT_INDEX[f"{other}_wrist"], 2] + 0.2
        print(f"{text}: {up[0]}/50 by cosine alone, {up[1]}/50 with the text's side")
        assert up[1] >= 48
    g = r.draw(enc.encode(["someone kicks"]), np.random.default_rng(0))[0]
    assert "kick" in g.text


def test_shipped_memory_holds_the_peak_of_an_action_at_its_height():
    """A kick clip kicks three times between long stretches of guard: its guides must be kicks
    (a foot well off the floor), and each pose keeps the root height it was taken at."""
    from pgt2m_engine.memory.default import open_retriever
    from pgt2m_engine.text.encoder import get_encoder

    r = open_retriever(user_path="/nonexistent/user.npz")
    cluster = int(r.nearest_clusters(get_encoder().encode(["a person kicks"]))[0][0, 0])
    feet = [JOINT_INDEX[n] for n in ("left_foot", "right_foot")]
    lifts = [np.ptp(pose_positions(r.memory.poses[i].astype(np.float32))[feet, 2]) for i in r.memory.cluster_poses(cluster)]
    # 73 % with the corpus-v2 memory: the cluster also holds CMU 01_08's seated "swings the legs"
    assert np.mean(np.array(lifts) >= 0.3) >= 0.7
    heights = r.memory.pose_height
    assert heights is not None and np.isfinite(heights).all() and 0.2 < np.median(heights) < 1.2


def test_user_poses_go_through_the_reader_gate(tmp_path, monkeypatch):
    """An overlay whose arrays would inflate past the npz limit is skipped before inflating."""
    import warnings

    from pgt2m_engine import limits
    from pgt2m_engine.memory.overlay import add_user_pose, read_user_poses

    path = tmp_path / "user_poses.npz"
    add_user_pose(path, "a person waves", np.ones(8, np.float32) / np.sqrt(8), np.zeros(132, np.float32), "test", "enc")
    assert len(read_user_poses(path, "enc")) == 1
    monkeypatch.setattr(limits, "MAX_NPZ_BYTES", 100)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert read_user_poses(path, "enc") is None
    assert "user poses skipped" in str(caught[0].message) and "(100 bytes) together" in str(caught[0].message)


def test_a_caption_that_is_a_fifo_is_not_waited_on_and_a_huge_one_is_refused(tmp_path):
    import os

    from pgt2m_engine.errors import Pgt2mError
    from pgt2m_engine.limits import MAX_TEXT_BYTES
    from pgt2m_engine.memory.images import caption_for

    os.mkfifo(tmp_path / "photo.txt")
    assert caption_for(tmp_path / "photo.jpg") is None  # not a caption file: no read, no hang
    (tmp_path / "big.txt").write_bytes(b"a" * (MAX_TEXT_BYTES + 1))
    with pytest.raises(Pgt2mError, match="the caption file is 4,194,305 bytes; the limit is 4 MiB"):
        caption_for(tmp_path / "big.jpg")
