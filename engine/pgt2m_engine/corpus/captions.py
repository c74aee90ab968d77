"""Captions for the training corpus, written from dataset labels and CMU descriptions.

A caption is a subject plus a verb phrase plus (for styled clips) a style phrase, in several
phrasings, so that the model sees the natural variety users type. Verb phrases are kept
separate so multi-action samples can chain them with connectives.
"""

from __future__ import annotations

import json
import re
from importlib import resources

import numpy as np

# Bandai-Namco content label -> verb phrases (third person, no subject)
BANDAI_CONTENT: dict[str, list[str]] = {
    "walk": ["walks forward", "walks straight ahead", "takes a walk forward"],
    "run": ["runs forward", "jogs forward", "runs straight ahead"],
    "dash": ["sprints forward", "dashes forward", "runs forward very fast"],
    "walk-back": ["walks backwards", "steps backwards", "walks back"],
    "walk-left": ["walks to the left", "moves to the left", "walks sideways to the left"],
    "walk-right": ["walks to the right", "moves to the right", "walks sideways to the right"],
    "walk-turn-left": ["walks and turns left", "walks forward, turning to the left", "turns left while walking"],
    "walk-turn-right": ["walks and turns right", "walks forward, turning to the right", "turns right while walking"],
    "bow": ["bows", "bows politely", "bends forward in a bow"],
    "bye": ["waves goodbye", "waves a hand to say goodbye", "says goodbye with a wave"],
    "byebye": ["waves bye-bye", "waves a hand back and forth to say bye", "says bye-bye with a big wave"],
    "guide": ["gestures to show the way", "points the way with a hand", "guides someone with an arm gesture"],
    "respond": ["responds with a gesture", "answers someone with a nod and a gesture", "reacts to someone"],
    "call": ["calls someone over", "beckons someone with a hand", "waves someone over"],
    "punch": ["punches", "throws a punch", "punches forward"],
    "kick": ["kicks", "kicks forward with one leg", "does a kick"],
    "slash": ["slashes with a sword", "swings an imaginary sword", "slashes the air"],
    "dance-long": ["dances", "dances to music", "performs a dance"],
    "dance-short": ["dances", "does a short dance", "dances for a moment"],
    "wave-both-hands": ["waves both hands", "waves with both hands", "waves both arms"],
    "wave-left-hand": ["waves the left hand", "waves with the left hand", "waves with the left arm"],
    "wave-right-hand": ["waves the right hand", "waves with the right hand", "waves with the right arm"],
    "raise-up-both-hands": ["raises both hands", "lifts both arms up", "raises both arms above the head"],
    "raise-up-left-hand": ["raises the left hand", "lifts the left arm up", "raises the left arm"],
    "raise-up-right-hand": ["raises the right hand", "lifts the right arm up", "raises the right arm"],
}

# style label -> (subjects, manner phrases appended after the verb phrase)
BANDAI_STYLE: dict[str, tuple[list[str], list[str]]] = {
    "normal": (["a person", "someone", "a man"], [""]),
    "happy": (["a happy person", "a cheerful person"], ["happily", "cheerfully"]),
    "sad": (["a sad person", "an unhappy person"], ["sadly", "gloomily"]),
    "angry": (["an angry person", "an annoyed person"], ["angrily", "furiously"]),
    "proud": (["a proud person", "a confident person"], ["proudly", "with pride"]),
    "not-confident": (["a shy person", "an insecure person"], ["hesitantly", "timidly"]),
    "masculinity": (["a person", "a man"], ["in a masculine way", "in a manly manner"]),
    "masculine": (["a person", "a man"], ["in a masculine way", "in a manly manner"]),
    "feminine": (["a person", "a woman"], ["in a feminine way", "gracefully"]),
    "childish": (["a child", "a childish person"], ["like a child", "playfully"]),
    "youthful": (["a young person", "a youthful person"], ["energetically", "in a youthful way"]),
    "old": (["an elderly person", "an old man"], ["slowly", "like an old person"]),
    "elderly": (["an elderly person", "an old man"], ["slowly", "like an old person"]),
    "tired": (["a tired person", "an exhausted person"], ["wearily", "tiredly"]),
    "exhausted": (["an exhausted person", "a tired person"], ["wearily", "with exhaustion"]),
    "active": (["an energetic person", "a lively person"], ["energetically", "actively"]),
    "musical": (["a person", "a performer"], ["rhythmically", "in a theatrical way"]),
    "giant": (["a giant", "a huge person"], ["heavily", "like a giant"]),
    "chimpira": (["a thug", "a tough guy"], ["with a swagger", "like a thug"]),
}

CHAIN_TEMPLATES = (
    "{s} {a}, then {b}",
    "{s} {a} and then {b}",
    "first {s} {a}, after that {p} {b}",
    "{s} {a}. then {p} {b}",
)

_SWAP = {"left": "right", "right": "left", "Left": "Right", "Right": "Left"}


def _load_cmu() -> dict[str, list[str]]:
    text = (resources.files("pgt2m_engine") / "corpus" / "cmu_captions.json").read_text(encoding="utf-8")
    return {k: v for k, v in json.loads(text).items() if not k.startswith("_")}


CMU_PHRASES = _load_cmu()


def compose(subject: str, phrase: str, manner: str = "") -> str:
    """One sentence: subject + verb phrase (+ manner)."""
    return " ".join(w for w in (subject, phrase, manner) if w)


def bandai_phrases(content: str, style: str) -> tuple[list[str], list[str], list[str]]:
    """(subjects, verb phrases, manners) for a Bandai-Namco label pair."""
    subjects, manners = BANDAI_STYLE.get(style, (["a person"], [""]))
    return subjects, BANDAI_CONTENT[content], manners


def captions_for(subjects: list[str], phrases: list[str], manners: list[str], rng: np.random.Generator, n: int = 4) -> list[str]:
    """``n`` distinct phrasings (fewer if there are not that many), always including a plain
    'a person ...' one so the unstyled wording is covered."""
    combos = [(s, p, m) for s in subjects for p in phrases for m in manners]
    order = rng.permutation(len(combos))
    out = [compose(*combos[i]) for i in order[:n]]
    plain = compose("a person", phrases[0], manners[0])
    if plain not in out:
        out[-1:] = [plain]
    return out


def chain_caption(subject: str, phrases: list[str], rng: np.random.Generator) -> str:
    """A sequential caption for 2-3 verb phrases, e.g. 'a person walks forward, then waves'."""
    # second mention: "a tired person" -> "the tired person" (a pronoun would need "they walk")
    again = "the " + subject.split(" ", 1)[1] if subject.startswith(("a ", "an ")) else subject
    template = CHAIN_TEMPLATES[int(rng.integers(len(CHAIN_TEMPLATES)))]
    text = template.format(s=subject, a=phrases[0], b=phrases[1], p=again)
    for extra in phrases[2:]:
        text += f", and then {extra}"
    return text


def mirror_text(text: str) -> str:
    """Swap 'left' and 'right' (the caption of a left/right mirrored motion)."""
    return re.sub(r"\b(left|right|Left|Right)\b", lambda m: _SWAP[m.group(1)], text)
