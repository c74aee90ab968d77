"""A small numpy rasteriser: an SMPL-22 pose drawn as an armature-like stick figure.

Orthographic camera, painter's algorithm (primitives sorted far to near), anti-aliased capsules
and discs. Work is vectorised per primitive over its pixel bounding box, never per pixel in Python.

Pixel coordinates are (column, row), row 0 at the top, pixel ``(r, c)`` covering
``[c, c + 1) x [r, r + 1)``. Images are RGBA ``uint8`` arrays of shape ``(H, W, 4)``.
World frame as in docs/clip-format.md: metres, Z up, the body faces -Y, its left side is +X.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS

Color = tuple[int, int, int]
RGBA = tuple[int, int, int, int]

# View name -> (azimuth, elevation) of the camera in degrees. Azimuth 0 looks from -Y towards +Y
# (the body's front, its left side +X on the image right); 90 looks from +X (the body's left side).
VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, 0.0),
    "side": (90.0, 0.0),
    "three-quarter": (35.0, 20.0),
}
DEFAULT_VIEW = "three-quarter"

BACKGROUND: RGBA = (244, 245, 247, 255)
TRANSPARENT: RGBA = (0, 0, 0, 0)
LEFT_COLOR: Color = (40, 110, 230)
RIGHT_COLOR: Color = (235, 90, 35)
MID_COLOR: Color = (120, 124, 132)
OUTLINE_COLOR: Color = (28, 30, 36)
NOSE_COLOR: Color = (28, 30, 36)
GROUND_COLOR: Color = (214, 218, 224)
GRID_COLOR: Color = (178, 184, 194)
GROUND_EDGE_COLOR: Color = (128, 134, 146)
TRAIL_COLOR: Color = (96, 100, 112)

# Sizes in metres, so a figure looks the same at any image size (with a floor in pixels below).
BONE_RADIUS = 0.026
JOINT_RADIUS = 0.034
HEAD_RADIUS = 0.095
HEAD_LIFT = 0.075  # head disc centre above the head joint (SMPL's sits at the skull base)
GROUND_PAD = 0.35  # ground tile beyond the framed box, each side
GRID_STEP = 0.5
DEPTH_DARKEN = 0.3  # farthest primitives are this much darker: a cheap depth cue

BONES: tuple[tuple[int, int], ...] = tuple((int(p), j) for j, p in enumerate(PARENTS) if p >= 0)


def _side(name: str) -> int:
    return 1 if name.startswith("left_") else -1 if name.startswith("right_") else 0


# +1 left, -1 right, 0 midline, per joint; a bone takes its child's side.
JOINT_SIDE = np.array([_side(n) for n in JOINT_NAMES], dtype=np.int8)
_SIDE_COLOR = {1: LEFT_COLOR, -1: RIGHT_COLOR, 0: MID_COLOR}


@dataclass(frozen=True)
class Camera:
    """Orthographic camera fitted to a world box.

    Attributes:
        axes: ``(3, 3)`` rows: image right, image up, viewing direction (into the scene).
        center: ``(2,)`` (right, up) coordinates shown at the image centre.
        scale: pixels per metre.
        size: image ``(h, w)``.
        bounds: ``(2, 3)`` world box (min, max) the camera frames; the ground tile spans it.
    """

    axes: np.ndarray
    center: np.ndarray
    scale: float
    size: tuple[int, int]
    bounds: np.ndarray

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` -> ``(..., 3)``: column, row (pixels), depth (m, larger is farther)."""
        p = np.asarray(points, dtype=np.float64) @ self.axes.T
        h, w = self.size
        col = w / 2 + (p[..., 0] - self.center[0]) * self.scale
        row = h / 2 - (p[..., 1] - self.center[1]) * self.scale
        return np.stack([col, row, p[..., 2]], axis=-1)


def view_axes(view: str) -> np.ndarray:
    """``(3, 3)`` rows right, up, forward of a named view (see ``VIEWS``)."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; expected one of {', '.join(VIEWS)}")
    az, el = np.radians(VIEWS[view])
    to_camera = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    forward = -to_camera
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(right, forward), forward])


def head_centres(positions: np.ndarray) -> np.ndarray:
    """Centre ``(..., 3)`` of the head disc drawn for poses ``(..., 22, 3)``."""
    head, neck = positions[..., JOINT_INDEX["head"], :], positions[..., JOINT_INDEX["neck"], :]
    up = head - neck
    return head + HEAD_LIFT * up / np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-9)


def pose_bounds(positions: np.ndarray) -> np.ndarray:
    """World box ``(2, 3)`` (min, max) holding every pose in ``(..., 22, 3)``, its head and the floor.

    Pass the positions of a whole clip ``(F, 22, 3)`` to frame every frame with one camera.
    """
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, NUM_JOINTS, 3)
    heads = head_centres(pos)
    lo = np.minimum(pos.min(axis=(0, 1)) - JOINT_RADIUS, heads.min(axis=0) - HEAD_RADIUS)
    hi = np.maximum(pos.max(axis=(0, 1)) + JOINT_RADIUS, heads.max(axis=0) + HEAD_RADIUS)
    lo[2] = min(lo[2], 0.0)  # keep the ground in view
    return np.stack([lo, hi])


def make_camera(bounds: np.ndarray, size: tuple[int, int], view: str = DEFAULT_VIEW, margin: float | None = None,
                points: np.ndarray | None = None) -> Camera:
    """Camera that fits the world box ``bounds (2, 3)`` into an image of ``size (h, w)``.

    ``points (N, 3)``: frame these world points (joints, head centres) instead of the box's
    corners, padded by a head radius; tighter for a clip that travels across a three-quarter view.
    ``bounds`` still sets the ground tile. ``margin`` is the free border in pixels (default 6% of
    the shorter side).
    """
    h, w = int(size[0]), int(size[1])
    if h < 1 or w < 1:
        raise ValueError(f"image size must be positive, got {size}")
    bounds = np.asarray(bounds, dtype=np.float64)
    axes = view_axes(view)
    if points is None:
        corners = np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        flat = corners @ axes[:2].T
        lo, hi = flat.min(axis=0), flat.max(axis=0)
    else:
        flat = np.asarray(points, dtype=np.float64).reshape(-1, 3) @ axes[:2].T
        lo, hi = flat.min(axis=0) - HEAD_RADIUS, flat.max(axis=0) + HEAD_RADIUS
    m = 0.06 * min(h, w) if margin is None else float(margin)
    extent = np.maximum(hi - lo, 1e-6)
    scale = float(min(max(w - 2 * m, 1.0) / extent[0], max(h - 2 * m, 1.0) / extent[1]))
    return Camera(axes=axes, center=(lo + hi) / 2, scale=scale, size=(h, w), bounds=bounds)


class _Canvas:
    """Premultiplied-alpha float image being drawn on: ``rgb (H, W, 3)``, ``alpha (H, W)``, in 0..1."""

    def __init__(self, rgba: np.ndarray):
        f = rgba.astype(np.float32) / 255.0
        self.alpha = f[..., 3].copy()
        self.rgb = f[..., :3] * self.alpha[..., None]
        self.h, self.w = self.alpha.shape

    @classmethod
    def blank(cls, size: tuple[int, int], background: RGBA) -> "_Canvas":
        return cls(np.broadcast_to(np.array(background, dtype=np.uint8), (size[0], size[1], 4)))

    def to_rgba(self) -> np.ndarray:
        out = np.empty((self.h, self.w, 4), dtype=np.float32)
        # Premultiplied colour is 0 wherever alpha is, so the guarded division needs no mask.
        np.divide(self.rgb, np.maximum(self.alpha, 1e-6)[..., None], out=out[..., :3])
        out[..., 3] = self.alpha
        out *= 255.0
        out += 0.5
        return np.clip(out, 0.0, 255.0, out=out).astype(np.uint8)

    def over(self, y0: int, x0: int, cov: np.ndarray, color: np.ndarray) -> None:
        """Composite ``color`` (``(3,)`` or ``(h, w, 3)``, 0..1) with coverage ``cov (h, w)`` at (y0, x0)."""
        h, w = cov.shape
        rgb = self.rgb[y0 : y0 + h, x0 : x0 + w]
        alpha = self.alpha[y0 : y0 + h, x0 : x0 + w]
        rgb += cov[..., None] * (color - rgb)  # = rgb (1 - cov) + color cov, in fewer passes
        alpha += cov * (1.0 - alpha)


def _box(canvas: _Canvas, lo: np.ndarray, hi: np.ndarray) -> tuple[int, int, int, int] | None:
    """Pixel box ``(y0, y1, x0, x1)`` covering continuous ``[lo, hi]`` (col, row), clipped."""
    x0, y0 = max(int(np.floor(lo[0])), 0), max(int(np.floor(lo[1])), 0)
    x1, y1 = min(int(np.ceil(hi[0])) + 1, canvas.w), min(int(np.ceil(hi[1])) + 1, canvas.h)
    return None if x0 >= x1 or y0 >= y1 else (y0, y1, x0, x1)


def _segment_distance(canvas: _Canvas, a: np.ndarray, b: np.ndarray, reach: float):
    """Distance ``(h, w)`` from pixel centres to segment a-b (pixels) over its box grown by ``reach``.

    Returns ``(y0, x0, dist)`` or None when the box is off the image.
    """
    box = _box(canvas, np.minimum(a, b) - reach, np.maximum(a, b) + reach)
    if box is None:
        return None
    y0, y1, x0, x1 = box
    px = (np.arange(x0, x1, dtype=np.float32) + np.float32(0.5 - a[0]))[None, :]
    py = (np.arange(y0, y1, dtype=np.float32) + np.float32(0.5 - a[1]))[:, None]
    dx, dy = np.float32(b[0] - a[0]), np.float32(b[1] - a[1])
    length2 = dx * dx + dy * dy
    if length2 > 1e-6:
        t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0)
        px, py = px - t * dx, py - t * dy
    return y0, x0, np.sqrt(px * px + py * py)


def _capsule(canvas: _Canvas, a: np.ndarray, b: np.ndarray, radius: float, fill: np.ndarray,
             outline: np.ndarray | None = None, width: float = 0.0) -> None:
    """Draw a round-capped segment (a disc when a == b), with an optional outline ring of ``width``."""
    outer = radius + width
    field = _segment_distance(canvas, a, b, outer + 1.0)
    if field is None:
        return
    y0, x0, dist = field
    cov = np.clip(outer + 0.5 - dist, 0.0, 1.0)  # one-pixel ramp: anti-aliased edge
    color = fill
    if outline is not None and width > 0:
        inner = np.clip(radius + 0.5 - dist, 0.0, 1.0)[..., None]
        color = outline + (fill - outline) * inner
    canvas.over(y0, x0, cov, color)


def _rgb(color: Color) -> np.ndarray:
    return np.array(color, dtype=np.float32) / 255.0


def _draw_ground(canvas: _Canvas, camera: Camera) -> None:
    """A floor tile at z = 0 under the framed box, gridded on world multiples of GRID_STEP.

    One pass over the tile's pixels: the tile is an affine image of the plane, so a pixel's world
    (x, y), and its pixel distance to the nearest grid line, come from one 2x2 inverse.
    """
    lo, hi = camera.bounds[0, :2] - GROUND_PAD, camera.bounds[1, :2] + GROUND_PAD
    quad = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
    q = camera.project(quad)[:, :2]
    edge_r, grid_r = 0.7, 0.45
    jac = np.stack([(q[1] - q[0]) / (hi[0] - lo[0]), (q[3] - q[0]) / (hi[1] - lo[1])], axis=1)  # pixels per metre
    if abs(np.linalg.det(jac)) * (hi[0] - lo[0]) * (hi[1] - lo[1]) < 1.0:
        ends = q[np.argsort(q[:, 0])[[0, -1]]]  # seen edge-on, the tile is a line
        _capsule(canvas, ends[0], ends[1], edge_r, _rgb(GROUND_EDGE_COLOR))
        return
    box = _box(canvas, q.min(axis=0) - 1, q.max(axis=0) + 1)
    if box is None:
        return
    y0, y1, x0, x1 = box
    px = (np.arange(x0, x1, dtype=np.float32) + np.float32(0.5 - q[0, 0]))[None, :]
    py = (np.arange(y0, y1, dtype=np.float32) + np.float32(0.5 - q[0, 1]))[:, None]
    # Signed pixel distance to the outline, positive inside: min over the convex quad's edges.
    inside = np.full((y1 - y0, x1 - x0), np.inf, dtype=np.float32)
    rel = q - q[0]
    centre = rel.mean(axis=0)
    for p0, p1 in zip(rel, np.roll(rel, -1, axis=0)):
        n = np.array([p0[1] - p1[1], p1[0] - p0[0]]) / max(np.hypot(*(p1 - p0)), 1e-9)
        n = n if np.dot(centre - p0, n) >= 0 else -n
        np.minimum(inside, (px - np.float32(p0[0])) * np.float32(n[0]) + (py - np.float32(p0[1])) * np.float32(n[1]), out=inside)
    inv = np.linalg.inv(jac)  # metres per pixel
    step = np.float32(GRID_STEP)
    grid = np.zeros_like(inside)
    for axis in (0, 1):
        world = px * np.float32(inv[axis, 0]) + py * np.float32(inv[axis, 1]) + np.float32(lo[axis])
        # World distance to the nearest line over the gradient's length = distance in pixels.
        off = np.abs(world - step * np.round(world / step)) / np.float32(np.hypot(*inv[axis]))
        np.maximum(grid, np.clip(grid_r + 0.5 - off, 0.0, 1.0), out=grid)
    fill = np.clip(inside + 0.5, 0.0, 1.0)
    edge = np.clip(edge_r + 0.5 - np.abs(inside), 0.0, 1.0)
    g, gl, ge = _rgb(GROUND_COLOR), _rgb(GRID_COLOR), _rgb(GROUND_EDGE_COLOR)
    color = g + (gl - g) * grid[..., None]
    color += (ge - color) * edge[..., None]
    canvas.over(y0, x0, np.maximum(fill * np.maximum(0.85, grid), edge), color)


def _draw_trail(canvas: _Canvas, camera: Camera, points: np.ndarray) -> None:
    """A polyline through world ``points (N, 3)``; segments merge into one mask so joins do not darken."""
    p = camera.project(points)[:, :2]
    mask = np.zeros((canvas.h, canvas.w), dtype=np.float32)
    radius = max(0.012 * camera.scale, 0.6)
    for a, b in zip(p[:-1], p[1:]):
        field = _segment_distance(canvas, a, b, radius + 1.0)
        if field is not None:
            y0, x0, dist = field
            view = mask[y0 : y0 + dist.shape[0], x0 : x0 + dist.shape[1]]
            np.maximum(view, np.clip(radius + 0.5 - dist, 0.0, 1.0), out=view)
    canvas.over(0, 0, mask * 0.75, _rgb(TRAIL_COLOR))


def _draw_figure(canvas: _Canvas, camera: Camera, positions: np.ndarray) -> None:
    """Bones, joints and head of one pose ``(22, 3)``, far to near, left and right in their colours."""
    s = camera.scale
    bone_r, joint_r, head_r = max(BONE_RADIUS * s, 1.0), max(JOINT_RADIUS * s, 1.3), max(HEAD_RADIUS * s, 2.5)
    line = float(np.clip(0.3 * bone_r, 0.5, 2.0))
    outline = _rgb(OUTLINE_COLOR)
    pj = camera.project(positions)
    head = head_centres(positions)
    # Facing from the shoulder line and the spine: left x up points forward (-Y at rest).
    forward = np.cross(positions[JOINT_INDEX["left_shoulder"]] - positions[JOINT_INDEX["right_shoulder"]],
                       positions[JOINT_INDEX["neck"]] - positions[JOINT_INDEX["spine3"]])
    nose = head + 0.75 * HEAD_RADIUS * forward / max(np.linalg.norm(forward), 1e-9)
    ph, pn = camera.project(np.stack([head, nose]))

    d = pj[:, 2]
    d_lo, d_span = d.min() - HEAD_RADIUS, max(np.ptp(d) + 2 * HEAD_RADIUS, 1e-6)

    def shade(color: Color, depth: float, tint: float = 0.0) -> np.ndarray:
        c = _rgb(color)
        c = c + (1.0 - c) * tint
        return c * (1.0 - DEPTH_DARKEN * (depth - d_lo) / d_span)

    # (depth, draw) pairs; a stable sort keeps list order on ties (the nose after the head).
    items: list[tuple[float, tuple]] = []
    for p, j in BONES:
        depth = 0.5 * (d[p] + d[j])
        items.append((depth, (pj[p, :2], pj[j, :2], bone_r, shade(_SIDE_COLOR[JOINT_SIDE[j]], depth))))
    for j in range(NUM_JOINTS):
        items.append((d[j], (pj[j, :2], pj[j, :2], joint_r, shade(_SIDE_COLOR[JOINT_SIDE[j]], d[j], 0.45))))
    items.append((ph[2], (ph[:2], ph[:2], head_r, shade(MID_COLOR, ph[2], 0.55))))
    # Biased nearer by half a head radius so a face seen side-on still shows its nose.
    items.append((pn[2] - 0.5 * HEAD_RADIUS, (pn[:2], pn[:2], max(0.28 * head_r, 1.0), _rgb(NOSE_COLOR))))
    for _, (a, b, r, fill) in sorted(items, key=lambda it: -it[0]):
        _capsule(canvas, a, b, r, fill, outline, line)


def render_backdrop(camera: Camera, background: RGBA | None = BACKGROUND, ground: bool = True,
                    trail: np.ndarray | None = None) -> np.ndarray:
    """The static part of a view: background, ground tile, optional trail ``(N, 3)`` world points.

    Returns RGBA ``(h, w, 4)`` uint8 to pass as ``render_pose(..., backdrop=)`` for every frame of
    a clip (drawn once, not per frame). ``background=None`` is transparent.
    """
    canvas = _Canvas.blank(camera.size, TRANSPARENT if background is None else background)
    if ground:
        _draw_ground(canvas, camera)
    if trail is not None and len(trail) > 1:
        _draw_trail(canvas, camera, np.asarray(trail, dtype=np.float64))
    return canvas.to_rgba()


def render_pose(
    positions: np.ndarray,
    size: tuple[int, int] = (128, 128),
    view: str = DEFAULT_VIEW,
    bounds: np.ndarray | None = None,
    background: RGBA | None = BACKGROUND,
    ground: bool = True,
    camera: Camera | None = None,
    backdrop: np.ndarray | None = None,
) -> np.ndarray:
    """Draw one pose as an RGBA image.

    Args:
        positions: ``(22, 3)`` world joint positions (metres, Z up).
        size: image ``(h, w)`` in pixels.
        view: a key of ``VIEWS``: ``"front"`` (the body's left on the image right), ``"side"``
            (seen from its left) or ``"three-quarter"``.
        bounds: ``(2, 3)`` world box to frame (e.g. ``pose_bounds`` of a whole clip); default:
            this pose's own box.
        background: RGBA colour, or None for a transparent background.
        ground: draw the floor tile at z = 0.
        camera: use this camera instead of ``size``/``view``/``bounds``.
        backdrop: ``(h, w, 4)`` image from ``render_backdrop(camera)`` to draw on (needs ``camera``);
            replaces ``background`` and ``ground``.

    Returns:
        ``(h, w, 4)`` uint8 RGBA.
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.shape != (NUM_JOINTS, 3) or not np.isfinite(pos).all():
        raise ValueError(f"positions must be finite with shape ({NUM_JOINTS}, 3), got {pos.shape}")
    if camera is None:
        if backdrop is not None:
            raise ValueError("a backdrop needs the camera it was drawn with")
        camera = make_camera(pose_bounds(pos) if bounds is None else bounds, size, view)
    if backdrop is not None:
        if backdrop.shape != camera.size + (4,):
            raise ValueError(f"backdrop must have shape {camera.size + (4,)}, got {backdrop.shape}")
        canvas = _Canvas(backdrop)
    else:
        canvas = _Canvas.blank(camera.size, TRANSPARENT if background is None else background)
        if ground:
            _draw_ground(canvas, camera)
    _draw_figure(canvas, camera, pos)
    return canvas.to_rgba()
