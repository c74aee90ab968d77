"""docs/photo-pose.png: scikit-image's photos next to the poses `pgt2m memory add-images` filed for them."""
import argparse, shutil, sys, tempfile
from pathlib import Path

import cv2
import numpy as np
import skimage.data

from pgt2m_engine.cli.memory_images import register_add_images
from pgt2m_engine.memory.overlay import read_user_poses
from pgt2m_engine.memory.pose import pose_positions
from pgt2m_engine.render.text import draw_text, LINE_HEIGHT
from pgt2m_engine.render.png import write_png
from pgt2m_engine.render.raster import BACKGROUND, render_pose
from pgt2m_engine.text.encoder import get_encoder

H, GAP, SCALE = 256, 8, 2
PHOTOS = {"astronaut.png": "a person stands with the arms down", "camera.png": "a person films with a camera on a tripod"}
data = Path(skimage.data.__file__).parent
with tempfile.TemporaryDirectory() as tmp:
    photos, overlay = Path(tmp) / "photos", Path(tmp) / "user_poses.npz"
    photos.mkdir()
    for name, text in PHOTOS.items():
        shutil.copy(data / name, photos / name)
        (photos / name).with_suffix(".txt").write_text(text + "\n", encoding="utf-8")
    parser = argparse.ArgumentParser()
    register_add_images(parser.add_subparsers())
    args = parser.parse_args(["add-images", str(photos), "--user-poses", str(overlay)])
    print(f"$ pgt2m memory add-images photos/ --user-poses {overlay.name}")
    args.func(args)
    stored = read_user_poses(overlay, get_encoder().encoder_id)

rows = []
for text, source, pose in zip(stored.texts, stored.sources, stored.poses):
    rgb = cv2.cvtColor(cv2.imread(str(data / source.split(":", 1)[1]), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    photo = cv2.resize(rgb, (round(rgb.shape[1] * H / rgb.shape[0]), H), interpolation=cv2.INTER_AREA)
    photo = np.concatenate([photo, np.full(photo.shape[:2] + (1,), 255, np.uint8)], axis=2)
    pos = pose_positions(pose)
    thumbs = [render_pose(pos, size=(H, H), view=v) for v in ("front", "side")]
    gap = np.full((H, GAP, 4), BACKGROUND, np.uint8)
    body = np.concatenate([photo, gap, thumbs[0], gap, thumbs[1]], axis=1)
    label = np.full((LINE_HEIGHT * SCALE + 2 * GAP, body.shape[1], 4), BACKGROUND, np.uint8)
    draw_text(label, f'{source}: pose {len(rows) // 2} "{text}"', GAP, GAP, scale=SCALE)
    rows += [label, body]
footer = np.full((LINE_HEIGHT * SCALE + 2 * GAP, rows[-1].shape[1], 4), BACKGROUND, np.uint8)
draw_text(footer, "photo | front | side view of the pose; blue = left; joints out of frame hang down", GAP, GAP, scale=1)
rows.append(footer)
W = max(r.shape[1] for r in rows)
rows = [np.concatenate([r, np.full((r.shape[0], W - r.shape[1], 4), BACKGROUND, np.uint8)], axis=1) for r in rows]
out = write_png(sys.argv[1], np.concatenate(rows, axis=0))
print("wrote", out)
