"""The text-to-motion metrics of Guo et al. 2022 (the paper's sec. 4.1), on evaluator embeddings.

Pure numpy. Distances are Euclidean between embeddings, as in Guo et al.'s evaluation code.
"""

from __future__ import annotations

import numpy as np

R_BATCH = 32  # each text ranked against the motions of its batch of 32
DIVERSITY_PAIRS = 300
MM_PAIRS = 10


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N, E), (M, E)`` -> ``(N, M)`` Euclidean distances."""
    sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None] - 2 * a @ b.T
    return np.sqrt(np.maximum(sq, 0.0))


def r_precision(text: np.ndarray, motion: np.ndarray, rng: np.random.Generator, top: int = 3) -> np.ndarray:
    """Top-1..``top`` retrieval accuracy of each text ``(N, E)`` against its own motion ``(N, E)`` and
    the 31 others of a random batch of 32 (the remainder of ``N`` that fills no batch is dropped)."""
    order = rng.permutation(len(text))
    hits = np.zeros(top)
    n = 0
    for a in range(0, len(order) - R_BATCH + 1, R_BATCH):
        idx = order[a : a + R_BATCH]
        d = _distances(text[idx], motion[idx])
        rank = (d < d.diagonal()[:, None]).sum(1)  # motions strictly closer than the true one
        hits += [(rank < k).sum() for k in range(1, top + 1)]
        n += R_BATCH
    return hits / max(n, 1)


def r_precision_all(captions: np.ndarray, motion: np.ndarray, own: np.ndarray, groups: list[np.ndarray] | None = None,
                    top: int = 3) -> np.ndarray:
    """Top-1..``top`` share of motions ``(N, E)`` whose own caption ranks within the ``k`` nearest
    of all captions ``(C, E)`` (one row per distinct caption string); ``own (N,)`` indexes them.
    With ``groups`` (caption indices of each of G descriptions; a caption may be in several) the
    ranking is among descriptions, each as near as its nearest caption, and ``own`` indexes the
    groups. Ties count for the own one: only strictly nearer ones push it down."""
    hits = np.zeros(top)
    for a in range(0, len(motion), 256):  # (256, C) distances at a time
        d = _distances(motion[a : a + 256], captions)
        if groups is not None:
            d = np.stack([d[:, g].min(axis=1) for g in groups], axis=1)
        mine = d[np.arange(len(d)), own[a : a + 256]]
        rank = (d < mine[:, None]).sum(1)
        hits += [(rank < k).sum() for k in range(1, top + 1)]
    return hits / max(len(motion), 1)


def mm_dist(text: np.ndarray, motion: np.ndarray) -> float:
    """Mean distance between each text and its motion."""
    return float(np.linalg.norm(text - motion, axis=1).mean())


def _sqrtm_psd(c: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(c)
    return (v * np.sqrt(np.maximum(w, 0.0))) @ v.T


def fid(real: np.ndarray, gen: np.ndarray) -> float:
    """Fréchet distance between Gaussians fitted to ``real (N, E)`` and ``gen (M, E)``.

    ``Tr sqrt(C1 C2)`` is taken as ``Tr sqrt(C1^1/2 C2 C1^1/2)`` (same eigenvalues, but symmetric,
    so no complex round-off).
    """
    mu1, mu2 = real.mean(0), gen.mean(0)
    c1, c2 = np.cov(real, rowvar=False), np.cov(gen, rowvar=False)
    s1 = _sqrtm_psd(c1)
    cross = np.sqrt(np.maximum(np.linalg.eigvalsh(s1 @ c2 @ s1), 0.0)).sum()
    return max(float(((mu1 - mu2) ** 2).sum() + np.trace(c1) + np.trace(c2) - 2 * cross), 0.0)  # round-off can dip below 0


def diversity(motion: np.ndarray, rng: np.random.Generator, pairs: int = DIVERSITY_PAIRS) -> float:
    """Mean distance between ``pairs`` random pairs of motions ``(N, E)``."""
    pairs = min(pairs, len(motion))
    a = rng.choice(len(motion), pairs, replace=False)
    b = rng.choice(len(motion), pairs, replace=False)
    return float(np.linalg.norm(motion[a] - motion[b], axis=1).mean())


def multimodality(groups: np.ndarray, rng: np.random.Generator, pairs: int = MM_PAIRS) -> float:
    """``groups (N_text, R, E)``: R motions generated per text; mean distance of ``pairs`` random pairs
    within each group."""
    r = groups.shape[1]
    pairs = min(pairs, r)
    a = np.stack([rng.choice(r, pairs, replace=False) for _ in groups])
    b = np.stack([rng.choice(r, pairs, replace=False) for _ in groups])
    rows = np.arange(len(groups))[:, None]
    return float(np.linalg.norm(groups[rows, a] - groups[rows, b], axis=-1).mean())


def ci95(values: list | np.ndarray) -> np.ndarray:
    """Half-width of the 95 % confidence interval over repeated runs ``(R, ...)`` (1.96 sigma /
    sqrt(R), as in the paper's tables); NaN for a single run."""
    v = np.asarray(values, dtype=np.float64)
    return 1.96 * v.std(axis=0) / np.sqrt(len(v)) if len(v) > 1 else np.full(v.shape[1:], np.nan)
