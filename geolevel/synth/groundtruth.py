"""Analytic ground truth of a rendered scene, computed from geometry, never read off the render.

- the contact line seen through the wall: each 3D contact point on the inner wall is found in the
  image by solving for the pixel whose ray, refracted by Snell's law at the outer wall, meets the
  inner wall at that point (Gauss-Newton on the pixel, the pinhole projection as the start);
- DTLD's ``liquid_label`` points (four corners for boxes, sixteen points around round ones);
- masks (full and visible silhouettes, the visible liquid surface) and depth, by casting one ray
  per pixel against every solid of the scene.

Examples
--------
>>> import numpy as np
>>> from geolevel import Camera
>>> from geolevel.container import cylinder
>>> from geolevel.transforms import invert, look_at
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> T = invert(look_at([0, -0.35, 0.25], [0, 0, 0.04]))
>>> curve = beaker.contact_curve(0.04, n=64)
>>> P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
>>> i = int(np.argmin(P[:, 2]))  # the contact point nearest the camera
>>> seen = seen_through_wall(cam, T, beaker, curve.points_in_container[i:i + 1], wall_ior=1.5)
>>> pin = cam.project(P[i:i + 1])
>>> bool(0.05 < np.linalg.norm(seen - pin) < 5.0)   # refraction moves it by a pixel or so
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..container import Container
from ..projection import front_half, through_wall
from ..tolerances import NORM_EPS
from ..transforms import as_rigid, invert

#: Pixel step of the finite-difference Jacobian, and the Gauss-Newton stop (px).
_FD_STEP_PX = 1e-3
_GN_TOL_PX = 1e-6
_GN_ITERS = 20
#: A refracted-ray solution is accepted when its ray meets the wall within this distance (m).
_HIT_TOL_M = 1e-7


def seen_through_wall(camera: Camera, camera_from_container, container: Container, points_in_container, *, wall_ior: float):
    """Pixels ``(N, 2)`` where points on the inner wall are seen through the wall (NaN: not solved).

    The light from a point on the inner wall crosses the wall and refracts once at the outer
    surface (air on the camera side). The ray's pixel is solved by Gauss-Newton so that the
    refracted ray meets the inner wall at the point, to below 1e-6 px.

    Parameters
    ----------
    points_in_container : (N, 3) float64 array
        Points on the cavity's side wall (m, container frame), e.g. a contact curve's front half.
    wall_ior : float
        Refractive index of the wall (`geolevel.synth.materials.wall_ior`).
    """
    T = as_rigid("camera_from_container", camera_from_container)
    X = np.asarray(points_in_container, dtype=np.float64)
    q = camera.project(X @ T[:3, :3].T + T[:3, 3])
    active = np.all(np.isfinite(q), axis=1)
    for _ in range(_GN_ITERS):
        if not np.any(active):
            break
        qa = q[active]
        f0 = through_wall(camera, T, container, qa, wall_ior) - X[active]
        fx = through_wall(camera, T, container, qa + [_FD_STEP_PX, 0.0], wall_ior) - X[active]
        fy = through_wall(camera, T, container, qa + [0.0, _FD_STEP_PX], wall_ior) - X[active]
        J = np.stack([(fx - f0) / _FD_STEP_PX, (fy - f0) / _FD_STEP_PX], axis=2)  # (n, 3, 2)
        JtJ = np.einsum("nki,nkj->nij", J, J)
        Jtr = np.einsum("nki,nk->ni", J, f0)
        det = JtJ[:, 0, 0] * JtJ[:, 1, 1] - JtJ[:, 0, 1] ** 2
        finite = np.all(np.isfinite(f0), axis=1) & np.isfinite(det) & (np.abs(det) > 0)
        step = np.full_like(qa, np.nan)
        inv = np.zeros_like(JtJ)
        inv[finite, 0, 0] = JtJ[finite, 1, 1] / det[finite]
        inv[finite, 1, 1] = JtJ[finite, 0, 0] / det[finite]
        inv[finite, 0, 1] = inv[finite, 1, 0] = -JtJ[finite, 0, 1] / det[finite]
        step[finite] = -np.einsum("nij,nj->ni", inv[finite], Jtr[finite])
        idx = np.nonzero(active)[0]
        q[idx[~finite]] = np.nan
        q[idx[finite]] = qa[finite] + step[finite]
        done = finite & (np.linalg.norm(np.nan_to_num(step, nan=np.inf), axis=1) < _GN_TOL_PX)
        active[idx[done | ~finite]] = False
    # Accept only solutions whose refracted ray really meets the wall at the point.
    final = np.full(len(X), np.inf)
    fin = np.all(np.isfinite(q), axis=1)
    if np.any(fin):
        final[fin] = np.linalg.norm(through_wall(camera, T, container, q[fin], wall_ior) - X[fin], axis=1)
    q[~(final < _HIT_TOL_M)] = np.nan
    return q


def dtld_label(container: Container, camera: Camera, camera_from_container, curve) -> dict:
    """DTLD's ``liquid_label`` for a contact curve: ``A..D`` corners or ``"0".."15"``, pixels.

    Boxes: the interface's corners when it is a quadrilateral (A front-left, B back-left,
    C front-right, D back-right, "front" = nearer the camera); empty otherwise. Round kinds:
    sixteen points evenly spaced around the interface.
    """
    T = as_rigid("camera_from_container", camera_from_container)
    if curve.empty:
        return {}
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    if container.kind == "box":
        corners = _box_section_corners(container, curve)
        if len(corners) != 4:
            return {}
        Pc = corners @ T[:3, :3].T + T[:3, 3]
        xy = camera.project(Pc)
        order = np.argsort(xy[:, 0])
        left, right = order[:2], order[2:]
        left = left[np.argsort(Pc[left, 2])]
        right = right[np.argsort(Pc[right, 2])]
        keys = {"A": left[0], "B": left[1], "C": right[0], "D": right[1]}
        return {k: [float(v) for v in xy[i]] for k, i in keys.items()}
    n = len(P)
    idx = (np.arange(16) * n) // 16
    xy = camera.project(P[idx])
    return {str(i): [float(v) for v in xy[i]] for i in range(16)}


def _box_section_corners(container, curve):
    """Vertices of the plane's section polygon of a box cavity (intersections with its edges)."""
    c = container.cavity
    xs, ys, zs = (-c.half_x, c.half_x), (-c.half_y, c.half_y), (c.z0, c.z1)
    u, off = curve.up_in_container, curve.offset
    pts = []
    corners = np.array([[x, y, z] for x in xs for y in ys for z in zs])
    for i in range(8):
        for j in range(i + 1, 8):
            a, b = corners[i], corners[j]
            if np.sum(a != b) != 1:
                continue  # not an edge
            da, db = a @ u - off, b @ u - off
            if da * db < 0:
                pts.append(a + da / (da - db) * (b - a))
    return np.array(pts)


@dataclass(frozen=True)
class SceneSolid:
    """A solid of the scene for ray casting: its pose in the camera frame and what it is.

    ``kind`` is ``"container"`` (transparent wall: it occludes others but not its own liquid),
    or ``"opaque"`` (clutter). ``index`` is the container's instance index (gt_idx) or -1.
    """

    solid: object
    camera_from_solid: np.ndarray
    kind: str
    index: int = -1


def raycast(camera: Camera, solids, table_from_camera=None, bbox=None):
    """First hits of one ray per pixel: per-solid depth (z, m) and the id of the nearest solid.

    Parameters
    ----------
    solids : list of SceneSolid
    table_from_camera : (4,) plane ``[n, d]`` with ``n . x + d = 0`` in the camera frame, or None
    bbox : (x0, y0, x1, y1) pixel window to cast (inclusive-exclusive), default the whole image

    Returns
    -------
    depth_each : (K, h, w) float64 array
        z-depth of each solid's outer surface where its ray hits it, inf elsewhere.
    depth : (h, w) float64 array
        z-depth of the nearest surface (solids and table), 0 where nothing is hit.
    """
    x0, y0, x1, y1 = bbox if bbox is not None else (0, 0, camera.width, camera.height)
    xs, ys = np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))
    xy = np.stack([xs.ravel(), ys.ravel()], axis=1)
    d = camera.rays(xy)
    dz = d[:, 2]
    depth_each = np.full((len(solids), len(xy)), np.inf)
    for k, s in enumerate(solids):
        T = invert(s.camera_from_solid)
        o = np.broadcast_to(T[:3, 3], d.shape).copy()
        hits = s.solid.intersect(o, d @ T[:3, :3].T)
        ok = hits.hit
        depth_each[k, ok] = hits.t[ok] * dz[ok]
    nearest = depth_each.min(axis=0) if len(solids) else np.full(len(xy), np.inf)
    if table_from_camera is not None:
        n, dd = np.asarray(table_from_camera[:3]), float(table_from_camera[3])
        den = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -dd / den
        tz = np.where((t > 0) & np.isfinite(t), t * dz, np.inf)
        nearest = np.minimum(nearest, tz)
    depth = np.where(np.isfinite(nearest), nearest, 0.0)
    h, w = y1 - y0, x1 - x0
    return depth_each.reshape(len(solids), h, w), depth.reshape(h, w)


def liquid_surface_mask(camera: Camera, camera_from_container, container: Container, curve, occluder_depth=None):
    """Pixels whose ray meets the liquid surface inside the cavity (pinhole, no refraction).

    ``occluder_depth`` (H, W) is the z-depth of the nearest *other* surface that hides it
    (inf where none); hidden surface pixels are excluded.
    """
    import cv2

    T = as_rigid("camera_from_container", camera_from_container)
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    if curve.empty:
        return mask
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    xy = camera.project(P)
    if not np.all(np.isfinite(xy)):
        return mask
    n_c = T[:3, :3] @ curve.up_in_container
    p0 = P.mean(axis=0)
    # The surface polygon is convex: fill its projected outline, then check the ray's side.
    poly = np.round(xy * 16).astype(np.int32)
    img = np.zeros((camera.height, camera.width), dtype=np.uint8)
    cv2.fillPoly(img, [poly], 1, lineType=cv2.LINE_8, shift=4)
    mask = img.astype(bool)
    if abs(float(n_c @ p0)) < NORM_EPS:
        return np.zeros_like(mask)  # seen edge-on
    if occluder_depth is not None:
        ys, xs = np.nonzero(mask)
        rays = camera.rays(np.stack([xs, ys], axis=1).astype(np.float64))
        t = (n_c @ p0) / (rays @ n_c)
        z = t * rays[:, 2]
        hidden = occluder_depth[ys, xs] < z
        mask[ys[hidden], xs[hidden]] = False
    return mask


#: A contact point this close (m) to the top of an open cavity lies on the rim's inner edge.
_ON_RIM_M = 1e-6
#: How far (m) below the rim a brimful line seen from below is solved through the wall: at the
#: edge itself the refracted ray grazes the rim's top face; 0.2 mm is under half a pixel at
#: bench distances (0.3-0.6 m, f ~ 700-1100 px).
BRIM_SOLVE_BELOW_M = 2e-4


def seen_contact_line(camera: Camera, camera_from_container, container: Container, curve, *, wall_ior: float):
    """The front half of a contact curve as seen through the wall: ``(seen, pinhole)`` ``(M, 2)`` pixels.

    Every point of the curve's front half (`geolevel.projection.front_half`) is solved with
    `seen_through_wall`, whichever face it lies on: a tipped or lying container's level meets
    its bottom (a T-flask's end wall) as well as its side walls, and both are seen through a
    wall. ``seen`` keeps the points solved (seen directly through the wall, not through the
    liquid), in front-half order; ``pinhole`` is the whole front half projected without refraction.
    A point seen through another wall and then the air inside (a closed container looked into
    through its top wall) is not solved either, and is left out: its ray would meet the inner
    surface of the wall it enters by first. A curve along the opening of an upright open
    container (filled to the brim, the meniscus pinned at the rim) lies on the rim's inner edge:
    a camera above the liquid sees it directly over the rim (its pinhole projection); a camera
    below sees it through the glass, solved `BRIM_SOLVE_BELOW_M` under it, where the refracted
    ray does not graze the rim's top face. A tilted container that touches the rim at one point
    keeps the refracted line of its other points (the rim point, seen both over the rim and
    through the glass, is left out).

    Examples
    --------
    >>> from geolevel.container import box
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(550, 550, 319.5, 239.5, 640, 480)
    >>> flask = box("f", width=0.06, depth=0.03, height=0.09, wall=0.002, bottom=0.002, closed=True)
    >>> up = np.array([1.0, 0.0, 0.0])                         # lying on its side
    >>> curve = flask.contact_curve(0.01, up, n=256)            # meets the bottom end wall too
    >>> T = invert(look_at([0.25, -0.15, -0.25], [0.015, 0.0, 0.045], up=up))
    >>> seen, pinhole = seen_contact_line(cam, T, flask, curve, wall_ior=1.5)
    >>> len(pinhole), len(seen)
    (129, 128)
    """
    T = as_rigid("camera_from_container", camera_from_container)
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    xy = camera.project(P)
    ok = np.all(np.isfinite(xy), axis=1)
    up_c = T[:3, :3] @ curve.up_in_container
    fh = front_half(xy[ok], P[ok], up_c, curve.parts[ok])
    if len(fh.xy) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    X = (fh.points_in_camera - T[:3, 3]) @ T[:3, :3]
    seen = seen_through_wall(camera, T, container, X, wall_ior=wall_ior)
    # An upright brim, the whole curve on the rim's inner edge (the opening's height along the axis).
    if container.is_open and np.all(X[:, 2] >= container.inner_bottom() + container.max_height() - _ON_RIM_M):
        u = curve.up_in_container
        if float(invert(T)[:3, 3] @ u) > curve.offset:
            return fh.xy.copy(), fh.xy
        if curve.height > BRIM_SOLVE_BELOW_M:
            below = container.contact_curve(curve.height - BRIM_SOLVE_BELOW_M, u, n=len(curve.points_in_container))
            return seen_contact_line(camera, T, container, below, wall_ior=wall_ior)[0], fh.xy
    return seen[np.all(np.isfinite(seen), axis=1)], fh.xy
