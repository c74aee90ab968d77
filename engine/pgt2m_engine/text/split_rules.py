"""Word lists, lemma guessing and the rule-based fallback splitter.

The word lists describe how people write motion captions ("a person walks forward, then waves");
the spaCy splitter in :mod:`.split` uses them to repair the small model's tagging slips (it often
tags "walks" or "stumbles" as a plural noun), and the fallback uses them on their own.

Fallback (used only when spaCy or its model cannot be imported, or when forced): sentences end at
". ! ? ;"; a word is a verb when :func:`verb_form` knows it (no typo guessing: without a
dictionary "short" would pass for "shoot") and its neighbours allow it: not after a determiner,
number, preposition or adjective ("two steps", "a right turn"), nor right after another verb
("performs gestures"); a participle only after "is"/"gets"/a connective ("is pushed", not "arms
extended"), a base form only where a clause can open ("and turn", not "low sit"). A verb after
"to" or after an aspect verb ("starts walking", "keeps on walking") stays with it. A clause starts
at the last run of connectives before its verb (",", "and", "then", "after that", "while",
"before", ...), which is dropped from its text; "while" marks it simultaneous, "before"/"after"
order it in time. Words before the first verb are the actor.
"""

from __future__ import annotations

import re
from collections.abc import Container
from dataclasses import dataclass, field

# Base forms of verbs that describe bodily motion or actions in motion captions (KIT-ML,
# HumanML3D, Bandai-Namco and CMU vocabularies, written from general knowledge).
MOTION_VERBS = frozenset("""
act adjust advance answer approach arch ascend attack attempt back balance bang bat beckon begin
bend bite block bounce bow box brace brush bump call carry cartwheel catch chase check cheer chew
chop circle clap clean climb close comb come compensate conduct continue counterbalance crawl
creep cross crouch cry cut dance dangle dash defend descend dig direct do dodge drag draw dribble
drink drive drop drum dry duck dust eat embrace enter evade examine exercise exit explore extend
fall fight finish flap flex flip float fold follow gallop gesture get give glance go grab grasp
greet grip guard guide halt hammer hang have hide hit hobble hold hop hug hurry imitate inspect
jab jerk jog juggle jump kick kneel knock land laugh lay lead lean leap lie lift limp listen look
lose lower lunge maintain make march mimic mop move nod open paddle paint pass pause peek perform
pick pivot place plant play point poke pose pour practice pray prepare press proceed pull punch
push put raise reach receive recover relax remove repeat respond rest resume retreat return rise
rock roll rotate row rub run salute saw say scoop scratch screw scrub search set shake shiver shoot
shout shove show shrug shuffle sidestep sip sit skate skip slap slash slide slip slow smash sneak
sniff somersault spar speak spin spread sprint squat stagger stamp stand stare start stay step
stir stomp stoop stop straighten stretch stride strike stroke stroll strum stumble swat sway sweep swim
swing swivel take talk tap tense throw tilt tiptoe toss touch trip try tumble turn twirl twist
type unscrew use vacuum vault wait walk wander warm wash watch wave wear wiggle wipe wobble write
yawn yell
""".split())

# Verbs that, bare before "and", share the object of the next verb ("raises and lowers his leg");
# others are intransitive there ("walks and waves his hand" does not walk the hand).
SHARES_OBJECT = frozenset("""
raise lift lower move throw catch open close hold grab grasp swing shake stretch extend rotate twist
push pull drop put place carry touch rub wipe clap flex fold release take toss
""".split())

# Irregular past forms; regular inflections are undone by rule in _base_candidates.
IRREGULAR_FORMS = {
    "ran": "run", "sat": "sit", "stood": "stand", "fell": "fall", "threw": "throw", "thrown": "throw",
    "caught": "catch", "took": "take", "taken": "take", "went": "go", "gone": "go", "got": "get",
    "made": "make", "rose": "rise", "risen": "rise", "knelt": "kneel", "held": "hold", "lay": "lie",
    "lain": "lie", "laid": "lay", "swam": "swim", "swung": "swing", "spun": "spin", "struck": "strike",
    "bent": "bend", "lost": "lose", "kept": "keep", "led": "lead", "leapt": "leap", "sprang": "spring",
    "shook": "shake", "shaken": "shake", "came": "come", "began": "begin", "begun": "begin",
    "fought": "fight", "dug": "dig", "drew": "draw", "drawn": "draw", "ate": "eat", "eaten": "eat",
    "drank": "drink", "did": "do", "done": "do", "gave": "give", "given": "give", "slid": "slide",
    "strode": "stride", "wore": "wear", "worn": "wear", "hung": "hang", "spoke": "speak",
}

# Aspect, trying and seeming verbs: "starts walking", "tries to evade", "seems to throw" are one
# sub-action named after the complement ("walk", "evade", "throw"), which carries the content.
ASPECT_VERBS = frozenset("start begin continue keep resume proceed restart try attempt seem appear".split())

# Words that name the actor of a caption; the small model sometimes tags "human" as an adjective.
ACTOR_WORDS = frozenset("""
person human man woman boy girl child kid someone somebody subject he she they character figure
people dancer player actor individual guy lady adult athlete one persons humans men women children
""".split())

# Words never taken as verbs even when tagged so ("turns left", "elbows bent", "hands are down").
DIRECTIONS = frozenset("""
left right forward forwards backward backwards back up down around round sideways aside straight
ahead behind over away upward upwards downward downwards clockwise counterclockwise anticlockwise
""".split())
BODY_PARTS = frozenset("""
hand hands arm arms leg legs foot feet knee knees elbow elbows head shoulder shoulders hip hips
chest body torso finger fingers toe toes side
""".split())
NEVER_VERBS = DIRECTIONS | BODY_PARTS

BE_FORMS = frozenset("be is are was were am been being beeing ist 's 're".split())
# Auxiliaries; those that can also be the main verb ("does two squats", "gets a push") are LIGHT_VERBS.
LIGHT_VERBS = frozenset("get gets got getting has have had does do did".split())
AUX_WORDS = BE_FORMS | LIGHT_VERBS | frozenset("will would can could".split())

# Subordinators and the temporal relation of their clause to the clause they attach to.
MARKERS = {
    "while": "while", "whilst": "while", "as": "while",
    "before": "before", "until": "before", "till": "before",
    "after": "after", "once": "after", "when": "after", "whenever": "after", "upon": "after",
}
# Words that only link or sequence sub-actions; dropped from sub-action texts.
SEQUENCE_WORDS = frozenset("""
and but or then afterwards afterward finally first firstly next later subsequently thereafter
eventually therefore
""".split())
CONNECTIVES = SEQUENCE_WORDS | frozenset(MARKERS)
# "after that", "after this": plain sequencing, not a temporal clause.
ANAPHORS = frozenset({"that", "this"})

# Left neighbours that make a following verb-looking word a noun ("two steps", "a right turn").
NOUN_MARKERS = frozenset("""
a an the his her their its my your our this these those another some every each any no
one two three four five six seven eight nine ten few several many more
of with to on in at by from for into onto like without
right left side quick slow fast single small big large short long little full sharp half quarter
tight gentle light heavy
""".split())

_WORD_RE = re.compile(r"[\w']+(?:-[\w']+)*|[^\w\s]")
_SENTENCE_END_RE = re.compile(r"(?<!\d)[.!?;]+(?!\d)")
_DOUBLED_CONSONANTS = re.compile(r"([bdgklmnprtz])\1$")


@dataclass
class Clause:
    """One sub-action before ordering: char ranges into the cleaned text, and how it relates."""

    pieces: list[tuple[int, int]]  # its own text, in order
    lemma: str
    subject: list[tuple[int, int]] | None = None  # its own actor, when it names one
    relation: str = ""  # "", "while", "before" or "after" (from MARKERS)
    governor: int | None = None  # clause (index in the sentence) a marked clause attaches to
    shared: list[tuple[int, int]] = field(default_factory=list)  # an object shared with the next verb


def _base_candidates(word: str) -> list[str]:
    """Possible base forms of an inflected English verb form, most likely first."""
    out = [word]
    if word.endswith("ies"):
        out.append(word[:-3] + "y")
    if word.endswith("es"):
        out.append(word[:-2])
    if word.endswith("s"):
        out.append(word[:-1])
    for suffix in ("ing", "ed"):
        if word.endswith(suffix) and len(word) > len(suffix) + 1:
            stem = word[: -len(suffix)]
            out += [stem, stem + "e"]
            if _DOUBLED_CONSONANTS.search(stem):
                out.append(stem[:-1])  # running -> run, stepped -> step
    return out


def _inflections(lemma: str) -> list[str]:
    """Regular forms of a base verb, generous rather than exact (extra forms do no harm)."""
    stem = lemma[:-1] if lemma.endswith("e") and not lemma.endswith("ee") else lemma
    third = lemma + "es" if re.search(r"(s|sh|ch|x|z|o)$", lemma) else lemma + "s"
    if re.search(r"[^aeiou]y$", lemma):
        third = lemma[:-1] + "ies"
    forms = [lemma, third, stem + "ing", stem + "ed", lemma + "d"]
    if re.search(r"[^aeiou][aeiou][bdgklmnprt]$", lemma):
        forms += [lemma + lemma[-1] + "ing", lemma + lemma[-1] + "ed"]
    return forms


_FORMS = {form: lemma for lemma in MOTION_VERBS for form in _inflections(lemma)}
_FORMS.update(IRREGULAR_FORMS)


def _within_one_edit(a: str, b: str) -> bool:
    """True when a and b differ by one insertion, deletion, substitution or adjacent swap."""
    if abs(len(a) - len(b)) > 1 or a == b:
        return a == b
    if len(a) == len(b):
        diff = [i for i in range(len(a)) if a[i] != b[i]]
        if len(diff) == 1:
            return True
        return len(diff) == 2 and diff[1] == diff[0] + 1 and a[diff[0]] == b[diff[1]] and a[diff[1]] == b[diff[0]]
    short, long_ = (a, b) if len(a) < len(b) else (b, a)
    i = 0
    while i < len(short) and short[i] == long_[i]:
        i += 1
    return short[i:] == long_[i + 1 :]


def _typo_form(word: str) -> str | None:
    """The motion-verb form a misspelt word most likely meant ("perfoms", "wlaks", "wavse")."""
    # Short words are too often other real words ("lick" is one edit from "kick").
    if len(word) < 5:
        return None
    return next((form for form in _FORMS if len(form) >= 4 and _within_one_edit(word, form)), None)


def verb_form(word: str, typos: bool = True) -> tuple[str, str] | None:
    """(lemma, form) when ``word`` is a form of a known motion verb, else None.

    ``form`` is the word spelt right. With ``typos``, a word one edit away from such a form counts
    too ("wlaks" -> ("walk", "walks")); pass False for words known to be spelt right ("short").
    """
    word = word.lower()
    if word in NEVER_VERBS or word in BE_FORMS:
        return None
    if word in IRREGULAR_FORMS:
        return IRREGULAR_FORMS[word], word
    for candidate in _base_candidates(word):
        if candidate in MOTION_VERBS:
            return candidate, word
    form = _typo_form(word) if typos else None
    return (_FORMS[form], form) if form else None


def verb_lemma(word: str, typos: bool = True) -> str | None:
    """The base form of ``word`` when it is a form of a known motion verb (see verb_form), else None."""
    found = verb_form(word, typos)
    return found[0] if found else None


def correct_lemma(lemma: str, word: str, known_verbs: Container[str] = ()) -> str:
    """A parser's lemma, or the motion verb a misspelt ``word`` meant when the lemma is no known
    verb ("perfoms" -> "perform"; but "letting" stays "let", which ``known_verbs`` lists)."""
    if lemma in MOTION_VERBS or lemma in known_verbs:
        return lemma
    return verb_lemma(word) or lemma


def is_participle(word: str) -> bool:
    """True for a past participle form ("pushed", "bent"), a verb only after "is"/"gets"/"being"."""
    word = word.lower()
    return word in IRREGULAR_FORMS or word.endswith("ed")


def is_inflected(word: str) -> bool:
    """True for an -s or -ing form, which a noun-tagged motion verb is when it is a verb."""
    return word.lower().endswith(("s", "ing"))


def sentence_ranges(text: str) -> list[tuple[int, int]]:
    """Char ranges of the sentences of ``text`` (ends at . ! ? ; not inside a number like 1.5)."""
    ranges, start = [], 0
    for match in _SENTENCE_END_RE.finditer(text):
        ranges.append((start, match.end()))
        start = match.end()
    ranges.append((start, len(text)))
    return [(a, b) for a, b in ranges if text[a:b].strip()]


def _subject_words(words: list[tuple[int, int, str]]) -> list[tuple[int, int]] | None:
    """The actor among the words before a verb: what is left after auxiliaries and adverbs."""
    kept = list(words)
    while kept and (kept[-1][2].lower() in AUX_WORDS or kept[-1][2].lower().endswith("ly")
                    or kept[-1][2].lower() in SEQUENCE_WORDS or kept[-1][2].lower() in ("not", "to")):
        kept.pop()
    kept = [w for w in kept if w[2].lower() not in ("who", "which", "that")]
    if not kept or not any(w[2][0].isalnum() for w in kept):
        return None
    return [(kept[0][0], kept[-1][1])]


def _strip_edges(words: list[tuple[int, int, str]]) -> tuple[list[tuple[int, int, str]], str]:
    """Drop leading connectives (noting a temporal marker) and trailing punctuation/connectives."""
    relation = ""
    i = 0
    while i < len(words):
        low = words[i][2].lower()
        if low in MARKERS and i + 1 < len(words) and words[i + 1][2].lower() in ANAPHORS:
            i += 2  # "after that": sequencing only
            continue
        if low in MARKERS:
            relation = MARKERS[low]
        elif low not in SEQUENCE_WORDS and low[0].isalnum():
            break
        i += 1
    words = words[i:]
    while words and (not words[-1][2][0].isalnum() or words[-1][2].lower() in SEQUENCE_WORDS):
        words.pop()
    return words, relation


def _completes_aspect(words: list[tuple[int, int, str]], head: int, i: int) -> bool:
    """True when words[i] is the complement of an aspect verb at ``head`` ("starts walking")."""
    if verb_lemma(words[head][2], typos=False) not in ASPECT_VERBS:
        return False
    return i == head + 1 or (i == head + 2 and words[head + 1][2].lower() in ("on", "to"))


def _verb_here(words: list[tuple[int, int, str]], i: int) -> str | None:
    """The lemma of words[i] when it is used as a verb where it stands, else None.

    No typo guessing here: without a dictionary "short" would pass for "shoot".
    """
    found = verb_form(words[i][2], typos=False)
    if found is None:
        return None
    lemma, form = found
    prev = words[i - 1][2].lower() if i else ""
    following = words[i + 1][2] if i + 1 < len(words) else ""
    if form in AUX_WORDS and following and verb_form(following, typos=False):
        return None  # "gets pushed", "has walked"
    if prev in NOUN_MARKERS or prev.isdigit():
        return None  # "two steps", "a right turn"
    opener = not prev or prev in CONNECTIVES or prev in (",", ";") or prev in ACTOR_WORDS or prev.endswith("ly")
    if is_participle(form):
        return lemma if opener or prev in AUX_WORDS else None  # "is pushed", not "arms extended"
    if is_inflected(form):
        return lemma
    return lemma if opener else None  # a base form opens a clause ("and turn"), else a noun ("low sit")


def _clause_start(words: list[tuple[int, int, str]], prev_verb: int, verb: int) -> int:
    """Index where the clause of ``verb`` begins: its actor and auxiliaries, then connectives."""
    j = verb
    while j - 1 > prev_verb and _is_actor_or_aux(words[j - 1][2]):
        j -= 1
    k = j
    while k - 1 > prev_verb and _is_connective(words, k - 1):
        k -= 1
    return k


def _is_actor_or_aux(word: str) -> bool:
    low = word.lower()
    return low in ACTOR_WORDS or low in AUX_WORDS or low in ("a", "an", "the") or low.endswith("ly")


def _is_connective(words: list[tuple[int, int, str]], i: int) -> bool:
    """True for punctuation or a linking word, but not a noun such as "a short while"."""
    low = words[i][2].lower()
    if low == "while" and i > 0 and words[i - 1][2].lower() in ("a", "the", "short", "little", "long", "whole"):
        return False
    return low in CONNECTIVES or not low[0].isalnum()


def split_rules(text: str, start: int, end: int) -> list[Clause]:
    """Clauses of the sentence ``text[start:end]`` by the connective rules in the module docstring."""
    words = [(start + m.start(), start + m.end(), m.group()) for m in _WORD_RE.finditer(text[start:end])]
    verbs: list[int] = []
    complement: dict[int, str] = {}  # verb index -> lemma of the verb completing it
    for i, (_, _, word) in enumerate(words):
        prev = words[i - 1][2].lower() if i else ""
        if verbs and (prev == "to" or _completes_aspect(words, verbs[-1], i)):
            lemma = verb_lemma(word, typos=False)
            if lemma:
                complement.setdefault(verbs[-1], lemma)  # "to run", "starts walking" stay with their verb
        elif _verb_here(words, i) and not (verbs and verbs[-1] == i - 1):
            verbs.append(i)  # (a verb right after a verb is its object: "performs gestures")
    starts = [0] + [_clause_start(words, a, b) for a, b in zip(verbs, verbs[1:])]
    ends = starts[1:] + [len(words)]
    clauses = []
    for verb, a, b in zip(verbs, starts, ends):
        chunk, relation = _strip_edges(words[a:b])
        lemma = verb_lemma(words[verb][2], typos=False) or ""
        if lemma in ASPECT_VERBS and verb in complement:
            lemma = complement[verb]
        before_verb = [w for w in chunk if w[0] < words[verb][0]]
        clauses.append(Clause(pieces=[(chunk[0][0], chunk[-1][1])], lemma=lemma,
                              subject=_subject_words(before_verb), relation=relation))
    return clauses
