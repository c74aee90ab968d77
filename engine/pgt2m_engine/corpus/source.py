"""A clip the corpus build imports, with what captions it."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Source:
    """A clip to import. Label-captioned sources (Bandai, CMU) get captions composed from
    ``subjects`` x ``phrases`` x ``manners``, mirrored copies and multi-action chains;
    human-captioned ones (HumanML3D) bring ``captions`` and their official ``split`` and are
    already mirrored by the dataset, and captions of sub-ranges; a studio's library (:mod:`library`) brings captions and,
    optionally, its sub-actions' frame spans."""

    id: str
    path: str
    dataset: str
    subjects: list[str] = field(default_factory=list)
    phrases: list[str] = field(default_factory=list)
    manners: list[str] = field(default_factory=lambda: [""])
    captions: list[str] = field(default_factory=list)
    split: str = ""
    sub_actions: list[dict] = field(default_factory=list)  # [{"texts", "span"}] recorded in a library's captions
    ranges: list[dict] = field(default_factory=list)  # [{"start", "stop", "captions"}] HumanML3D captions of sub-ranges (frames)
