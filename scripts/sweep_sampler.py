"""Probe results for sampler settings at the default guidance (docs/model.md, "Sampler setting").

Usage: .venv/bin/python scripts/sweep_sampler.py ddim:20 ddim:10 dpm++2m:10 ...
Prints a Markdown row per setting: seed-checks passed, probes passing, generation seconds."""
import sys
import time

import pgt2m_engine.evaluation.probes as P
from pgt2m_engine.generate import Generator, Settings

g = Generator()
print("| sampler | steps | seed-checks passed | probes pass | seconds |\n|---|---|---|---|---|")
for arg in sys.argv[1:] or ["ddim:5", "ddim:10", "ddim:20", "ddim:50"]:
    sampler, steps = arg.split(":")
    t = time.time()
    res = P.run_probes(g, seeds=(0, 1, 2), base=Settings(sampler=sampler, steps=int(steps)))
    probes = [r for r in res if r.label not in ("physics", "determinism")]
    print(f"| {sampler} | {steps} | {sum(r.passed for r in probes)}/{sum(r.total for r in probes)} | "
          f"{sum(r.ok for r in res)}/{len(res)} | {time.time() - t:.0f} |", flush=True)
    print("  failing:", ", ".join(r.name for r in res if not r.ok), flush=True)
