"""Rotation and rigid-transform maths shared by every part of the project.

Conventions (docs/architecture.md): quaternions are ``(w, x, y, z)``, unit norm, and
act on column vectors in a right-handed, z-up world. Every function is
vectorised over leading dimensions (``(..., 4)``, ``(..., 3)``) and works on
NumPy arrays of float32 or float64. Converters to and from other conventions
(``xyzw`` from SciPy/InterMimic, exponential maps) say so in their names.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.floating]

__all__ = [
    "quat_from_xyzw",
    "quat_to_xyzw",
    "quat_normalize",
    "quat_conj",
    "quat_mul",
    "quat_rotate",
    "quat_to_mat",
    "mat_to_quat",
    "quat_from_axis_angle",
    "quat_to_axis_angle",
    "quat_angle",
    "quat_slerp",
    "quat_yaw",
    "quat_from_yaw",
    "wrap_angle",
    "quat_canonical",
    "quat_continuous",
    "quat_error",
    "quat_from_rpy",
    "quat_between",
    "mat_between",
    "mat_from_yaw",
    "skew",
    "so3_left_jacobian_inv",
]


def _arr(q: ArrayLike) -> Array:
    a = np.asarray(q)
    if not np.issubdtype(a.dtype, np.floating):
        a = a.astype(np.float64)
    return a


def quat_from_xyzw(q_xyzw: ArrayLike) -> Array:
    """Reorder ``(x, y, z, w)`` quaternions (SciPy, InterMimic .pt) to ``(w, x, y, z)``."""
    q = _arr(q_xyzw)
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def quat_to_xyzw(q_wxyz: ArrayLike) -> Array:
    """Reorder ``(w, x, y, z)`` quaternions to ``(x, y, z, w)`` (SciPy)."""
    q = _arr(q_wxyz)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def quat_normalize(q: ArrayLike) -> Array:
    """Unit-normalise quaternions; raises on zero-norm input."""
    q = _arr(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("zero-norm quaternion cannot be normalised")
    return q / n


def quat_canonical(q: ArrayLike) -> Array:
    """Pick the representative with ``w >= 0`` (q and -q are the same rotation)."""
    q = _arr(q)
    return np.where(q[..., :1] < 0, -q, q)


def quat_continuous(q: ArrayLike) -> Array:
    """Flip signs along time (axis 0) so that consecutive quaternions have a non-negative dot product.

    ``q`` is ``(T, ..., 4)``; frame 0 keeps its sign. Each frame is the same rotation as before
    (q and -q are one rotation), and the sequence no longer jumps between the two covers.
    """
    q = _arr(q)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([np.zeros((1,) + dots.shape[1:], dtype=bool), dots < 0], axis=0)
    sign = np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)
    return q * sign[..., None]


def quat_conj(q: ArrayLike) -> Array:
    """Conjugate (the inverse for unit quaternions)."""
    q = _arr(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def quat_mul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``)."""
    a, b = _arr(a), _arr(b)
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


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``."""
    q, v = _arr(q), _arr(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_mat(q: ArrayLike) -> Array:
    """Unit quaternions ``(..., 4)`` to rotation matrices ``(..., 3, 3)``."""
    q = _arr(q)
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


def mat_to_quat(m: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` to unit quaternions with ``w >= 0``.

    Uses the numerically stable branch on the largest diagonal term.
    """
    m = _arr(m)
    shape = m.shape[:-2]
    r = m.reshape(-1, 3, 3)
    out = np.empty((r.shape[0], 4), dtype=r.dtype)
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    d = np.stack([r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=-1)
    case = np.where(tr > d.max(axis=-1), 3, d.argmax(axis=-1))
    # case 3: w largest
    i = case == 3
    s = np.sqrt(np.maximum(tr[i] + 1.0, 1e-300)) * 2.0
    out[i] = np.stack(
        [0.25 * s, (r[i, 2, 1] - r[i, 1, 2]) / s, (r[i, 0, 2] - r[i, 2, 0]) / s, (r[i, 1, 0] - r[i, 0, 1]) / s],
        axis=-1,
    )
    for k, (a, b, c) in enumerate([(0, 1, 2), (1, 2, 0), (2, 0, 1)]):
        i = case == k
        if not np.any(i):
            continue
        s = np.sqrt(np.maximum(1.0 + r[i, a, a] - r[i, b, b] - r[i, c, c], 1e-300)) * 2.0
        q = np.empty((int(i.sum()), 4), dtype=r.dtype)
        q[:, 0] = (r[i, c, b] - r[i, b, c]) / s
        q[:, 1 + a] = 0.25 * s
        q[:, 1 + b] = (r[i, b, a] + r[i, a, b]) / s
        q[:, 1 + c] = (r[i, c, a] + r[i, a, c]) / s
        out[i] = q
    out = quat_canonical(out / np.linalg.norm(out, axis=-1, keepdims=True))
    return out.reshape(shape + (4,))


def quat_from_axis_angle(rotvec: ArrayLike) -> Array:
    """Exponential map: rotation vectors ``(..., 3)`` (axis · angle, rad) to quaternions."""
    v = _arr(rotvec)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle with its Taylor expansion near zero
    small = angle < 1e-8
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half), v * k], axis=-1)


def quat_to_axis_angle(q: ArrayLike) -> Array:
    """Logarithm map: unit quaternions to rotation vectors with angle in [0, π]."""
    q = quat_canonical(q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-8
    k = np.where(small, 2.0, angle / np.where(small, 1.0, s))
    return v * k


def quat_angle(a: ArrayLike, b: ArrayLike | None = None) -> Array:
    """Geodesic angle (rad, in [0, π]) of ``a`` or, with ``b``, between ``a`` and ``b``."""
    a = _arr(a)
    d = a if b is None else quat_mul(quat_conj(a), _arr(b))
    w = np.clip(np.abs(d[..., 0]) / np.linalg.norm(d, axis=-1), 0.0, 1.0)
    return 2.0 * np.arccos(w)


def quat_slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Spherical linear interpolation from ``a`` (t=0) to ``b`` (t=1), shortest arc."""
    a, b = _arr(a), _arr(b)
    t = _arr(t)[..., None] if np.ndim(t) else _arr(t)
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    close = dot > 0.9995
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    sin = np.where(close, 1.0, sin)
    wa = np.where(close, 1.0 - t, np.sin((1.0 - t) * theta) / sin)
    wb = np.where(close, t, np.sin(t * theta) / sin)
    return quat_normalize(wa * a + wb * b)


def quat_yaw(q: ArrayLike) -> Array:
    """Heading angle (rad) about world z of the rotated x axis."""
    x = quat_rotate(q, np.array([1.0, 0.0, 0.0]))
    return np.arctan2(x[..., 1], x[..., 0])


def wrap_angle(a: ArrayLike) -> Array:
    """Angles ``a`` (rad) wrapped to ``[-pi, pi]``."""
    a = _arr(a)
    return np.arctan2(np.sin(a), np.cos(a))


def quat_from_yaw(yaw: ArrayLike) -> Array:
    """Quaternions of pure rotations by ``yaw`` (rad) about world z."""
    y = _arr(yaw)
    z = np.zeros_like(y)
    return np.stack([np.cos(y / 2), z, z, np.sin(y / 2)], axis=-1)


def quat_error(q: ArrayLike, target: ArrayLike) -> Array:
    """Rotation vectors ``(..., 3)`` (rad, world frame) of ``q ⊗ conj(target)``: the rotation taking
    ``target`` onto ``q``, with angle in [0, π]."""
    return quat_to_axis_angle(quat_mul(q, quat_conj(target)))


def quat_from_rpy(rpy: ArrayLike) -> Array:
    """URDF fixed-axis roll, pitch, yaw ``(..., 3)`` (rad) to quaternions: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    a = _arr(rpy)
    z = np.zeros_like(a[..., 0])
    qx = quat_from_axis_angle(np.stack([a[..., 0], z, z], axis=-1))
    qy = quat_from_axis_angle(np.stack([z, a[..., 1], z], axis=-1))
    qz = quat_from_axis_angle(np.stack([z, z, a[..., 2]], axis=-1))
    return quat_normalize(quat_mul(qz, quat_mul(qy, qx)))


def _perpendicular(a: Array) -> Array:
    """Unit vectors perpendicular to unit vectors ``a (..., 3)``: ``a × x``, or ``a × y`` where ``a`` is near x."""
    ref = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    p = np.cross(a, ref)
    return p / np.sqrt(np.vecdot(p, p))[..., None]


def quat_between(a: ArrayLike, b: ArrayLike) -> Array:
    """Shortest-arc quaternions taking directions ``a`` onto ``b`` (``(..., 3)``, any non-zero length).

    Parallel directions give the identity; antiparallel ones a half turn about an axis
    perpendicular to ``a`` (``a × x``, or ``a × y`` when ``a`` is near x).
    """
    a, b = _arr(a), _arr(b)
    a = a / np.sqrt(np.vecdot(a, a))[..., None]
    b = b / np.sqrt(np.vecdot(b, b))[..., None]
    axis = np.cross(a, b)
    s = np.sqrt(np.vecdot(axis, axis))
    c = np.vecdot(a, b)
    aligned = s < 1e-12
    safe = np.where(aligned, 1.0, s)
    q = quat_from_axis_angle(axis / safe[..., None] * np.arctan2(s, c)[..., None])
    half_turn = quat_from_axis_angle(_perpendicular(a) * np.pi)
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    return np.where(aligned[..., None], np.where((c > 0.0)[..., None], identity, half_turn), q)


def mat_between(a: ArrayLike, b: ArrayLike) -> Array:
    """Shortest-arc rotation matrices ``(..., 3, 3)`` taking unit directions ``a`` onto unit ``b`` (``(..., 3)``).

    Rodrigues' form ``I + K + K²/(1 + a·b)`` with ``K = skew(a × b)``; the inputs are used as given
    (not re-normalised). Parallel directions give the identity, antiparallel ones the half turn of
    :func:`quat_between`.
    """
    a, b = _arr(a), _arr(b)
    v = np.cross(a, b)
    c = np.vecdot(a, b)
    aligned = np.sqrt(np.vecdot(v, v)) < 1e-12
    K = skew(v)
    denom = np.where(aligned, 1.0, 1.0 + c)[..., None, None]
    R = np.eye(3) + K + K @ K / denom
    u = _perpendicular(a / np.sqrt(np.vecdot(a, a))[..., None])
    half_turn = 2.0 * u[..., :, None] * u[..., None, :] - np.eye(3)
    eye = np.broadcast_to(np.eye(3), R.shape)
    return np.where(aligned[..., None, None], np.where((c > 0.0)[..., None, None], eye, half_turn), R)


def mat_from_yaw(yaw: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of ``yaw`` (rad) about world z."""
    return quat_to_mat(quat_from_yaw(yaw))


def skew(v: ArrayLike) -> Array:
    """Skew-symmetric matrices ``(..., 3, 3)`` of vectors ``v (..., 3)``: ``skew(v) @ u == v × u``."""
    v = _arr(v)
    K = np.zeros(v.shape + (3,), dtype=v.dtype)
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return K


def so3_left_jacobian_inv(phi: ArrayLike) -> Array:
    """Inverse left Jacobians ``(..., 3, 3)`` of SO(3) at rotation vectors ``phi (..., 3)`` (rad).

    ``d log(exp(w) R) / dw`` at ``w = 0`` with ``phi = log R``: ``I - K/2 + c (phi phi^T - |phi|^2 I)``
    with ``K = skew(phi)`` and ``c = 1/th^2 - (1 + cos th) / (2 th sin th)`` (-> 1/12 at 0; ``1/th^2``
    where ``sin th`` vanishes, at ``th = π``).
    """
    phi = _arr(phi)
    shape = phi.shape[:-1]
    phi = phi.reshape(-1, 3)
    th2 = np.einsum("ni,ni->n", phi, phi)
    th = np.sqrt(th2)
    sn = np.sin(th)
    c = np.full(th.shape, 1.0 / 12.0)
    ok = (th2 > 1e-12) & (np.abs(sn) > 1e-9)
    c[ok] = 1.0 / th2[ok] - (1.0 + np.cos(th[ok])) / (2.0 * th[ok] * sn[ok])
    near_pi = (th2 > 1e-12) & ~ok
    c[near_pi] = 1.0 / th2[near_pi]
    out = c[:, None, None] * (phi[:, :, None] * phi[:, None, :])
    out -= 0.5 * skew(phi)
    diag = 1.0 - c * th2
    out[:, 0, 0] += diag
    out[:, 1, 1] += diag
    out[:, 2, 2] += diag
    return out.reshape(shape + (3, 3))
