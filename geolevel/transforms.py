"""Rigid transforms: ``(4, 4)`` float64 matrices on column vectors, named ``<to>_from_<from>``.

Examples
--------
>>> import numpy as np
>>> camera_from_world = rigid(rotation_about([0, 0, 1], np.pi / 2), [0, 0, 1])
>>> apply(camera_from_world, np.array([[1.0, 0, 0]])).round(12)
array([[0., 1., 1.]])
>>> np.allclose(invert(camera_from_world) @ camera_from_world, np.eye(4))
True
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .tolerances import NORM_EPS, RIGID_ATOL
from .validate import as_direction, as_matrix, as_points

#: The last row of every rigid transform.
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def as_rigid(name: str, value) -> np.ndarray:
    """``value`` checked to be a rigid ``(4, 4)`` transform (rotation + translation), a copy.

    Raises
    ------
    ShapeError, InputError
        Wrong shape, non-finite entries, a rotation that is not orthonormal with det +1, or a
        last row other than ``[0, 0, 0, 1]``.

    Examples
    --------
    >>> as_rigid("camera_from_container", np.diag([2.0, 1, 1, 1]))
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `camera_from_container` must be rigid: |R^T R - I| = 3 > 1e-06
    """
    T = as_matrix(name, value, (4, 4))
    # The entries are finite (as_matrix): a plain max is np.allclose(..., rtol=0) at a tenth of its cost.
    if float(np.abs(T[3] - _LAST_ROW).max()) > RIGID_ATOL:
        raise InputError(f"`{name}` must have last row [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > RIGID_ATOL:
        raise InputError(f"`{name}` must be rigid: |R^T R - I| = {err:.3g} > {RIGID_ATOL:g}")
    det = float(np.linalg.det(R))
    if det < 0:
        raise InputError(f"`{name}` must be a proper rotation (det +1), got a reflection (det {det:.3g})")
    return T


def rigid(rotation, translation) -> np.ndarray:
    """A ``(4, 4)`` transform from a ``(3, 3)`` rotation and a ``(3,)`` translation.

    Examples
    --------
    >>> rigid(np.eye(3), [1, 2, 3])[:3, 3]
    array([1., 2., 3.])
    """
    R = as_matrix("rotation", rotation, (3, 3))
    t = as_matrix("translation", translation, (3,))
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return as_rigid("rigid(rotation, translation)", T)


def invert(transform) -> np.ndarray:
    """Inverse of a rigid transform, computed as ``[R^T, -R^T t]``.

    Examples
    --------
    >>> invert(rigid(np.eye(3), [1, 0, 0]))[:3, 3] + 0.0
    array([-1.,  0.,  0.])
    """
    T = as_rigid("transform", transform)
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def apply(transform, points) -> np.ndarray:
    """Apply a ``(4, 4)`` transform to ``(N, 3)`` points; returns a new ``(N, 3)`` array.

    Examples
    --------
    >>> apply(np.eye(4), np.zeros((0, 3))).shape
    (0, 3)
    """
    T = as_matrix("transform", transform, (4, 4))
    P = as_points("points", points, 3)
    return P @ T[:3, :3].T + T[:3, 3]


def rotate(transform, vectors) -> np.ndarray:
    """Apply only the rotation of a transform to ``(N, 3)`` direction vectors.

    Examples
    --------
    >>> rotate(rigid(np.eye(3), [5, 5, 5]), [[0, 0, 1]])
    array([[0., 0., 1.]])
    """
    T = as_matrix("transform", transform, (4, 4))
    V = as_points("vectors", vectors, 3)
    return V @ T[:3, :3].T


def rotation_about(axis, angle: float) -> np.ndarray:
    """``(3, 3)`` rotation by ``angle`` radians about ``axis`` (Rodrigues), right-handed.

    Examples
    --------
    >>> (rotation_about([0, 0, 1], np.pi / 2) @ [1, 0, 0]).round(12) + 0.0
    array([0., 1., 0.])
    """
    k = as_direction("axis", axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * (Kx @ Kx)


def rotation_between(a, b) -> np.ndarray:
    """The smallest ``(3, 3)`` rotation taking direction ``a`` to direction ``b``.

    Examples
    --------
    >>> np.allclose(rotation_between([0, 0, 1], [1, 0, 0]) @ [0, 0, 1], [1, 0, 0])
    True
    """
    a = as_direction("a", a)
    b = as_direction("b", b)
    v = np.cross(a, b)
    s = float(np.linalg.norm(v))
    c = float(np.dot(a, b))
    if s < NORM_EPS:
        if c > 0:
            return np.eye(3)
        # Opposite: rotate by pi about any axis perpendicular to a.
        helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        return rotation_about(np.cross(a, helper), np.pi)
    return rotation_about(v, float(np.arctan2(s, c)))


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``world_from_camera`` of an OpenCV camera at ``eye`` looking at ``target``.

    The image's "up" (-y of the camera) is as close to the world ``up`` as possible.

    Parameters
    ----------
    eye, target : (3,) array_like
        Camera centre and a point on the optical axis, in the world frame.
    up : (3,) array_like
        World direction that should appear upward in the image.

    Examples
    --------
    >>> T = look_at([0, -1, 0], [0, 0, 0])
    >>> T[:3, 2].round(12)  # optical axis along +y of the world
    array([0., 1., 0.])
    >>> T[:3, 1].round(12)  # image down is world -z
    array([ 0.,  0., -1.])
    """
    eye = as_matrix("eye", eye, (3,))
    target = as_matrix("target", target, (3,))
    z = target - eye
    if np.linalg.norm(z) < NORM_EPS:
        raise InputError("`eye` and `target` must differ")
    z = z / np.linalg.norm(z)
    up_v = as_direction("up", up)
    x = np.cross(-up_v, z)
    if np.linalg.norm(x) < NORM_EPS:
        raise InputError("`up` must not be parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def angle_between(a, b) -> float:
    """Angle in radians between two non-zero ``(3,)`` vectors, accurate near 0 and pi.

    Examples
    --------
    >>> round(angle_between([1, 0, 0], [0, 1, 0]), 12)
    1.570796326795
    """
    a = as_direction("a", a)
    b = as_direction("b", b)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))
