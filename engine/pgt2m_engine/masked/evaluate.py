"""The masked model's rows of the evaluation table (Guo et al. metrics, ``docs/masked.md``):
``python -m pgt2m_engine.masked.evaluate --out FILE.json``.

Rows are paired with the table's (:mod:`..evaluation.table`): the same test split, caption draw
per repeat, motion lengths and seeds, the same evaluator and metrics; generation goes through
the same :class:`~..generate.Generator`, with the base model a row names, from the assets folder
it names (the no-pose twin lives in its own folder beside the shipped assets). MultiModality is
left out (the table's 32 x 10 extra generations per row); the diffusion row of the same run is
the comparison.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..settings import BASE_GUIDANCE, BASE_STEPS


@dataclass(frozen=True)
class MaskedRow:
    name: str
    label: str
    base: str = "masked"
    assets: str = ""  # an assets folder holding the row's model; "" = the shipped assets
    split_text: bool = True
    random_selection: bool = True


def rows(masked: str, twin: str, no_temporal: str = "") -> list[MaskedRow]:
    """The rows: the diffusion model, the masked model, its no-pose twin and (where
    ``no_temporal`` names its folder) its twin without the temporal encoder (``masked``, ``twin``,
    ``no_temporal``: the assets folders holding them; "" = the shipped assets), and the masked
    model's Table 10 ablations that need no training."""
    return [
        MaskedRow("diffusion", "Diffusion base (shipped)", base="diffusion"),
        MaskedRow("masked", "Masked base, with pose", assets=masked),
        MaskedRow("masked_no_pose", "Masked base, no pose (same budget)", assets=twin),
        *([MaskedRow("masked_no_temporal_encoder", "Masked base, w/o temporal encoder (same budget)", assets=no_temporal)]
          if no_temporal else []),
        MaskedRow("masked_no_random_selection", "Masked base, w/o random selection", assets=masked, random_selection=False),
        MaskedRow("masked_no_text_split", "Masked base, w/o text splitting", assets=masked, split_text=False),
    ]


def evaluate(chosen: list[MaskedRow], repeats: int, limit: int | None, threads: int = 1, guidance: float | None = None,
             pose_strength: float = 1.0, log=print) -> list[dict]:
    """The rows' summaries (:func:`..evaluation.table.summarise`); ``guidance`` overrides the masked rows'."""
    from .. import places
    from ..evaluation.evaluator import Evaluator
    from ..evaluation.table import _caption_draw, _seconds, load_test_set, score, summarise
    from ..generate import Generator, Settings
    from ..onnx_model import open_model

    evaluator = Evaluator(threads=threads)
    test = load_test_set(limit)
    real = evaluator.embed_features(test.features)
    caps = [_caption_draw(test, r) for r in range(repeats)]
    texts = [evaluator.embed_texts(test.caption_emb[c]) for c in caps]
    out = []
    for row in chosen:
        t0 = time.monotonic()
        with places.using("assets", Path(row.assets)) if row.assets else contextlib.nullcontext():
            gen = Generator(open_model(row.base, threads=threads))
            scale = guidance if guidance is not None and row.base == "masked" else BASE_GUIDANCE[row.base]
            runs = []
            for r in range(repeats):
                clips = [gen.generate(test.texts[caps[r][i]], Settings(
                    seconds=_seconds(test.features[i]), seed=100_000 * r + i, steps=BASE_STEPS[row.base],
                    guidance=scale, split_text=row.split_text, random_selection=row.random_selection,
                    pose_strength=pose_strength)).clip
                    for i in range(len(caps[r]))]
                runs.append(score(texts[r], evaluator.embed_clips(clips), real, None, r))
        seconds = (time.monotonic() - t0) / repeats
        out.append(summarise(row.name, row.label, runs, seconds, len(test.features)) | {"model": gen.model.id, "base": row.base,
                                                                                   "guidance": scale, "pose_strength": pose_strength})
        log(f"{row.name} ({gen.model.id}): R-precision {np.round(out[-1]['r_precision'], 3).tolist()}, FID {out[-1]['fid']:.3f}, "
            f"MM-Dist {out[-1]['mm_dist']:.3f}, diversity {out[-1]['diversity']:.3f} ({seconds:.0f} s a repeat)")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pgt2m_engine.masked.evaluate", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="results JSON to write")
    p.add_argument("--masked", default="", help="assets folder holding the pose-guided masked model (default the shipped one)")
    p.add_argument("--twin", required=True, help="assets folder holding the no-pose twin in masked/")
    p.add_argument("--no-temporal", default="", help="assets folder holding the twin trained without the temporal encoder")
    p.add_argument("--rows", help="comma-separated row names (default all)")
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--guidance", type=float, help="the masked rows' guidance (default settings.BASE_GUIDANCE)")
    p.add_argument("--pose-strength", type=float, default=1.0, help="every row's pose strength (default 1)")
    p.add_argument("--limit", type=int, help="test samples (default the whole split)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    chosen = rows(args.masked, args.twin, args.no_temporal)
    if args.rows:
        names = args.rows.split(",")
        chosen = [r for r in chosen if r.name in names]
    table = evaluate(chosen, args.repeats, args.limit, args.threads, args.guidance, args.pose_strength)
    write_text(args.out, json.dumps({"rows": table, "repeats": args.repeats, "limit": args.limit}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
