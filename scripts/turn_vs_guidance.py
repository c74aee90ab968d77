"""How far turns turn at several classifier-free guidance scales (docs/model.md, "Turns"): the
heading change of three turn prompts over 6 s, seeds 0-2.

Usage: .venv/bin/python scripts/turn_vs_guidance.py [GUIDANCE ...]   (default 1.0 1.5 2.5)"""
import sys

from pgt2m_engine.evaluation.probes import heading_change
from pgt2m_engine.generate import Generator, Settings

gen = Generator()
scales = [float(a) for a in sys.argv[1:]] or [1.0, 1.5, 2.5]
print("| prompt | " + " | ".join(f"guidance {g:g}" for g in scales) + " |\n|---|" + "---|" * len(scales))
for prompt in ("a person walks and turns left", "a person walks and turns right", "a person turns around"):
    cells = []
    for g in scales:
        turns = [heading_change(gen.generate(prompt, Settings(seconds=6, seed=s, guidance=g)).clip.positions()) for s in range(3)]
        cells.append(", ".join(f"{v:.0f}" for v in turns))
    print(f"| {prompt} | " + " | ".join(cells) + " |", flush=True)
