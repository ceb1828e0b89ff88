"""Regions from the pose: a container's outline in the image, what nearer containers hide of it,
and the box where its contact line can lie (inner bottom to the brim)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..projection import drawable_polygon, silhouette_polygon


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
        w, h = x1 - x0, y1 - y0
        x, y = xy_in_image[..., 0], xy_in_image[..., 1]
        finite = np.isfinite(x) & np.isfinite(y)
        xi = np.round(np.where(finite, x, -1e6)).astype(np.int64) - x0
        yi = np.round(np.where(finite, y, -1e6)).astype(np.int64) - y0
        ok = finite & (xi >= 0) & (yi >= 0) & (xi < w) & (yi < h)
        # Points off the crop read its first pixel, then are cleared by ``ok``.
        return ok & self.usable.ravel()[np.where(ok, yi * w + xi, 0)]


def region(camera, camera_from_container, container, occluders=(), margin_px: float = 4.0, pad_px: int = 8, behind=(),
           beside_px: int = 0, outline=None):
    """The `Region` of a posed container, or None if its outline misses the image.

    ``occluders`` are ``(M, 2)`` outline polygons of nearer containers, ``behind`` of farther ones;
    ``beside_px > 0`` also builds `Region.beside` (the crop is padded to hold it). ``outline`` is
    the container's own (`silhouette_polygon`) when the caller has already projected it.
    """
    import cv2

    poly = silhouette_polygon(camera, camera_from_container, container) if outline is None else outline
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

    def fill(polygons):
        # One canvas per group: each polygon sets its own pixels, so the canvas is their union.
        m = np.zeros(shape, dtype=np.uint8)
        for p in polygons:
            # One reaching beyond OpenCV's range is clipped to the canvas (and a pixel round it) first.
            p = drawable_polygon(np.asarray(p, dtype=np.float64) - [x0, y0], (-1.0, -1.0, shape[1] + 1.0, shape[0] + 1.0)) \
                if len(p) >= 3 else p
            if len(p) >= 3:
                pts = np.round(p * 16).astype(np.int32).reshape(-1, 1, 2)
                cv2.fillPoly(m, [pts], 1, lineType=cv2.LINE_8, shift=4)
        return m.view(bool)  # 0 and 1 only

    own = fill([poly])
    n_own = np.count_nonzero(own)
    if n_own == 0:
        return None
    hidden = fill(occluders)
    mask = own & ~hidden
    usable = cv2.erode(mask.view(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)).view(bool) if k > 0 else mask
    seen_through = fill(behind)
    n_mask = np.count_nonzero(mask)
    beside = None
    if beside_px > 0:
        # Distance (px) of each pixel outside the outline to its nearest inside pixel.
        d = cv2.distanceTransform((~own).view(np.uint8), cv2.DIST_L2, 3)
        beside = (d > k) & (d <= k + beside_px) & ~(hidden | seen_through)
    return Region((x0, y0, x1, y1), mask, usable, float(n_mask / n_own), float(np.count_nonzero(seen_through & mask) / max(1, n_mask)),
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
    # All rings are moved and projected at once (rows without a point stay NaN).
    rings = np.stack(rings)
    in_camera = (rings.reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]).reshape(rings.shape)
    xy = (project_points(camera.K, camera.dist, in_camera.reshape(-1, 3)) - [x0, y0]).reshape(rings.shape[:-1] + (2,))
    ok = np.isfinite(rings).all(axis=-1)
    # A ring is drawn where it has 3 points or more, none of them behind the camera.
    drawn = (ok.sum(axis=1) >= 3) & ~np.any(ok & (in_camera[..., 2] <= 0), axis=1)
    # A ring of a container very near the camera plane, beyond OpenCV's range, is clipped to the
    # canvas and its line's width round it first (4 fractional bits, shift=4).
    pad = 2.0 * half_width_px + 2.0
    win = (-pad, -pad, (x1 - x0) + pad, (y1 - y0) + pad)
    rings_in = [drawable_polygon(xy[i, ok[i]], win) for i in np.flatnonzero(drawn)]
    loops = [np.round(r * 16).astype(np.int32).reshape(-1, 1, 2) for r in rings_in if len(r) >= 2]
    m = np.zeros((y1 - y0, x1 - x0), np.uint8)
    if loops:
        cv2.polylines(m, loops, True, 1, thickness=max(1, int(round(2 * half_width_px))), lineType=cv2.LINE_8, shift=4)
    return m.view(bool)
