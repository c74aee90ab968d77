"""How far turns turn at several classifier-free guidance scales (docs/model.md, "Turns"): the
heading change of three turn prompts over 6 s, seeds 0-2.

Usage: .venv/bin/python scripts/turn_vs_guidance.py [--turn-strength S] [GUIDANCE ...]   (default 1.0 1.5 2.5;
S default the engine's: 0 shows the model's own turns, without the action statistics' turns)"""
import argparse

from pgt2m_engine import defaults
from pgt2m_engine.evaluation.probes import heading_change
from pgt2m_engine.generate import Generator, Settings

parser = argparse.ArgumentParser()
parser.add_argument("--turn-strength", type=float, default=defaults.TURN_STRENGTH)
parser.add_argument("guidance", type=float, nargs="*")
args = parser.parse_args()
gen = Generator()
scales = args.guidance or [1.0, 1.5, 2.5]
print("| prompt | " + " | ".join(f"guidance {g:g}" for g in scales) + " |\n|---|" + "---|" * len(scales))
for prompt in ("a person walks and turns left", "a person walks and turns right", "a person turns around"):
    cells = []
    for g in scales:
        turns = [heading_change(gen.generate(prompt, Settings(seconds=6, seed=s, guidance=g, turn_strength=args.turn_strength)).clip.positions()) for s in range(3)]
        cells.append(", ".join(f"{v:.0f}" for v in turns))
    print(f"| {prompt} | " + " | ".join(cells) + " |", flush=True)
