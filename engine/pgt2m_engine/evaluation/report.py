"""docs/results.md, docs/results.json and bar charts from the rows of :func:`table.build_table`."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..atomic import write_text
from ..render.plot import bar_chart

NOTES = "results-notes.md"  # hand-written reading of the table, kept beside results.md
TRAINED_ROWS = ("baseline_no_pose", "ours_1000", "no_temporal_encoder")  # need scripts/train_ablations.sh


def cpu_name() -> str:
    """"2-core AMD EPYC without AMX": the machine the table was made on, as /proc/cpuinfo names
    it (AMX matters: the model's matrix products run several times faster with it)."""
    import os
    import platform

    name, amx = platform.processor() or "CPU", ""
    try:
        info = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        info = []
    for line in info:
        if line.startswith("model name"):
            name = line.split(":", 1)[1].strip()
        elif line.startswith("flags"):
            amx = " with AMX" if "amx_tile" in line.split() else " without AMX"
    return f"{os.cpu_count()}-core {name}{amx}"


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


def _count(value, half) -> str:
    """A count of clips, averaged over repeats."""
    if value is None:
        return "–"
    text = f"{value:.0f}" if float(value).is_integer() else f"{value:.1f}"
    return text if half is None or not math.isfinite(half) or half == 0 else f"{text} ± {half:.1f}"


def _pair(r: dict, key: str) -> list[str]:
    """Top-1 and top-3 cells of an R-precision list (``–`` when absent)."""
    vals, half = r.get(key), r["ci95"].get(key)
    return ["–", "–"] if vals is None else [_cell(vals[k], None if half is None else half[k]) for k in (0, 2)]


def match_table(rows: list[dict]) -> str:
    """R-precision against all test captions and all descriptions, and style accuracy."""
    lines = ["| row | all captions: top-1 ↑ | top-3 ↑ | all descriptions: top-1 ↑ | top-3 ↑ | style accuracy ↑ (motions) |",
             "|" + "---|" * 6]
    for r in rows:
        style = _cell(r.get("style_accuracy"), r["ci95"].get("style_accuracy"))
        if r.get("style_accuracy") is not None:
            style += f" ({r['style_samples']:.0f})"
        lines.append(f"| {r['label']} (`{r['name']}`) | {' | '.join(_pair(r, 'r_precision_all') + _pair(r, 'r_precision_described'))} | "
                     f"{style} |")
    return "\n".join(lines)


def physics_table(rows: list[dict]) -> str:
    """The four physical measures and the real sentences of each row."""
    lines = ["| row | foot skating ↓ | pops p99.9 (m/s) ↓ | largest pop (m/s) ↓ | frame-0 feet > 3 cm ↓ | floating > 0.6 s ↓ | "
             "real sentences ↑ |", "|" + "---|" * 7]
    for r in rows:
        ci, sentences = r["ci95"], r.get("real_sentences")
        said = "–" if not sentences else f"{r['real_sentences_passed']} of {len(sentences)}"
        lines.append(f"| {r['label']} (`{r['name']}`) | {_cell(r.get('skating'), ci.get('skating'))} | "
                     f"{_cell(r.get('pop_p999'), ci.get('pop_p999'))} | {_cell(r.get('pop_max'), ci.get('pop_max'))} | "
                     f"{_count(r.get('frame0_over_3cm'), ci.get('frame0_over_3cm'))} of {r['samples']} | "
                     f"{_count(r.get('floating_over_0_6s'), ci.get('floating_over_0_6s'))} of {r['samples']} | {said} |")
    return "\n".join(lines)


def sentence_table(rows: list[dict]) -> str:
    """The real sentences by kind (a side, a count, a jump), passing on 2 of 3 seeds, per row."""
    from .realism import sentence_passed

    rows = [r for r in rows if r.get("real_sentences")]
    kinds: dict[str, int] = {}
    for s in rows[0]["real_sentences"]:
        kinds[f"{s['check']} {s['value']}".strip()] = kinds.get(f"{s['check']} {s['value']}".strip(), 0) + 1
    lines = ["| kind | sentences | " + " | ".join(f"`{r['name']}`" for r in rows) + " |", "|" + "---|" * (2 + len(rows))]
    for kind, n in kinds.items():
        cells = [sum(sentence_passed(s) for s in r["real_sentences"] if f"{s['check']} {s['value']}".strip() == kind) for r in rows]
        lines.append(f"| {kind} | {n} | " + " | ".join(str(c) for c in cells) + " |")
    lines.append(f"| all | {sum(kinds.values())} | " + " | ".join(str(r["real_sentences_passed"]) for r in rows) + " |")
    return "\n".join(lines)


def write_report(rows: list[dict], out: Path, command: str, repeats: int, minutes: float, cpu: str | None = None) -> None:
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
        "Made by (this table, all rows; generated motions are cached under `~/.cache/pgt2m/eval`):",
        "",
        "```sh",
        *(["scripts/train_ablations.sh            # the three 1,000-step models (ours, no pose, no temporal encoder)"]
          if any(r["name"] in TRAINED_ROWS for r in main) else []),
        *([".venv/bin/pgt2m memory build --k 32 --out ~/.cache/pgt2m/eval/memory-k32.npz"]
          if any(r["name"] == "memory_k32" for r in main) else []),
        ".venv/bin/pgt2m eval train-evaluator --epochs 6 --threads 1  # or use the shipped assets/evaluator",
        ".venv/bin/pgt2m eval train-style --threads 1                # or use the shipped style head",
        f".venv/bin/{command}",
        "```",
        "",
        f"{repeats} repeats per row (95 % interval: ±1.96 σ/√{repeats}). Generating the rows took {generated:.0f} min of wall time",
        f"on a {cpu or cpu_name()} (column \"gen. s / run\"; cached since), assembling this table {minutes:.0f} min.",
        "Each repeat draws one caption per test sample (seeds 1000+r, the same draw for every row) and generates one",
        "motion of the sample's length per caption (seed 100000·r + i). R-precision ranks each text against its batch",
        "of 32; FID is against all the test motions; Diversity uses 300 pairs; MultiModality generates 10 motions for",
        "each of 32 test captions and averages 10 pairs. Distances are between the evaluator's unit-length embeddings,",
        "so MM-Dist and Diversity lie in [0, 2], not on the scale of Guo et al.'s numbers. A caption the splitter cuts",
        "into more sub-actions than the model's 6 guide slots is never drawn (`table.drawable_captions`).",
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
    if any(r.get("r_precision_all") is not None for r in main):
        text += [
            "## What a batch of 32 cannot see: all captions, style, physics, real sentences",
            "",
            "The same motions (repeats and intervals as above), measured more ways.",
            "",
            "- **R-precision against all captions**: the rank of each motion's own caption among every distinct test",
            "  caption string (ties count for it; chance is k / the number of strings). Another phrasing of the same",
            "  action (\"someone walks forward\" for \"a person walks forward\") is a competitor, though no motion can",
            "  show which phrasing it was made from.",
            "- **Against all descriptions**: the same ranking among descriptions instead of strings. A description is",
            "  every caption of the test samples whose sub-actions have the same verb phrases (the measured side and",
            "  count included) from clips of the same style (`table.descriptions`), ranked by its nearest caption: the",
            "  motion must show its action, side, count, order and style, not its phrasing.",
            "- **Style accuracy**: a style head on the evaluator's motion embedding (`evaluation/style.py`, shipped as",
            "  `assets/evaluator/style_head.npz`, `pgt2m eval train-style`) names one of the 15 Bandai-Namco styles; scored",
            "  on the single-action test samples of one Bandai clip whose drawn caption names the clip's style (how many",
            "  motions in brackets). The ground-truth row is the head's accuracy on those real test clips.",
            "",
            match_table(main),
            "",
            "- **Physical measures** (`evaluation/physics.py`, defined in `docs/realism.md`), pooled over the row's motions",
            "  at 20 fps: foot skating (share of toe-contact frames sliding faster than 0.25 m/s), the 99.9th percentile and",
            "  the largest joint velocity change, clips with the lower sole more than 3 cm up at frame 0, clips floating",
            "  (lowest point 0.3 m or more up) for more than 0.6 s. Real multi-action samples are chained clips, blends",
            "  included.",
            "- **Real sentences**: the 41 human-written KIT-ML sentences of `pgt2m eval realism`",
            "  (`evaluation/real_sentences.json`), generated 5 s long with seeds 0-2 and the row's model and settings,",
            "  checked by `realism.real_sentence_passes`; one passes on 2 of 3 seeds.",
            "",
            physics_table(main),
            "",
        ]
        if any(r.get("real_sentences") for r in main):
            text += ["### Real sentences (KIT-ML) by kind", "", sentence_table(main), ""]
    if split:
        text += ["## Single-action versus multi-action test samples (as the paper's Tables 6-9)", "",
                 markdown_table(split), ""]
        if any(r.get("r_precision_all") is not None for r in split):
            text += [match_table(split), "", physics_table(split), ""]
    if notes.is_file():
        text += [notes.read_text().strip(), ""]
    write_text(out / "results.md", "\n".join(text))
