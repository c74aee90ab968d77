"""docs/results.md, docs/results.json and bar charts from the rows of :func:`table.build_table`."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..atomic import write_text
from ..render.plot import bar_chart

NOTES = "results-notes.md"  # hand-written reading of the table, kept beside results.md


def _cell(value, half) -> str:
    if value is None:
        return "–"
    return f"{value:.3f}" if half is None or not math.isfinite(half) else f"{value:.3f} ± {half:.3f}"


def markdown_table(rows: list[dict]) -> str:
    head = "| row | R-precision top-1 ↑ | top-2 ↑ | top-3 ↑ | FID ↓ | MM-Dist ↓ | Diversity → | MultiModality ↑ | gen. s / run |"
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        ci = r["ci95"]
        rp = [_cell(v, None if ci["r_precision"] is None else ci["r_precision"][k]) for k, v in enumerate(r["r_precision"])]
        secs = r.get("generation_seconds")
        lines.append(f"| {r['label']} (`{r['name']}`) | {' | '.join(rp)} | {_cell(r['fid'], ci['fid'])} | "
                     f"{_cell(r['mm_dist'], ci['mm_dist'])} | {_cell(r['diversity'], ci['diversity'])} | "
                     f"{_cell(r['multimodality'], ci['multimodality'])} | {'' if not secs else f'{secs:.0f}'} |")
    return "\n".join(lines)


def write_report(rows: list[dict], out: Path, command: str, repeats: int, minutes: float) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "results.json", json.dumps({"command": command, "repeats": repeats, "rows": rows}, indent=1) + "\n")
    main = [r for r in rows if not r["name"].endswith(("_single", "_multi"))]
    split = [r for r in rows if r["name"].endswith(("_single", "_multi"))]
    labels = [r["label"] for r in main]
    bar_chart(out / "results-r-precision.png", labels, [r["r_precision"][2] for r in main],
              [r["ci95"]["r_precision"][2] if r["ci95"]["r_precision"] else None for r in main], "R-precision top-3 (higher is better)")
    bar_chart(out / "results-fid.png", labels, [r["fid"] for r in main], [r["ci95"]["fid"] for r in main],
              "FID against the test motion (lower is better)")
    generated = sum(r.get("generation_seconds") or 0.0 for r in main) * repeats / 60
    notes = out / NOTES
    text = [
        "# Evaluation: the Guo et al. 2022 protocol on our corpus",
        "",
        "Made by (this table, all rows; generated embeddings are cached under `~/.cache/pgt2m/eval`):",
        "",
        "```sh",
        "scripts/train_ablations.sh            # the three 1,000-step models (ours, no pose, no temporal encoder)",
        *([".venv/bin/pgt2m memory build --k 32 --out ~/.cache/pgt2m/eval/memory-k32.npz"]
          if any(r["name"] == "memory_k32" for r in main) else []),
        ".venv/bin/pgt2m eval train-evaluator --epochs 6 --threads 1  # or use the shipped assets/evaluator",
        f".venv/bin/{command}",
        "```",
        "",
        f"{repeats} repeats per row (95 % interval: ±1.96 σ/√{repeats}). Generating the rows took {generated:.0f} min of wall time",
        f"on this 2-core CPU (column \"gen. s / run\"; cached since), assembling this table {minutes:.0f} min.",
        "Each repeat draws one caption per test sample (seeds 1000+r, the same draw for every row) and generates one",
        "motion of the sample's length per caption (seed 100000·r + i). R-precision ranks each text against its batch",
        "of 32; FID is against all the test motions; Diversity uses 300 pairs; MultiModality generates 10 motions for",
        "each of 32 test captions and averages 10 pairs. Distances are between the evaluator's unit-length embeddings,",
        "so MM-Dist and Diversity lie in [0, 2], not on the scale of Guo et al.'s numbers.",
        "",
        "## All rows",
        "",
        markdown_table(main),
        "",
        "![R-precision](results-r-precision.png)",
        "",
        "![FID](results-fid.png)",
        "",
    ]
    if split:
        text += ["## Single-action versus multi-action test samples (as the paper's Tables 6-9)", "",
                 markdown_table(split), ""]
    if notes.is_file():
        text += [notes.read_text().strip(), ""]
    write_text(out / "results.md", "\n".join(text))
