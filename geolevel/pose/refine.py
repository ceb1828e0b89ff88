"""Model-based pose refinement: align a known container's outline with the image's edges.

A container on the support plane has three unknowns, ``(x, y, yaw)`` of a `PlanePose` (two
for a round container standing upright: its yaw changes nothing in the image). They are found
by aligning what the model says must be an edge with the edges of the image:

- the outer silhouette (the convex hull of the projected outer solid) is the strongest edge of
  a transparent container: the background seen past it and seen through the wall meet there,
  and grazing reflections light it up. Its points weigh 1.
- the rim (the outer solid's top loop, wholly seen) and the front half of the base loop (its
  back half is seen through the liquid and the walls, displaced by refraction) weigh
  ``loop_weight``. Points of these loops that lie on the silhouette are not counted twice.

The image evidence is computed once per image (`edge_evidence`) and shared by all containers:
Canny edges (on the colour channel of largest gradient, so an edge of a tinted liquid against a
grey table counts) split by orientation into ``bins`` overlapping bins, and per bin the
distance from every pixel to the nearest edge, truncated at ``truncate_px``, at two scales (a
coarse one, blurred and halved, to widen the basin, and the full one). A model point is scored
by the distance to the nearest edge of its own orientation, so the texture of a table whose
edges cross the outline does not pull it.

The fit (`refine_pose`) searches a grid of plane positions and yaws around the initial guess
on the coarse scale, then minimises a soft-L1 (robust) sum of those distances with
`scipy.optimize.least_squares`, coarse then fine, re-extracting the silhouette between rounds.
The result says whether the image supports the fit: the share of outline points on an edge of
their orientation (``inlier_fraction``) and how much more that is than the same outline gets
shifted off the container (``support``); a fit pinned at the edge of the search region is
reported as diverged, never as a pose.

Examples
--------
>>> import cv2
>>> from geolevel import Camera
>>> from geolevel.container import cylinder
>>> from geolevel.pose import Plane, pose_from_position
>>> from geolevel.projection import silhouette_polygon
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> table = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.25)
>>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> truth = pose_from_position([0.01, 0.45], table, beaker)
>>> image = np.full((480, 640, 3), 90, np.uint8)
>>> hull = silhouette_polygon(cam, truth.camera_from_container, beaker)
>>> _ = cv2.fillPoly(image, [np.round(hull).astype(np.int32)], (170, 170, 170))
>>> guess = truth.with_params(truth.x + 0.008, truth.y - 0.006, 0.0)
>>> fit = refine_pose(image, cam, beaker, table, guess)
>>> fit.ok, fit.identifiable
(True, ('x', 'y'))
>>> bool(np.hypot(fit.x - truth.x, fit.y - truth.y) < 1e-3)
True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..camera import Camera, project_points
from ..container import Container
from ..container.solids import BoxSolid, FrustumSolid
from ..errors import DTypeError, InputError
from ..projection import drawable_polygon
from ..tolerances import MIN_DEPTH_M
from ..transforms import as_rigid
from ..validate import as_bool, as_camera_image, as_image, as_instance, as_int, as_items, as_options, as_points, as_scalar
from .initial import PlanePose, plane_frame, plane_motion, pose_on_plane
from .plane import Plane

#: Statuses of a `PoseRefinement`: "ok", or why there is no pose.
OK = "ok"
OUT_OF_VIEW = "out_of_view"
BEHIND_CAMERA = "behind_camera"
OCCLUDED = "occluded"
WEAK_EVIDENCE = "weak_evidence"
DIVERGED = "diverged"
NOT_CONVERGED = "not_converged"

#: A standing container whose axis is within this angle (rad) of the plane normal is "upright":
#: if it is round, yaw does not change its image (1e-3 rad moves a 50 mm rim by 0.05 mm).
_UPRIGHT_RAD = 1e-3
#: A fit closer than this share of the search radius to its bound ran into it (diverged).
_AT_BOUND = 0.02
#: Parameter units per m, m, rad (mm, mm, degrees), and the step in those units below which a
#: round of the fit has settled (0.05 mm, 0.05 degree: a tenth of a pixel at 1 m and f = 1000 px).
_PER_UNIT = np.array([1e3, 1e3, 180.0 / np.pi])
_SETTLED = 0.05
#: Model points that score a grid candidate (evenly picked along the outline and loops).
_GRID_POINTS = 64
#: Most cells (positions x yaws) of the grid search: its memory and time grow with them (the
#: default grid has 9 x 9 x 5 = 405); 20000 in one yaw peaks at about 200 MB per container.
MAX_GRID_CELLS = 20000
#: An initial `PlanePose` is on ``plane`` when its plane frame is `plane_frame(plane)` to within
#: this (in each rotation entry, about rad, and in the origin, m): 10 um is a hundredth of a
#: pixel at 0.5 m and f = 600 px, and a plane rebuilt from a file or a copy agrees to ~1e-15.
_SAME_PLANE = 1e-5
#: An occluder beyond OpenCV's range (`RASTER_MAX_PX`) is cut this far (px) outside the
#: evidence region: its edges, drawn 5 px wide, stay off the mask.
_OCCLUDER_CUT_MARGIN_PX = 16.0


@dataclass(frozen=True)
class RefineOptions:
    """Settings of `refine_pose` and `edge_evidence`, with the reason for each default.

    Attributes
    ----------
    search_radius : float
        How far (m) ``x`` and ``y`` may move from the initial guess (25 mm: a detection box or
        a user's click is within 1-2 cm; the fit is bounded to this box).
    search_yaw : float
        How far (rad) ``yaw`` may turn (15 degrees); at most pi.
    grid_search : bool
        Start with a grid search on the coarse scale (True): widens the basin beyond the
        coarse edges' reach, which a textured table limits to a few pixels.
    grid_step : float
        Grid spacing (m) of ``x`` and ``y`` (6 mm: 4-8 coarse pixels at 0.5-1 m, inside the
        truncated distances' reach).
    grid_yaw_step : float
        Grid spacing (rad) of yaw (7.5 degrees). The grid these four imply,
        ``(2 floor(search_radius / grid_step) + 1)^2`` positions times
        ``2 floor(search_yaw / grid_yaw_step) + 1`` yaws, has at most `MAX_GRID_CELLS` cells
        (checked also with ``grid_search`` off, so that switching it on cannot fail).
    bins : int
        Edge orientation bins over 180 degrees (6: each model point accepts edges within
        about +-30-45 degrees of its own orientation).
    coarse_scale, fine_scale : float
        Scales of the two levels, pixels per image pixel (0.5 and 1.0).
    blur_px : float
        Gaussian sigma (px of each level) before the gradients (1.0: takes out most sensor
        and render noise). Not more: just inside a glass's silhouette the wall shows a band
        1-2 px wide (grazing reflections, the background bent through the wall), and a wider
        blur merges that band's edge with the silhouette's, whose gradient maximum then sits
        inside the outline. The container then looks smaller and higher, so farther away, and
        its level reads low: with 1.5, round containers refined from their true pose drifted a
        median 0.8 mm away from the camera (0.4 mm with 1.0) and their levels read 2.1 mm off
        with the chain's poses (1.1 mm with 1.0).
    colour : bool
        Edges on the colour channel of largest gradient (True) or on luminance (False, a
        third of the cost).
    canny_low, canny_high : float
        Canny hysteresis thresholds on the 3x3 Sobel magnitude of a 0-255 image (20, 50: an
        edge of 12 grey levels starts one, of 5 continues it).
    truncate_px : float
        Distances beyond this (px) count as this much (8): points that found no edge stop
        pulling the fit.
    loss_scale_px : float
        Soft-L1 scale (px) (1.5): residuals beyond it count less than quadratically.
    spacing_px : float
        Spacing (px) of silhouette and loop points (4).
    max_points : int
        Most silhouette points (96; half as many per loop): bounds the cost per container.
    loop_weight : float
        Weight of rim and base points relative to silhouette points (0.5).
    rounds : int
        Silhouette re-extractions on the fine level (2; 1 on the coarse one): its generators
        move as the pose moves.
    max_iterations : int
        Levenberg-Marquardt iterations per round (15).
    inlier_px : float
        A point within this distance (px) of an edge of its orientation is an inlier (2).
    min_points : int
        Fewest visible model points (20), at most ``max_points``; fewer: "occluded" or "out_of_view".
    min_inlier_fraction : float
        Fewest inliers (weighted share) for a fit to count (0.5).
    min_support : float
        How much the inlier share must exceed that of the same outline shifted off the
        container (0.2): on a textured table many points find an edge anywhere.
    max_position_std : float
        Largest `PoseRefinement.position_std` (m) of a fit that counts (0.5 mm: that estimate
        is optimistic, neighbouring points share their errors; on the development set fits
        above it were off by 5-30 mm, mostly seen at grazing angles).
    segments : int
        Segments of the round outer meshes (48).
    tilt_probe_deg : float
        The pose chain (`geolevel.pose.chain.poses_from_boxes`) also fits each round standing
        container tilted by this much (degrees) from 12 starts around the normal (10); 0 skips it.
        The refinement models standing and lying containers: a tilted one fits them badly but can
        still pass, with its pose off by 10-30 mm.
    max_tilt_deg : float
        When the probe's tilted fit is clearly better supported than the standing one, the chain
        searches the tilt (degrees) up to this (30) and returns the best supported tilted pose
        (or a refusal, `geolevel.pose.chain`); 0: it refuses the container as "tilted" instead.
    support_margin : float
        How much more support (`PoseRefinement.support`) one fit must have than another to be
        clearly better (0.1). The pose chain fits the tilt when the tilted fit beats the standing
        one by this, and says "ambiguous" when a distinct pose of a box (another yaw, another
        place), or a tilt in another direction, comes within it of the best.
    """

    search_radius: float = 0.025
    search_yaw: float = float(np.radians(15.0))
    grid_search: bool = True
    grid_step: float = 0.006
    grid_yaw_step: float = float(np.radians(7.5))
    bins: int = 6
    coarse_scale: float = 0.5
    fine_scale: float = 1.0
    blur_px: float = 1.0
    colour: bool = True
    canny_low: float = 20.0
    canny_high: float = 50.0
    truncate_px: float = 8.0
    loss_scale_px: float = 1.5
    spacing_px: float = 4.0
    max_points: int = 96
    loop_weight: float = 0.5
    rounds: int = 2
    max_iterations: int = 15
    inlier_px: float = 2.0
    min_points: int = 20
    min_inlier_fraction: float = 0.5
    min_support: float = 0.2
    max_position_std: float = 0.0005
    segments: int = 48
    tilt_probe_deg: float = 10.0
    max_tilt_deg: float = 30.0
    support_margin: float = 0.1

    def __post_init__(self):
        for name in ("search_radius", "grid_step", "grid_yaw_step", "coarse_scale", "fine_scale", "blur_px", "canny_high", "truncate_px",
                     "loss_scale_px", "spacing_px", "inlier_px", "max_position_std"):
            as_scalar(name, getattr(self, name), positive=True)
        if not 0.0 <= as_scalar("tilt_probe_deg", self.tilt_probe_deg, nonnegative=True) < 45.0:
            raise InputError(f"`tilt_probe_deg` must be in [0, 45), got {self.tilt_probe_deg}")
        if not 0.0 <= as_scalar("max_tilt_deg", self.max_tilt_deg, nonnegative=True) < 60.0:
            raise InputError(f"`max_tilt_deg` must be in [0, 60), got {self.max_tilt_deg}")
        for name in ("search_yaw", "canny_low", "loop_weight", "min_inlier_fraction", "min_support", "support_margin"):
            as_scalar(name, getattr(self, name), nonnegative=True)
        for name in ("grid_search", "colour"):
            as_bool(name, getattr(self, name))
        as_int("bins", self.bins, minimum=2)
        as_int("max_points", self.max_points, minimum=8)
        as_int("rounds", self.rounds, minimum=1)
        as_int("max_iterations", self.max_iterations, minimum=1)
        as_int("min_points", self.min_points, minimum=3)
        as_int("segments", self.segments, minimum=8)
        if self.min_points > self.max_points:
            raise InputError(f"`min_points` must be <= `max_points`, got {self.min_points} > {self.max_points}")
        if self.search_yaw > math.pi:
            raise InputError(f"`search_yaw` must be at most pi (a half turn each way), got {self.search_yaw}")
        # The grid as `_grid_search` builds it, in floats: a tiny step gives inf, not a huge int.
        side = 2.0 * float(np.floor(self.search_radius / self.grid_step)) + 1.0
        yaws = 2.0 * float(np.floor(self.search_yaw / self.grid_yaw_step)) + 1.0
        if not side * side * yaws <= MAX_GRID_CELLS:
            raise InputError(f"`search_radius` / `grid_step` and `search_yaw` / `grid_yaw_step` must give a grid of at most "
                             f"{MAX_GRID_CELLS} cells, got {side:.4g} x {side:.4g} positions x {yaws:.4g} yaws "
                             f"= {side * side * yaws:.4g}")
        if not self.coarse_scale <= self.fine_scale <= 1.0:
            raise InputError(f"`coarse_scale` <= `fine_scale` <= 1 needed, got {self.coarse_scale} and {self.fine_scale}")
        if self.canny_low > self.canny_high:
            raise InputError(f"`canny_low` must be <= `canny_high`, got {self.canny_low} > {self.canny_high}")


@dataclass(frozen=True, eq=False)
class EdgeLevel:
    """One scale of `EdgeEvidence`.

    Attributes
    ----------
    scale : (2,) float tuple
        Pixels of this level per image pixel, in x and in y.
    distances : (B, h, w) float32 array
        Per orientation bin, distance (level pixels) to the nearest edge of that orientation,
        truncated; over the evidence's region.
    edges : (h, w) bool array
        The Canny edges of this level.
    """

    scale: tuple
    distances: np.ndarray
    edges: np.ndarray


@dataclass(frozen=True, eq=False)
class EdgeEvidence:
    """Oriented edge distances of one image over a region, at a coarse and a full scale.

    Build with `edge_evidence`; share one among all containers of an image.

    Attributes
    ----------
    origin : (2,) int tuple
        ``(x0, y0)``: the region's top-left pixel in the image.
    size : (2,) int tuple
        ``(width, height)`` of the region (full-resolution pixels).
    image_size : (2,) int tuple
        ``(width, height)`` of the image.
    levels : tuple of EdgeLevel
        Coarse first, full resolution last.
    bins : int
    truncate_px : float
    """

    origin: tuple
    size: tuple
    image_size: tuple
    levels: tuple
    bins: int
    truncate_px: float

    def covers(self, xy_in_image, margin: float = 1.0) -> np.ndarray:
        """``(N,)`` bool: pixels inside the region, shrunk by ``margin`` pixels."""
        xy = np.asarray(xy_in_image, dtype=np.float64).reshape(-1, 2)
        x0, y0 = self.origin
        w, h = self.size
        with np.errstate(invalid="ignore"):
            return ((xy[:, 0] >= x0 - 0.5 + margin) & (xy[:, 0] <= x0 + w - 0.5 - margin)
                    & (xy[:, 1] >= y0 - 0.5 + margin) & (xy[:, 1] <= y0 + h - 0.5 - margin))

    def distance(self, level: int, xy_in_image, bins) -> np.ndarray:
        """Distance (px of the full image) from pixels to the nearest edge of their bin, ``(N,)``.

        Bilinear between pixel centres; pixels outside the region read ``truncate_px``.

        Examples
        --------
        >>> img = np.zeros((40, 40), np.uint8); img[:, 20:] = 200          # one vertical edge
        >>> ev = edge_evidence(img)
        >>> d = ev.distance(-1, np.array([[25.0, 20.0], [19.5, 20.0]]), np.array([0, 0]))
        >>> bool(4.0 < d[0] < 6.5 and d[1] < 1.0)
        True
        """
        return self._sample(level, xy_in_image, bins, False)[0]

    def distance_and_gradient(self, level: int, xy_in_image, bins):
        """`distance` ``(N,)`` and its gradient ``(N, 2)`` in full-image pixels (0 where truncated).

        Examples
        --------
        >>> img = np.zeros((40, 40), np.uint8); img[:, 20:] = 200
        >>> d, g = edge_evidence(img).distance_and_gradient(-1, np.array([[25.0, 20.0]]), np.array([0]))
        >>> bool(g[0, 0] > 0.5 and abs(g[0, 1]) < 0.1)
        True
        """
        return self._sample(level, xy_in_image, bins, True)

    def _sample(self, level, xy_in_image, bins, with_gradient):
        lev = self.levels[level]
        D = lev.distances
        xy = np.asarray(xy_in_image, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(bins, dtype=np.int64).reshape(-1)
        sx, sy = lev.scale
        u = (xy[:, 0] - self.origin[0] + 0.5) * sx - 0.5
        v = (xy[:, 1] - self.origin[1] + 0.5) * sy - 0.5
        h, w = D.shape[1], D.shape[2]
        with np.errstate(invalid="ignore"):
            inside = (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)  # NaN compares False
        outside = ~inside
        u[outside] = 0.0
        v[outside] = 0.0
        np.clip(u, 0, w - 1.000001, out=u)
        np.clip(v, 0, h - 1.000001, out=v)
        iu, iv = u.astype(np.int64), v.astype(np.int64)
        fu, fv = u - iu, v - iv
        ru, rv = 1 - fu, 1 - fv  # the bilinear weights' other halves
        flat = D.reshape(-1)
        base = b * (h * w) + iv * w + iu
        d00, d01, d10, d11 = flat[base], flat[base + 1], flat[base + w], flat[base + w + 1]
        s = 0.5 * (sx + sy)  # level px per image px (the axes differ by rounding only)
        d = (ru * rv * d00 + fu * rv * d01 + ru * fv * d10 + fu * fv * d11) / s
        dead = ~(inside & (d < self.truncate_px))
        d[dead] = self.truncate_px
        if not with_gradient:
            return d, None
        # Derivatives of the bilinear interpolant, in image px per image px.
        grad = np.empty((len(d), 2))
        grad[:, 0] = (rv * (d01 - d00) + fv * (d11 - d10)) * (sx / s)
        grad[:, 1] = (ru * (d10 - d00) + fu * (d11 - d01)) * (sy / s)
        grad[dead] = 0.0
        return d, grad


def _as_uint8(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.uint16:
        return (image / 257.0).astype(np.uint8)
    img = np.nan_to_num(image.astype(np.float64))
    if img.max(initial=0.0) <= 1.0:  # float images in [0, 1]
        img = img * 255.0
    return np.clip(img, 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _free_tables(B: int):
    """Per bin, a `cv2.LUT` table from a pixel's half-bin index to 0 (an edge of that bin) or 255 (none).

    A half-bin index ``q`` in ``[0, 4B]`` cuts 360 degrees of gradient direction into ``4B``;
    orientation is direction mod 180 degrees, ``q mod 2B``; 255 marks a pixel without an edge.
    """
    q = np.arange(256) % (2 * B)
    own = q // 2
    # Each edge also joins the nearer neighbouring bin: bins overlap, no orientation falls between.
    other = np.where(q % 2 == 1, own + 1, own - 1) % B
    tables = []
    for b in range(B):
        t = np.where((own == b) | (other == b), 0, 255).astype(np.uint8)
        t[4 * B + 1:] = 255
        t.setflags(write=False)  # cached: shared by every call
        tables.append(t)
    return tuple(tables)


def _oriented_distances(level_img: np.ndarray, opt: RefineOptions):
    import cv2

    sigma = opt.blur_px
    k = 2 * int(np.ceil(3 * sigma)) + 1
    g = cv2.GaussianBlur(level_img, (k, k), sigma)
    dx = cv2.Sobel(g, cv2.CV_16S, 1, 0, ksize=3)
    dy = cv2.Sobel(g, cv2.CV_16S, 0, 1, ksize=3)
    if dx.ndim == 3:
        # Per pixel, the channel of the largest gradient (the first one on ties): a tinted
        # liquid's edge need not be a grey one. Channel by channel on contiguous planes: an
        # argmax across the interleaved channels costs as much as the rest of the function.
        dxs, dys = cv2.split(dx), cv2.split(dy)
        dx, dy = dxs[0], dys[0]
        best = np.abs(dx) + np.abs(dy)
        for cx, cy in zip(dxs[1:], dys[1:]):
            mag = np.abs(cx) + np.abs(cy)
            more = cv2.compare(mag, best, cv2.CMP_GT)
            cv2.copyTo(cx, more, dx)
            cv2.copyTo(cy, more, dy)
            np.maximum(best, mag, out=best)
    edges = cv2.Canny(dx, dy, float(opt.canny_low), float(opt.canny_high), L2gradient=True)
    B = opt.bins
    # Half-bins over 360 degrees of gradient direction, [0, 4B], on the (sparse) edge pixels; 255: no edge.
    on = np.flatnonzero(edges)
    ang = cv2.phase(dx.reshape(-1)[on].astype(np.float32), dy.reshape(-1)[on].astype(np.float32)).reshape(-1)  # [0, 2 pi]
    q = np.full(edges.shape, 255, np.uint8)
    q.reshape(-1)[on] = (ang * np.float32(2 * B / np.pi)).astype(np.uint8)
    trunc = opt.truncate_px + 2.0
    out = np.empty((B,) + edges.shape, np.float32)
    for b, free_lut in enumerate(_free_tables(B)):
        d = cv2.distanceTransform(cv2.LUT(q, free_lut), cv2.DIST_L2, cv2.DIST_MASK_5)
        np.minimum(d, trunc, out=out[b])
    return out, edges > 0


def edge_evidence(image, options: RefineOptions | None = None, roi=None) -> EdgeEvidence:
    """The oriented edge distances of an image (or of a region of it), for `refine_pose`.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
        RGB or grey image, uint8, uint16 or float (floats in [0, 1] or [0, 255]).
    options : RefineOptions
    roi : (4,) int sequence, optional
        ``(x0, y0, x1, y1)``: the region (pixels, x1 and y1 excluded) to compute; default the
        whole image. Clipped to the image.

    Returns
    -------
    EdgeEvidence

    Examples
    --------
    >>> img = np.zeros((48, 64, 3), np.uint8); img[10:30, 20:40] = 255
    >>> ev = edge_evidence(img, roi=(8, 4, 56, 40))
    >>> ev.origin, ev.size, [lev.distances.shape for lev in ev.levels]
    ((8, 4), (48, 36), [(6, 18, 24), (6, 36, 48)])
    """
    import cv2

    opt = as_options("options", options, RefineOptions)
    img = _as_uint8(as_image("image", image))
    H, W = img.shape[:2]
    if img.ndim == 3 and not opt.colour:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    if roi is None:
        x0, y0, x1, y1 = 0, 0, W, H
    else:
        r = np.asarray(roi, dtype=np.float64).reshape(-1)
        if r.shape != (4,) or not np.all(np.isfinite(r)):
            raise InputError(f"`roi` must be 4 finite numbers (x0, y0, x1, y1), got {np.asarray(roi).tolist()}")
        x0, y0 = int(max(0, np.floor(r[0]))), int(max(0, np.floor(r[1])))
        x1, y1 = int(min(W, np.ceil(r[2]))), int(min(H, np.ceil(r[3])))
        if x1 - x0 < 4 or y1 - y0 < 4:
            raise InputError(f"`roi` must cover at least 4x4 pixels of the {W}x{H} image, got {r.tolist()}")
    crop = np.ascontiguousarray(img[y0:y1, x0:x1])
    levels = []
    for s in sorted({opt.coarse_scale, opt.fine_scale}):
        if s < 1.0:
            size = (max(4, int(round(crop.shape[1] * s))), max(4, int(round(crop.shape[0] * s))))
            level_img = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
            scale = (size[0] / crop.shape[1], size[1] / crop.shape[0])
        else:
            level_img, scale = crop, (1.0, 1.0)
        D, E = _oriented_distances(level_img, opt)
        D.setflags(write=False)
        levels.append(EdgeLevel(scale, D, E))
    return EdgeEvidence((x0, y0), (x1 - x0, y1 - y0), (W, H), tuple(levels), opt.bins, opt.truncate_px)


@dataclass(frozen=True)
class PoseRefinement:
    """The result of `refine_pose`.

    Attributes
    ----------
    status : str
        ``"ok"``, or why there is no pose: ``"out_of_view"``, ``"behind_camera"``,
        ``"occluded"``, ``"weak_evidence"``, ``"diverged"``, ``"not_converged"``; the pose chain
        adds ``"no_start"``, ``"tilted"`` and ``"ambiguous"`` (`geolevel.pose.chain`).
    reason : str
        A sentence for people.
    camera_from_container : (4, 4) float64 array or None
        The refined pose (m); None unless ``ok``: a pose the image does not support is never
        handed out as one.
    plane_pose : PlanePose or None
        The refined pose on the plane; None unless ``ok``.
    x, y, yaw : float
        Last iterate (m, m, rad) in the plane frame, also when not ok (NaN when never fitted).
    residual_px : float
        Weighted RMS of the truncated point-to-edge distances at the last iterate (px).
    inlier_fraction : float
        Weighted share of model points within ``inlier_px`` of an edge of their orientation.
    support : float
        ``inlier_fraction`` minus the median share of the same outline shifted off the container.
    iterations : int
        Residual evaluations in all least-squares rounds.
    n_points : int
        Visible model points at the last iterate.
    position_std : float
        Standard deviation (m) of the position along its worst-determined direction on the
        plane, from the fit's normal matrix and the inliers' spread (small-noise estimate;
        neighbouring points share errors, so it is optimistic).
    yaw_std : float
        Standard deviation (rad) of yaw; NaN when yaw is not identifiable.
    identifiable : tuple of str
        The parameters the image determines: ``("x", "y", "yaw")``, or ``("x", "y")`` for a
        round container standing upright (its yaw is kept from the initial guess).
    initial : PlanePose or None
        The initial guess, on the plane.
    """

    status: str
    reason: str = ""
    camera_from_container: np.ndarray | None = None
    plane_pose: PlanePose | None = None
    x: float = float("nan")
    y: float = float("nan")
    yaw: float = float("nan")
    residual_px: float = float("nan")
    inlier_fraction: float = 0.0
    support: float = 0.0
    iterations: int = 0
    n_points: int = 0
    position_std: float = float("nan")
    yaw_std: float = float("nan")
    identifiable: tuple = ("x", "y", "yaw")
    initial: PlanePose | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when there is a pose."""
        return self.status == OK

    @property
    def tilt(self) -> float:
        """Angle (rad) of the container's axis from the plane normal at the pose; NaN without one.

        0 for a standing container, pi/2 for a lying one; in between for one the pose chain
        fitted tilted (`geolevel.pose.chain`).
        """
        if self.plane_pose is None:
            return float("nan")
        axis = self.plane_pose.plane_from_rest[:3, 2]  # the turn on the plane keeps the angle to its normal
        return float(np.arccos(np.clip(axis[2], -1.0, 1.0)))


class _Model:
    """What of a container is fitted: outer mesh vertices and its top and bottom loops (container frame)."""

    def __init__(self, container: Container, segments: int):
        v, _ = container.outer_mesh(segments)
        self.vertices = np.asarray(v, dtype=np.float64)
        self.top, self.bottom = _loops(container.outer, segments)
        self.round = isinstance(container.outer, FrustumSolid)


def _loops(outer, segments):
    """Top and bottom outer loops ``(K, 3)``, in loop order; empty for mesh solids."""
    if isinstance(outer, FrustumSolid):
        t = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        c, s = np.cos(t), np.sin(t)
        top = np.stack([outer.r1 * c, outer.r1 * s, np.full_like(t, outer.z1)], axis=1)
        bottom = np.stack([outer.r0 * c, outer.r0 * s, np.full_like(t, outer.z0)], axis=1)
        return top, bottom
    if isinstance(outer, BoxSolid):
        hx, hy = outer.half_x, outer.half_y
        corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]])
        per = max(2, segments // 4)
        t = np.arange(per) / per
        ring = np.concatenate([(1 - t)[:, None] * a + t[:, None] * b for a, b in zip(corners[:-1], corners[1:])])
        return (np.concatenate([ring, np.full((len(ring), 1), outer.z1)], axis=1),
                np.concatenate([ring, np.full((len(ring), 1), outer.z0)], axis=1))
    return np.zeros((0, 3)), np.zeros((0, 3))


def _project(camera, T, P):
    return project_points(camera.K, camera.dist, P @ T[:3, :3].T + T[:3, 3])


def _hull_points(xy_v, vertices, spacing, max_points):
    """Points along the hull of projected vertices, with their 3D source points and normal angles."""
    import cv2

    idx = cv2.convexHull(xy_v.astype(np.float32), returnPoints=False).reshape(-1)
    hv = xy_v[idx]
    edge = _next(hv) - hv
    length = np.linalg.norm(edge, axis=1)
    keep = length > 1e-9
    idx, hv, edge, length = idx[keep], hv[keep], edge[keep], length[keep]
    if len(idx) < 3:
        return np.zeros((0, 3)), np.zeros(0), hv
    spacing = max(spacing, float(length.sum()) / max_points)
    counts = np.maximum(1, np.ceil(length / spacing).astype(np.int64))
    k = np.repeat(np.arange(len(idx)), counts)
    t = (np.arange(len(k)) - np.repeat(np.cumsum(counts) - counts, counts)) / np.repeat(counts, counts)
    a, b = vertices[idx[k]], vertices[_next(idx)[k]]
    P = (1 - t)[:, None] * a + t[:, None] * b
    ang = np.mod(np.arctan2(edge[k, 1], edge[k, 0]) + np.pi / 2, np.pi)
    return P, ang, hv


def _next(a):
    """``a`` shifted by one along axis 0, the first row last (``np.roll(a, -1, axis=0)``, cheaper on short arrays)."""
    return np.concatenate([a[1:], a[:1]])


def _inward_edges(poly):
    """The edge lines of a convex polygon ``(M, 2)``: inward unit normals ``(M, 2)`` and offsets ``(M,)``.

    Inside a convex polygon (an intersection of half-planes) the nearest boundary point lies on
    the nearest edge line, so a point's distance to the boundary is ``min(xy @ n.T - c)``
    (negative outside): one matrix product instead of a distance to every segment.
    """
    nxt = _next(poly)
    ab = nxt - poly
    turn = np.sign(np.sum(poly[:, 0] * nxt[:, 1] - nxt[:, 0] * poly[:, 1])) or 1.0  # either way round
    n = turn * np.stack([-ab[:, 1], ab[:, 0]], axis=1) / np.maximum(np.linalg.norm(ab, axis=1), 1e-12)[:, None]
    return n, np.sum(n * poly, axis=1)


def _loop_points(camera, T, loop, hull_edges, front_only, spacing, max_points):
    """Interior points of a projected loop (not on the hull, `_inward_edges`), optionally its front half only."""
    if len(loop) < 3:
        return np.zeros((0, 3)), np.zeros(0)
    Pc = loop @ T[:3, :3].T + T[:3, 3]
    xy = project_points(camera.K, camera.dist, Pc)
    ok = np.all(np.isfinite(xy), axis=1)
    tang = _next(xy) - np.concatenate([xy[-1:], xy[:-1]])
    ang = np.mod(np.arctan2(tang[:, 1], tang[:, 0]) + np.pi / 2, np.pi)
    if front_only:
        mid = Pc.mean(axis=0)
        ok &= np.sum(Pc * Pc, axis=1) <= mid @ mid  # the nearer half
    if hull_edges is not None and np.any(ok):
        n, c = hull_edges
        ok[ok] &= np.min(xy[ok] @ n.T - c, axis=1) > 1.5 * spacing
    sel = np.flatnonzero(ok)
    if len(sel) > max_points:
        sel = sel[np.linspace(0, len(sel) - 1, max_points).astype(np.int64)]
    return loop[sel], ang[sel]


def _model_points(camera, T, model: _Model, opt: RefineOptions, visible_fn):
    """Model points (container frame), their bins and weights, visible at pose ``T``; and the hull."""
    xy_v = _project(camera, T, model.vertices)
    if not np.all(np.isfinite(xy_v)):
        return None
    P_s, a_s, hull = _hull_points(xy_v, model.vertices, opt.spacing_px, opt.max_points)
    edges = _inward_edges(hull) if len(hull) >= 3 else None
    P_t, a_t = _loop_points(camera, T, model.top, edges, False, opt.spacing_px, opt.max_points // 2)
    P_b, a_b = _loop_points(camera, T, model.bottom, edges, True, opt.spacing_px, opt.max_points // 2)
    P = np.concatenate([P_s, P_t, P_b])
    ang = np.concatenate([a_s, a_t, a_b])
    w = np.concatenate([np.ones(len(P_s)), np.full(len(P_t) + len(P_b), opt.loop_weight)])
    xy = _project(camera, T, P)
    vis = visible_fn(xy)
    bins = np.floor(ang * (opt.bins / np.pi)).astype(np.int64) % opt.bins
    return P[vis], bins[vis], w[vis], hull, int(np.sum(vis)), len(P)


def _soft_l1(r, c):
    z = (r / c) ** 2
    return 2.0 * (np.sqrt(1.0 + z) - 1.0)


class _Problem:
    """One container's fit: the plane pose, the model, the evidence and visibility."""

    def __init__(self, camera, model, evidence, initial: PlanePose, opt, occlusion):
        self.camera, self.model, self.ev, self.init, self.opt = camera, model, evidence, initial, opt
        self.C = initial.camera_from_plane
        self.rest = initial.plane_from_rest
        self.occlusion = occlusion  # (mask over the evidence region, origin) or None
        self.nfev = 0

    def pose(self, x, y, yaw):
        return self.C @ plane_motion(x, y, yaw) @ self.rest

    def visible(self, xy):
        W, H = self.camera.width, self.camera.height
        with np.errstate(invalid="ignore"):
            ok = (self.ev.covers(xy, 2.0) & (xy[:, 0] >= 1.5) & (xy[:, 0] <= W - 2.5) & (xy[:, 1] >= 1.5) & (xy[:, 1] <= H - 2.5))
        if self.occlusion is not None and np.any(ok):
            m = self.occlusion
            u = np.clip(np.round(xy[ok, 0]).astype(np.int64) - self.ev.origin[0], 0, m.shape[1] - 1)
            v = np.clip(np.round(xy[ok, 1]).astype(np.int64) - self.ev.origin[1], 0, m.shape[0] - 1)
            ok[ok] = ~m[v, u]
        return ok

    def points(self, params):
        return _model_points(self.camera, self.pose(*params), self.model, self.opt, self.visible)

    def residuals(self, level, params, P, bins, w):
        xy = _project(self.camera, self.pose(*params), P)
        return w * self.ev.distance(level, xy, bins)

    def residuals_jac(self, level, params, P, bins, w):
        """Residuals ``(N,)`` and their Jacobian ``(N, 3)`` in ``(x, y, yaw)`` (per m, m, rad)."""
        self.nfev += 1
        x, y, yaw = params
        cy, sy = np.cos(yaw), np.sin(yaw)
        Q = P @ self.rest[:3, :3].T + self.rest[:3, 3]
        n = len(Q)
        Qr = np.empty((n, 3))
        Qr[:, 0] = cy * Q[:, 0] - sy * Q[:, 1]
        Qr[:, 1] = sy * Q[:, 0] + cy * Q[:, 1]
        Qr[:, 2] = Q[:, 2]
        CR, Ct = self.C[:3, :3], self.C[:3, 3]
        # The points, then each moved a small step (1e-5 m or rad: far below a pixel) along the
        # three motions in the camera frame: the image Jacobian by differences, the camera's
        # distortion included.
        h = 1e-5
        Xs = np.empty((4 * n, 3))
        X = Xs[:n]
        np.matmul(Qr + np.array([x, y, 0.0]), CR.T, out=X)
        X += Ct
        turn = np.zeros((n, 3))
        turn[:, 0], turn[:, 1] = -Qr[:, 1], Qr[:, 0]
        Xs[n:2 * n] = X + h * CR[:, 0]
        Xs[2 * n:3 * n] = X + h * CR[:, 1]
        Xs[3 * n:] = X + h * (turn @ CR.T)
        uv = project_points(self.camera.K, self.camera.dist, Xs)
        xy = uv[:n]
        d, grad = self.ev.distance_and_gradient(level, xy, bins)
        duv = (uv[n:].reshape(3, n, 2) - xy[None]) / h
        J = (duv[:, :, 0] * grad[:, 0] + duv[:, :, 1] * grad[:, 1]).T
        return w * d, w[:, None] * J


def _solve_level(prob: _Problem, level: int, params, lo, hi, free, rounds):
    """Robust Levenberg-Marquardt rounds on one level; returns the parameters and whether the last round settled.

    Soft-L1 by iteratively reweighted least squares: a residual ``r`` weighs
    ``1 / sqrt(1 + (r / c)^2)``; truncated distances have no gradient and drop out. Bounds are
    kept by clipping each step into the search box.
    """
    opt = prob.opt
    c = opt.loss_scale_px
    settled = False
    idx = np.flatnonzero(free)
    for _ in range(rounds):
        pts = prob.points(params)
        if pts is None or pts[4] < opt.min_points:
            return params, settled
        P, bins, w = pts[0], pts[1], pts[2]
        r, J = prob.residuals_jac(level, params, P, bins, w)
        cost = float(np.sum(_soft_l1(r, c)))
        lam = 1e-3
        settled = False
        for _ in range(opt.max_iterations):
            om = 1.0 / np.sqrt(1.0 + (r / c) ** 2)
            Jf = J[:, idx]
            A = Jf.T @ (om[:, None] * Jf)
            g = Jf.T @ (om * r)
            if not np.all(np.isfinite(A)) or np.trace(A) <= 0:
                break
            accepted = False
            for _ in range(6):
                step = np.zeros(3)
                try:
                    step[idx] = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), g)
                except np.linalg.LinAlgError:
                    lam *= 10.0
                    continue
                cand = np.clip(params + step, lo, hi)
                r2, J2 = prob.residuals_jac(level, cand, P, bins, w)
                cost2 = float(np.sum(_soft_l1(r2, c)))
                if cost2 <= cost:
                    moved = cand - params
                    params, r, J, cost = cand, r2, J2, cost2
                    lam = max(lam / 3.0, 1e-7)
                    accepted = True
                    break
                lam *= 4.0
            if not accepted:
                settled = True  # no step lowers the cost: a minimum (of the truncated, piecewise cost)
                break
            if np.all(np.abs(moved * _PER_UNIT) < _SETTLED):
                settled = True
                break
    return params, settled


def _grid_search(prob: _Problem, params, free, pts):
    """Best ``(x, y, yaw)`` of a grid around ``params`` on the coarse level (``pts``: the outline at ``params``)."""
    opt = prob.opt
    P, bins, w = pts[0], pts[1], pts[2]
    if len(P) > _GRID_POINTS:  # a subset scores the grid as well and bounds its cost
        pick = np.linspace(0, len(P) - 1, _GRID_POINTS).astype(np.int64)
        P, bins, w = P[pick], bins[pick], w[pick]
    r = opt.search_radius
    n = int(np.floor(r / opt.grid_step))
    offs = np.arange(-n, n + 1) * opt.grid_step
    yaws = np.arange(-np.floor(opt.search_yaw / opt.grid_yaw_step), np.floor(opt.search_yaw / opt.grid_yaw_step) + 1) * opt.grid_yaw_step
    if not free[2]:
        yaws = np.zeros(1)
    dx, dy = np.meshgrid(offs, offs, indexing="ij")
    dxy = np.stack([dx.ravel(), dy.ravel()], axis=1)
    CR, Ct = prob.C[:3, :3], prob.C[:3, 3]
    Q = P @ prob.rest[:3, :3].T + prob.rest[:3, 3]  # points in the rest frame
    best, best_cost = params, np.inf
    cam = prob.camera
    for dyaw in yaws:
        yaw = params[2] + dyaw
        c, s = np.cos(yaw), np.sin(yaw)
        Qr = np.stack([c * Q[:, 0] - s * Q[:, 1], s * Q[:, 0] + c * Q[:, 1], Q[:, 2]], axis=1)
        base = Qr + np.array([params[0], params[1], 0.0])
        shift = np.concatenate([dxy, np.zeros((len(dxy), 1))], axis=1)
        Xc = (base[None, :, :] + shift[:, None, :]) @ CR.T + Ct
        xy = project_points(cam.K, cam.dist, Xc.reshape(-1, 3))
        d = prob.ev.distance(0, xy, np.tile(bins, len(dxy))).reshape(len(dxy), -1)
        cost = (_soft_l1(d, opt.loss_scale_px) * w).sum(axis=1)
        k = int(np.argmin(cost))
        if cost[k] < best_cost:
            best_cost = cost[k]
            best = np.array([params[0] + dxy[k, 0], params[1] + dxy[k, 1], yaw])
    return best


def _score(prob: _Problem, params, free, level=-1):
    """``(residual_px, inlier_fraction, n_points, points, std)`` at ``params`` on a level.

    ``std`` ``(3,)``: standard deviations (m, m, rad) of the free parameters from the robust
    Gauss-Newton normal matrix and the inliers' residual spread (NaN for fixed ones); the
    largest horizontal one is how well the image pins the position down.
    """
    pts = prob.points(params)
    if pts is None or pts[4] == 0:
        return np.nan, 0.0, 0, None, np.full(3, np.inf)
    P, bins, w, _, n = pts[:5]
    r, J = prob.residuals_jac(level, params, P, bins, w)
    d = r / np.maximum(w, 1e-12)
    inl = d <= prob.opt.inlier_px
    c = prob.opt.loss_scale_px
    om = 1.0 / np.sqrt(1.0 + (r / c) ** 2)
    idx = np.flatnonzero(free)
    A = J[:, idx].T @ (om[:, None] * J[:, idx])
    # The edges' own noise: the inliers' spread, at least a pixel's quantisation (1/sqrt(12) px).
    sigma2 = max(float(np.sum(w[inl] * d[inl] ** 2) / max(np.sum(w[inl]), 1e-12)), 1.0 / 12.0)
    std = np.full(3, np.nan)
    try:
        cov = np.linalg.inv(A) * sigma2
        std[idx] = np.sqrt(np.maximum(np.diag(cov), 0.0))
        if free[0] and free[1]:
            std[0] = std[1] = float(np.sqrt(max(np.linalg.eigvalsh(cov[:2, :2]).max(), 0.0)))
    except np.linalg.LinAlgError:
        std[idx] = np.inf
    return (float(np.sqrt(np.sum(w * d * d) / np.sum(w))), float(np.sum(w * inl) / np.sum(w)), n, pts, std)


def _background_share(prob: _Problem, params, footprint, pts):
    """Median inlier share of the outline ``pts`` (at ``params``) shifted by its footprint on the plane."""
    P, bins, w = pts[0], pts[1], pts[2]
    n = len(P)
    angles = np.arange(8) * (np.pi / 4)
    shifts = params + 2.0 * footprint * np.stack([np.cos(angles), np.sin(angles), np.zeros(8)], axis=1)
    # The eight shifted outlines in one projection and one lookup (the steps are all per point).
    Ts = [prob.pose(*q) for q in shifts]
    X = np.concatenate([P @ T[:3, :3].T + T[:3, 3] for T in Ts])
    xy = project_points(prob.camera.K, prob.camera.dist, X)
    vis = prob.visible(xy)
    hit = np.zeros(len(xy), bool)
    hit[vis] = prob.ev.distance(-1, xy[vis], np.tile(bins, 8)[vis]) <= prob.opt.inlier_px
    vis, hit = vis.reshape(8, n), hit.reshape(8, n)
    shares = [float(np.sum(w[v] * h[v]) / np.sum(w[v])) for v, h in zip(vis, hit) if v.sum() >= prob.opt.min_points]
    return float(np.median(shares)) if shares else 0.0


def _check_inputs(image, camera, container, plane, options):
    as_instance("camera", camera, Camera, "geolevel Camera")
    as_instance("container", container, Container, "geolevel Container")
    return _check_scene(image, camera, plane, options)


def _check_scene(image, camera, plane, options):
    """The options; an error for a camera, plane or options of the wrong type, or an image of another size than the camera's."""
    as_instance("camera", camera, Camera, "geolevel Camera")
    if not isinstance(plane, Plane):
        raise DTypeError(f"`plane` must be a geolevel.pose.Plane, got {type(plane).__name__}")
    opt = as_options("options", options, RefineOptions)
    if image is not None:
        as_camera_image("image", image, camera)
    return opt


def _as_plane_pose(initial, plane, container) -> PlanePose:
    if isinstance(initial, PlanePose):
        # Its own plane frame places it: one of another plane would be fitted off ``plane``.
        C, D = initial.camera_from_plane, plane_frame(plane)
        turn = float(np.abs(C[:3, :3] - D[:3, :3]).max())
        shift = float(np.linalg.norm(C[:3, 3] - D[:3, 3]))
        if not (turn <= _SAME_PLANE and shift <= _SAME_PLANE):
            angle = float(np.degrees(np.arccos(np.clip(C[:3, 2] @ plane.normal, -1.0, 1.0))))
            raise InputError(f"`initial` is a PlanePose on another plane than `plane` (normals {angle:.3g} degrees apart, "
                             f"its plane's origin {plane.distance(C[None, :3, 3])[0] * 1e3:.3g} mm off `plane`): build it "
                             "on `plane`, or pass its camera_from_container to be set down on `plane`")
        return initial
    if isinstance(initial, np.ndarray) or isinstance(initial, (list, tuple)):
        return pose_on_plane(initial, plane, container)
    raise DTypeError(f"`initial` must be a PlanePose or a (4, 4) camera_from_container, got {type(initial).__name__}")


def _search_region_px(camera, pose: PlanePose, model: _Model, opt) -> np.ndarray | None:
    """Bounding box ``(x0, y0, x1, y1)`` of the outline over the search region, or None."""
    r = opt.search_radius
    Xs = []
    for dx, dy in ((-r, -r), (-r, r), (r, -r), (r, r), (0.0, 0.0)):
        T = pose.camera_from_plane @ plane_motion(pose.x + dx, pose.y + dy, pose.yaw) @ pose.plane_from_rest
        Xs.append(model.vertices @ T[:3, :3].T + T[:3, 3])
    xy = project_points(camera.K, camera.dist, np.concatenate(Xs))
    pts = xy[np.all(np.isfinite(xy), axis=1)]
    if len(pts) == 0:
        return None
    m = opt.truncate_px + 8.0
    return np.array([pts[:, 0].min() - m, pts[:, 1].min() - m, pts[:, 0].max() + m + 1, pts[:, 1].max() + m + 1])


def _occlusion_mask(evidence: EdgeEvidence, occluders):
    import cv2

    if not occluders:
        return None
    w, h = evidence.size
    m = np.zeros((h, w), np.uint8)
    for k, poly in enumerate(occluders):
        p = as_points(f"occluders[{k}]", poly, 2)
        if len(p) >= 3:
            p = p - np.array(evidence.origin)
            p = drawable_polygon(p, (-_OCCLUDER_CUT_MARGIN_PX, -_OCCLUDER_CUT_MARGIN_PX, w + _OCCLUDER_CUT_MARGIN_PX,
                                     h + _OCCLUDER_CUT_MARGIN_PX))
            if len(p) < 3:
                continue
            q = np.round(p).astype(np.int32)
            cv2.fillPoly(m, [q], 1)
            cv2.polylines(m, [q], True, 1, 5)  # a margin: the occluder's own edge is not ours
    return m.astype(bool) if m.any() else None


def _footprint_radius(container, rest):
    v, _ = container.outer_mesh(16)
    Q = v @ rest[:3, :3].T + rest[:3, 3]
    return float(np.max(np.linalg.norm(Q[:, :2], axis=1)))


def refine_pose(image, camera: Camera, container: Container, plane: Plane, initial, options: RefineOptions | None = None,
                *, evidence: EdgeEvidence | None = None, occluders=()) -> PoseRefinement:
    """Refine a container's ``(x, y, yaw)`` on the support plane by aligning its outline with image edges.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
        The image from ``camera``. Not read when ``evidence`` is given (pass None then).
    camera : Camera
    container : Container
        The container's geometry (its outer solid is what is aligned).
    plane : Plane
        The support plane in the camera frame (`Plane.from_camera_from_world`,
        `fit_plane_from_depth`).
    initial : PlanePose or (4, 4) array
        The initial guess: a `PlanePose` on ``plane`` (from `pose_from_position`,
        `pose_from_box`... with this plane) or a rough ``camera_from_container``, set down on
        the plane by `pose_on_plane`. Its rest orientation (standing, lying, tilted) is kept;
        only ``(x, y, yaw)`` are refined.
    options : RefineOptions
    evidence : EdgeEvidence, optional
        Precomputed `edge_evidence` of ``image`` (shared among containers); default: computed
        here over the search region.
    occluders : sequence of (M, 2) arrays
        Image outlines of nearer objects (pixels, any size: cut to the image's neighbourhood):
        model points inside them are not used.

    Returns
    -------
    PoseRefinement
        ``ok`` with the pose, or the status and reason there is none.

    Raises
    ------
    DTypeError, InputError, ShapeError
        Wrong argument types, an image of another size than the camera's, a non-rigid initial
        pose or a `PlanePose` on another plane, malformed occluders.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> from geolevel.pose import pose_from_position
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> table = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.25)
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> away = pose_from_position([3.0, 0.45], table, c)      # 3 m to the right: not in view
    >>> res = refine_pose(np.zeros((480, 640), np.uint8), cam, c, table, away)
    >>> res.status, res.camera_from_container is None
    ('out_of_view', True)
    """
    opt = _check_inputs(image, camera, container, plane, options)
    init = _as_plane_pose(initial, plane, container)
    occluders = as_items("occluders", occluders, "(M, 2) outline arrays", array_ndim=(3,))
    rest = init.plane_from_rest
    model = _Model(container, opt.segments)
    upright = float(np.arccos(np.clip(rest[2, 2], -1.0, 1.0))) < _UPRIGHT_RAD
    free = np.array([True, True, not (model.round and upright)])
    ident = ("x", "y", "yaw") if free[2] else ("x", "y")
    base = {"identifiable": ident, "initial": init, "x": init.x, "y": init.y, "yaw": init.yaw}

    T0 = init.camera_from_container
    depth = model.vertices @ T0[2, :3] + T0[2, 3]
    if np.all(depth <= MIN_DEPTH_M):
        return PoseRefinement(BEHIND_CAMERA, "the initial pose puts the container behind the camera", **base)
    if np.any(depth <= MIN_DEPTH_M):
        return PoseRefinement(OUT_OF_VIEW, "the initial pose puts part of the container behind the camera plane", **base)
    region = _search_region_px(camera, init, model, opt)
    W, H = camera.width, camera.height
    if region is None or region[2] <= 0 or region[3] <= 0 or region[0] >= W or region[1] >= H:
        return PoseRefinement(OUT_OF_VIEW, "the container's projection misses the image over the whole search region", **base)
    if evidence is None:
        if image is None:
            raise InputError("`image` must be given when `evidence` is not")
        evidence = edge_evidence(image, opt, roi=region)
    elif not isinstance(evidence, EdgeEvidence):
        raise DTypeError(f"`evidence` must be EdgeEvidence, got {type(evidence).__name__}")
    elif tuple(evidence.image_size) != (W, H):
        raise InputError(f"`evidence` is of a {evidence.image_size[0]}x{evidence.image_size[1]} image, the camera is {W}x{H}")
    prob = _Problem(camera, model, evidence, init, opt, _occlusion_mask(evidence, occluders))

    p = init.params
    first = prob.points(p)
    n_all = 0 if first is None else first[5]
    n_vis = 0 if first is None else first[4]
    if n_vis < opt.min_points:
        xy = _project(camera, T0, model.vertices)
        in_img = camera.in_image(xy)
        if not np.any(in_img):
            return PoseRefinement(OUT_OF_VIEW, "the container's projection misses the image", n_points=n_vis, **base)
        return PoseRefinement(OCCLUDED, f"only {n_vis} of {n_all} model points are visible (in the image, not hidden by "
                              f"nearer containers); {opt.min_points} needed", n_points=n_vis, **base)

    half = np.array([opt.search_radius, opt.search_radius, opt.search_yaw])
    lo, hi = p - half, p + half
    if opt.grid_search:
        p = _grid_search(prob, p, free, first)
    coarse_levels = range(len(evidence.levels))
    settled = False
    for level in coarse_levels:
        p, settled = _solve_level(prob, level, p, lo, hi, free, 1 if level < len(evidence.levels) - 1 else opt.rounds)
    res, inl, n, final_pts, std = _score(prob, p, free)
    out = dict(base, x=float(p[0]), y=float(p[1]), yaw=float(p[2]), residual_px=res, inlier_fraction=inl,
               iterations=prob.nfev, n_points=n, position_std=float(std[0]), yaw_std=float(std[2]))
    if n < opt.min_points:
        return PoseRefinement(OCCLUDED, f"only {n} model points are visible at the fitted pose; {opt.min_points} needed", **out)
    moved = np.abs(p - init.params)
    at_bound = free & (moved >= half * (1.0 - _AT_BOUND))
    if np.any(at_bound):
        names = [nm for nm, b in zip(("x", "y", "yaw"), at_bound) if b]
        return PoseRefinement(DIVERGED, f"the fit ran to the edge of the search region in {', '.join(names)} "
                              f"(moved {moved[0] * 1e3:.1f}, {moved[1] * 1e3:.1f} mm, {np.degrees(moved[2]):.1f} deg; limits "
                              f"{opt.search_radius * 1e3:.0f} mm, {np.degrees(opt.search_yaw):.0f} deg): the evidence pulls elsewhere",
                              **out)
    support = inl - _background_share(prob, p, _footprint_radius(container, rest), final_pts)
    out["support"] = support
    if inl < opt.min_inlier_fraction or support < opt.min_support:
        return PoseRefinement(WEAK_EVIDENCE, f"the image does not support the outline: {inl:.0%} of its points on an edge "
                              f"(need {opt.min_inlier_fraction:.0%}), {support:+.0%} over the same outline shifted off the "
                              f"container (need {opt.min_support:+.0%})", **out)
    if not std[0] <= opt.max_position_std:
        return PoseRefinement(WEAK_EVIDENCE, f"the image pins the position down poorly: its standard deviation along the "
                              f"worst direction is {std[0] * 1e3:.2f} mm (most {opt.max_position_std * 1e3:.2f} mm); "
                              "seen at a grazing angle only the outline's size tells the distance", **out)
    if not settled:
        return PoseRefinement(NOT_CONVERGED, f"the last least-squares round still moved after {opt.max_iterations} iterations", **out)
    final = init.with_params(float(p[0]), float(p[1]), float(p[2]))
    return PoseRefinement(OK, "", camera_from_container=final.camera_from_container, plane_pose=final, **out)


def refine_poses(image, camera: Camera, containers, plane: Plane, initials, options: RefineOptions | None = None,
                 evidence: EdgeEvidence | None = None):
    """Refine all containers of one image; the edge evidence is computed once and shared.

    Nearer containers (by the initial guesses' distance from the camera) are refined first, and
    the model points of farther ones that their outlines hide are not used.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
    camera : Camera
    containers : sequence of Container
    plane : Plane
    initials : sequence of PlanePose or (4, 4) arrays, or (N, 4, 4) array
        One initial guess per container (see `refine_pose`).
    options : RefineOptions

    Returns
    -------
    list of PoseRefinement
        In the order of ``containers``.

    Examples
    --------
    >>> import cv2
    >>> from geolevel.container import box, cylinder
    >>> from geolevel.pose import pose_from_position
    >>> from geolevel.projection import silhouette_polygon
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> table = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.25)
    >>> cs = [cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003),
    ...       box("f", width=0.077, depth=0.035, height=0.1, wall=0.001, bottom=0.001, closed=True)]
    >>> truth = [pose_from_position([-0.06, 0.45], table, cs[0]), pose_from_position([0.06, 0.5], table, cs[1], yaw=0.4)]
    >>> image = np.full((480, 640, 3), 80, np.uint8)
    >>> for c, t in zip(cs, truth):                     # anti-aliased, 1/16 px vertices
    ...     hull = np.round(16 * silhouette_polygon(cam, t.camera_from_container, c)).astype(np.int32)
    ...     _ = cv2.fillPoly(image, [hull], (200, 190, 180), lineType=cv2.LINE_AA, shift=4)
    >>> guesses = [t.with_params(t.x + 0.01, t.y + 0.005, t.yaw - 0.1) for t in truth]
    >>> fits = refine_poses(image, cam, cs, table, guesses)
    >>> [f.status for f in fits], [bool(np.hypot(f.x - t.x, f.y - t.y) < 1.5e-3) for f, t in zip(fits, truth)]
    (['ok', 'ok'], [True, True])
    >>> bool(abs(fits[1].yaw - 0.4) < np.radians(3.0))
    True
    """
    cs = as_items("containers", containers, "Containers")
    ins = as_items("initials", initials, "PlanePoses or (4, 4) arrays", array_ndim=(3,))
    if len(cs) != len(ins):
        raise InputError(f"`initials` must have one entry per container ({len(cs)}), got {len(ins)}")
    opt = _check_inputs(image, camera, cs[0] if cs else None, plane, options) if cs else as_options("options", options, RefineOptions)
    for k, c in enumerate(cs):
        if not isinstance(c, Container):
            raise DTypeError(f"`containers[{k}]` must be a geolevel Container, got {type(c).__name__}")
    poses = [_as_plane_pose(p, plane, c) for p, c in zip(ins, cs)]
    if evidence is None:
        evidence = search_evidence(image, camera, cs, plane, poses, opt)
    order = np.argsort([float(np.linalg.norm(p.camera_from_container[:3, 3])) for p in poses])
    out = [None] * len(cs)
    done_outlines = []
    for k in order:
        if evidence is None:
            out[k] = refine_pose(image, camera, cs[k], plane, poses[k], opt)
        else:
            out[k] = refine_pose(None, camera, cs[k], plane, poses[k], opt, evidence=evidence, occluders=done_outlines)
        hull = outline_in_front(camera, cs[k], out[k].camera_from_container if out[k].ok else poses[k].camera_from_container)
        if hull is not None:
            done_outlines = done_outlines + [hull]
    return out


def outline_in_front(camera: Camera, container: Container, camera_from_container):
    """The container's image outline as an occluder of farther ones, or None when part of it is behind the camera.

    Its `silhouette_polygon` with 32 segments, ``(M, 2)`` pixels.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    >>> T = np.eye(4); T[2, 3] = 0.5
    >>> outline_in_front(cam, c, T).shape[1], outline_in_front(cam, c, np.eye(4)) is None
    (2, True)
    """
    from ..projection import silhouette_polygon

    if not np.all(model_depths(container, camera_from_container) > MIN_DEPTH_M):
        return None
    return silhouette_polygon(camera, camera_from_container, container, segments=32)


def search_evidence(image, camera: Camera, containers, plane: Plane, initials, options: RefineOptions | None = None):
    """The `EdgeEvidence` over the union of the search regions of all ``initials`` (None if none is in view).

    Computed once, it serves every `refine_poses` call on the same image whose starts lie within
    those regions (several yaw starts, say).
    """
    opt = as_options("options", options, RefineOptions)
    cs = as_items("containers", containers, "Containers")
    ins = as_items("initials", initials, "PlanePoses or (4, 4) arrays", array_ndim=(3,))
    if len(cs) != len(ins):
        raise InputError(f"`initials` must have one entry per container ({len(cs)}), got {len(ins)}")
    poses = [_as_plane_pose(p, plane, c) for p, c in zip(ins, cs)]
    regions = [_search_region_px(camera, p, _Model(c, 16), opt) for p, c in zip(poses, cs)]
    boxes = [r for r in regions if r is not None and r[2] > 0 and r[3] > 0 and r[0] < camera.width and r[1] < camera.height]
    if not boxes:
        return None
    b = np.array(boxes)
    return edge_evidence(image, opt, roi=(b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()))


def model_depths(container: Container, camera_from_container) -> np.ndarray:
    """Depths (m, camera z) of the outer mesh's vertices at a pose, ``(V,)``.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> T = np.eye(4); T[2, 3] = 0.5
    >>> float(model_depths(c, T).min())
    0.5
    """
    T = as_rigid("camera_from_container", camera_from_container)
    v, _ = container.outer_mesh(16)
    return v @ T[2, :3] + T[2, 3]
