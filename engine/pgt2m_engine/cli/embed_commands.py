"""``pgt2m embed``: show the sentence encoder's vectors for some texts (a debugging aid)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..errors import Pgt2mError

SHOWN_VALUES = 6  # leading components printed per vector without --json


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``embed`` subcommand."""
    parser = sub.add_parser(
        "embed", help="print sentence-encoder vectors (debugging)",
        description="Embed each TEXT with the shipped sentence encoder and print the encoder id, the "
                    "dimension, each vector's norm and first values, and the cosines between the texts.")
    parser.add_argument("texts", nargs="+", metavar="TEXT", help="a text to embed, e.g. 'a person walks forward'")
    parser.add_argument("--json", action="store_true", help="print one JSON object with the full vectors")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Embed the texts and print them."""
    for text in args.texts:
        if not text.strip():
            raise Pgt2mError("empty text: give words to embed")
    from ..text.encoder import get_encoder  # loads onnxruntime, so only when this command runs

    encoder = get_encoder()
    vectors = encoder.encode(args.texts)  # (N, D)
    if args.json:
        print(json.dumps({"encoder_id": encoder.encoder_id, "dims": encoder.dims, "vectors": [
            {"text": text, "vector": vector.tolist()} for text, vector in zip(args.texts, vectors)]}, ensure_ascii=False))
        return 0
    print(f"encoder {encoder.encoder_id}, {encoder.dims} dims")
    for n, (text, vector) in enumerate(zip(args.texts, vectors), start=1):
        head = ", ".join(f"{v:+.4f}" for v in vector[:SHOWN_VALUES])
        print(f"{n}. {text!r}: norm {np.linalg.norm(vector):.6f}, [{head}, ...]")
    if len(args.texts) > 1:
        cosines = vectors @ vectors.T  # (N, N); the rows are unit vectors
        print("cosine:")
        for n, row in enumerate(cosines, start=1):
            print(f"  {n}: " + " ".join(f"{c:6.3f}" for c in row))
    return 0
