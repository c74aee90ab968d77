"""``pgt2m memory add-images``: file the poses of people in photos as user guide poses.

The ``memory`` command group calls :func:`register_add_images` with its subparsers.
"""

from __future__ import annotations

import argparse

from ..errors import Pgt2mError
from ..memory.images import AddedImage, add_images

_LIMB_OF = {"hip": "leg", "knee": "leg", "ankle": "leg", "foot": "leg", "shoulder": "arm", "elbow": "arm", "wrist": "arm"}


def register_add_images(memory_sub: argparse._SubParsersAction) -> None:
    """Add the ``add-images`` subcommand to the ``memory`` group's subparsers."""
    parser = memory_sub.add_parser(
        "add-images", help="file the pose of the person in each photo of DIR as a user guide pose",
        description="Read the pose of the person in each .jpg/.jpeg/.png image of DIR (BlazePose 3D landmarks, "
                    "fitted to the SMPL-22 skeleton) and file it in the user poses overlay under the first line "
                    "of the caption file IMAGE_STEM.txt beside it, else under --text. Images without a person "
                    "or a text are reported and skipped. Needs the images extra: pip install 'pgt2m[images]'.")
    parser.add_argument("dir", metavar="DIR", help="folder of images")
    parser.add_argument("--text", metavar="TEXT",
                        help="the sub-sentence for images without a caption file, e.g. 'a person raises both arms'")
    parser.add_argument("--user-poses", metavar="FILE", default=None,
                        help="overlay file to add to (default: $PGT2M_USER_POSES, else user_poses.npz in the user config folder, ~/.config/pgt2m on Linux)")
    parser.set_defaults(func=run_add_images)


def run_add_images(args: argparse.Namespace) -> int:
    """Add the poses and print one line per image; an error if none was added."""
    results = add_images(args.dir, text=args.text, user_poses=args.user_poses)
    for result in results:
        print(describe(result))
    if all(r.index is None for r in results):
        raise Pgt2mError(f"{args.dir}: no pose added (every image was skipped)")
    return 0


def describe(result: AddedImage) -> str:
    """One line: ``file: pose N "text"`` (with the limbs that were not visible), or ``file: skipped (why)``."""
    if result.index is None:
        return f"{result.file}: skipped ({result.reason})"
    line = f'{result.file}: pose {result.index} "{result.text}"'
    limbs = sorted({_limb(name) for name in result.fit.guessed})
    return f"{line} (not visible, guessed: {', '.join(limbs)})" if limbs else line


def _limb(joint: str) -> str:
    """``left_knee`` -> ``left leg``, ``head`` -> ``head``."""
    side, _, part = joint.partition("_")
    return f"{side} {_LIMB_OF[part]}" if part in _LIMB_OF else joint
