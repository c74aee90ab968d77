"""How sub-actions fill the temporal encoder's ``N_s`` guide slots (paper sec. 3.4)."""

from __future__ import annotations


def interleave_guides(n_sub: int, slots: int) -> list[int]:
    """Which sub-action fills each slot: repeated interleaved when ``n_sub < slots``
    (2 -> AABB, 3 -> AABC), truncated otherwise."""
    if n_sub >= slots:
        return list(range(slots))
    return [min(i * n_sub // slots, n_sub - 1) for i in range(slots)]
