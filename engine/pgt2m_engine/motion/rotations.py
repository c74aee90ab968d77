"""Rotation math on numpy arrays: quaternions (w, x, y, z), matrices, Euler angles, 6D.

Pure functions, no state. Every function broadcasts over leading dimensions: a quaternion
argument is ``(..., 4)``, a vector ``(..., 3)``, a matrix ``(..., 3, 3)``.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-9


def qnormalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)``; a zero quaternion becomes identity."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    ident = np.zeros_like(q)
    ident[..., 0] = 1.0
    return np.where(n > _EPS, q / np.maximum(n, _EPS), ident)


def qidentity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of shape ``shape + (4,)``."""
    q = np.zeros(tuple(shape) + (4,))
    q[..., 0] = 1.0
    return q


def qconj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion) ``(..., 4)``."""
    return np.asarray(q) * np.array([1.0, -1.0, -1.0, -1.0])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``), ``(..., 4)``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def qcanonical(q: np.ndarray) -> np.ndarray:
    """Same rotation with ``w >= 0`` (one of the two quaternions of each rotation)."""
    q = np.asarray(q, dtype=np.float64)
    return np.where(q[..., :1] < 0.0, -q, q)


def qcontinuous(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions lie in one hemisphere.

    Needed before interpolating or learning from quaternion sequences: ``q`` and ``-q`` are
    the same rotation but far apart as vectors.
    """
    q = np.moveaxis(np.array(q, dtype=np.float64), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)


def qslerp(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical linear interpolation from ``a`` to ``b`` at ``t`` (shortest path), ``(..., 4)``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim:
        t = t[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-6
    safe = np.where(near, 1.0, sin_t)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return qnormalize(wa * a + wb * b)


def quat_from_axis_angle(axis_angle: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (axis times angle in radians) to quaternions ``(..., 4)``."""
    aa = np.asarray(axis_angle, dtype=np.float64)
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x/2)/x -> 1/2 as x -> 0
    k = np.where(angle > 1e-8, np.sin(half) / np.maximum(angle, 1e-12), 0.5 - angle**2 / 48.0)
    return np.concatenate([np.cos(half), aa * k], axis=-1)


def axis_angle_from_quat(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` to rotation vectors ``(..., 3)`` with angle in [0, pi]."""
    q = qcanonical(qnormalize(q))
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    k = np.where(s > 1e-8, angle / np.maximum(s, 1e-12), 2.0)
    return q[..., 1:] * k


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` to rotation matrices ``(..., 3, 3)``."""
    q = qnormalize(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` to unit quaternions ``(..., 4)`` with ``w >= 0``.

    Uses the numerically stable branch per element (largest diagonal term).
    """
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cands = np.stack(
        [
            np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22, m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], -1),
        ],
        axis=-2,
    )
    best = np.argmax(np.stack([trace, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    return qcanonical(qnormalize(q))


_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def quat_from_euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles in degrees ``(..., 3)`` to quaternions, BVH style.

    ``order`` names the axes as the channels appear (e.g. ``"ZXY"``): the rotation is
    ``R = R_order[0] @ R_order[1] @ R_order[2]``, each angle taken from the matching column.
    """
    angles = np.radians(np.asarray(angles_deg, dtype=np.float64))
    q = qidentity(angles.shape[:-1])
    for i, axis in enumerate(order.upper()):
        q = qmul(q, quat_from_axis_angle(angles[..., i : i + 1] * _AXES[axis]))
    return q


def euler_from_quat(q: np.ndarray, order: str) -> np.ndarray:
    """Quaternions ``(..., 4)`` to intrinsic Euler angles in degrees for ``order`` (inverse of
    :func:`quat_from_euler`). Angles are unwrapped nowhere; gimbal lock picks the third angle 0."""
    m = matrix_from_quat(q)
    idx = {"X": 0, "Y": 1, "Z": 2}
    i, j, k = (idx[a] for a in order.upper())
    # sign of the permutation (i, j, k) decides the signs in the decomposition
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    sin_b = np.clip(sign * m[..., i, k], -1.0, 1.0)
    b = np.arcsin(sin_b)
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    locked = np.abs(sin_b) > 1.0 - 1e-9
    a_locked = np.arctan2(sign * m[..., k, j], m[..., j, j])
    a = np.where(locked, a_locked, a)
    c = np.where(locked, 0.0, c)
    return np.degrees(np.stack([a, b, c], axis=-1))


def quat_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking direction ``u`` onto direction ``v`` (``(..., 3)`` each)."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), _EPS)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), _EPS)
    d = np.sum(u * v, axis=-1, keepdims=True)
    c = np.cross(u, v)
    q = np.concatenate([1.0 + d, c], axis=-1)
    # opposite vectors: rotate pi about any axis perpendicular to u
    opposite = (d[..., 0] < -1.0 + 1e-9)
    if np.any(opposite):
        alt = np.cross(u, np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(alt, axis=-1) < 1e-6
        alt = np.where(small[..., None], np.cross(u, np.array([0.0, 1.0, 0.0])), alt)
        q = np.where(opposite[..., None], np.concatenate([np.zeros_like(d), alt], axis=-1), q)
    return qnormalize(q)


def quat_from_frames(src_a: np.ndarray, src_b: np.ndarray, dst_a: np.ndarray, dst_b: np.ndarray) -> np.ndarray:
    """Rotation taking the frame spanned by ``(src_a, src_b)`` onto that of ``(dst_a, dst_b)``.

    ``a`` is matched exactly; ``b`` is matched as well as ``a`` allows (its component
    perpendicular to ``a``). All arguments ``(..., 3)``.
    """
    src = frame_basis(src_a, src_b)
    dst = frame_basis(dst_a, dst_b)
    return quat_from_matrix(dst @ np.swapaxes(src, -1, -2))


def frame_basis(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``(..., 3, 3)`` (columns) with the first axis along ``a`` and the second
    in the plane of ``a`` and ``b``; ``a, b (..., 3)``."""
    a = np.asarray(a, dtype=np.float64)
    e1 = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), _EPS)
    e3 = np.cross(e1, np.asarray(b, dtype=np.float64))
    e3 = e3 / np.maximum(np.linalg.norm(e3, axis=-1, keepdims=True), _EPS)
    e2 = np.cross(e3, e1)
    return np.stack([e1, e2, e3], axis=-1)


def sixd_from_quat(q: np.ndarray) -> np.ndarray:
    """Continuous 6D rotation representation (Zhou et al. 2019): the first two matrix columns,
    ``(..., 4)`` -> ``(..., 6)``."""
    m = matrix_from_quat(q)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def quat_from_sixd(d6: np.ndarray) -> np.ndarray:
    """Inverse of :func:`sixd_from_quat` by Gram-Schmidt, ``(..., 6)`` -> ``(..., 4)``."""
    d6 = np.asarray(d6, dtype=np.float64)
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = a1 / np.maximum(np.linalg.norm(a1, axis=-1, keepdims=True), _EPS)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.maximum(np.linalg.norm(a2, axis=-1, keepdims=True), _EPS)
    b3 = np.cross(b1, b2)
    return quat_from_matrix(np.stack([b1, b2, b3], axis=-1))


def yaw_quat(angle: np.ndarray | float) -> np.ndarray:
    """Rotations about world +Z (up) by ``angle`` radians, ``(...)`` -> ``(..., 4)``."""
    angle = np.asarray(angle, dtype=np.float64)
    z = np.zeros_like(angle)
    return np.stack([np.cos(angle / 2), z, z, np.sin(angle / 2)], axis=-1)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles (radians) wrapped into ``[-pi, pi)``."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi
