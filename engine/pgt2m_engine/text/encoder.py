"""Runtime sentence encoder: all-MiniLM-L6-v2 as int8 ONNX, run by onnxruntime with ``tokenizers``.

Needs only onnxruntime, tokenizers and numpy (no torch), so the Blender add-on can ship it; they are
imported when the first encoder is made. ``encode(texts)`` gives ``(N, 384)`` float32 unit vectors.
The graph computes in float32 and masks padding out, so a text's vector does not depend on the other
texts in its batch: results are cached per text and are the same however they were batched.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from ..assets import read_manifest, verify_file
from ..errors import Pgt2mError, needs_extra

# One intra-op thread: a prompt is a handful of short sub-actions (~5 ms for one text on one core),
# where more threads win little, and inside Blender they would compete with the UI and depsgraph.
# Bulk jobs (thousands of captions) pass threads=os.cpu_count().
DEFAULT_THREADS = 1
BATCH_SIZE = 32  # texts per onnxruntime call; texts are sorted by length first, so padding stays small
CACHE_SIZE = 4096  # vectors kept (1.5 KiB each, ~6 MiB)


class CacheInfo(NamedTuple):
    """Per-text cache counters, as ``functools.lru_cache`` reports them."""

    hits: int
    misses: int
    size: int
    maxsize: int


class TextEncoder:
    """The shipped sentence encoder, loaded from the assets folder after checking its sha256."""

    def __init__(self, root: Path | None = None, threads: int = DEFAULT_THREADS, cache_size: int = CACHE_SIZE) -> None:
        """Load the encoder listed as ``encoders.text`` in the manifest under ``root`` (default: shipped assets).

        Raises Pgt2mError if onnxruntime or tokenizers is missing, or an asset is missing or altered.
        """
        try:
            import onnxruntime as ort
            from tokenizers import Tokenizer
        except ImportError as exc:
            raise needs_extra(exc, "the text encoder") from None
        spec = read_manifest(root)["encoders"].get("text")
        if spec is None:
            raise Pgt2mError("no text encoder listed in the asset manifest (run scripts/export_text_encoder.py)")
        model_path = verify_file(spec["model"], root)
        tokenizer_path = verify_file(spec["tokenizer"], root)

        self._id: str = spec["id"]
        self.dims: int = int(spec["dims"])
        self.max_tokens: int = int(spec["max_tokens"])
        self._tokenizer = Tokenizer.from_file(str(tokenizer_path))
        # The file pads every text to 128; batches are padded here instead, to their longest text.
        self._tokenizer.no_padding()
        self._tokenizer.enable_truncation(max_length=self.max_tokens)

        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")  # idle threads sleep
        self._session = ort.InferenceSession(str(model_path), options, providers=["CPUExecutionProvider"])
        self._output = spec["output"]

        self._cache: OrderedDict[str, np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        self._hits = self._misses = 0
        self._lock = threading.Lock()  # guards the cache; onnxruntime sessions are thread-safe

    @property
    def encoder_id(self) -> str:
        """Id stored with everything computed from these vectors, e.g. ``minilm-l6-v2-int8@6511cca58d7b``."""
        return self._id

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        """Embed ``N`` texts: ``(N, 384)`` float32, each row L2-normalised (``(0, 384)`` for none).

        Texts longer than ``max_tokens`` word pieces are truncated, as sentence-transformers does.
        """
        if isinstance(texts, str):
            raise TypeError("encode() takes a list of texts, not one string")
        if not all(isinstance(t, str) for t in texts):
            raise TypeError("encode() takes strings only")
        for text in texts:  # bytes that were not UTF-8 (an argument typed in another encoding) arrive as surrogates
            try:
                text.encode("utf-8")
            except UnicodeEncodeError as exc:
                raise Pgt2mError(f"the text {text.encode('utf-8', 'surrogateescape')[:60]!r} holds byte "
                                 f"0x{ord(text[exc.start]) & 0xFF:02x}, which is not UTF-8: retype it or save it as UTF-8") from None
        out = np.empty((len(texts), self.dims), dtype=np.float32)
        missing: dict[str, list[int]] = {}  # text -> rows of out waiting for it
        with self._lock:
            for row, text in enumerate(texts):
                vector = self._cache.get(text)
                if vector is None:
                    missing.setdefault(text, []).append(row)
                else:
                    self._cache.move_to_end(text)
                    out[row] = vector
            self._hits += len(texts) - sum(map(len, missing.values()))
            self._misses += len(missing)
        if missing:
            new = list(missing)
            vectors = self._encode_uncached(new)
            with self._lock:
                for text, vector in zip(new, vectors):
                    out[missing[text]] = vector
                    cached = vector.copy()  # not a view: evicting it must free it
                    cached.setflags(write=False)
                    self._cache[text] = cached
                while len(self._cache) > self._cache_size:
                    self._cache.popitem(last=False)
        return out

    def cache_info(self) -> CacheInfo:
        """Hits and misses (in texts) since the encoder was made, and the cache's fill."""
        with self._lock:
            return CacheInfo(self._hits, self._misses, len(self._cache), self._cache_size)

    def _encode_uncached(self, texts: list[str]) -> np.ndarray:
        """Run the model on ``N`` texts: ``(N, 384)`` float32, in the order given."""
        encodings = self._tokenizer.encode_batch(texts)
        order = sorted(range(len(texts)), key=lambda i: len(encodings[i].ids))  # similar lengths share a batch
        out = np.empty((len(texts), self.dims), dtype=np.float32)
        for start in range(0, len(order), BATCH_SIZE):
            chunk = order[start : start + BATCH_SIZE]
            width = max(len(encodings[i].ids) for i in chunk)
            ids = np.zeros((len(chunk), width), dtype=np.int64)  # (B, T); 0 is [PAD]
            mask = np.zeros((len(chunk), width), dtype=np.int64)  # (B, T); 1 on real tokens
            for b, i in enumerate(chunk):
                n = len(encodings[i].ids)
                ids[b, :n] = encodings[i].ids
                mask[b, :n] = 1
            (vectors,) = self._session.run([self._output], {"input_ids": ids, "attention_mask": mask})  # (B, 384)
            out[chunk] = vectors
        return out


_shared: TextEncoder | None = None
_shared_lock = threading.Lock()


def get_encoder() -> TextEncoder:
    """The process-wide encoder on the shipped assets, loaded and verified on first use."""
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = TextEncoder()
        return _shared
