"""Regions from the pose: a container's outline in the image, what nearer containers hide of it,
and the box where its contact line can lie (inner bottom to the brim)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..projection import silhouette_polygon


@dataclass(frozen=True)
class Region:
    """Where to look for one container.

    Attributes
    ----------
    box : (x0, y0, x1, y1) ints
        Crop window (exclusive end) in the full image.
    mask : (y1 - y0, x1 - x0) bool array
        Own silhouette, minus the silhouettes of nearer containers.
    usable : (y1 - y0, x1 - x0) bool array
        ``mask`` shrunk by the silhouette margin: where curve points count.
    visible_fraction : float
        Share of the own silhouette not hidden by nearer containers.
    behind_fraction : float
        Share of the visible silhouette through which a farther container is seen: its edges
        and its liquid show through this one and can pass for this one's.
    beside : (y1 - y0, x1 - x0) bool array or None
        Background next to the container: a band ``beside_px`` wide, ``margin_px`` off its
        outline, on no other container. What the container's air-filled part lets through looks
        like it, row by row (two thin walls barely deflect or dim the rays); liquid changes it.
    """

    box: tuple
    mask: np.ndarray
    usable: np.ndarray
    visible_fraction: float
    behind_fraction: float = 0.0
    beside: np.ndarray | None = None

    def visible(self, xy_in_image: np.ndarray) -> np.ndarray:
        """Bool per point (last axis 2): inside ``usable``."""
        x0, y0, x1, y1 = self.box
        finite = np.all(np.isfinite(xy_in_image), axis=-1)
        xy = np.where(finite[..., None], xy_in_image, -1e6)
        xi = np.round(xy[..., 0]).astype(np.int64) - x0
        yi = np.round(xy[..., 1]).astype(np.int64) - y0
        ok = finite & (xi >= 0) & (yi >= 0) & (xi < x1 - x0) & (yi < y1 - y0)
        out = np.zeros(xy_in_image.shape[:-1], dtype=bool)
        out[ok] = self.usable[yi[ok], xi[ok]]
        return out


def region(camera, camera_from_container, container, occluders=(), margin_px: float = 4.0, pad_px: int = 8, behind=(),
           beside_px: int = 0):
    """The `Region` of a posed container, or None if its outline misses the image.

    ``occluders`` are ``(M, 2)`` outline polygons of nearer containers, ``behind`` of farther ones;
    ``beside_px > 0`` also builds `Region.beside` (the crop is padded to hold it).
    """
    import cv2

    poly = silhouette_polygon(camera, camera_from_container, container)
    if len(poly) < 3:
        return None
    k = int(np.ceil(margin_px))
    if beside_px > 0:
        pad_px = max(pad_px, k + beside_px + 1)
    x0 = int(max(0, np.floor(poly[:, 0].min()) - pad_px))
    y0 = int(max(0, np.floor(poly[:, 1].min()) - pad_px))
    x1 = int(min(camera.width, np.ceil(poly[:, 0].max()) + pad_px + 1))
    y1 = int(min(camera.height, np.ceil(poly[:, 1].max()) + pad_px + 1))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    shape = (y1 - y0, x1 - x0)

    def fill(p):
        m = np.zeros(shape, dtype=np.uint8)
        pts = np.round((p - [x0, y0]) * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillPoly(m, [pts], 1, lineType=cv2.LINE_8, shift=4)
        return m.astype(bool)

    own = fill(poly)
    n_own = int(own.sum())
    if n_own == 0:
        return None
    mask = own.copy()
    for occ in occluders:
        if len(occ) >= 3:
            mask &= ~fill(np.asarray(occ, dtype=np.float64))
    usable = cv2.erode(mask.astype(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)).astype(bool) if k > 0 else mask
    seen_through = np.zeros(shape, dtype=bool)
    for b in behind:
        if len(b) >= 3:
            seen_through |= fill(np.asarray(b, dtype=np.float64))
    n_vis = max(1, int(mask.sum()))
    beside = None
    if beside_px > 0:
        # Distance (px) of each pixel outside the outline to its nearest inside pixel.
        d = cv2.distanceTransform((~own).astype(np.uint8), cv2.DIST_L2, 3)
        beside = (d > k) & (d <= k + beside_px)
        for o in (*occluders, *behind):
            if len(o) >= 3:
                beside &= ~fill(np.asarray(o, dtype=np.float64))
    return Region((x0, y0, x1, y1), mask, usable, float(mask.sum() / n_own), float((seen_through & mask).sum() / n_vis),
                  beside)


def structure_mask(camera, camera_from_container, container, box, half_width_px: float, n: int = 96) -> np.ndarray:
    """Crop pixels within ``half_width_px`` of the container's own rim and bottom edges.

    The rim (inner and outer top edge) and the bottom corner (inner and outer) are edges of every
    container, full or empty, and through a transparent container both their front and back
    halves are seen. A level hypothesis whose curve runs along one of them (at low elevation the
    back half of a level some millimetres below the brim lies on the front of the rim) would
    score the container instead of the liquid. The edges are built in the container's own
    frame: they do not depend on gravity.

    Parameters
    ----------
    camera : Camera
    camera_from_container : (4, 4) array
    container : Container
    box : (x0, y0, x1, y1) ints
        The crop (`Region.box`).
    half_width_px : float
        Half width of the band drawn along each edge.
    n : int
        Points per edge loop.

    Returns
    -------
    (y1 - y0, x1 - x0) bool array

    Examples
    --------
    >>> from geolevel import Camera
    >>> from geolevel.container import cylinder
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> T = invert(look_at([0, -0.4, 0.2], [0, 0, 0.05]))
    >>> m = structure_mask(cam, T, c, (0, 0, 640, 480), 2.0)
    >>> m.shape, bool(0.0 < m.mean() < 0.1)
    ((480, 640), True)
    """
    import cv2

    from ..camera import project_points
    from ..container.model import UPRIGHT

    x0, y0, x1, y1 = box
    top = container.max_height(UPRIGHT)
    eps = 1e-4
    P, N = container.wall_points(np.array([eps, max(eps, top - eps)]), UPRIGHT, n)
    rings = [P[0], P[1]]
    w = container.wall_thickness
    if w and np.all(np.isfinite(N)):
        outer = P + w * N
        outer_bottom = outer[0].copy()
        outer_bottom[:, 2] = 0.0
        rings += [outer_bottom, outer[1]]
    T = camera_from_container
    m = np.zeros((y1 - y0, x1 - x0), np.uint8)
    thick = max(1, int(round(2 * half_width_px)))
    for ring in rings:
        ok = np.all(np.isfinite(ring), axis=1)
        if ok.sum() < 3:
            continue
        Pc = ring[ok] @ T[:3, :3].T + T[:3, 3]
        if np.any(Pc[:, 2] <= 0):
            continue
        xy = project_points(camera.K, camera.dist, Pc) - [x0, y0]
        pts = np.round(xy * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(m, [pts], True, 1, thickness=thick, lineType=cv2.LINE_8, shift=4)
    return m.astype(bool)
