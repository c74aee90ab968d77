"""Probe results for several DDIM step counts at the default guidance (docs/model.md, "Sampler setting")."""
import time
from pgt2m_engine.generate import Generator
import pgt2m_engine.evaluation.probes as P
g = Generator()
for steps in (5, 10, 20, 50):
    t = time.time()
    res = P.run_probes(g, seeds=(0, 1, 2), steps=steps)
    gen_t = time.time() - t
    print(f"| {steps} | {sum(r.passed for r in res[:9])}/27 | {sum(r.ok for r in res)}/{len(res)} | {gen_t:.1f} |", flush=True)
