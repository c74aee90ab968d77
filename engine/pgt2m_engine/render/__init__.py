"""Pictures of poses and clips without Blender: a numpy rasteriser (the add-on's thumbnails, where
Blender's background mode cannot render offscreen), and for the command line PNG/GIF files and
text through Pillow, previews and charts.
"""

from .png import encode_gif, encode_png, write_gif, write_png
from .preview import make_animation, make_contact_sheet
from .raster import VIEWS, Camera, make_camera, pose_bounds, render_backdrop, render_pose

__all__ = [
    "VIEWS", "Camera", "encode_gif", "encode_png", "make_animation", "make_camera", "make_contact_sheet",
    "pose_bounds", "render_backdrop", "render_pose", "write_gif", "write_png",
]
