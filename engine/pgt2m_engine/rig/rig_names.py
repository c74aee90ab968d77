"""What a rig's joint name says: its side and the body part it belongs to.

``parse_name("mixamorig:LeftForeArm")`` -> ``NameInfo(side="left", part="forearm", ...)``. Names are
reduced to lower-case tokens after dropping namespaces (``mixamorig:``, ``Armature|``) and the
prefixes of common rigs (``Bip01``, ``CC_Base_``, ``DEF-``, ``ORG-``, ``J_Bip_``, ``Character1_``),
and split at separators, camel case and digits. The side comes from any common form (``Left``,
``L``, ``_l``, ``.L``, Daz's ``lShin``); the part from synonym lists. Some words mean two parts
("Shoulder" is the collar on Mixamo and the upper arm on Biovision files): those get both, and
the mapper decides by position along the chain.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

# Body parts, in the order they are tested: the more specific first ("forearm" before "arm").
# Each entry: part, words that name it (exact compact token string or a contained word).
_PART_WORDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("finger", ("thumb", "index", "middle", "ring", "pinky", "pinkie", "little", "finger", "carpal", "digit", "palm",
                "bigtoe", "smalltoe", "midtoe", "indextoe", "ringtoe", "pinkytoe", "littletoe")),
    ("toe", ("toe", "toes", "ball")),
    ("foot", ("foot", "ankle", "metatarsal")),
    ("thigh", ("thigh", "upleg", "upperleg")),
    ("shin", ("knee", "shin", "calf", "lowerleg", "lowleg")),
    ("hand", ("hand", "wrist")),
    ("forearm", ("forearm", "lowerarm", "lowarm", "elbow")),
    ("upperarm", ("upperarm", "uparm", "shldr", "bicep", "humerus")),
    ("collar", ("collar", "clavicle", "clav")),
    ("neck", ("neck",)),
    ("head", ("head", "skull")),
    ("spine", ("spine", "chest", "abdomen", "torso", "waist", "back", "belly", "stomach", "thorax", "lumbar")),
    ("pelvis", ("pelvis", "hips")),
)
# whole-name words whose part depends on the rig (resolved by position along the chain)
_AMBIGUOUS = {"shoulder": ("collar", "upperarm"), "arm": ("upperarm",), "leg": ("shin",)}
# bones that ride along a segment or help a controller: usable, but the plain bone is preferred
_EXTRA_WORDS = ("twist", "roll", "share", "corrective", "helper", "ik", "fk", "pole", "metatarsals", "metatarsal", "target", "ctrl",
                "nub", "end", "top", "tip", "site", "adjust", "pivot", "mch", "tweak", "socket", "prop", "weapon")
_SIDE_WORDS = {"left": "left", "l": "left", "lft": "left", "right": "right", "r": "right", "rt": "right", "rgt": "right"}
_CENTRE_WORDS = {"c", "m", "center", "centre"}
_NOISE_WORDS = {"jnt", "joint", "bone", "bn"}  # say only that it is a joint (Maya's arm_jnt_l)
# rig prefixes, dropped (repeatedly) from the front of a name when a separator follows them
_PREFIX = re.compile(r"^(?:mixamorig\d*|bip0*\d+|cc_base|rl|def|org|j_bip|character\d*|armature|rig|skeleton|sk)(?:[_\s.\-]+|$)",
                     re.IGNORECASE)
_TOKENS = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")
# Rigify numbers its whole midline 'spine.NNN': .004/.005 are the neck, .006 the head
_RIGIFY_MIDLINE = {"004": "neck", "005": "neck", "006": "head"}


@dataclass(frozen=True)
class NameInfo:
    """What a name says. ``parts``: candidate body parts, best first (empty when the name says
    nothing); ``extra``: a twist, roll, IK or end bone; ``tokens``: its lower-case words."""

    side: str | None
    parts: tuple[str, ...]
    extra: bool
    tokens: tuple[str, ...]


def tokens_of(name: str) -> list[str]:
    """Lower-case tokens of a joint name, namespaces and rig prefixes removed."""
    name = re.split(r"[:|]", name)[-1]
    while True:
        stripped = _PREFIX.sub("", name, count=1)
        if stripped == name or not stripped:
            break
        name = stripped
    return [t.lower() for part in re.split(r"[_\s.\-]+", name) for t in _TOKENS.findall(part)]


def _glued_side(token: str) -> tuple[str | None, str]:
    """'lshin' -> ('left', 'shin'): a one-letter side glued to a body-part word (Daz, some mocap)."""
    if len(token) > 3 and token[0] in "lr" and _part_of(token[1:], (token[1:],)):
        return ("left" if token[0] == "l" else "right"), token[1:]
    return None, token


def _part_of(compact: str, words: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The parts a name's words say. Words of five letters or more may sit inside the joined
    name ("upperarm" in "DEF-upper_arm"); shorter ones must be whole words, so "Spring" is not a
    ring finger and "eyeball" not a toe ball."""
    if compact in _AMBIGUOUS:
        return _AMBIGUOUS[compact]
    for part, names in _PART_WORDS:
        if any(w in words or (len(w) >= 5 and w in compact) for w in names):
            return (part,)
    if compact.startswith("hip"):  # a sided "hip" is the thigh joint (Biovision); unsided, the pelvis
        return ("hip",)
    return ()


@lru_cache(maxsize=4096)
def parse_name(name: str) -> NameInfo:
    """What ``name`` says of its side and body part (see the module doc)."""
    tokens = tokens_of(name)
    side, words = None, []
    for i, tok in enumerate(tokens):
        if tok.isdigit():
            continue
        if tok in _SIDE_WORDS and side is None:
            side = _SIDE_WORDS[tok]
            continue
        if tok in _CENTRE_WORDS or tok in _NOISE_WORDS:
            continue
        if i == 0 and side is None:
            glued, tok = _glued_side(tok)
            side = glued
        words.append(tok)
    extra = any(w in _EXTRA_WORDS for w in words)
    core = [w for w in words if w not in _EXTRA_WORDS]
    compact = "".join(core)
    parts = _part_of(compact, tuple(core)) if compact else ()
    if parts == ("hip",):
        parts = ("thigh",) if side else ("pelvis",)
    if parts == ("spine",) and compact == "spine":
        digits = next((t for t in tokens if t.isdigit() and len(t) == 3), None)
        if digits in _RIGIFY_MIDLINE:
            parts = (_RIGIFY_MIDLINE[digits],)
    return NameInfo(side=side, parts=parts, extra=extra, tokens=tuple(tokens))


# a side marker's left and right spellings: (left pattern, right text, right pattern, left text)
_MIRRORS = tuple((left, right, left_r, right_r) for left, right, left_r, right_r in (
    (r"Left", "Right", r"Right", "Left"), (r"left", "right", r"right", "left"), (r"LEFT", "RIGHT", r"RIGHT", "LEFT"),
    (r"(?<=[._ ])L(?=$|[._ ])", "R", r"(?<=[._ ])R(?=$|[._ ])", "L"),
    (r"(?<=[._ ])l(?=$|[._ ])", "r", r"(?<=[._ ])r(?=$|[._ ])", "l"),
    (r"^L(?=[_ .])", "R", r"^R(?=[_ .])", "L"), (r"^l(?=[_ .A-Z])", "r", r"^r(?=[_ .A-Z])", "l"),
    (r"(?<=:)l(?=[A-Z])", "r", r"(?<=:)r(?=[A-Z])", "l"),
))


def mirror_name(name: str, names: set[str] | frozenset[str]) -> str | None:
    """The other side's bone of ``name`` among ``names`` (``thigh.L`` <-> ``thigh.R``,
    ``mixamorig:LeftArm`` <-> ``mixamorig:RightArm``, Daz's ``lShin`` <-> ``rShin``), or None."""
    for left, right, right_pattern, left_text in _MIRRORS:
        for pattern, text in ((left, right), (right_pattern, left_text)):
            other, n = re.subn(pattern, text, name, count=1)
            if n and other != name and other in names:
                return other
    return None
