"""BVH files: a reader for real-world files and a writer for the canonical skeleton."""

from .reader import BvhError, BvhMotion, read_bvh
from .writer import bvh_text, write_bvh

__all__ = ["BvhError", "BvhMotion", "bvh_text", "read_bvh", "write_bvh"]
