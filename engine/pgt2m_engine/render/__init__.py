"""Pictures of poses and clips without Blender: a numpy rasteriser, PNG and GIF writers, previews.

Used for thumbnails in the add-on (where Blender's background mode cannot render offscreen) and
for ``pgt2m preview``.
"""

from .gif import encode_gif, write_gif
from .png import encode_png, write_png
from .preview import make_animation, make_contact_sheet
from .raster import VIEWS, Camera, make_camera, pose_bounds, render_backdrop, render_pose

__all__ = [
    "VIEWS", "Camera", "encode_gif", "encode_png", "make_animation", "make_camera", "make_contact_sheet",
    "pose_bounds", "render_backdrop", "render_pose", "write_gif", "write_png",
]
