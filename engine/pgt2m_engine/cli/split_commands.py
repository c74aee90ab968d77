"""``pgt2m split``: show how a prompt is split into single-verb sub-actions."""

from __future__ import annotations

import argparse
import json

from ..errors import Pgt2mError
from ..limits import MAX_TEXT_BYTES, read_text, shown
from ..text.split import BACKENDS, PromptError, SubAction, clean_prompt, split_prompts


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``split`` subcommand."""
    parser = sub.add_parser(
        "split", help="split a prompt into single-verb sub-actions",
        description="Split a prompt into single-verb sub-actions, in the order they happen. "
                    "With --file, each non-empty line of FILE is one prompt.")
    parser.add_argument("text", nargs="?", metavar="TEXT", help="the prompt, e.g. 'a person walks forward, then waves'")
    parser.add_argument("--file", metavar="FILE", help="read one prompt per line from FILE ('-' for standard input)")
    parser.add_argument("--json", action="store_true", help="print one JSON line per prompt")
    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help="splitter: spaCy when installed (auto, the default), spacy, or the rule-based fallback")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Split TEXT or each line of --file and print the sub-actions."""
    if args.text is None and args.file is None:
        raise Pgt2mError("nothing to split: give a TEXT or --file FILE")
    if args.text is not None and args.file is not None:
        raise Pgt2mError("give a TEXT or --file FILE, not both")
    prompts = [args.text] if args.file is None else read_prompt_file(args.file)
    for text, sub_actions in zip(prompts, split_prompts(prompts, backend=args.backend)):
        if args.json:
            print(json.dumps(_as_json(text, sub_actions), ensure_ascii=False))
        else:
            print(_as_lines(text, sub_actions, with_prompt=args.file is not None))
    return 0


def read_prompt_file(path: str) -> list[str]:
    """The non-empty lines of ``path``, each checked as a prompt (errors name the line)."""
    content = read_text(path, MAX_TEXT_BYTES, "prompts file").replace("\r\n", "\n").replace("\r", "\n")
    where = shown(path)
    prompts = []
    # Only "\n", "\r\n" and "\r" end a line: str.splitlines would also split at form feeds, U+2028
    # and other separators, turning one prompt into several.
    for number, line in enumerate(content.split("\n"), start=1):
        if not line.strip():
            continue  # blank lines separate nothing; they are not prompts
        try:
            clean_prompt(line)
        except PromptError as exc:
            raise PromptError(f"{where}:{number}: {exc}") from None
        prompts.append(line)
    if not prompts:
        raise PromptError(f"{where}: no prompts in it (one per line)")
    return prompts


def _as_json(text: str, sub_actions: list[SubAction]) -> dict:
    """The JSON object for one prompt."""
    return {"text": text, "sub_actions": [
        {"text": s.text, "verb": s.verb_lemma, "span": list(s.span), "simultaneous_with": s.simultaneous_with}
        for s in sub_actions]}


def _as_lines(text: str, sub_actions: list[SubAction], with_prompt: bool) -> str:
    """Numbered sub-actions with their verbs, under the prompt when several are printed."""
    lines = [text] if with_prompt else []
    for n, s in enumerate(sub_actions, start=1):
        during = f"  (during {s.simultaneous_with + 1})" if s.simultaneous_with is not None else ""
        lines.append(f"{'  ' if with_prompt else ''}{n}. {s.text}  [{s.verb_lemma or 'no verb'}]{during}")
    return "\n".join(lines)
