"""``pgt2m data build``: the real motion data turned into the training corpus.

Every Bandai-Namco and CMU iClone clip is retargeted onto the canonical skeleton at 20 fps and
captioned in several phrasings. Left/right mirrored copies and multi-action samples (2-3 real
clips chained with a blended transition, captioned with sequential connectives) are stored as
references to the imported clips and built on load (:func:`materialize`), which keeps the cache
small. Splits are by source clip and fixed by a hash of its id, so no clip is in two splits and
a rebuild gives the same split.

Layout of the corpus folder::

    motions.npz    rotations (N, 22, 4) f32, root (N, 3) f32, offsets (C + 1,) i64, ids (C,),
                   lifted (N,) f16 (m each frame was lowered onto the floor, support.py)
    motions.json   what motions.npz was made from, and per-clip retarget errors
    corpus.json    version and the blend length used to chain multi-action samples
    samples.jsonl  one JSON object per training sample (see :func:`build_corpus`)
    norm.npz       feature mean / std (140,) over the train split
    stats.json     counts, hours and per-split numbers
    build.json     the configuration and source signature the build was made from
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import json
import math
import os
import shutil
import signal
import tempfile
import time
from dataclasses import asdict, dataclass
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_text
from ..rig.bvh.reader import read_bvh
from ..motion.clip import GENERATED_FPS, MotionClip
from ..motion.clip_ops import chain, mirror
from ..errors import Pgt2mError
from ..motion.features import FEATURE_DIM, encode
from ..rig.humanml3d import import_new_joints, read_split
from ..rig.importers import choose_map
from tqdm import tqdm
from ..rig.to_smpl import retarget_bvh
from ..motion import frames, support
from ..motion.support import supported
from .observed import observed_phrases
from .captions import CMU_PHRASES, bandai_phrases, captions_for, chain_caption, mirror_text
from .library import list_library_sources
from .paths import cache_dir, require_shared_data, unpacked_raw
from .source import Source

# 2: every clip held by the floor (support.py); captions say what the motion shows (observed.py);
# 3: a chained sample longer than a training crop says no counts
CORPUS_VERSION = 3
SPLIT_FRACTIONS = (("train", 0.8), ("val", 0.1), ("test", 0.1))
WINDOW_EVERY = 40  # frames: a long clip gives one counted window per this many (2 s)
TRAIN_CROP_FRAMES = 160  # configs' [train] max_frames: a longer sample is seen in 8 s crops
MIN_RANGE_FRAMES = 40  # a HumanML3D sub-range caption's frames: shorter ones are dropped, as MDM's loader does
SHARED_DATA = {
    "licence": "CC BY-NC 4.0 (trained on the Bandai-Namco Research Motion dataset, CC BY-NC 4.0, Kobayashi et al. 2023, "
               "arXiv:2306.08861; and CMU Graphics Lab Motion Capture Database clips)",
    "attribution": "Bandai-Namco Research Motion dataset (Kobayashi et al. 2023, arXiv:2306.08861); "
                   "CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu)",
}
HUMANML3D_DATA = {
    "licence": "as HumanML3D's: annotations MIT; motions derived from AMASS, whose licence allows research use only",
    "attribution": "HumanML3D (Guo et al., CVPR 2022); AMASS (Mahmood et al., ICCV 2019) and its source datasets",
}


@dataclass(frozen=True)
class BuildConfig:
    seed: int = 0
    captions_per_clip: int = 4
    multi_per_split_clip: float = 1.5  # multi-action samples per source clip of the split
    segment_seconds: tuple[float, float] = (2.0, 4.0)  # window taken from each chained clip
    blend_frames: int = 8  # 0.4 s cross-fade at 20 fps
    workers: int = 2
    windows_per_counted_clip: int = 3  # extra samples cut from a clip whose action has a count (kicks, steps)
    window_seconds: tuple[float, float] = (1.5, 5.0)


def _digest(*paths: Path) -> str:
    h = hashlib.sha1()
    for path in paths:
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


def _listing_digest(root: Path, patterns: list[str]) -> str:
    """Changes when a file matching ``patterns`` under ``root`` is added, removed or rewritten
    (names, sizes and modification times: reading 45 k caption files would take longer)."""
    h = hashlib.sha1()
    for path in sorted(p for pattern in patterns for p in root.glob(pattern)):
        st = path.stat()
        h.update(f"{path.relative_to(root)} {st.st_size} {st.st_mtime_ns}\n".encode())
    return h.hexdigest()[:12]


def _support_digest() -> str:
    """The floor and seat pass applied at import (support.py and the frame runs it reads)."""
    return _digest(Path(support.__file__), Path(frames.__file__))


def _captions_digest() -> str:
    """Changes when the caption templates or what they measure change, so the corpus is rebuilt."""
    from . import captions, observed

    return _digest(Path(captions.__file__), Path(captions.__file__).parent / "cmu_captions.json", Path(observed.__file__))


def split_of(clip_id: str, seed: int) -> str:
    """Fixed split of a source clip from a hash of its id."""
    h = int(hashlib.sha1(f"{seed}:{clip_id}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
    acc = 0.0
    for name, frac in SPLIT_FRACTIONS:
        acc += frac
        if h <= acc:
            return name
    return SPLIT_FRACTIONS[-1][0]


def list_sources(raw: Path, data_dir: Path) -> list[Source]:
    """Every usable BVH in the unpacked archives with its caption parts."""
    out: list[Source] = []
    for ds in sorted((raw / "dataset").glob("Bandai-Namco-Research-Motiondataset-*")):
        cfg = ds / "cfg"
        contents = [l.strip().split("_", 1)[1] for l in (cfg / "content_label.txt").read_text().splitlines() if l.strip()]
        styles = [l.strip().split("_", 1)[1] for l in (cfg / "style_label.txt").read_text().splitlines() if l.strip()]
        for bvh in sorted((ds / "data").glob("*.bvh")):
            label = json.loads(bvh.with_suffix(".json").read_text())
            subjects, phrases, manners = bandai_phrases(contents[label["content"]], styles[label["style"]])
            out.append(Source(f"bandai/{bvh.stem}", str(bvh), "bandai-namco", subjects, phrases, manners))
    with open(data_dir / "cmu-trial-descriptions.csv", newline="", encoding="utf-8") as fh:
        desc = {(int(r["Subject"]), int(r["Trial #"])): r["Motion Description"] for r in csv.DictReader(fh)}
    for bvh in sorted((raw / "All_BVH" / "subjects").glob("*/*.bvh")):
        subject, trial = (int(x) for x in bvh.stem.split("_"))
        phrases = CMU_PHRASES.get(desc.get((subject, trial), ""))
        if phrases:
            out.append(Source(f"cmu/{bvh.stem}", str(bvh), "cmu-iclone", ["a person", "someone"], phrases))
    return out


def list_humanml3d_sources(root: Path) -> tuple[list[Source], list[list[str]]]:
    """The clips of a HumanML3D folder (``new_joints/``, ``texts/``, split files) that have
    captions, with the official train/val/test split, and ``[clip, reason]`` for each one left
    out. A caption of a sub-range (``caption#tokens#start#end``, seconds) describes only those
    frames: it becomes a sample of its own, as MDM and MoMask train on them."""
    root = Path(root)
    for need in ("new_joints", "texts"):
        if not (root / need).is_dir():
            raise Pgt2mError(f"{root}: not a HumanML3D folder (no {need}/)")
    split = {cid: name for name in ("train", "val", "test") for cid in read_split(root, name)}
    out, skipped = [], []
    for npy in sorted((root / "new_joints").glob("*.npy")):
        text = root / "texts" / f"{npy.stem}.txt"
        if npy.stem not in split:
            skipped.append([npy.stem, "in none of train.txt, val.txt, test.txt"])
            continue
        if not text.is_file():
            skipped.append([npy.stem, f"no texts/{text.name}"])
            continue
        whole, ranges = read_humanml3d_texts(text)
        if not whole and not ranges:
            skipped.append([npy.stem, f"no caption in texts/{text.name}"])
            continue
        out.append(Source(f"humanml3d/{npy.stem}", str(npy), "humanml3d", captions=whole, split=split[npy.stem], ranges=ranges))
    if not out:
        raise Pgt2mError(f"{root}: no HumanML3D clips with captions listed in train/val/test.txt"
                         + (f" ({len(skipped)} left out, e.g. {skipped[0][0]}: {skipped[0][1]})" if skipped else ""))
    return out, skipped


def read_humanml3d_texts(path: Path) -> tuple[list[str], list[dict]]:
    """A HumanML3D text file: the whole clip's captions, and ``[{"start", "stop", "captions"}]``
    (frames at 20 fps) for the captions of sub-ranges, those of one range together."""
    whole: list[str] = []
    ranges: dict[tuple[int, int], list[str]] = {}
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        parts = line.split("#")
        caption = parts[0].strip()
        if not caption:
            continue
        try:
            # MDM reads a missing or NaN bound as 0 (the clip's start / end)
            start, end = (0.0 if math.isnan(v) else v for v in (float(x or 0) for x in (parts[2:4] if len(parts) >= 4 else [0, 0])))
        except ValueError:
            raise Pgt2mError(f"{path}:{n}: start and end ({'#'.join(parts[2:4])}) must be seconds") from None
        if start == 0 and end == 0:
            whole.append(caption)
        else:
            ranges.setdefault((round(start * GENERATED_FPS), round(end * GENERATED_FPS)), []).append(caption)
    return whole, [{"start": a, "stop": b, "captions": caps} for (a, b), caps in ranges.items()]


def _import(src: Source) -> tuple[str, np.ndarray, np.ndarray, np.ndarray, float, float] | tuple[str, str]:
    try:
        if src.path.endswith(".npy"):
            result = import_new_joints(src.path)
        else:
            motion = read_bvh(src.path)
            result = retarget_bvh(motion, choose_map(motion, src.path)[0])
    except Pgt2mError as exc:
        return src.id, str(exc)
    except Exception as exc:  # one odd take must not stop a library's build: it is reported
        return src.id, f"cannot import ({exc.__class__.__name__}: {exc})"
    c = supported(result.clip, seat_height=None)  # no seat in the scene: a pose held up by a platform stands on the floor
    lifted = result.clip.root_translation[:, 2] - c.root_translation[:, 2]
    return src.id, c.rotations.astype(np.float32), c.root_translation.astype(np.float32), lifted.astype(np.float16), result.error_mean, result.error_max


def build_corpus(out: Path | None = None, data_dir: Path | None = None, config: BuildConfig = BuildConfig(),
                 force: bool = False, humanml3d: Path | None = None, library: tuple[Path, Path] | None = None) -> dict:
    """Build (or confirm up to date) the corpus and return its stats: from ../shared/data, from
    a HumanML3D folder (``humanml3d``) a user owns, or from a studio's ``library`` (BVH folder,
    captions file; :mod:`library`), the last two in their own cache folders.

    Each line of ``samples.jsonl``: ``{"id", "kind": "single"|"window"|"multi", "split", "mirror",
    "segments": [{"clip", "start", "stop"}], "captions": [...], "sub_actions": [{"texts": [...],
    "span": [start, stop]}], "frames"}``; a "window" is a piece of a training clip whose captions
    count what that piece shows (two kicks, three steps).
    """
    skipped: list[list[str]] = []
    if library is not None:
        lib_sources, skipped = list_library_sources(*library)
        where = str(Path(library[0]).resolve())
        # the motions depend on the files; the captions only on the samples (signature below)
        file_stats = {s.id: Path(s.path).stat() for s in lib_sources}
        inputs = {"library": where, "files": {cid: [st.st_size, st.st_mtime_ns] for cid, st in file_stats.items()}}
        default_name = f"corpus-library-{hashlib.sha1(where.encode()).hexdigest()[:8]}-v{CORPUS_VERSION}"
    elif humanml3d is None:
        data_dir = require_shared_data(data_dir)
        inputs = {p.name: p.stat().st_size for p in sorted(data_dir.glob("*.tar.xz"))}
        default_name = f"corpus-v{CORPUS_VERSION}"
    else:
        where = str(Path(humanml3d).resolve())
        inputs = {"humanml3d": where, "clips": len(list(Path(humanml3d).glob("new_joints/*.npy")))}
        # one cache per source folder: two HumanML3D copies (full, a subset) do not overwrite each other
        default_name = f"corpus-humanml3d-{hashlib.sha1(where.encode()).hexdigest()[:8]}-v{CORPUS_VERSION}"
    out = Path(out) if out else cache_dir() / default_name
    signature = json.loads(json.dumps({  # through JSON so tuples compare equal to the stored lists
        "version": CORPUS_VERSION,
        "config": asdict(config),
        "archives": inputs,
        "captions": _captions_digest(),
        "support": _support_digest(),
        "library_captions": hashlib.sha1(Path(library[1]).read_bytes()).hexdigest() if library is not None else None,
        # HumanML3D's captions and splits change the samples, not the imported motions
        "humanml3d_texts": _listing_digest(Path(humanml3d), ["texts/*.txt", "*.txt"]) if humanml3d is not None else None,
    }))
    stamp = out / "build.json"
    if not force and stamp.is_file() and json.loads(stamp.read_text()) == signature and (out / "stats.json").is_file():
        stats = json.loads((out / "stats.json").read_text())
        return {**stats, "up_to_date": True, "folder": str(out)}
    t0 = time.monotonic()
    if library is not None:
        sources = lib_sources
    elif humanml3d is None:
        sources = list_sources(unpacked_raw(data_dir), data_dir)
    else:
        sources, skipped = list_humanml3d_sources(humanml3d)
    with staged_folder(out) as work:
        stats = _build_into(work, sources, skipped, signature, config, t0)
    return {**stats, "up_to_date": False, "folder": str(out)}


@contextlib.contextmanager
def staged_folder(out: Path):
    """A fresh folder beside ``out`` holding links to ``out``'s files (its imported motions and
    training caches are reused; writes replace the links, never the files), renamed onto ``out``
    when the block succeeds and removed when it fails: a failed build leaves ``out`` as it was."""
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.building-", dir=out.parent))
    try:
        for f in (p for p in out.iterdir() if p.is_file()) if out.is_dir() else ():
            try:
                os.link(f, work / f.name)
            except OSError:  # a file system without hard links
                shutil.copy2(f, work / f.name)
        yield work
        old = out.with_name(f".{out.name}.old-{work.name.rsplit('-', 1)[-1]}")
        if out.exists():
            out.rename(old)
        work.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _build_into(out: Path, sources: list[Source], skipped: list[list[str]], signature: dict, config: BuildConfig,
                started: float) -> dict:
    """Import, caption, chain and split ``sources`` into the folder ``out``; returns the stats."""
    by_id = {s.id: s for s in sources}
    rng = np.random.default_rng(config.seed)
    ids, rots, roots, failed, errors = _imported_motions(out, sources, signature["archives"], config.workers)
    if not ids:
        raise Pgt2mError(f"no clip could be imported ({len(failed)} failed, e.g. {failed[0][0]}: {failed[0][1]})" if failed
                         else "no clip to import")
    failed = skipped + failed
    clip_frames = {cid: len(r) for cid, r in zip(ids, rots)}

    lookup = dict(zip(ids, zip(rots, roots)))

    def phrases_of(cid: str, start: int = 0, stop: int | None = None, counts: bool = True) -> list[str]:
        """The source's verb phrases, led by those that say what frames ``start:stop`` show."""
        src = by_id[cid]
        if not src.phrases:
            return []
        seen = observed_phrases(src.phrases[0], MotionClip(*(a[start:stop] for a in lookup[cid]), GENERATED_FPS).positions(), counts)
        return list(dict.fromkeys(seen + src.phrases))

    samples: list[dict] = []
    for cid in ids:
        src = by_id[cid]
        n = clip_frames[cid]
        # a count holds for the whole clip only where training sees it whole (crops are 8 s)
        phrases = phrases_of(cid, counts=n <= TRAIN_CROP_FRAMES)
        human = bool(src.captions or src.ranges)
        caps = src.captions if human else captions_for(src.subjects, phrases, src.manners, rng, config.captions_per_clip)
        parts = phrases or src.captions
        windows = [(0, n, caps, parts)] if caps else [None]  # None: a clip captioned only in pieces
        windows += [(r["start"], min(r["stop"], n), r["captions"], r["captions"]) for r in src.ranges
                    if min(r["stop"], n) - r["start"] >= MIN_RANGE_FRAMES]
        split = src.split or split_of(cid, config.seed)
        # in the train split, pieces of a counted action (kicks, steps), each captioned with its own count
        for _ in range(max(config.windows_per_counted_clip, n // WINDOW_EVERY) if split == "train" and phrases else 0):
            want = int(rng.uniform(*config.window_seconds) * GENERATED_FPS)
            if want >= n:
                continue
            a = int(rng.integers(0, n - want + 1))
            seen = phrases_of(cid, a, a + want)
            if seen != phrases_of(cid, a, a + want, counts=False):
                windows.append((a, a + want, captions_for(src.subjects, seen, src.manners, rng, config.captions_per_clip), seen))
        for w, (a, b, caps, parts) in ((w, x) for w, x in enumerate(windows) if x is not None):
            for mirrored in (False, True) if not human else (False,):
                samples.append({
                    "id": f"{cid}{f'@{a}/{w}' if w else ''}{'#m' if mirrored else ''}", "kind": "window" if w else "single",
                    "split": split,
                    "mirror": mirrored, "segments": [{"clip": cid, "start": a, "stop": b}],
                    "captions": [mirror_text(c) for c in caps] if mirrored else caps,
                    "sub_actions": (_recorded_spans(src, n) if not w else []) or [
                        {"texts": [mirror_text(p) for p in parts] if mirrored else parts, "span": [0, b - a]}],
                    "frames": b - a,
                })

    per_split: dict[str, list[str]] = {}
    for cid in ids:
        if by_id[cid].phrases:  # human captions (HumanML3D) are not chained: they have no verb phrases
            per_split.setdefault(split_of(cid, config.seed), []).append(cid)
    for split, members in sorted(per_split.items()):
        for k in range(int(len(members) * config.multi_per_split_clip) if len(members) >= 3 else 0):
            parts = list(rng.choice(members, size=int(rng.integers(2, 4)), replace=False))
            segs = []
            for cid in parts:
                n = clip_frames[cid]
                want = int(rng.uniform(*config.segment_seconds) * GENERATED_FPS)
                start = int(rng.integers(0, max(n - want, 0) + 1))
                segs.append({"clip": cid, "start": start, "stop": min(n, start + want)})
            spans = _chain_spans(segs, lookup, config.blend_frames)
            subject = "a person"
            # counts hold only where training sees the whole chain (a crop could cut a kick off)
            seg_phrases = [phrases_of(s["clip"], s["start"], s["stop"], counts=spans[-1][1] <= TRAIN_CROP_FRAMES) for s in segs]
            phrase_choice = [str(rng.choice(p)) for p in seg_phrases]
            caps = list(dict.fromkeys(chain_caption(subject, phrase_choice, rng) for _ in range(config.captions_per_clip)))
            mirrored = bool(rng.integers(2))
            samples.append({
                "id": f"multi/{split}/{k:05d}", "kind": "multi", "split": split, "mirror": mirrored, "segments": segs,
                "captions": [mirror_text(c) for c in caps] if mirrored else caps,
                "sub_actions": [
                    {"texts": [mirror_text(p) if mirrored else p for p in phrases], "span": list(sp)}
                    for phrases, sp in zip(seg_phrases, spans)
                ],
                "frames": spans[-1][1],
            })

    train = [s for s in samples if s["split"] == "train"]
    if not train:
        counts = {name: len({seg["clip"] for s in samples if s["split"] == name for seg in s["segments"]}) for name in ("val", "test")}
        raise Pgt2mError(f"no clip landed in the train split ({len(ids)} clips: val {counts['val']}, test {counts['test']}); "
                         "splits are 80/10/10 by a hash of each clip's id, so a library needs about ten clips or more")
    write_text(out / "corpus.json", json.dumps({"version": CORPUS_VERSION, "blend_frames": config.blend_frames}) + "\n")
    write_text(out / "samples.jsonl", "".join(json.dumps(s) + "\n" for s in samples))
    corpus = Corpus(out)
    mean, std = normalisation(corpus, train)
    with atomic_path(out / "norm.npz", suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, mean=mean, std=std)
    stats = _stats(samples, clip_frames, errors, failed, len(sources), time.monotonic() - started, config.seed)
    write_text(out / "stats.json", json.dumps(stats, indent=2) + "\n")
    write_text(out / "build.json", json.dumps(signature, indent=2) + "\n")
    return stats


def _plain_worker() -> None:
    """Pool workers die quietly when the pool ends them (SIGTERM), without the CLI's handler,
    which would print a traceback from each."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _imported_motions(out: Path, sources: list[Source], archives: dict, workers: int) -> tuple[list, list, list, list, list]:
    """Retarget every source clip, or reuse ``motions.npz`` if it was made from the same
    archives by the same corpus version (the slow step: minutes)."""
    meta_path = out / "motions.json"
    # the import lowers held-up frames onto the floor: a change there is a new import
    key = {"version": CORPUS_VERSION, "archives": archives, "support": _support_digest()}
    if meta_path.is_file() and (out / "motions.npz").is_file():
        meta = json.loads(meta_path.read_text())
        if meta["key"] == key:
            with np.load(out / "motions.npz", allow_pickle=False) as npz:
                # each npz[key] access decompresses the whole array again: read each once
                off, rot_all, root_all, ids = npz["offsets"], npz["rotations"], npz["root"], [str(i) for i in npz["ids"]]
            rots = [rot_all[off[i] : off[i + 1]] for i in range(len(ids))]
            roots = [root_all[off[i] : off[i + 1]] for i in range(len(ids))]
            return ids, rots, roots, meta["failed"], [tuple(e) for e in meta["errors"]]
    by_id = {s.id: s for s in sources}
    ids, rots, roots, lifted, failed, errors = [], [], [], [], [], []
    with Pool(workers, initializer=_plain_worker) as pool:
        for res in tqdm(pool.imap(_import, sources, chunksize=8), total=len(sources), desc="importing clips", disable=None):
            if len(res) == 2:
                failed.append(list(res))
                continue
            cid, rot, root, lift, emean, emax = res
            ids.append(cid)
            rots.append(rot)
            roots.append(root)
            lifted.append(lift)
            errors.append((by_id[cid].dataset, emean, emax))
    offsets = np.concatenate([[0], np.cumsum([len(r) for r in rots])]).astype(np.int64)
    with atomic_path(out / "motions.npz", suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, rotations=np.concatenate(rots), root=np.concatenate(roots), offsets=offsets, ids=np.array(ids),
                     lifted=np.concatenate(lifted))
    write_text(meta_path, json.dumps({"key": key, "failed": failed, "errors": errors}) + "\n")
    return ids, rots, roots, failed, errors


def _recorded_spans(src: Source, frames: int) -> list[dict]:
    """A library clip's own sub-action spans, clipped to its imported length (empty: none recorded)."""
    out = []
    for sa in src.sub_actions:
        a, b = min(sa["span"][0], frames), min(sa["span"][1], frames)
        if b > a:
            out.append({"texts": sa["texts"], "span": [a, b]})
    return out


def _chain_spans(segs: list[dict], lookup: dict, blend: int) -> list[tuple[int, int]]:
    clips = [MotionClip(lookup[s["clip"]][0][s["start"] : s["stop"]], lookup[s["clip"]][1][s["start"] : s["stop"]], GENERATED_FPS) for s in segs]
    return chain(clips, blend)[1]


def normalisation(corpus: "Corpus", samples: list[dict], max_samples: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Feature mean and std ``(140,)`` over (up to ``max_samples`` of) the given samples.

    Contact flags keep mean 0 / std 1 (they are already 0/1 targets); tiny stds are floored so
    near-constant features do not blow up.
    """
    feats = np.concatenate([encode(corpus.materialize(s)) for s in samples[:max_samples]])
    mean, std = feats.mean(axis=0), feats.std(axis=0)
    mean[FEATURE_DIM - 4 :], std[FEATURE_DIM - 4 :] = 0.0, 1.0
    return mean.astype(np.float32), np.maximum(std, 1e-3).astype(np.float32)


def _stats(samples: list[dict], clip_frames: dict, errors: list, failed: list, n_sources: int, seconds: float, seed: int) -> dict:
    splits: dict[str, dict] = {}
    for s in samples:
        d = splits.setdefault(s["split"], {"source_clips": 0, "samples": 0, "multi_action": 0, "hours": 0.0})
        d["samples"] += 1
        d["multi_action"] += s["kind"] == "multi"
        if s["kind"] == "single" and not s["mirror"]:
            d["source_clips"] += 1
            d["hours"] += s["frames"] / GENERATED_FPS / 3600
    per_dataset: dict[str, dict] = {}
    for ds, emean, emax in errors:
        d = per_dataset.setdefault(ds, {"clips": 0, "error_mean_cm": 0.0, "error_max_cm": 0.0})
        d["clips"] += 1
        d["error_mean_cm"] += emean * 100
        d["error_max_cm"] = max(d["error_max_cm"], emax * 100)
    for d in per_dataset.values():
        d["error_mean_cm"] = round(d["error_mean_cm"] / d["clips"], 2)
        d["error_max_cm"] = round(d["error_max_cm"], 2)
    for d in splits.values():
        d["hours"] = round(d["hours"], 3)
    return {
        "source_files": n_sources,
        "clips": len(clip_frames),
        "failed": [f"{cid}: {msg}" for cid, msg in failed],
        "hours": round(sum(clip_frames.values()) / GENERATED_FPS / 3600, 3),
        "samples": len(samples),
        "captions": sum(len(s["captions"]) for s in samples),
        "multi_action_samples": sum(s["kind"] == "multi" for s in samples),
        "mirrored_samples": sum(s["mirror"] for s in samples),
        "splits": splits,
        "retarget": per_dataset,
        "seed": seed,
        "build_seconds": round(seconds, 1),
    }


def corpus_licence(folder: Path) -> dict:
    """``{"licence", "attribution", "corpus"}`` of the data a corpus folder was built from (what a
    model trained on it inherits), read from its ``build.json``."""
    folder = Path(folder)
    try:
        sources = json.loads((folder / "build.json").read_text())["archives"]
    except (OSError, ValueError, KeyError):
        return {"licence": "unknown: as the data it was trained on", "attribution": "unknown", "corpus": folder.name}
    if "library" in sources:
        data = {"licence": f"as the motion library it was trained on ({sources['library']}): its owner's terms",
                "attribution": f"motion library {sources['library']}"}
    elif "humanml3d" in sources:
        data = dict(HUMANML3D_DATA)
    else:
        data = dict(SHARED_DATA)
    return {**data, "corpus": folder.name}


class Corpus:
    """A built corpus folder: its samples and their motions. The motions (the bulk: about 1.5 GB
    at HumanML3D size) are read on the first clip asked for, so a training rank that only reads
    the feature cache never holds them."""

    def __init__(self, folder: str | os.PathLike | None = None):
        self.folder = Path(folder) if folder else cache_dir() / f"corpus-v{CORPUS_VERSION}"
        if not (self.folder / "motions.npz").is_file():
            raise Pgt2mError(f"{self.folder}: no corpus here; run 'pgt2m data build' first")
        with np.load(self.folder / "motions.npz", allow_pickle=False) as npz:
            off = npz["offsets"]
            self._index = {str(cid): (int(off[i]), int(off[i + 1])) for i, cid in enumerate(npz["ids"])}
        self.samples = [json.loads(l) for l in (self.folder / "samples.jsonl").read_text().splitlines() if l]
        self.blend_frames = int(json.loads((self.folder / "corpus.json").read_text())["blend_frames"])

    @functools.cached_property
    def _motions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotations ``(N, 22, 4)``, root ``(N, 3)`` and lift ``(N,)`` of every frame."""
        with np.load(self.folder / "motions.npz", allow_pickle=False) as npz:
            root = npz["root"]
            # how far each frame was lowered onto the floor from where it was captured (support.py)
            lifted = npz["lifted"].astype(np.float32) if "lifted" in npz.files else np.zeros(len(root), np.float32)
            return npz["rotations"], root, lifted

    def release_motions(self) -> None:
        """Drop the motions read so far (they are read again if a clip is asked for)."""
        self.__dict__.pop("_motions", None)

    def clip_ids(self) -> list[str]:
        """Every source clip's id, in the order stored."""
        return list(self._index)

    def clip(self, clip_id: str, start: int = 0, stop: int | None = None) -> MotionClip:
        a, b = self._index[clip_id]
        stop = b - a if stop is None else stop
        rot, root, _ = self._motions
        return MotionClip(rot[a + start : a + stop], root[a + start : a + stop], GENERATED_FPS)

    def lifted(self, clip_id: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """``(F,)`` metres each frame of a source clip was lowered to stand on the floor (0 where
        the capture stood on it; a platform, a bar or a climb otherwise)."""
        a, b = self._index[clip_id]
        stop = b - a if stop is None else stop
        return self._motions[2][a + start : a + stop]

    def materialize(self, sample: dict) -> MotionClip:
        """The motion of a sample: its segments chained (multi-action) and mirrored as recorded."""
        parts = [self.clip(s["clip"], s["start"], s["stop"]) for s in sample["segments"]]
        clip = parts[0] if len(parts) == 1 else chain(parts, self.blend_frames)[0]
        clip = mirror(clip) if sample["mirror"] else clip
        clip.text = sample["captions"][0]
        clip.sub_actions = [sa["texts"][0] for sa in sample["sub_actions"]]
        return clip
