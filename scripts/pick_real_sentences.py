"""Writes engine/pgt2m_engine/evaluation/real_sentences.json: human-written KIT-ML descriptions
(../shared/data/kitml-texts, MIT repackaging by TMR) of actions the corpus holds, each with the
check its words ask for. The pick is mechanical, never by looking at generations: every text
that names one action (no second verb from OTHER) with one side or a count, sorted, the first
PER_CHECK of each kind.

Usage: .venv/bin/python scripts/pick_real_sentences.py [DATA_DIR]"""
import json
import re
import sys
from pathlib import Path

data = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data") / "kitml-texts" / "annotations.json"
out = Path(__file__).resolve().parent.parent / "engine" / "pgt2m_engine" / "evaluation" / "real_sentences.json"
PER_CHECK = 5
OTHER = r"\b(walk|run|jog|turn|jump|step|punch|kick|wave|bow|sit|stand|squat|lift|throw|catch|box|danc|hit|dodg|fall|trip|stumbl|rais|lower|hold|push|pull|kneel|get|gets|and|then|after|while|before|again|twice|times|ball|box|wall|chair|stair)\w*"
KINDS = {  # check: (pattern the text must match, the value it asks for, the action's own word)
    "kick-side": [(rf"\bkick\w*\b.*\b{s} (leg|foot)|\b{s}\b (leg|foot)\b.*\bkick", s, "kick") for s in ("left", "right")],
    "punch-side": [(rf"\bpunch\w*\b.*\b{s}\b (hand|arm|fist)|\b{s}\b.*\bpunch", s, "punch") for s in ("left", "right")],
    "wave-side": [(rf"\bwav\w*\b.*\b{s}\b (hand|arm)", s, "wav") for s in ("left", "right")],
    "steps": [(rf"\b(walks?|takes?|does|makes?) {w} steps (forward|forwards|ahead)\b", str(n), "step") for n, w in ((2, "two"), (3, "three"), (4, "four"))],
    "jump": [(r"^(a|the) (person|human) jumps (forward|forwards|ahead|to the front)\.?$", "", "jump")],
}
texts = sorted({a["text"].strip() for v in json.loads(data.read_text()).values() for a in v["annotations"]})
picked = []
for check, kinds in KINDS.items():
    for pattern, value, own in kinds:
        found = []
        for t in texts:
            low = t.lower()
            if not re.search(pattern, low):
                continue
            rest = re.sub(rf"\b{own}\w*", "", re.sub(pattern, "", low))
            if check != "jump" and re.search(OTHER, rest):
                continue
            if check.endswith("side") and re.search(r"\b(left|right)\b", re.sub(rf"\b{value}\b", "", low)):
                continue  # both sides named
            if low not in {f["text"].lower() for f in found}:
                found.append({"text": t, "check": check, "value": value})
        picked += found[:PER_CHECK]
out.write_text(json.dumps({"_source": "KIT-ML texts (../shared/data/kitml-texts/annotations.json; MIT, repackaged by TMR), "
                           "picked by scripts/pick_real_sentences.py", "sentences": picked}, indent=1) + "\n", encoding="utf-8")
print(f"wrote {out}: {len(picked)} sentences")
for p in picked:
    print(f"  {p['check']:<11} {p['value']:<6} {p['text']}")
