"""The support plane (the table containers stand on) in the camera frame, from depth or extrinsics.

A plane is ``{x : dot(normal, x) + offset = 0}`` in the camera frame (m), ``normal`` the unit
upward normal (against gravity). From a depth image it is found by RANSAC on the back-projected
points with a least-squares refit on the inliers. Depth on transparent objects is wrong (a
sensor sees through glass or reads nothing), so their pixels are excluded when a mask is given,
zero depth is ignored, and the upright-camera assumption picks the table among planes: its
normal must point up in the image (within ``max_tilt`` of the camera's -y axis).

Two backends run the RANSAC (`PlaneOptions.backend`). ``"numpy"``, always available, scores
only upward candidates. ``"open3d"`` (the ``depth`` extra) is Open3D's
``PointCloud.segment_plane``, seeded from ``rng`` (Open3D has one global generator, which
each fit reseeds), with the same inlier threshold and at most as many trials (it stops early
by its own confidence rule); it finds the best plane of any orientation, so a plane that is
not upward loses its inliers and the search repeats on the rest. Both end with the same
upward check and least-squares refit on the inliers, so when both find the table they reach
the same inliers, hence the same plane. ``"auto"`` (the default) takes Open3D when it imports
and numpy otherwise; `PlaneFit.backend` says which ran.

Examples
--------
>>> from geolevel import Camera
>>> cam = Camera.from_intrinsics(300, 300, 79.5, 59.5, 160, 120)
>>> ys, xs = np.mgrid[0:120, 0:160]
>>> n = np.array([0.0, -np.cos(0.5), -np.sin(0.5)])        # a table seen from above
>>> rays = cam.rays(np.stack([xs.ravel(), ys.ravel()], 1).astype(float))
>>> t = 0.4 / -(rays @ n)                                    # plane n.x + 0.4 = 0
>>> depth = np.where(t > 0, t * rays[:, 2], 0.0).reshape(120, 160)
>>> fit = fit_plane_from_depth(depth, cam, options=PlaneOptions(backend="numpy"), rng=0)
>>> fit.ok, (np.round(fit.plane.normal, 6) + 0.0).tolist(), round(fit.plane.offset, 6)
(True, [0.0, -0.877583, -0.479426], 0.4)
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..errors import DTypeError, InputError, ShapeError, require
from ..tolerances import NORM_EPS
from ..transforms import as_rigid
from ..validate import as_direction, as_int, as_options, as_points, as_scalar, choice

#: The RANSAC backends of `PlaneOptions.backend`.
BACKENDS = ("auto", "numpy", "open3d")

_UP_IN_IMAGE = np.array([0.0, -1.0, 0.0])

#: Open3D's own default: it stops before ``max_trials`` once a plane with more inliers than the
#: best so far would have been drawn with probability above this (20x faster on the fixtures).
_OPEN3D_CONFIDENCE = 0.99999999


@dataclass(frozen=True)
class Plane:
    """``dot(normal, x) + offset = 0`` in the camera frame; ``normal`` unit, pointing up.

    Examples
    --------
    >>> p = Plane([0, -2, 0], 0.5)
    >>> p.normal.tolist(), p.distance(np.array([[0.0, -1.0, 3.0]])).tolist()
    ([0.0, -1.0, 0.0], [1.5])
    """

    normal: np.ndarray
    offset: float

    def __post_init__(self):
        n = as_direction("normal", self.normal)
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "offset", as_scalar("offset", self.offset))

    def distance(self, points_in_camera) -> np.ndarray:
        """Signed distances (m) of ``(N, 3)`` points, positive above the plane.

        Examples
        --------
        >>> Plane([0, 0, 1], -1.0).distance(np.array([[0.0, 0.0, 3.0]])).tolist()
        [2.0]
        """
        return as_points("points_in_camera", points_in_camera, 3, finite=False) @ self.normal + self.offset

    @classmethod
    def from_camera_from_world(cls, camera_from_world) -> Plane:
        """The world's ``z = 0`` plane (the table in the dataset format) in the camera frame.

        Examples
        --------
        >>> T = np.eye(4); T[2, 3] = 2.0
        >>> Plane.from_camera_from_world(T).offset
        -2.0
        """
        T = as_rigid("camera_from_world", camera_from_world)
        n = T[:3, 2]
        return cls(n, -float(n @ T[:3, 3]))

    def angle_to(self, other: Plane) -> float:
        """Angle (rad) between the two normals.

        Examples
        --------
        >>> round(Plane([0, 0, 1], 0.0).angle_to(Plane([0, 1, 1], 0.0)), 6)
        0.785398
        """
        if not isinstance(other, Plane):
            raise DTypeError(f"`other` must be a Plane, got {type(other).__name__}")
        return float(np.arctan2(np.linalg.norm(np.cross(self.normal, other.normal)), self.normal @ other.normal))


@dataclass(frozen=True)
class PlaneOptions:
    """RANSAC settings of the plane fit.

    Attributes
    ----------
    threshold : float
        Inlier distance (m) (3 mm: above a depth sensor's noise at 1 m, below a container's base).
    max_trials : int
        RANSAC trials (200); for Open3D the most (``num_iterations``), as it stops early when
        more trials would find a better plane with probability below 1e-8.
    max_points : int
        Points sampled from the depth image for the fit (20000), for speed.
    max_tilt : float
        The table's normal is within this angle (rad) of the image's up (-y) (60 degrees).
    min_inliers : float
        Fewest inliers, as a share of the valid points, for a plane to be reported (0.15).
    backend : {"auto", "numpy", "open3d"}
        Who runs the RANSAC ("auto": Open3D when the ``depth`` extra is installed, else numpy).

    Examples
    --------
    >>> PlaneOptions(threshold=2e-3).max_trials
    200
    >>> PlaneOptions(backend="pcl")
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `backend` must be one of ['auto', 'numpy', 'open3d'], got 'pcl'
    """

    threshold: float = 3e-3
    max_trials: int = 200
    max_points: int = 20000
    max_tilt: float = np.radians(60.0)
    min_inliers: float = 0.15
    backend: str = "auto"

    def __post_init__(self):
        object.__setattr__(self, "threshold", as_scalar("threshold", self.threshold, positive=True))
        object.__setattr__(self, "max_trials", as_int("max_trials", self.max_trials, minimum=1))
        object.__setattr__(self, "max_points", as_int("max_points", self.max_points, minimum=3))
        tilt = as_scalar("max_tilt", self.max_tilt, positive=True)
        if tilt > np.pi:
            raise InputError(f"`max_tilt` must be in (0, pi] rad, got {tilt}")
        object.__setattr__(self, "max_tilt", tilt)
        share = as_scalar("min_inliers", self.min_inliers, nonnegative=True)
        if share > 1:
            raise InputError(f"`min_inliers` must be a share in [0, 1], got {share}")
        object.__setattr__(self, "min_inliers", share)
        choice("backend", self.backend, BACKENDS)


@dataclass(frozen=True)
class PlaneFit:
    """The result of a plane fit: the plane, or None with the reason; inlier share and RMS (m).

    ``backend`` is the RANSAC that ran ("numpy" or "open3d"; "" when none ran).

    Examples
    --------
    >>> PlaneFit(None, "no_depth", "all zero").ok
    False
    """

    plane: Plane | None
    status: str
    reason: str = ""
    inlier_fraction: float = 0.0
    rms: float = float("nan")
    backend: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _refit(points):
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[-1]
    return n, -float(n @ c)


def _open3d():
    return require("open3d", "depth")


def _resolve_backend(backend: str) -> str:
    """The backend that will run: "auto" is Open3D if it imports, else numpy."""
    if backend == "open3d":
        _open3d()
    elif backend == "auto":
        try:
            _open3d()
        except ImportError:
            return "numpy"
        return "open3d"
    return backend


def _upward(n):
    """``n`` flipped toward the image's up, and its angle (rad) to it."""
    if n @ _UP_IN_IMAGE < 0:
        n = -n
    return n, float(np.arccos(np.clip(n @ _UP_IN_IMAGE, -1, 1)))


def _ransac_numpy(P, opt, gen):
    """Best upward candidate ``(n, d)`` or None, and its inlier count."""
    best, best_count = None, 0
    for _ in range(opt.max_trials):
        a, b, c = P[gen.choice(len(P), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < NORM_EPS:
            continue
        n, tilt = _upward(n / norm)
        if tilt > opt.max_tilt:
            continue
        d = -float(n @ a)
        count = int(np.sum(np.abs(P @ n + d) < opt.threshold))
        if count > best_count:
            best, best_count = (n, d), count
    return best, best_count


def _ransac_open3d(P, opt, gen):
    """Best upward plane ``(n, d)`` or None, and its inlier count, by Open3D on one thread."""
    o3d = _open3d()
    seed = int(gen.integers(0, 2**31 - 1))
    # Open3D's parallel RANSAC stops early at a point that depends on thread timing, so one
    # thread makes a seed give one result; its logger is global too. Both are restored after.
    threads = o3d.utility.get_max_threads()
    o3d.utility.set_max_threads(1)
    try:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            return _segment_upward(o3d, P, opt, seed)
    finally:
        o3d.utility.set_max_threads(threads)


def _segment_upward(o3d, P, opt, seed):
    """Open3D's best plane; one that is not upward loses its inliers and the search repeats."""
    remaining = np.arange(len(P))
    needed = opt.min_inliers * len(P)
    while len(remaining) >= 3:
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P[remaining]))
        o3d.utility.random.seed(seed)
        model, inliers = cloud.segment_plane(opt.threshold, 3, opt.max_trials, _OPEN3D_CONFIDENCE)
        model = np.asarray(model, dtype=np.float64).reshape(4)
        norm = float(np.linalg.norm(model[:3]))
        if len(inliers) < needed or norm < NORM_EPS:
            break  # Open3D's best is the best there is: no upward plane can have more support
        n, tilt = _upward(model[:3] / norm)
        if tilt <= opt.max_tilt:
            return (n, -float(n @ P[remaining[inliers[0]]])), len(inliers)
        remaining = np.delete(remaining, np.asarray(inliers, dtype=np.int64))
    return None, 0


def _options(options) -> PlaneOptions:
    """``options``, or the defaults when None; anything else is an error naming it."""
    return as_options("options", options, PlaneOptions)


def _generator(rng) -> np.random.Generator:
    """``np.random.default_rng(rng)`` for None, a non-negative int or a Generator; else an error naming ``rng``."""
    if rng is not None and not isinstance(rng, np.random.Generator):
        if isinstance(rng, bool) or not isinstance(rng, (numbers.Integral, np.integer)):
            raise DTypeError(f"`rng` must be None, a non-negative int or a numpy.random.Generator, got {type(rng).__name__} {rng!r}")
        if rng < 0:
            raise InputError(f"`rng` must be None, a non-negative int or a numpy.random.Generator, got {int(rng)}")
    return np.random.default_rng(rng)


def _fit(P, opt, gen, backend):
    if len(P) < 3:
        return PlaneFit(None, "no_plane", f"{len(P)} valid points, 3 needed", backend=backend)
    search = _ransac_open3d if backend == "open3d" else _ransac_numpy
    best, best_count = search(P, opt, gen)
    if best is None or best_count < opt.min_inliers * len(P):
        share = best_count / len(P) if len(P) else 0.0
        return PlaneFit(None, "no_plane", f"no upward plane with enough support ({share:.0%} of points)", share, backend=backend)
    n, d = best
    for _ in range(3):  # least-squares refit on the inliers, then re-select them
        inl = np.abs(P @ n + d) < opt.threshold
        if inl.sum() < 3:
            return PlaneFit(None, "no_plane", f"{int(inl.sum())} inliers left after the refit, 3 needed", backend=backend)
        n, d = _refit(P[inl])
        if n @ _UP_IN_IMAGE < 0:
            n, d = -n, -d
    res = P[inl] @ n + d
    return PlaneFit(Plane(n, d), "ok", "", float(inl.mean()), float(np.sqrt(np.mean(res ** 2))), backend)


def fit_plane_ransac(points_in_camera, options: PlaneOptions | None = None, rng=None) -> PlaneFit:
    """RANSAC plane through 3D points, upward normal toward image up, refit by least squares.

    Parameters
    ----------
    points_in_camera : (N, 3) float64 array
        Points in the camera frame (m).
    options : PlaneOptions, optional
        Threshold, trials, tilt limit, support and backend; defaults as documented there.
    rng : numpy.random.Generator or int or None
        Randomness of the samples (the Open3D backend is seeded from it).

    Returns
    -------
    PlaneFit
        Status "ok" with the plane, or "no_plane" with the reason.

    Raises
    ------
    ShapeError
        ``points_in_camera`` is not ``(N, 3)``.
    DTypeError, InputError
        ``points_in_camera`` not numeric, ``options`` not a `PlaneOptions`, ``rng`` not None, a
        non-negative int or a Generator.
    OptionalDependencyError
        ``backend="open3d"`` without open3d installed (the ``depth`` extra).

    Examples
    --------
    >>> g = np.random.default_rng(0)
    >>> P = np.c_[g.uniform(-1, 1, 300), np.full(300, 0.5), g.uniform(1, 3, 300)]
    >>> fit = fit_plane_ransac(P, PlaneOptions(backend="numpy"), rng=0)
    >>> (fit.plane.normal.round(9) + 0.0).tolist(), round(fit.plane.offset, 9), fit.backend
    ([0.0, -1.0, 0.0], 0.5, 'numpy')
    """
    opt = _options(options)
    P = as_points("points_in_camera", points_in_camera, 3, finite=False)
    gen = _generator(rng)
    backend = _resolve_backend(opt.backend)
    return _fit(P, opt, gen, backend)


def _depth(name, value) -> np.ndarray:
    """``value`` as an ``(H, W)`` float64 array (not checked for finiteness: NaN is no reading)."""
    if isinstance(value, (str, bytes)) or hasattr(value, "__fspath__"):
        raise DTypeError(f"`{name}` must be an (H, W) numeric array of depths (m), got the path {value!r}; read a "
                         "depth PNG with geolevel.dataset.files.read_depth_raw and scale its units to metres")
    try:
        D = None if value is None else np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        D = None
    if D is None:
        raise DTypeError(f"`{name}` must be an (H, W) numeric array of depths (m), got {type(value).__name__}")
    if D.ndim != 2:
        raise ShapeError(f"`{name}` must be an (H, W) array of depths (m), got shape {D.shape}")
    return D


def fit_plane_from_depth(depth_m, camera: Camera, exclude_mask=None, options: PlaneOptions | None = None, rng=None) -> PlaneFit:
    """The support plane from a depth image (m, 0 = no reading), ignoring ``exclude_mask`` pixels.

    Parameters
    ----------
    depth_m : (H, W) float array
        Depth (z, m) of the camera's image; 0 or non-finite is no reading.
    camera : Camera
        Its intrinsics, of the same size.
    exclude_mask : (H, W) bool array, optional
        Pixels to ignore (transparent objects, whose depth is wrong).
    options : PlaneOptions, optional
        RANSAC settings and backend.
    rng : numpy.random.Generator or int or None
        Randomness of the point sample and the RANSAC.

    Returns
    -------
    PlaneFit
        "ok", "no_depth" (no valid pixel) or "no_plane", with the reason.

    Raises
    ------
    ShapeError
        Depth or mask of another size than the camera's image.
    DTypeError, InputError
        ``depth_m`` not a numeric array (a file path: read it first), ``camera`` not a `Camera`,
        ``options`` not a `PlaneOptions`, ``rng`` not None, a non-negative int or a Generator.
    OptionalDependencyError
        ``backend="open3d"`` without open3d installed (the ``depth`` extra).

    Examples
    --------
    >>> from geolevel import Camera
    >>> cam = Camera.from_intrinsics(50, 50, 15.5, 11.5, 32, 24)
    >>> fit_plane_from_depth(np.zeros((24, 32)), cam).status
    'no_depth'
    """
    opt = _options(options)
    D = _depth("depth_m", depth_m)
    if not isinstance(camera, Camera):
        raise DTypeError(f"`camera` must be a geolevel.Camera, got {type(camera).__name__}")
    gen = _generator(rng)
    if D.shape != (camera.height, camera.width):
        raise ShapeError(f"`depth_m` must be {camera.height}x{camera.width} like the camera, got {D.shape}")
    backend = _resolve_backend(opt.backend)
    valid = np.isfinite(D) & (D > 0)
    if exclude_mask is not None:
        M = np.asarray(exclude_mask, dtype=bool)
        if M.shape != D.shape:
            raise ShapeError(f"`exclude_mask` must have the depth's shape {D.shape}, got {M.shape}")
        valid &= ~M
    if not np.any(valid):
        return PlaneFit(None, "no_depth", "no valid depth reading (all zero, or all excluded)", backend=backend)
    ys, xs = np.nonzero(valid)
    if len(xs) > opt.max_points:
        pick = gen.choice(len(xs), opt.max_points, replace=False)
        ys, xs = ys[pick], xs[pick]
    P = camera.unproject(np.stack([xs, ys], axis=1).astype(np.float64), D[ys, xs])
    if not np.all(np.isfinite(P)):
        raise InputError("`depth_m` produced non-finite points")
    return _fit(P, opt, gen, backend)
