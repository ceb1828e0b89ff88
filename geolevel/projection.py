"""Posed containers in the image: projected contact lines, their front half, silhouettes, rays through the wall.

The contact line that DTLD annotates and scores is the front half of the liquid surface's
boundary, the one nearer the camera, ordered left to right. `front_half` splits a projected
closed loop at its two extreme points across the image of "up" and keeps the nearer arc.

Examples
--------
>>> import numpy as np
>>> from geolevel import Camera
>>> from geolevel.container import cylinder
>>> from geolevel.transforms import look_at, invert
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> camera_from_container = invert(look_at([0, -0.4, 0.25], [0, 0, 0.04]))
>>> line = contact_line_in_image(cam, camera_from_container, beaker, 0.04, n=64)
>>> len(line.xy) in (31, 32, 33), bool(np.all(np.diff(line.xy[:, 0]) > 0))
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .container import TOP, Container
from .errors import InputError
from .physics import refract
from .tolerances import RASTER_MAX_PX, RAY_T_MIN_M
from .transforms import apply, as_rigid, invert
from .validate import as_direction, as_points, as_scalar

#: A ray enters through the opening when it meets the cavity within this (m) of where it meets
#: the outer solid: the open top is shared by both, anywhere else glass lies between them.
OPENING_TOL_M = 1e-9


@dataclass(frozen=True)
class ImageCurve:
    """A curve of the container seen in the image.

    Attributes
    ----------
    xy : (N, 2) float64 array
        Pixels, left to right for a front half.
    points_in_camera : (N, 3) float64 array
        The 3D points (m) that project to ``xy``.
    parts : (N,) int64 array
        SIDE, BOTTOM or TOP of the cavity at each point.
    """

    xy: np.ndarray
    points_in_camera: np.ndarray
    parts: np.ndarray


def front_half(xy_in_image, points_in_camera, up_in_camera, parts=None) -> ImageCurve:
    """The arc of a projected closed loop nearer the camera, ordered left to right.

    The loop is split at its two extreme points along the image direction perpendicular to the
    image of ``up``; of the two arcs, the one with the smaller mean depth is the front.

    Parameters
    ----------
    xy_in_image : (N, 2) float64 array
        The projected loop, in loop order.
    points_in_camera : (N, 3) float64 array
        The loop in the camera frame (m).
    up_in_camera : (3,) array
        Unit up in the camera frame.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    >>> P = np.stack([np.cos(t), 0.5 * np.ones(8), 5 + np.sin(t)], axis=1)
    >>> xy = P[:, :2] / P[:, 2:] * 100 + 50
    >>> bool(front_half(xy, P, [0, -1, 0]).points_in_camera[:, 2].max() <= 5.0)
    True
    """
    xy = as_points("xy_in_image", xy_in_image, 2)
    P = as_points("points_in_camera", points_in_camera, 3)
    if len(xy) != len(P):
        raise ValueError(f"`xy_in_image` and `points_in_camera` must have the same length, got {len(xy)} and {len(P)}")
    labels = np.zeros(len(P), dtype=np.int64) if parts is None else np.asarray(parts, dtype=np.int64)
    if len(P) < 3:
        return ImageCurve(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    up = as_direction("up_in_camera", up_in_camera)
    c = P.mean(axis=0)
    # Image direction of up at the loop's centre, by projecting a short step along it.
    step = 1e-3 * max(float(np.linalg.norm(c)), 1e-3)
    a = _proj(c, step * up)
    b = np.array([-a[1], a[0]]) if np.linalg.norm(a) > 0 else np.array([1.0, 0.0])
    s = (xy - xy.mean(axis=0)) @ b
    i0, i1 = int(np.argmin(s)), int(np.argmax(s))
    n = len(P)
    arc1 = np.arange(i0, i0 + ((i1 - i0) % n) + 1) % n
    arc2 = np.arange(i1, i1 + ((i0 - i1) % n) + 1) % n
    arc = arc1 if P[arc1, 2].mean() <= P[arc2, 2].mean() else arc2
    out_xy, out_P, out_l = xy[arc], P[arc], labels[arc]
    if out_xy[-1, 0] < out_xy[0, 0]:
        out_xy, out_P, out_l = out_xy[::-1], out_P[::-1], out_l[::-1]
    return ImageCurve(out_xy, out_P, out_l)


def _proj(p, d):
    """Image-plane direction (normalized coordinates) of a small step d at point p."""
    q = p + d
    return q[:2] / q[2] - p[:2] / p[2]


def contact_line_in_image(camera: Camera, camera_from_container, container: Container, height: float,
                          up_in_camera=None, n: int = 256) -> ImageCurve:
    """The front half of the contact curve at ``height``, by pinhole projection (no refraction).

    ``up_in_camera`` defaults to the container's +z axis (standing upright). Empty when there
    is no liquid surface.
    """
    T = as_rigid("camera_from_container", camera_from_container)
    up_c = T[:3, 2] if up_in_camera is None else as_direction("up_in_camera", up_in_camera)
    curve = container.contact_curve(height, T[:3, :3].T @ up_c, n=n)
    if curve.empty:
        return ImageCurve(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    P = apply(T, curve.points_in_container)
    xy = camera.project(P)
    keep = np.all(np.isfinite(xy), axis=1)
    return front_half(xy[keep], P[keep], up_c, curve.parts[keep])


def silhouette_polygon(camera: Camera, camera_from_container, container: Container, segments: int = 64) -> np.ndarray:
    """Convex hull ``(M, 2)`` of the projected outer mesh: the container's image outline.

    Exact for convex containers (all parametric kinds) up to the mesh's polygonization.
    Points behind the camera are dropped.
    """
    import cv2

    T = as_rigid("camera_from_container", camera_from_container)
    v, _ = container.outer_mesh(segments)
    xy = camera.project(apply(T, v))
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) < 3:
        return np.zeros((0, 2))
    hull = cv2.convexHull(xy.astype(np.float32)).reshape(-1, 2)
    return hull.astype(np.float64)


def through_wall(camera: Camera, camera_from_container, container: Container, xy_in_image, wall_ior: float) -> np.ndarray:
    """Where the rays of pixels ``xy_in_image``, refracted by the wall, meet the inner wall: ``(N, 3)`` (m, container frame).

    Each ray meets the outer surface, bends by Snell's law into the glass (index ``wall_ior``)
    and goes on to the cavity; the point where it enters the cavity is returned. Only the
    opening is air: a ray that enters the outer solid where it enters the cavity (through the
    opening, no glass between) goes on straight to where it meets the cavity's wall or bottom
    from inside; a ray into the rim's glass or a closed container's top wall is bent like one
    into a side wall. NaN where a ray misses the container or its refracted ray misses the cavity.

    Parameters
    ----------
    camera : Camera
    camera_from_container : (4, 4) array
        The container's pose.
    container : Container
    xy_in_image : (N, 2) array
        Pixels.
    wall_ior : float
        Refractive index of the wall, >= 1 (`geolevel.physics.wall_ior`).

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> T = invert(look_at([0, -0.3, 0.3], [0, 0, 0.05]))
    >>> xy = cam.project((T @ [0, -0.035, 0.04, 1])[None, :3])   # the outer wall's front point at 40 mm
    >>> p = through_wall(cam, T, c, xy, 1.5)[0]
    >>> round(float(p[2]) * 1e3, 2), round(float(np.hypot(p[0], p[1])) * 1e3, 2)   # 1.06 mm lower, on the inner wall
    (38.94, 33.0)
    """
    T = as_rigid("camera_from_container", camera_from_container)
    xy = as_points("xy_in_image", xy_in_image, 2)
    if not as_scalar("wall_ior", wall_ior) >= 1.0:
        raise InputError(f"`wall_ior` must be a refractive index >= 1, got {wall_ior!r}")
    Tinv = invert(T)
    d = camera.rays(xy) @ Tinv[:3, :3].T
    o = np.broadcast_to(Tinv[:3, 3], d.shape).copy()
    outer = container.intersect_outer(o, d)
    out = np.full_like(d, np.nan)
    ok = outer.hit & (outer.t_near > 0)
    if not np.any(ok):
        return out
    idx = np.flatnonzero(ok)
    # The opening: a ray into the outer solid's top that enters the cavity right there.
    glass = np.ones(len(idx), dtype=bool)
    top = np.flatnonzero(outer.parts[idx] == TOP)
    if len(top):
        straight = container.intersect_inner(o[idx[top]], d[idx[top]])
        glass[top] = ~(straight.hit & (np.abs(straight.t_near - outer.t_near[idx[top]]) <= OPENING_TOL_M))
    td = d[idx].copy()
    # The outward normal faces the incoming ray.
    td[glass] = refract(d[idx][glass], outer.normals[idx][glass], 1.0 / wall_ior)
    good = np.all(np.isfinite(td), axis=1)
    idx, td = idx[good], td[good]
    start = outer.points[idx] + RAY_T_MIN_M * td
    inner = container.intersect_inner(start, td)
    # Through the glass the ray enters the cavity; through the opening it starts inside and
    # meets the wall (or the bottom) where it leaves: `RayHits.points` is the first ahead.
    out[idx[inner.hit]] = inner.points[inner.hit]
    return out


def clip_polygon(xy, box) -> np.ndarray:
    """The part of a polygon inside the rectangle ``box`` = ``(x0, y0, x1, y1)`` (pixels), as a polygon.

    Sutherland-Hodgman against the four sides: exact for any polygon against a convex window, so
    a polygon reaching far outside the image (an occluder's outline from a pose far off, a
    prediction in other units) rasterises inside the window as it would whole, without its
    coordinates overflowing a fixed-point cast. ``(0, 2)`` when nothing is inside.

    Examples
    --------
    >>> clip_polygon([[-1e12, 0.0], [5.0, 0.0], [5.0, 4.0]], (0, 0, 10, 10)).round(6).tolist()
    [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]]
    >>> clip_polygon([[20.0, 20.0], [30.0, 20.0], [30.0, 30.0]], (0, 0, 10, 10)).shape
    (0, 2)
    >>> sliver = [[1e300, 0.0], [-1e300, 1.0], [-1e300, -1.0]]
    >>> clip_polygon(sliver, (-10, -10, 10, 10)).round(6).tolist()
    [[10.0, 0.5], [-10.0, 0.5], [-10.0, -0.5], [10.0, -0.5]]
    """
    p = as_points("xy", xy, 2)
    x0, y0, x1, y1 = (float(v) for v in box)
    # Each side as (axis, bound, keep the side where coordinate >= bound (+1) or <= bound (-1)).
    for axis, bound, sign in ((0, x0, 1.0), (0, x1, -1.0), (1, y0, 1.0), (1, y1, -1.0)):
        if len(p) == 0:
            break
        # Halved: differences of huge coordinates (1e300 px) must not overflow.
        d = sign * (0.5 * p[:, axis] - 0.5 * bound)  # >= 0 inside
        q, dq = np.roll(p, -1, axis=0), np.roll(d, -1)
        inside, nxt_in = d >= 0, dq >= 0
        cross = inside != nxt_in
        t = np.where(cross, d / np.where(cross, d - dq, 1.0), 0.0)
        hit = (1.0 - t)[:, None] * p + t[:, None] * q
        hit[:, axis] = bound  # on the side exactly
        # Per edge p -> q: keep p if inside; add the crossing if the edge crosses the side.
        out = np.empty((2 * len(p), 2))
        keep = np.zeros(2 * len(p), dtype=bool)
        out[0::2], keep[0::2] = p, inside
        out[1::2], keep[1::2] = hit, cross
        p = out[keep]
    return p.reshape(-1, 2)


def drawable_polygon(xy, box) -> np.ndarray:
    """``xy`` as it is when OpenCV can draw it (all within `RASTER_MAX_PX`), else clipped to ``box``.

    Examples
    --------
    >>> drawable_polygon([[0.0, 0.0], [5.0, 0.0], [5.0, 4.0]], (0, 0, 2, 2)).tolist()   # small: as it is
    [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0]]
    >>> drawable_polygon([[-1e9, 0.0], [5.0, 0.0], [5.0, 4.0]], (0, 0, 10, 10)).round(3).tolist()
    [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]]
    """
    p = np.asarray(xy, dtype=np.float64)
    return p if len(p) == 0 or np.abs(p).max() <= RASTER_MAX_PX else clip_polygon(p, box)
