"""The tapered-cylinder glass and its five SPILL keypoints, in closed form (numpy or CasADi).

A glass stands on the support plane. Its container frame (`geolevel.conventions`) has its
origin at the centre of the outer bottom and +z up the axis. Its outer surface is a frustum:
radius ``r0`` at the bottom, ``r1`` at the rim, height ``h``; the taper is the wall's angle to
the axis, ``atan((r1 - r0) / h)``, positive when the glass widens upward.

The five keypoints, SPILL's channel order (`KEYPOINT_NAMES`), are defined from the camera
centre ``c`` seen in the container frame. ``X`` is the horizontal unit vector from the axis
toward the camera (SPILL's local X); ``right`` is ``(-X) x z``, the image's right for a
camera above the plane looking at the glass:

``bottom_front``
    ``r0 X``: the base circle's point nearest the camera (on the image of the axis).
``top_front``
    ``r1 X + h z``: the same on the rim.
``top_left``, ``top_right``
    The rim points where the silhouette's side lines touch the rim ellipse: the rim points
    whose tangent plane of the frustum holds the camera centre, ``r1 (cos b X -+ sin b right) + h z``
    with ``cos b = (r1 + tan(taper) (c_z - h)) / |c_xy|``.
``fluid_level``
    ``r(z) X + z z``: the front point of the liquid's contact line with the inner wall at
    height ``z`` above the outer bottom, ``r(z)`` the inner radius there.

The same formulas serve the ground truth (numpy) and the lifting (CasADi symbols): `keypoints_3d`
takes the array module as an argument.

Examples
--------
>>> import numpy as np
>>> P = keypoints_3d(np.array([0.0, -0.5, 0.3]), 0.03, 0.04, 0.1, 0.05, 0.002)
>>> P.shape, P[0].round(6).tolist(), P[1].round(6).tolist()
((5, 3), [0.0, -0.03, 0.0], [0.0, -0.04, 0.1])
>>> bool(P[3, 0] > 0 > P[2, 0])                     # top_right is on the image's right
True
"""

from __future__ import annotations

import math

import numpy as np

#: SPILL's keypoints in its heatmap channel order.
KEYPOINT_NAMES = ("bottom_front", "top_front", "top_left", "top_right", "fluid_level")


class _Numpy:
    """The handful of array operations `keypoints_3d` needs, for numpy."""

    sqrt, cos, sin, arccos, tan = np.sqrt, np.cos, np.sin, np.arccos, np.tan

    @staticmethod
    def stack(rows):
        return np.array([[float(v) for v in r] for r in rows])

    @staticmethod
    def fmin(a, b):
        return np.minimum(a, b)


NUMPY = _Numpy()


def casadi_ops():
    """The operations of `keypoints_3d` for CasADi symbols (imports casadi)."""
    import casadi as ca

    class _Casadi:
        sqrt, cos, sin = staticmethod(ca.sqrt), staticmethod(ca.cos), staticmethod(ca.sin)
        arccos, tan = staticmethod(ca.acos), staticmethod(ca.tan)

        @staticmethod
        def stack(rows):
            return ca.vertcat(*[ca.horzcat(*r) for r in rows])

        @staticmethod
        def fmin(a, b):
            return ca.fmin(a, b)

    return _Casadi()


def tangent_angle(c, r1, h, tan_taper, ops=NUMPY):
    """Angle ``b`` (rad) between ``X`` and the rim's silhouette points, seen from the axis.

    ``cos b = (r1 + tan_taper (c_z - h)) / |c_xy|``, clipped below 1 (a camera inside the
    cone has no silhouette; the caller rejects that case).

    Examples
    --------
    >>> round(float(tangent_angle(np.array([0.0, -0.5, 0.3]), 0.04, 0.1, 0.0)), 6)
    1.490711
    """
    rho = ops.sqrt(c[0] * c[0] + c[1] * c[1])
    cosb = ops.fmin((r1 + tan_taper * (c[2] - h)) / rho, 0.999999)
    return ops.arccos(cosb)


def keypoints_3d(c, r0, r1, h, z_contact, wall, ops=NUMPY):
    """The five keypoints ``(5, 3)`` in the container frame (m), `KEYPOINT_NAMES` order.

    Parameters
    ----------
    c : (3,) array
        Camera centre in the container frame (m); it must not be above the axis (``|c_xy| > r1``).
    r0, r1, h : float
        Outer radius at the bottom and at the rim, outer height (m).
    z_contact : float
        Height (m) above the outer bottom of the visible liquid line at the wall.
    wall : float
        Wall thickness (m), normal to the wall.
    ops : namespace
        ``NUMPY`` (default) or `casadi_ops()`.

    Examples
    --------
    >>> keypoints_3d(np.array([0.5, 0.0, 0.2]), 0.03, 0.03, 0.1, 0.05, 0.002)[4].round(6).tolist()
    [0.028, 0.0, 0.05]
    """
    rho = ops.sqrt(c[0] * c[0] + c[1] * c[1])
    xx, xy = c[0] / rho, c[1] / rho
    rx, ry = -xy, xx  # (-X) x z: the image's right for a camera looking at the glass from above
    t = (r1 - r0) / h
    b = tangent_angle(c, r1, h, t, ops)
    cb, sb = ops.cos(b), ops.sin(b)
    r_in = r0 + z_contact * t - wall * ops.sqrt(1 + t * t)
    return ops.stack([
        [r0 * xx, r0 * xy, 0 * h],
        [r1 * xx, r1 * xy, h],
        [r1 * (cb * xx - sb * rx), r1 * (cb * xy - sb * ry), h],
        [r1 * (cb * xx + sb * rx), r1 * (cb * xy + sb * ry), h],
        [r_in * xx, r_in * xy, z_contact],
    ])


def taper_of(r0: float, r1: float, h: float) -> float:
    """The wall's angle to the axis (rad), positive when the glass widens upward.

    Examples
    --------
    >>> round(math.degrees(taper_of(0.03, 0.04, 0.1)), 4)
    5.7106
    """
    return math.atan2(r1 - r0, h)


def spill_keypoints(camera, camera_from_container, r0: float, r1: float, h: float, z_contact: float, wall: float) -> np.ndarray:
    """The five keypoints of a posed glass in the image, ``(5, 2)`` pixels (`KEYPOINT_NAMES` order).

    Parameters
    ----------
    camera : Camera
    camera_from_container : (4, 4) array
        Pose (m) of an upright glass: its +z must be the support plane's normal.
    r0, r1, h, z_contact, wall : float
        As in `keypoints_3d` (m).

    Examples
    --------
    >>> from geolevel import Camera
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> T = invert(look_at([0, -0.4, 0.25], [0, 0, 0.05]))
    >>> xy = spill_keypoints(cam, T, 0.03, 0.04, 0.1, 0.05, 0.002)
    >>> bool(xy[0, 1] > xy[4, 1] > xy[1, 1]), bool(xy[2, 0] < xy[1, 0] < xy[3, 0])
    (True, True)
    """
    from ..transforms import apply, as_rigid, invert

    T = as_rigid("camera_from_container", camera_from_container)
    c = invert(T)[:3, 3]
    P = keypoints_3d(c, r0, r1, h, z_contact, wall)
    return camera.project(apply(T, P))


def outline_points(camera, camera_from_container, r0: float, r1: float, h: float, n: int = 32):
    """Image points ``(rim, base_front, sides)`` of a posed glass's outline, each ``(M, 2)`` pixels.

    ``rim``: ``n`` points around the rim circle; ``base_front``: ``n // 2`` points on the base
    circle's half nearer the camera; ``sides``: ``n // 2`` points on each silhouette generator
    (the straight lines of the frustum through the `keypoints_3d` rim-side points). What an edge
    detector would find on a clean image; the tests and the examples use them as evidence.

    Examples
    --------
    >>> from geolevel import Camera
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> T = invert(look_at([0, -0.4, 0.25], [0, 0, 0.05]))
    >>> rim, base, sides = outline_points(cam, T, 0.03, 0.04, 0.1)
    >>> rim.shape, base.shape, sides.shape
    ((32, 2), (16, 2), (32, 2))
    """
    from ..transforms import apply, as_rigid, invert

    T = as_rigid("camera_from_container", camera_from_container)
    c = invert(T)[:3, 3]
    psi = math.atan2(c[1], c[0])
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.stack([r1 * np.cos(a), r1 * np.sin(a), np.full(n, h)], axis=1)
    m = n // 2
    af = psi + np.linspace(-0.45 * np.pi, 0.45 * np.pi, m)
    base = np.stack([r0 * np.cos(af), r0 * np.sin(af), np.zeros(m)], axis=1)
    b = float(tangent_angle(c, r1, h, (r1 - r0) / h))
    s = np.linspace(0.02, 0.98, m)
    sides = []
    for phi in (psi - b, psi + b):
        u = np.array([math.cos(phi), math.sin(phi)])
        r = r0 + s * (r1 - r0)
        sides.append(np.stack([r * u[0], r * u[1], s * h], axis=1))
    return tuple(camera.project(apply(T, P)) for P in (rim, base, np.concatenate(sides)))
