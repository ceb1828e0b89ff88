"""The pinhole camera with OpenCV distortion: project, unproject, pixel rays, camera files.

The distortion model is OpenCV's five-coefficient one ``[k1, k2, p1, p2, k3]``, applied as
``cv2.projectPoints`` applies it. Conventions are those of `geolevel.conventions`.

Camera file (JSON), the form the CLI commands read and write::

    {"width": 1280, "height": 720,
     "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
     "dist": [k1, k2, p1, p2, k3]}          # optional, absent = no distortion

Examples
--------
>>> import numpy as np
>>> cam = Camera.from_intrinsics(fx=600, fy=600, cx=319.5, cy=239.5, width=640, height=480)
>>> xy = cam.project(np.array([[0.1, 0.0, 1.0]]))
>>> xy
array([[379.5, 239.5]])
>>> cam.unproject(xy, np.array([1.0]))
array([[0.1, 0. , 1. ]])
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from .errors import DatasetError, DTypeError, InputError, ShapeError
from .tolerances import MIN_DEPTH_M, UNDISTORT_ITERS, UNDISTORT_TOL_PX
from .validate import as_array, as_instance, as_int, as_matrix, as_points, as_scalar


def _check_K(K) -> np.ndarray:
    K = as_matrix("K", K, (3, 3))
    # At a focal length under a pixel, one pixel spans over 53 degrees: no lens, a unit mistake.
    if not (K[0, 0] >= 1.0 and K[1, 1] >= 1.0):
        raise InputError(f"`K` must have fx >= 1 and fy >= 1 (pixels), got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
    if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
        raise InputError(f"`K` must be upper triangular with last row [0, 0, 1], got {K.tolist()}")
    return K


def _check_dist(dist) -> np.ndarray:
    if dist is None:
        return np.zeros(5)
    try:
        d = np.asarray(dist, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise DTypeError(f"`dist` must be 4 or 5 numbers [k1, k2, p1, p2(, k3)], got {type(dist).__name__} {dist!r}") from None
    if isinstance(dist, (str, bytes, dict)) or d.shape not in ((4,), (5,)):
        raise ShapeError(f"`dist` must have 4 or 5 coefficients [k1, k2, p1, p2(, k3)], got {d.shape[0]}")
    if not np.all(np.isfinite(d)):
        raise InputError(f"`dist` must be finite, got {d.tolist()}")
    return np.concatenate([d, np.zeros(5 - d.shape[0])])


def _check_depth(depth, n: int) -> np.ndarray:
    """``depth`` as an ``(n,)`` float64 array of finite depths > 0 (`Camera.unproject`)."""
    raw = as_array("depth", depth, "a numeric (N,) array")
    if raw.ndim != 1:
        raise ShapeError(f"`depth` must be an (N,) array, one value per pixel, got shape {raw.shape}")
    if raw.shape[0] != n:
        raise ShapeError(f"`depth` must have one value per pixel ({n}), got {raw.shape[0]}")
    z = raw.astype(np.float64, copy=False)
    bad = ~(np.isfinite(z) & (z > 0))
    if np.any(bad):
        raise InputError(f"`depth` must be finite and > 0, got {z[bad][:5].tolist()} at pixels {np.flatnonzero(bad)[:5].tolist()}")
    return z


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera with OpenCV distortion, of a fixed image size.

    Parameters
    ----------
    K : (3, 3) float64 array
        Intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in pixels, pixel centres at
        integer coordinates.
    width, height : int
        Image size in pixels.
    dist : (5,) float64 array
        OpenCV distortion ``[k1, k2, p1, p2, k3]``; zeros for none.

    Examples
    --------
    >>> cam = Camera(np.diag([500.0, 500.0, 1.0]), 64, 48)
    >>> cam.has_distortion
    False
    """

    K: np.ndarray
    width: int
    height: int
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self):
        K = _check_K(self.K)
        K.setflags(write=False)
        d = _check_dist(self.dist)
        d.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", d)
        object.__setattr__(self, "width", as_int("width", self.width, minimum=1))
        object.__setattr__(self, "height", as_int("height", self.height, minimum=1))

    @classmethod
    def from_intrinsics(cls, fx, fy, cx, cy, width, height, dist=None) -> Camera:
        """A camera from focal lengths and principal point (pixels), each a finite real number.

        Examples
        --------
        >>> Camera.from_intrinsics(500, 500, 31.5, 23.5, 64, 48).K[0, 2].item()
        31.5
        """
        for name, value in (("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)):
            as_scalar(name, value)
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)
        return cls(K, width, height, np.zeros(5) if dist is None else dist)

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return bool(np.any(self.dist != 0.0))

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return (self.width, self.height)

    def project(self, points_in_camera) -> np.ndarray:
        """Project ``(N, 3)`` points in the camera frame (m) to ``(N, 2)`` pixels.

        Points on or behind the camera plane (``z <= MIN_DEPTH_M``) have no image; their rows
        are NaN. Points outside the image are projected normally (see `in_image`).

        Examples
        --------
        >>> cam = Camera.from_intrinsics(100, 100, 50, 50, 101, 101)
        >>> cam.project(np.array([[0.0, 0.0, 2.0], [0.0, 0.0, -1.0]]))
        array([[50., 50.],
               [nan, nan]])
        """
        P = as_points("points_in_camera", points_in_camera, 3)
        return project_points(self.K, self.dist, P)

    def unproject(self, xy_in_image, depth) -> np.ndarray:
        """Pixels and their depths (z, m) to ``(N, 3)`` points in the camera frame.

        Parameters
        ----------
        xy_in_image : (N, 2) float64 array
            Pixels.
        depth : (N,) float64 array
            Depth (z, m) of each pixel, finite and > 0: a point on or behind the camera plane
            has no pixel. A single depth is a ``(1,)`` array, as a single pixel is ``(1, 2)``.

        Examples
        --------
        >>> cam = Camera.from_intrinsics(100, 100, 50, 50, 101, 101)
        >>> cam.unproject(np.array([[60.0, 50.0]]), np.array([2.0]))
        array([[0.2, 0. , 2. ]])
        """
        xy = as_points("xy_in_image", xy_in_image, 2)
        z = _check_depth(depth, xy.shape[0])
        return self.normalized(xy) * z[:, None]

    def normalized(self, xy_in_image) -> np.ndarray:
        """Undistorted normalized coordinates ``(x/z, y/z, 1)`` of pixels, ``(N, 3)``.

        Examples
        --------
        >>> cam = Camera.from_intrinsics(100, 100, 50, 50, 101, 101)
        >>> cam.normalized(np.array([[150.0, 50.0]]))
        array([[1., 0., 1.]])
        """
        xy = as_points("xy_in_image", xy_in_image, 2)
        return unproject_normalized(self.K, self.dist, xy)

    def rays(self, xy_in_image) -> np.ndarray:
        """Unit viewing directions ``(N, 3)`` in the camera frame through the given pixels.

        Examples
        --------
        >>> cam = Camera.from_intrinsics(100, 100, 50, 50, 101, 101)
        >>> cam.rays(np.array([[50.0, 50.0]]))
        array([[0., 0., 1.]])
        """
        v = self.normalized(xy_in_image)
        # np.linalg.norm(v, axis=1) from the columns, and one division per column: a trailing
        # axis of 3 reduces and broadcasts slowly.
        x, y, z = v[:, 0], v[:, 1], v[:, 2]
        norm = np.sqrt(x * x + y * y + z * z)
        out = np.empty_like(v)
        np.divide(x, norm, out=out[:, 0])
        np.divide(y, norm, out=out[:, 1])
        np.divide(z, norm, out=out[:, 2])
        return out

    def in_image(self, xy_in_image, margin: float = 0.0) -> np.ndarray:
        """``(N,)`` bool: pixel inside the image area, shrunk by ``margin`` pixels; NaN is False.

        ``margin`` is a finite real number; a negative one grows the area.

        Examples
        --------
        >>> Camera.from_intrinsics(1, 1, 0, 0, 4, 3).in_image(np.array([[3.4, 2.0], [3.6, 0.0]]))
        array([ True, False])
        """
        # Checked only: the value is used as given, so a float32 margin rounds as it always did.
        as_scalar("margin", margin)
        xy = as_points("xy_in_image", xy_in_image, 2, finite=False)
        with np.errstate(invalid="ignore"):
            return (
                (xy[:, 0] >= -0.5 + margin)
                & (xy[:, 0] <= self.width - 0.5 - margin)
                & (xy[:, 1] >= -0.5 + margin)
                & (xy[:, 1] <= self.height - 0.5 - margin)
            )

    def scaled(self, factor: float) -> Camera:
        """The same camera for an image resized by ``factor`` (pixel-centre aware).

        ``factor`` is a finite real number > 0 that leaves the image at least 1x1 pixels and
        the focal lengths at least 1 px.

        Examples
        --------
        >>> Camera.from_intrinsics(100, 100, 49.5, 49.5, 100, 100).scaled(0.5).K[0, 2].item()
        24.5
        """
        f = as_scalar("factor", factor, positive=True)
        # Checked before scaling, in Python floats: a numpy overflow would warn, then fail naming `K`.
        if not np.isfinite(max(self.width, self.height, float(np.abs(self.K).max()) + 0.5) * f):
            raise InputError(f"`factor` must leave K and the image size finite, got {f:g}")
        K = self.K.copy()
        K[:2, :2] *= f
        K[:2, 2] = (K[:2, 2] + 0.5) * f - 0.5
        w, h = int(round(self.width * f)), int(round(self.height * f))
        if w < 1 or h < 1:
            raise InputError(f"`factor` must leave the image at least 1x1, got {f:g} ({self.width}x{self.height} becomes {w}x{h})")
        if min(K[0, 0], K[1, 1]) < 1.0:
            raise InputError(f"`factor` must leave the focal lengths at least 1 px, got {f:g} (fx {self.K[0, 0]:g} becomes {K[0, 0]:g})")
        return Camera(K, w, h, self.dist.copy())

    def to_dict(self) -> dict:
        """The camera-file form (JSON-ready).

        Examples
        --------
        >>> Camera.from_intrinsics(1, 1, 0, 0, 4, 3).to_dict()["width"]
        4
        """
        out = {"width": self.width, "height": self.height, "K": self.K.tolist()}
        if self.has_distortion:
            out["dist"] = self.dist.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "camera") -> Camera:
        """A camera from the camera-file form; ``source`` names the file in errors.

        Also accepts ``fx, fy, cx, cy`` instead of ``K``.

        Examples
        --------
        >>> Camera.from_dict({"width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1.5, "cy": 1}).K[1, 1].item()
        2.0
        """
        if not isinstance(data, dict):
            raise DatasetError(f"{source}: a camera must be a JSON object, got {type(data).__name__}")
        known = {"width", "height", "K", "dist", "fx", "fy", "cx", "cy"}
        unknown = set(data) - known
        if unknown:
            raise DatasetError(f"{source}: unknown camera fields {sorted(unknown)}; allowed {sorted(known)}")
        for key in ("width", "height"):
            if key not in data:
                raise DatasetError(f"{source}: camera field `{key}` is missing")
        try:
            if "K" in data:
                K = np.asarray(data["K"], dtype=np.float64).reshape(3, 3)
            else:
                missing = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
                if missing:
                    raise DatasetError(f"{source}: camera needs `K` or all of fx, fy, cx, cy; missing {missing}")
                K = np.array([[data["fx"], 0, data["cx"]], [0, data["fy"], data["cy"]], [0, 0, 1]], dtype=np.float64)
            return cls(K, data["width"], data["height"], data.get("dist"))
        except (ValueError, TypeError) as err:
            raise DatasetError(f"{source}: invalid camera: {err}") from err


def load_camera(path) -> Camera:
    """Read a camera file (JSON, see module docstring).

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "cam.json")
    >>> save_camera(p, Camera.from_intrinsics(500, 500, 319.5, 239.5, 640, 480))
    >>> load_camera(p).width
    640
    """
    from .jsonfile import read_json

    return Camera.from_dict(read_json(path, what="camera file"), source=str(path))


def save_camera(path, camera: Camera) -> None:
    """Write a camera file (JSON), creating its folder."""
    as_instance("camera", camera, Camera, "geolevel Camera")
    from .dataset.files import output_path

    output_path(path).write_text(json.dumps(camera.to_dict(), indent=2) + "\n")


def distort_normalized(dist: np.ndarray, xn: np.ndarray) -> np.ndarray:
    """Apply OpenCV distortion to ``(N, 2)`` normalized coordinates.

    Examples
    --------
    >>> distort_normalized(np.array([0.1, 0, 0, 0, 0]), np.array([[1.0, 0.0]]))
    array([[1.1, 0. ]])
    """
    return np.stack(_distort_xy(dist, xn[:, 0], xn[:, 1]), axis=1)


def _distort_xy(dist, x, y):
    """`distort_normalized` on the coordinate planes ``x``, ``y``: ``(xd, yd)``."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


def project_points(K: np.ndarray, dist: np.ndarray, points_in_camera: np.ndarray) -> np.ndarray:
    """Functional core of `Camera.project` on validated arrays (NaN behind the camera)."""
    z = points_in_camera[:, 2]
    ok = z > MIN_DEPTH_M
    everywhere = bool(ok.all())
    # Coordinates apart, and rows selected only when some are behind the camera (the usual
    # case has none): boolean row selection and (N, 2) broadcasting cost more than the arithmetic.
    P, z = (points_in_camera, z) if everywhere else (points_in_camera[ok], z[ok])
    x, y = P[:, 0] / z, P[:, 1] / z
    if np.any(dist != 0.0):
        x, y = _distort_xy(dist, x, y)
    out = np.empty((points_in_camera.shape[0], 2))
    if everywhere:
        out[:, 0] = K[0, 0] * x + K[0, 1] * y + K[0, 2]
        out[:, 1] = K[1, 1] * y + K[1, 2]
    else:
        out.fill(np.nan)
        out[ok, 0] = K[0, 0] * x + K[0, 1] * y + K[0, 2]
        out[ok, 1] = K[1, 1] * y + K[1, 2]
    return out


def unproject_normalized(K: np.ndarray, dist: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Functional core of `Camera.normalized`: undistort by fixed-point iteration."""
    yd = (xy[:, 1] - K[1, 2]) / K[1, 1]
    xd = (xy[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
    x, y = xd, yd
    if np.any(dist != 0.0):
        # Converges for the mild-to-moderate distortion of real lenses (|k1| r^2 < ~0.5).
        tol = UNDISTORT_TOL_PX / max(K[0, 0], K[1, 1])
        for _ in range(UNDISTORT_ITERS):
            dx, dy = _distort_xy(dist, x, y)
            ex, ey = dx - xd, dy - yd
            x, y = x - ex, y - ey
            if np.all(np.abs(ex) < tol) and np.all(np.abs(ey) < tol):
                break
    out = np.empty((len(x), 3))
    out[:, 0], out[:, 1], out[:, 2] = x, y, 1.0
    return out
