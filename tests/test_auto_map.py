"""The automatic joint mapper: names, structure, the shipped maps as test cases (real data), the
naming fixtures of tests/data/rigs (each built from its rig's public documentation or sample
files, see SOURCES.md there), and the import command around it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pgt2m_engine.rig.auto_map import auto_map_bvh
from pgt2m_engine.rig.bvh.reader import read_bvh
from pgt2m_engine.rig.importers import choose_map, import_motion
from pgt2m_engine.rig.joint_map import JointMapError, load_map, mapped_positions, shipped_maps
from pgt2m_engine.rig.to_smpl import retarget_bvh
from pgt2m_engine.rig.rig_names import parse_name
from pgt2m_engine.motion.skeleton import JOINT_NAMES

RIGS = Path(__file__).parent / "data" / "rigs"
FIXTURES = sorted(p.name.removesuffix(".bvh") for p in RIGS.glob("*.bvh"))


@pytest.mark.parametrize("name, side, part", [
    ("mixamorig:LeftForeArm", "left", "forearm"), ("LeftUpLeg", "left", "thigh"), ("RightLeg", "right", "shin"),
    ("Bip01 L Thigh", "left", "thigh"), ("Bip01 R Toe0Nub", "right", "toe"), ("CC_Base_L_Clavicle", "left", "collar"),
    ("DEF-upper_arm.L.001", "left", "upperarm"), ("DEF-spine.006", None, "head"), ("ball_r", "right", "toe"),
    ("lShldrBend", "left", "upperarm"), ("rShin", "right", "shin"), ("J_Bip_L_LowerLeg", "left", "shin"),
    ("LeftHip", "left", "thigh"), ("hip", None, "pelvis"), ("Character1_RightHand", "right", "hand"),
    ("thigh.L", "left", "thigh"), ("upperarm_twist_01_l", "left", "upperarm"), ("LeftHandIndex1", "left", "finger"),
])
def test_names_say_side_and_part(name, side, part):
    info = parse_name(name)
    assert info.side == side and info.parts[0] == part


def test_words_with_two_meanings_keep_both():
    # Mixamo's LeftShoulder is the collar, Biovision's the upper arm: the chain order decides
    assert parse_name("LeftShoulder").parts == ("collar", "upperarm")
    assert parse_name("upperarm_twist_01_l").extra and not parse_name("upperarm_l").extra


def _same_pose_cm(motion, a, b) -> np.ndarray:
    """Per-joint mean distance (file units) between two maps' placements of the 22 joints."""
    pa, pb = mapped_positions(motion, a.resolve(motion)), mapped_positions(motion, b.resolve(motion))
    return np.linalg.norm(pa - pb, axis=-1).mean(axis=0)


SHIPPED_CASES = [
    "dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh",
    "dataset/Bandai-Namco-Research-Motiondataset-2/data/dataset-2_wave-left-hand_normal_001.bvh",
    "All_BVH/subjects/001/001_01.bvh",
    "All_BVH/subjects/002/002_01.bvh",
]


@pytest.mark.data
@pytest.mark.parametrize("rel", SHIPPED_CASES)
def test_shipped_maps_are_found_again(raw_bvh, rel):
    """Real files of the shipped skeletons: the inferred map retargets as well as the hand-written
    one (mean error <= 9 cm and no worse than it by more than 0.5 cm) and gives the same motion
    within 2 cm."""
    motion = read_bvh(raw_bvh / rel)
    shipped, _ = choose_map(motion, rel)
    auto = auto_map_bvh(motion)
    assert auto.confidence >= 0.9
    ra, rh = retarget_bvh(motion, auto.joint_map), retarget_bvh(motion, shipped)
    assert ra.error_mean <= 0.09 and ra.error_mean <= rh.error_mean + 0.005
    diff = np.linalg.norm(ra.clip.positions() - rh.clip.positions(), axis=-1)
    assert diff.mean() < 0.02, f"{diff.mean() * 100:.2f} cm from the hand-written map's motion"


CMU_NAMING = __import__("pgt2m_engine.corpus.paths", fromlist=["cache_dir"]).cache_dir() / "testdata" / "cmu-01_01.bvh"


@pytest.mark.skipif(not CMU_NAMING.is_file(), reason=f"{CMU_NAMING} not fetched (scripts/fetch-test-data.sh needs apt-get)")
def test_cgspeed_naming_without_its_map():
    """cgspeed's CMU naming has zero-offset joints (LowerBack, Neck, LeftShoulder) that cannot
    stand for a joint: the mapper passes over them as the shipped map does."""
    motion = read_bvh(CMU_NAMING)
    auto = auto_map_bvh(motion)
    shipped = next(m for m in shipped_maps() if m.name == "cmu-motionbuilder")
    assert auto.joint_map.joints["spine1"] == "Spine" and auto.joint_map.joints["neck"] == "Neck1"
    assert _same_pose_cm(motion, auto.joint_map, shipped).mean() * 5.67 < 2.0  # ~5.67 cm per unit


@pytest.mark.skipif(not FIXTURES, reason="no rig fixtures in tests/data/rigs")
@pytest.mark.parametrize("rig", FIXTURES)
def test_each_naming_maps_like_its_hand_written_map(rig):
    motion = read_bvh(RIGS / f"{rig}.bvh")
    auto = auto_map_bvh(motion, name=rig)
    hand = load_map(RIGS / f"{rig}.map.json")
    ra, rh = retarget_bvh(motion, auto.joint_map), retarget_bvh(motion, hand)
    diff = np.linalg.norm(ra.clip.positions() - rh.clip.positions(), axis=-1).mean(axis=(0, 1))
    per_joint = _same_pose_cm(motion, auto.joint_map, hand)  # the fixtures are in cm
    worst = JOINT_NAMES[int(np.argmax(per_joint))]
    assert diff < 0.02, (f"{rig}: {diff * 100:.1f} cm from the hand-written map's motion; worst {worst} "
                         f"(auto {auto.joint_map.joints[worst]}, hand {hand.joints[worst]})")
    # the fixtures' proportions, not the map, decide how far SMPL's body is from them
    assert ra.error_mean <= rh.error_mean + 0.005


def _write(path: Path, hierarchy: str) -> Path:
    path.write_text("HIERARCHY\n" + hierarchy + "MOTION\nFrames: 1\nFrame Time: 0.05\n"
                    + " ".join(["0"] * (6 + 3 * (hierarchy.count("JOINT")))) + "\n")
    return path


def _joint(name: str, offset: tuple, inner: str = "", end: bool = False) -> str:
    body = inner or ("End Site\n{\nOFFSET 0 -5 5\n}\n" if end else "")
    return f"JOINT {name}\n{{\nOFFSET {offset[0]} {offset[1]} {offset[2]}\nCHANNELS 3 Zrotation Xrotation Yrotation\n{body}}}\n"


def _arm(side: str, sign: int, hands: tuple[str, ...] = ("Hand",)) -> str:
    inner = ""
    for k, h in enumerate(reversed(hands)):
        inner = _joint(f"{side}{h}", (sign * (25 if k == len(hands) - 1 else 5), 0, 0), inner, end=not inner)
    return _joint(f"{side}Arm", (sign * 15, 0, 0), _joint(f"{side}ForeArm", (sign * 28, 0, 0), inner))


def _body(arms: str, legs: bool = True) -> str:
    leg = "".join(_joint(f"{s}UpLeg", (g * 9, -5, 0), _joint(f"{s}Leg", (0, -42, 0), _joint(f"{s}Foot", (0, -42, 0),
                                                                                               _joint(f"{s}ToeBase", (0, -6, 12), end=True))))
                  for s, g in (("Left", 1), ("Right", -1))) if legs else ""
    spine = _joint("Spine", (0, 12, 0), _joint("Chest", (0, 25, 0), _joint("Neck", (0, 18, 0), _joint("Head", (0, 12, 0), end=True)) + arms))
    return f"ROOT Hips\n{{\nOFFSET 0 95 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n{leg}{spine}}}\n"


def test_a_skeleton_without_legs_names_what_is_missing(tmp_path):
    path = _write(tmp_path / "nolegs.bvh", _body(_arm("Left", 1) + _arm("Right", -1), legs=False))
    with pytest.raises(JointMapError) as exc:
        choose_map(read_bvh(path), str(path))
    msg = str(exc.value)
    assert "no left foot, right foot found" in msg and "--map" in msg and "\n" not in msg


def test_two_candidate_wrists_are_reported(tmp_path):
    path = _write(tmp_path / "twohands.bvh", _body(_arm("Left", 1, ("Hand", "Wrist")) + _arm("Right", -1)))
    auto = auto_map_bvh(read_bvh(path))
    assert auto.joint_map.joints["left_wrist"] in ("LeftHand", "LeftWrist")
    assert any("left_wrist" in w and "LeftHand" in w and "LeftWrist" in w for w in auto.warnings)
    assert any("left_wrist" in line and "--write-map" in line for line in auto.lines())  # the CLI's advice


def test_import_infers_the_map_and_writes_it_for_editing(tmp_path, capsys):
    from pgt2m_engine.cli import main

    path = _write(tmp_path / "rig.bvh", _body(_arm("Left", 1) + _arm("Right", -1)))
    out, saved = tmp_path / "c.npz", tmp_path / "map.json"
    assert main(["import", str(path), "--out", str(out), "--write-map", str(saved)]) == 0
    printed = capsys.readouterr().out
    assert "joint map inferred from the skeleton" in printed and "collar" in printed  # no collars: a guess
    edited = json.loads(saved.read_text())
    assert edited["joints"]["left_elbow"] == "LeftForeArm"
    again = import_motion(path, saved)  # the written map reads back and gives the same clip
    np.testing.assert_allclose(again.retarget.clip.positions(), import_motion(path).retarget.clip.positions(), atol=1e-9)
    assert main(["import", str(path), "--out", str(tmp_path / "d.npz"), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["map_inferred"] and record["map_confidence"] < 1.0 and record["map_guesses"]


def test_trailing_joints_a_rig_lacks_are_never_placed_twice(tmp_path):
    """An arm that ends at the forearm: the wrist is the forearm's End Site, and nothing is used
    twice (the map resolves)."""
    arm = lambda side, sign: _joint(f"{side}Arm", (sign * 15, 0, 0), _joint(f"{side}ForeArm", (sign * 28, 0, 0), end=True))
    path = _write(tmp_path / "short.bvh", _body(arm("Left", 1) + arm("Right", -1)))
    motion = read_bvh(path)
    auto = auto_map_bvh(motion)
    assert auto.joint_map.joints["left_wrist"] == {"end_site": "LeftForeArm"}
    auto.joint_map.resolve(motion)  # raises if two SMPL joints share a source joint


def test_a_rig_without_a_head_joint_in_centimetres(tmp_path):
    """No Head joint (the neck ends in an End Site): mapped in file units, whatever they are."""
    text = _body(_arm("Left", 1) + _arm("Right", -1)).replace(
        "JOINT Head\n{\nOFFSET 0 12 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 -5 5\n}\n}\n",
        "End Site\n{\nOFFSET 0 12 0\n}\n")
    assert "Head" not in text
    auto = auto_map_bvh(read_bvh(_write(tmp_path / "nohead.bvh", text)))
    assert auto.joint_map.joints["head"] == {"end_site": "Neck"}


def test_mirror_names_both_ways():
    from pgt2m_engine.rig.rig_names import mirror_name

    for a, b in (("thigh.L", "thigh.R"), ("upperarm_l", "upperarm_r"), ("Bip01 L Thigh", "Bip01 R Thigh"),
                 ("lShin", "rShin"), ("mixamorig:LeftArm", "mixamorig:RightArm"), ("J_Bip_L_Hand", "J_Bip_R_Hand")):
        assert mirror_name(a, {b}) == b and mirror_name(b, {a}) == a
    assert mirror_name("Spine", {"Spine1"}) is None
