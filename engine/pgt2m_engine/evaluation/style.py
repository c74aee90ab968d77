"""Style accuracy: does a motion show the Bandai-Namco style its caption names? (docs/results.md)

A style head on the evaluator's motion embedding: multinomial logistic regression over the 15
styles of Bandai-Namco dataset 1, fitted on the corpus's train split of real Bandai clips, its
L2 strength chosen on val, its accuracy measured on test. Dataset 2's styles join the dataset-1
style their captions share the words of (``masculine`` -> ``masculinity``, ``elderly`` -> ``old``,
``exhausted`` -> ``tired``); its ``youthful`` clips are left out (no dataset-1 style). The fit is
plain full-batch gradient descent in float64 from zeros, so the same embeddings give the same
head. Shipped as ``assets/evaluator/style_head.npz`` (``pgt2m eval train-style``).

A generated motion is scored when it comes from a single-action test sample of one Bandai clip
whose caption names that clip's style (:func:`caption_names_style`); "normal" captions name none.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..corpus.captions import BANDAI_STYLE

# dataset 1's style labels (cfg/style_label.txt order)
STYLES = ("normal", "happy", "sad", "angry", "proud", "not-confident", "masculinity", "feminine", "childish", "old",
          "tired", "active", "musical", "giant", "chimpira")
ALIASES = {"masculine": "masculinity", "elderly": "old", "exhausted": "tired"}  # dataset 2 -> dataset 1
HEAD_FILES = ("style_head.npz", "style_head.json")  # under assets/evaluator/
L2_CHOICES = (1e-4, 1e-3, 1e-2, 1e-1)
STEPS, LR = 3000, 0.5


def bandai_style(clip_id: str) -> str:
    """The style label in a Bandai clip id (``bandai/dataset-1_walk_happy_001`` -> ``happy``); ""
    for other clips."""
    m = re.fullmatch(r"bandai/dataset-\d_[^_]+_([^_]+)_\d+", clip_id)
    return m.group(1) if m else ""


def clip_style(clip_id: str) -> str | None:
    """The style class of a Bandai clip id, None for other clips and for styles outside the 15."""
    style = ALIASES.get(bandai_style(clip_id), bandai_style(clip_id))
    return style if style in STYLES else None


def sample_style(sample: dict) -> str | None:
    """The style of a corpus sample made of one Bandai clip (single-action); None otherwise."""
    clips = {seg["clip"] for seg in sample["segments"]}
    return clip_style(clips.pop()) if sample["kind"] == "single" and len(clips) == 1 else None


def _style_words(style: str) -> list[str]:
    """The subject and manner phrases of ``style``'s captions (its aliases' too) that a plain
    caption does not use."""
    generic = set(BANDAI_STYLE["normal"][0]) | {"", "a person"}
    names = [style] + [k for k, v in ALIASES.items() if v == style]
    return sorted({w for n in names for part in BANDAI_STYLE.get(n, ([], [])) for w in part} - generic)


def caption_names_style(caption: str, style: str) -> bool:
    """Does ``caption`` say ``style`` in its captions' words ("a tired person", "happily")?"""
    return any(re.search(rf"\b{re.escape(w)}\b", caption) for w in _style_words(style))


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def fit_head(x: np.ndarray, y: np.ndarray, l2: float, classes: int = len(STYLES)) -> tuple[np.ndarray, np.ndarray]:
    """Class-balanced multinomial logistic regression ``x (N, E)`` -> ``y (N,)``: weights ``(E, C)``
    and bias ``(C,)``, by full-batch gradient descent from zeros (deterministic)."""
    x = x.astype(np.float64)
    onehot = np.eye(classes)[y]
    counts = np.maximum(onehot.sum(0), 1)
    weight = (len(y) / (classes * counts))[y][:, None]  # each class weighs the same in the loss
    w, b = np.zeros((x.shape[1], classes)), np.zeros(classes)
    for _ in range(STEPS):
        g = (_softmax(x @ w + b) - onehot) * weight / len(y)
        w -= LR * (x.T @ g + l2 * w)
        b -= LR * g.sum(0)
    return w, b


class StyleHead:
    """The fitted head: standardise the embedding, then a linear layer over :data:`STYLES`."""

    def __init__(self, w: np.ndarray, b: np.ndarray, mean: np.ndarray, std: np.ndarray, meta: dict | None = None):
        self.w, self.b, self.mean, self.std, self.meta = w, b, mean, std, meta or {}

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, l2: float, meta: dict | None = None) -> "StyleHead":
        mean, std = x.mean(0), x.std(0) + 1e-6
        w, b = fit_head((x - mean) / std, y, l2)
        return cls(w, b, mean, std, meta)

    def predict(self, embeddings: np.ndarray) -> np.ndarray:
        """``(N, E)`` evaluator motion embeddings -> ``(N,)`` indices into :data:`STYLES`."""
        return np.argmax(((embeddings - self.mean) / self.std) @ self.w + self.b, axis=1)

    def save(self, folder: Path) -> None:
        from ..atomic import atomic_path, write_text

        folder.mkdir(parents=True, exist_ok=True)
        with atomic_path(folder / HEAD_FILES[0], suffix=".npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, w=self.w.astype(np.float32), b=self.b.astype(np.float32), mean=self.mean.astype(np.float32),
                     std=self.std.astype(np.float32), styles=np.array(STYLES))
        write_text(folder / HEAD_FILES[1], json.dumps(self.meta, indent=1) + "\n")

    @classmethod
    def load(cls, folder: Path | None = None, evaluator_sha: str | None = None) -> "StyleHead":
        """The head in ``folder`` (default: the shipped one, checked against the manifest); raises
        when it was fitted on another evaluator's embeddings than ``evaluator_sha``."""
        from ..assets import assets_dir, verify_file
        from ..errors import Pgt2mError
        from .evaluator import EVALUATOR_DIR

        if folder is None:
            paths = [verify_file(f"{EVALUATOR_DIR}/{n}") for n in HEAD_FILES]
        else:
            paths = [folder / n for n in HEAD_FILES]
            if not all(p.is_file() for p in paths):
                raise Pgt2mError(f"no style head in {folder}; run 'pgt2m eval train-style'")
        meta = json.loads(paths[1].read_text())
        if evaluator_sha and meta.get("evaluator_sha256") != evaluator_sha:
            raise Pgt2mError(f"the style head in {paths[0].parent} was fitted on another evaluator's embeddings; "
                             "run 'pgt2m eval train-style'")
        with np.load(paths[0]) as z:
            if tuple(z["styles"].tolist()) != STYLES:
                raise Pgt2mError(f"{paths[0]}: its styles are not this engine's")
            return cls(z["w"], z["b"], z["mean"], z["std"], meta)


def labelled_embeddings(corpus, evaluator, split: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Evaluator embeddings ``(N, E)``, style indices ``(N,)`` and sample ids of the real
    single-action Bandai samples of ``split`` (mirrored copies included) that have a style class."""
    from ..motion.features import encode

    samples = [s for s in corpus.samples if s["split"] == split and sample_style(s)]
    x = evaluator.embed_features([encode(corpus.materialize(s)) for s in samples])
    return x, np.array([STYLES.index(sample_style(s)) for s in samples]), [s["id"] for s in samples]


def accuracy(head: StyleHead, x: np.ndarray, y: np.ndarray) -> dict:
    """Accuracy and balanced accuracy (mean per-style recall over the styles present)."""
    pred = head.predict(x)
    recall = [float((pred[y == c] == c).mean()) for c in np.unique(y)]
    return {"accuracy": float((pred == y).mean()), "balanced_accuracy": float(np.mean(recall)), "samples": int(len(y))}


def train_style_head(evaluator, corpus=None, log=print) -> StyleHead:
    """Fit on train, choose the L2 strength on val, measure on test (the record goes in the
    head's json). Test clips are seen only for the reported accuracy."""
    from ..corpus.build import Corpus

    corpus = corpus or Corpus()
    data = {split: labelled_embeddings(corpus, evaluator, split) for split in ("train", "val", "test")}
    (xt, yt, ids), (xv, yv, _), (xs, ys, test_ids) = data["train"], data["val"], data["test"]
    tried = []
    for l2 in L2_CHOICES:
        acc = accuracy(StyleHead.fit(xt, yt, l2), xv, yv)
        tried.append({"l2": l2, "val": acc})
        log(f"style head l2={l2:g}: val accuracy {acc['accuracy']:.3f}, balanced {acc['balanced_accuracy']:.3f}")
    best = max(tried, key=lambda t: t["val"]["balanced_accuracy"])
    head = StyleHead.fit(xt, yt, best["l2"])
    # a content-only guess (each action's most common training style) shows how much of the
    # accuracy the action alone gives away, since dataset 2 has only some styles of some actions
    content = {split: [re.sub(r"_[^_]+_\d+$", "", next(iter({g["clip"] for g in s["segments"]})))
                       for s in corpus.samples if s["split"] == split and sample_style(s)] for split in ("train", "test")}
    prior: dict[str, np.ndarray] = {}
    for c, y in zip(content["train"], yt):
        prior.setdefault(c, np.zeros(len(STYLES)))[y] += 1
    guess = np.array([int(np.argmax(prior[c])) if c in prior else 0 for c in content["test"]])
    head.meta = {"evaluator_sha256": evaluator.sha, "styles": list(STYLES), "aliases": ALIASES, "l2": best["l2"],
                 "steps": STEPS, "lr": LR, "tried": tried, "train_samples": int(len(yt)),
                 "train_source_clips": len({i.split("#")[0] for i in ids}),
                 "test": accuracy(head, xs, ys), "test_source_clips": len({i.split("#")[0] for i in test_ids}),
                 "test_content_only_accuracy": float((guess == ys).mean())}
    log(f"style head: test accuracy {head.meta['test']['accuracy']:.3f} (balanced {head.meta['test']['balanced_accuracy']:.3f}), "
        f"content-only guess {head.meta['test_content_only_accuracy']:.3f}")
    return head
