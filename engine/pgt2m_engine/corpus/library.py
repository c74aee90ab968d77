"""A studio's own mocap library as corpus sources: a BVH folder and a captions file.

``pgt2m data build --bvh DIR --captions FILE``. The captions file names each BVH file (relative
to DIR) with one or more captions and, optionally, the frame spans of its sub-actions:

- CSV with a header: ``file,caption`` and optionally ``start,end`` (seconds). Several rows for one
  file give several captions; rows with ``start``/``end`` are its sub-actions in order, each
  ``caption`` then describing that span, and the whole clip is captioned by joining them with
  "then".
- JSON: a list of ``{"file": "walk.bvh", "captions": ["a person walks"], "sub_actions":
  [{"text": "walks forward", "start": 0.0, "end": 2.5}, ...]}`` (``caption`` for a single one).

Files named but missing, and BVH files without captions, are reported and skipped; the rest is
built. Every skeleton goes through the joint mapper (a shipped map, else an inferred one).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from ..motion.clip import GENERATED_FPS
from ..errors import Pgt2mError
from ..limits import MAX_SECONDS, MAX_TEXT_BYTES, read_json, read_text, shown
from .source import Source


def _seconds(value: object) -> float | None:
    """A sub-action time: a real number of seconds within a take's limit, else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return None
    try:
        t = float(value)
    except ValueError:
        return None
    return t if math.isfinite(t) and 0 <= t <= MAX_SECONDS else None


def _rows_csv(path: Path) -> list[dict]:
    try:
        reader = csv.DictReader(io.StringIO(read_text(path, MAX_TEXT_BYTES, "captions file"), newline=""))
        if reader.fieldnames is None or not {"file", "caption"} <= {f.strip().lower() for f in reader.fieldnames}:
            raise Pgt2mError(f"{shown(path)}: a captions CSV needs a header with 'file' and 'caption' columns")
        rows = [{k.strip().lower(): (v or "").strip() for k, v in r.items() if k} for r in reader]
    except csv.Error as exc:
        raise Pgt2mError(f"{shown(path)}: not a readable CSV ({exc})") from None
    entries: dict[str, dict] = {}
    for n, r in enumerate(rows, start=2):
        if not r.get("file") or not r.get("caption"):
            raise Pgt2mError(f"{path}, line {n}: 'file' and 'caption' must not be empty")
        e = entries.setdefault(r["file"], {"file": r["file"], "captions": [], "sub_actions": []})
        if r.get("start") or r.get("end"):
            start, end = _seconds(r.get("start")), _seconds(r.get("end"))
            if start is None or end is None:
                raise Pgt2mError(f"{shown(path)}, line {n}: start and end must both be seconds, 0..{MAX_SECONDS:g} "
                                 f"(got {r.get('start')!r}, {r.get('end')!r})")
            e["sub_actions"].append({"text": r["caption"], "start": start, "end": end})
        else:
            e["captions"].append(r["caption"])
    return list(entries.values())


def _rows_json(path: Path) -> list[dict]:
    data = read_json(path, "captions file")
    if not isinstance(data, list):
        raise Pgt2mError(f"{path}: a captions JSON file is a list of {{'file', 'captions', 'sub_actions'}} objects")
    out = []
    for i, e in enumerate(data):
        if not isinstance(e, dict) or not isinstance(e.get("file"), str):
            raise Pgt2mError(f"{path}: entry {i} needs a 'file' string")
        caps = e.get("captions", [e["caption"]] if "caption" in e else [])
        subs = e.get("sub_actions", [])
        if not (isinstance(caps, list) and all(isinstance(c, str) for c in caps)):
            raise Pgt2mError(f"{path}: entry {i} ({e['file']}): 'captions' must be a list of strings")
        if not (isinstance(subs, list) and all(isinstance(s, dict) and isinstance(s.get("text"), str)
                                               and all(not isinstance(s.get(k), str) and _seconds(s.get(k)) is not None
                                                       for k in ("start", "end")) for s in subs)):
            raise Pgt2mError(f"{shown(path)}: entry {i} ({e['file']}): each sub-action needs 'text', 'start' and 'end' "
                             f"(seconds, 0..{MAX_SECONDS:g})")
        out.append({"file": e["file"], "captions": [c.strip() for c in caps if c.strip()], "sub_actions": subs})
    return out


def read_captions(path: Path) -> list[dict]:
    """Entries ``{"file", "captions", "sub_actions"}`` of a CSV or JSON captions file."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return _rows_csv(path)
    if path.suffix.lower() == ".json":
        return _rows_json(path)
    raise Pgt2mError(f"{path}: captions must be a .csv or .json file")


def list_library_sources(bvh_dir: Path, captions: Path) -> tuple[list[Source], list[list[str]]]:
    """The captioned BVH files of a library, and ``[file, reason]`` for each one skipped."""
    bvh_dir = Path(bvh_dir)
    if not bvh_dir.is_dir():
        raise Pgt2mError(f"{bvh_dir}: not a folder")
    entries = read_captions(captions)
    skipped: list[list[str]] = []
    sources: list[Source] = []
    named: set[Path] = set()
    for e in entries:
        path = bvh_dir / e["file"]
        if path.resolve() in named:
            skipped.append([e["file"], f"listed twice in {Path(captions).name} (give one entry several captions)"])
            continue
        named.add(path.resolve())
        if not path.is_file():
            skipped.append([e["file"], f"named in {Path(captions).name} but not found in {bvh_dir}"])
            continue
        subs = sorted(e["sub_actions"], key=lambda s: s["start"])
        bad = next((sa for sa in subs if not 0 <= sa["start"] < sa["end"]), None)
        if bad is not None:
            skipped.append([e["file"], f"sub-action {bad['text']!r} needs 0 <= start < end (got {bad['start']}, {bad['end']})"])
            continue
        for a, b in zip(subs, subs[1:]):
            if b["start"] < a["end"] - 1e-6:
                skipped.append([e["file"], f"sub-actions {a['text']!r} and {b['text']!r} overlap"])
                break
        else:
            caps = e["captions"] or ([" then ".join(s["text"] for s in subs)] if subs else [])
            if not caps:
                skipped.append([e["file"], "no caption"])
                continue
            spans = [{"texts": [s["text"]], "span": [round(s["start"] * GENERATED_FPS), round(s["end"] * GENERATED_FPS)]}
                     for s in subs]
            sources.append(Source(f"library/{Path(e['file']).with_suffix('').as_posix()}", str(path), "library",
                                  captions=caps, sub_actions=spans))
    for path in sorted(bvh_dir.rglob("*.bvh")):
        if path.resolve() not in named:
            skipped.append([path.relative_to(bvh_dir).as_posix(), f"no caption in {Path(captions).name}"])
    if not sources:
        raise Pgt2mError(f"{captions}: no captioned BVH file found in {bvh_dir}"
                         + (f" ({len(skipped)} skipped, e.g. {skipped[0][0]}: {skipped[0][1]})" if skipped else ""))
    return sources, skipped
