#!/usr/bin/env python
"""Peak memory of each reader on the largest input it accepts and on one just over its limit
(docs/limits.md): every input is made in a temporary folder, each read runs in its own process,
and its peak RSS comes from the kernel (wait4). Prints a Markdown table.

    .venv/bin/python scripts/reader_rss.py [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from pgt2m_engine.motion.clip import MotionClip, save_clip
from pgt2m_engine.limits import MAX_FRAMES, MAX_JOINT_FRAMES, MAX_JSON_BYTES, MAX_TEXT_BYTES
from pgt2m_engine.motion.rotations import qidentity
from pgt2m_engine.motion.skeleton import REST_OFFSETS

RIG = Path(__file__).resolve().parents[1] / "tests" / "data" / "rigs" / "mixamo.bvh"  # 65 joints
CLI = "import sys; from pgt2m_engine.cli import main; sys.exit(main(sys.argv[1:]))"
CALL = ("import sys, importlib; mod, fn = sys.argv[1].rsplit('.', 1); "
        "getattr(importlib.import_module(mod), fn)(sys.argv[2])")


def long_take(path: Path, frames: int) -> Path:
    """The Mixamo rig's motion repeated (with noise) to ``frames`` frames at 60 fps."""
    head, _, motion = RIG.read_text().partition("MOTION")
    rows = np.array([ln.split() for ln in motion.strip().split("\n")[2:] if ln.strip()], float)
    rng = np.random.default_rng(0)
    with open(path, "w") as fh:
        fh.write(f"{head}MOTION\nFrames: {frames}\nFrame Time: {1 / 60:.6f}\n")
        for start in range(0, frames, 5000):
            n = min(5000, frames - start)
            np.savetxt(fh, rows[np.arange(start, start + n) % len(rows)] + rng.normal(0, 0.5, (n, rows.shape[1])), fmt="%.4f")
    return path


def declared_take(path: Path, joints: int, frames: int) -> Path:
    """A small BVH whose header declares ``joints`` joints without channels and ``frames`` frames."""
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 0"]
    for j in range(1, joints):
        lines += [f"JOINT j{j}", "{", "OFFSET 0 1 0", "CHANNELS 0"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * joints + ["MOTION", f"Frames: {frames}", "Frame Time: 0.016666"]
    path.write_text("\n".join(lines) + "\n")
    return path


def new_joints(path: Path, frames: int) -> Path:
    arr = np.lib.format.open_memmap(path, "w+", np.float32, (frames, 22, 3))
    arr[:, :, 0], arr[:, :, 1] = np.linspace(-0.2, 0.2, 22), np.linspace(0.0, 1.7, 22)
    arr.flush()
    return path


def clip_file(path: Path, frames: int) -> Path:
    return save_clip(MotionClip(qidentity((frames, 22)), np.tile(REST_OFFSETS[0], (frames, 1)), 60.0), path)


def keys_file(path: Path, count: int) -> Path:
    np.savez_compressed(path, times=np.arange(count) * 0.05, rotations=np.tile([1.0, 0, 0, 0], (count, 22, 1)),
                        root_translation=np.zeros((count, 3)))
    return path


def zip_bomb(path: Path) -> Path:
    """Five members of 256 MiB of zeros: a 1.3 MB keys file."""
    n = (256 * 2**20 - 128) // 8
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for key in ("rotations", "root_translation", "times", "frames", "fps"):
            with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
                for left in range(n * 8, 0, -2**22):
                    fh.write(b"\0" * min(left, 2**22))
    return path


def padded(path: Path, text: str, size: int) -> Path:
    """``text`` padded with spaces (JSON) or a last line (text) to ``size`` bytes."""
    path.write_text(text + " " * (size - len(text.encode())))
    return path


def text_lines(path: Path, line: str, size: int, header: str = "") -> Path:
    """``header`` and copies of ``line``, the last one lengthened to make ``size`` bytes."""
    body = header + line * ((size - len(header)) // len(line))
    path.write_text(body[:-1] + "s" * (size - len(body)) + "\n")
    return path


def cases(d: Path, make: bool) -> list[tuple[str, list[str]]]:
    """(what, the command reading it) for each reader at and just over its limit; ``make``: also
    write the inputs into ``d`` (else only their names are given)."""
    at = MAX_JOINT_FRAMES // 65
    path_json = json.dumps({"points": [[round(i * 0.01, 4), 0.0] for i in range(100_000)]})
    line = "a person walks forward, then waves with the right hand\n"
    cap = "walk.bvh,a person walks forward\n"
    return [
        (f"BVH, 65 joints x {at:,} frames (the joint-frame limit)", ["-c", CLI, "import", str(_m(make, long_take, d / "at.bvh", at)), "--out", str(d / "o.npz")]),
        ("the same file, read_bvh alone", ["-c", CALL, "pgt2m_engine.rig.bvh.reader.read_bvh", str(d / "at.bvh")]),
        (f"BVH, 65 joints x {at + 1:,} frames", ["-c", CLI, "import", str(_m(make, long_take, d / "over.bvh", at + 1)), "--out", str(d / "o.npz")]),
        ("BVH, 40 KB declaring 1,024 joints x 216,000 frames", ["-c", CLI, "import", str(_m(make, declared_take, d / "decl.bvh", 1024, 216_000)), "--out", str(d / "o.npz")]),
        ("HumanML3D .npy, 72,000 frames (3,600 s)", ["-c", CLI, "import", str(_m(make, new_joints, d / "at.npy", 72_000)), "--out", str(d / "o.npz")]),
        ("HumanML3D .npy, 72,001 frames", ["-c", CLI, "import", str(_m(make, new_joints, d / "over.npy", 72_001)), "--out", str(d / "o.npz")]),
        (f"clip .npz, {MAX_FRAMES:,} frames at 60 fps", ["-c", CALL, "pgt2m_engine.motion.clip.load_clip", str(_m(make, clip_file, d / "at.npz", MAX_FRAMES))]),
        (f"clip .npz, {MAX_FRAMES + 1:,} frames", ["-c", CALL, "pgt2m_engine.motion.clip.load_clip", str(_m(make, clip_file, d / "over.npz", MAX_FRAMES + 1))]),
        ("keys .npz, 10,000 keys", ["-c", CALL, "pgt2m_engine.control.keys.load_keys", str(_m(make, keys_file, d / "keys.npz", 10_000))]),
        ("keys .npz, 1.3 MB holding 5 x 256 MiB", ["-c", CALL, "pgt2m_engine.control.keys.load_keys", str(_m(make, zip_bomb, d / "bomb.npz"))]),
        ("path .json, 100,000 points", ["-c", CALL, "pgt2m_engine.control.constraints.load_path", str(_m(make, padded, d / "path.json", path_json, len(path_json)))]),
        ("path .json, 4 MiB + 1 byte", ["-c", CALL, "pgt2m_engine.control.constraints.load_path", str(_m(make, padded, d / "big.json", '{"points": [[0, 0], [1, 0]]}', MAX_JSON_BYTES + 1))]),
        ("prompts file, 4 MiB", ["-c", CALL, "pgt2m_engine.cli.split_commands.read_prompt_file", str(_m(make, text_lines, d / "p.txt", line, MAX_TEXT_BYTES))]),
        ("prompts file, 4 MiB + 1 byte", ["-c", CALL, "pgt2m_engine.cli.split_commands.read_prompt_file", str(_m(make, text_lines, d / "p2.txt", line, MAX_TEXT_BYTES + 1))]),
        ("captions CSV, 4 MiB", ["-c", CALL, "pgt2m_engine.corpus.library.read_captions", str(_m(make, text_lines, d / "c.csv", cap, MAX_TEXT_BYTES, "file,caption\n"))]),
        ("captions CSV, 4 MiB + 1 byte", ["-c", CALL, "pgt2m_engine.corpus.library.read_captions", str(_m(make, text_lines, d / "c2.csv", cap, MAX_TEXT_BYTES + 1, "file,caption\n"))]),
        ("timeline /dev/zero", ["-c", CALL, "pgt2m_engine.control.timeline.load_timeline", "/dev/zero"]),
    ]


def _m(make: bool, maker, path: Path, *args) -> Path:
    return maker(path, *args) if make else path


# A small process that runs the command and reports its rusage: Linux keeps a process's peak
# RSS across exec, so a command started straight from this one (numpy and the inputs' makers
# loaded) would report this one's pages as its own.
SHIM = """import os, sys
pid = os.fork()
if pid == 0:
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    os.execv(sys.argv[1], sys.argv[1:])
_, status, usage = os.wait4(pid, 0)
print(os.waitstatus_to_exitcode(status), usage.ru_maxrss)
"""


def peak_rss(argv: list[str]) -> tuple[int, float, str]:
    """Exit status, peak RSS (MB, ru_maxrss is in KiB on Linux) and last stderr line of ``python ARGV``."""
    proc = subprocess.run([sys.executable, "-S", "-c", SHIM, sys.executable, *argv], capture_output=True, text=True)
    code, kib = proc.stdout.split()
    last = (proc.stderr.strip().splitlines() or [""])[-1]
    return int(code), int(kib) / 1024, last


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, help="make the inputs in DIR and leave them there")
    parser.add_argument("--make", type=Path, help=argparse.SUPPRESS)  # the child that writes the inputs
    args = parser.parse_args()
    if args.make:
        cases(args.make, make=True)
        return
    with tempfile.TemporaryDirectory(prefix="pgt2m-rss-") as tmp:
        d = args.keep or Path(tmp)
        d.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, __file__, "--make", str(d)], check=True)  # this process stays small
        base = peak_rss(["-c", "import pgt2m_engine.motion.clip, pgt2m_engine.rig.bvh.reader"])[1]
        print(f"| input | peak RSS | outcome |\n|---|---|---|\n| (Python, numpy and the engine imported) | {base:.0f} MB | |")
        for what, argv in cases(d, make=False):
            code, mb, last = peak_rss(argv)
            said = last.replace(f"{d}/", "").removeprefix("pgt2m: error: ").split("Error: ", 1)[-1]
            print(f"| {what} | {mb:.0f} MB | {'accepted' if code == 0 else 'refused: ' + said} |", flush=True)


if __name__ == "__main__":
    main()
