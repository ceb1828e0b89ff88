"""Camera calibration from images of a ChArUco board: intrinsics, 5 distortion coefficients, errors.

Each image is checked before it is used; a rejected image gets a status and a reason that names
it: ``"no_board"`` (none, or a board of another size or dictionary), ``"partial_view"`` (too few
corners, or corners on a small part of the board only), ``"blurred"`` (the edges at the corners
are wider than `CalibrationOptions.max_blur`), ``"size_mismatch"`` (not the size of most images),
``"same_view"`` (the board where it was in an image kept before: neither the board nor the camera
moved), ``"poor_fit"`` (reprojection error above `CalibrationOptions.max_image_rms` after calibration:
the board moved, bent, or was misdetected). Then OpenCV's ``calibrateCamera`` (Zhang's method
with Levenberg-Marquardt) fits ``K`` and ``[k1, k2, p1, p2, k3]`` on the images kept.

Examples
--------
>>> from geolevel import Camera
>>> from geolevel.markers import BoardSpec
>>> from geolevel.synth.board_render import board_layout, sample_cameras, warp_views
>>> spec = BoardSpec(7, 5, 0.03, 0.022)
>>> truth = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0])
>>> layout = board_layout(spec)
>>> images = warp_views(layout, truth, sample_cameras(layout, truth, 12, rng=1), rng=1)
>>> cal = calibrate_camera(images, spec)
>>> cal.ok, len(cal.images), bool(abs(cal.camera.K[0, 0] / 560 - 1) < 0.005), bool(cal.rms < 0.2)
(True, 12, True, True)
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import DTypeError, InputError
from ..markers.board import BoardSpec, detect_board, gray_u8
from ..markers.pose import _rigid_from_rvec
from ..tolerances import SAME_VIEW_PX
from ..validate import as_bool, as_int, as_options, as_scalar, as_sequence


@dataclass(frozen=True)
class CalibrationOptions:
    """What images are kept and what the fit frees.

    Attributes
    ----------
    min_corners : int
        Fewest corners in an image (default 10): fewer constrain the distortion little.
    min_coverage : float
        Smallest share of the board's corner area that the hull of the corners found must cover
        (default 0.3): corners on a small part of the board only constrain the focal length
        badly.
    max_blur : float
        Largest edge blur (px, as `corner_blur` measures it) at the corners, median over
        corners (default 1.5, a Gaussian blur of sigma 1.3 px): sharp frames read 0.7-0.9 px;
        more is defocus or motion blur, which also drags corners along the motion.
    max_image_rms : float
        Largest reprojection RMS (px) of one image after calibration (default 1.0); the worst
        such image is dropped and the fit repeated, one image at a time.
    max_corner_error : float
        Corners whose reprojection error (px) after a first fit exceeds this are dropped and the
        fit repeated (default 0.75): a corner refined onto a marker's edge, or glare, pulls the
        principal point by pixels otherwise.
    min_images : int
        Fewest images kept for a calibration (default 4).
    fix_k3 : bool
        Keep k3 = 0 (default False): for lenses of little distortion and few images.
    zero_tangential : bool
        Keep p1 = p2 = 0 (default False).
    fix_aspect_ratio : bool
        Fit one focal length, fx = fy (default False).
    """

    min_corners: int = 10
    min_coverage: float = 0.3
    max_blur: float = 1.5
    max_image_rms: float = 1.0
    max_corner_error: float = 0.75
    min_images: int = 4
    fix_k3: bool = False
    zero_tangential: bool = False
    fix_aspect_ratio: bool = False

    def __post_init__(self):
        as_int("min_corners", self.min_corners, minimum=6)
        if not 0.0 <= as_scalar("min_coverage", self.min_coverage) <= 1.0:
            raise InputError(f"`min_coverage` must be in [0, 1] (a share of the image), got {self.min_coverage}")
        as_scalar("max_blur", self.max_blur, positive=True)
        as_scalar("max_image_rms", self.max_image_rms, positive=True)
        as_scalar("max_corner_error", self.max_corner_error, positive=True)
        as_int("min_images", self.min_images, minimum=3)
        for name in ("fix_k3", "zero_tangential", "fix_aspect_ratio"):
            as_bool(name, getattr(self, name))


@dataclass(frozen=True, eq=False)
class ImageFit:
    """One image used in the calibration.

    Attributes
    ----------
    name : str
        The image's path, or ``image <k>`` for an array.
    rms : float
        Its reprojection RMS (px).
    n_corners : int
        Corners used.
    blur : float
        Median edge blur at its corners (px, Gaussian sigma).
    camera_from_board : (4, 4) float64 array
        The board's pose in it.
    """

    name: str
    rms: float
    n_corners: int
    blur: float
    camera_from_board: np.ndarray


@dataclass(frozen=True)
class Rejection:
    """An image not used: its name, a status (see the module docstring) and the reason."""

    name: str
    status: str
    reason: str


@dataclass(frozen=True, eq=False)
class CameraCalibration:
    """The result of `calibrate_camera`.

    Attributes
    ----------
    camera : Camera or None
        The calibrated camera (K, 5 distortion coefficients, image size).
    rms : float
        Overall reprojection RMS (px) over every corner of the images used; NaN if failed.
    images : tuple of ImageFit
        The images used, in input order.
    rejected : tuple of Rejection
        The images not used, in input order.
    intrinsics_std : (9,) float64 array
        Standard deviations of ``fx, fy, cx, cy, k1, k2, p1, p2, k3`` (px, unitless) estimated by
        the fit; NaN if failed.
    status : str
        ``"ok"`` or ``"too_few_images"``.
    reason : str
        Why there is no camera.
    """

    camera: Camera | None
    rms: float
    images: tuple
    rejected: tuple
    intrinsics_std: np.ndarray = field(default_factory=lambda: np.full(9, np.nan))
    status: str = "ok"
    reason: str = ""

    @property
    def ok(self) -> bool:
        """True if there is a camera."""
        return self.status == "ok"


def corner_blur(image, xy_in_image) -> np.ndarray:
    """Edge blur (px, Gaussian sigma) around chessboard corners, one value per corner.

    Around each corner, in a window of about a third of the distance to its nearest neighbour,
    the blur of a step edge of contrast ``C`` with a steepest gradient ``G`` is
    ``C / (sqrt(2 pi) G)``; central differences make a perfect step read 0.8 px, and a step
    blurred by sigma read about ``sqrt(sigma^2 + 0.8^2)``.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        The image.
    xy_in_image : (N, 2) array
        Corner positions (px), N >= 2.

    Returns
    -------
    (N,) float64 array
        NaN where the window has no contrast or leaves the image.

    Examples
    --------
    >>> import cv2
    >>> img = np.kron(np.indices((3, 3)).sum(axis=0) % 2 * 255, np.ones((20, 20))).astype(np.uint8)
    >>> xy = np.array([[19.5, 19.5], [39.5, 39.5]])
    >>> bool(np.all(corner_blur(img, xy) < 0.85)), bool(np.all(corner_blur(cv2.GaussianBlur(img, (0, 0), 3), xy) > 2.5))
    (True, True)
    """
    import cv2

    from ..validate import as_points

    gray = gray_u8("image", image).astype(np.float32)
    xy = as_points("xy_in_image", xy_in_image, 2)
    out = np.full(len(xy), np.nan)
    if len(xy) < 2:
        return out
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=1, scale=0.5)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=1, scale=0.5)
    grad = np.hypot(gx, gy)
    D = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    np.fill_diagonal(D, np.inf)
    nearest = D.min(axis=1)
    H, W = gray.shape
    for k, ((x, y), d) in enumerate(zip(xy, nearest)):
        r = int(np.clip(round(d / 3), 3, 20))
        xi, yi = int(round(x)), int(round(y))
        if xi - r < 0 or yi - r < 0 or xi + r >= W or yi + r >= H:
            continue
        patch = gray[yi - r:yi + r + 1, xi - r:xi + r + 1]
        lo, hi = np.percentile(patch, [5, 95])
        g = float(np.percentile(grad[yi - r:yi + r + 1, xi - r:xi + r + 1], 98))
        if hi - lo < 10 or g <= 0:
            continue
        out[k] = (hi - lo) / (np.sqrt(2 * np.pi) * g)
    return out


def _same_view(a, b) -> bool:
    """Whether two board detections see the board from the same place (`SAME_VIEW_PX`)."""
    common, ia, ib = np.intersect1d(a.ids, b.ids, assume_unique=True, return_indices=True)
    if len(common) < 0.5 * min(len(a.ids), len(b.ids)):
        return False
    return bool(np.max(np.linalg.norm(a.xy_in_image[ia] - b.xy_in_image[ib], axis=1)) <= SAME_VIEW_PX)


def _coverage(spec: BoardSpec, points_in_board: np.ndarray) -> float:
    import cv2

    full = spec.corners_in_board[:, :2]
    area = float(np.ptp(full[:, 0]) * np.ptp(full[:, 1])) if len(full) > 1 else 0.0
    if area <= 0 or len(points_in_board) < 3:
        return 0.0
    hull = cv2.convexHull(points_in_board[:, :2].astype(np.float32))
    return float(cv2.contourArea(hull)) / area


def _load(item, k: int):
    from ..dataset.files import read_rgb

    if isinstance(item, (str, Path)):
        return str(item), read_rgb(item)
    if isinstance(item, np.ndarray):
        return f"image {k}", item
    raise DTypeError(f"`images[{k}]` must be an image array or a file path, got {type(item).__name__}")


def calibrate_camera(images, spec: BoardSpec, options: CalibrationOptions | None = None) -> CameraCalibration:
    """Intrinsics and distortion of a camera from images of a ChArUco board.

    Parameters
    ----------
    images : sequence of arrays or paths
        ``(H, W)`` / ``(H, W, 3)`` images or image files, all of one camera at one size.
    spec : BoardSpec
        The board, as printed (its ``square_length`` sets the poses' scale only).
    options : CalibrationOptions, optional
        Thresholds and what the fit frees.

    Returns
    -------
    CameraCalibration
        The camera, RMS overall and per image, and the rejected images with reasons; or
        ``status="too_few_images"`` when fewer than ``options.min_images`` remain.

    Raises
    ------
    MissingFileError, DatasetError
        A path that is not a readable image (the message names it).
    ShapeError, DTypeError
        An array that is not an image (the message names its index); ``images`` not a list or
        tuple (a single array or path included).

    Examples
    --------
    >>> spec = BoardSpec(7, 5, 0.03, 0.022)
    >>> cal = calibrate_camera([np.zeros((48, 64), np.uint8)] * 3, spec)
    >>> cal.status, cal.reason, cal.rejected[0].reason
    ('too_few_images', '0 of 3 images usable, 4 needed', 'image 0: no marker found')
    """
    import cv2

    if not isinstance(spec, BoardSpec):
        raise DTypeError(f"`spec` must be a BoardSpec, got {type(spec).__name__}")
    opt = as_options("options", options, CalibrationOptions)
    items = list(as_sequence("images", images, "image arrays or paths"))
    loaded = []
    for k, item in enumerate(items):
        name, img = _load(item, k)
        try:
            gray = gray_u8("image", img)
        except (ValueError, TypeError) as err:
            raise type(err)(f"`images[{k}]` ({name}): {err}") from err
        loaded.append((name, gray))
    sizes = Counter((g.shape[1], g.shape[0]) for _, g in loaded)
    size = sizes.most_common(1)[0][0] if sizes else (0, 0)  # ties: the size seen first

    rejected: dict[int, Rejection] = {}
    kept = {}
    for k, (name, gray) in enumerate(loaded):
        here = (gray.shape[1], gray.shape[0])
        if here != size:
            rejected[k] = Rejection(name, "size_mismatch", f"{name}: image size {here[0]}x{here[1]} differs from the "
                                                           f"{size[0]}x{size[1]} of the other images")
            continue
        found = detect_board(gray, spec)
        if found.status in ("no_board", "wrong_board"):
            rejected[k] = Rejection(name, "no_board", f"{name}: {found.reason}")
            continue
        if found.n_corners < opt.min_corners or not found.ok:
            why = found.reason if not found.ok else f"{found.n_corners} corners found, {opt.min_corners} needed"
            rejected[k] = Rejection(name, "partial_view", f"{name}: {why}")
            continue
        cover = _coverage(spec, found.points_in_board)
        if cover < opt.min_coverage:
            rejected[k] = Rejection(name, "partial_view", f"{name}: the corners found cover {cover:.0%} of the board, "
                                                          f"{opt.min_coverage:.0%} needed")
            continue
        blurs = corner_blur(gray, found.xy_in_image)
        blur = float(np.nanmedian(blurs)) if np.any(np.isfinite(blurs)) else float("nan")
        if not blur <= opt.max_blur:
            rejected[k] = Rejection(name, "blurred", f"{name}: edges at the corners are blurred over {blur:.2f} px, "
                                                     f"at most {opt.max_blur:.2f} px allowed")
            continue
        same = next((j for j in kept if _same_view(kept[j][0], found)), None)
        if same is not None:
            rejected[k] = Rejection(name, "same_view", f"{name}: the same view as {loaded[same][0]} (every shared corner within "
                                                       f"{SAME_VIEW_PX:g} px): move the board or the camera between images")
            continue
        kept[k] = (found, blur)

    flags = 0
    if opt.fix_k3:
        flags |= cv2.CALIB_FIX_K3
    if opt.zero_tangential:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if opt.fix_aspect_ratio:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)

    def done(camera, rms, fits, std, status="ok", reason=""):
        rej = tuple(rejected[k] for k in sorted(rejected))
        return CameraCalibration(camera, rms, fits, rej, std, status, reason)

    def fit(order, masks):
        obj = [kept[k][0].points_in_board[masks[k]].astype(np.float32).reshape(-1, 1, 3) for k in order]
        img = [kept[k][0].xy_in_image[masks[k]].astype(np.float32).reshape(-1, 1, 2) for k in order]
        rms, K, dist, rvecs, tvecs, std, _, _ = cv2.calibrateCameraExtended(obj, img, size, np.eye(3), np.zeros(5), flags=flags,
                                                                             criteria=criteria)
        camera = Camera(K, size[0], size[1], np.asarray(dist, np.float64).reshape(-1)[:5])
        errors = {}
        for k, rvec, tvec in zip(order, rvecs, tvecs):
            found = kept[k][0]
            T = _rigid_from_rvec(rvec, tvec)
            P = found.points_in_board @ T[:3, :3].T + T[:3, 3]
            errors[k] = (np.linalg.norm(camera.project(P) - found.xy_in_image, axis=1), T)
        return float(rms), camera, np.asarray(std, np.float64).reshape(-1), errors

    while True:
        if len(kept) < opt.min_images:
            return done(None, float("nan"), (), np.full(9, np.nan), "too_few_images",
                        f"{len(kept)} of {len(loaded)} images usable, {opt.min_images} needed")
        order = sorted(kept)
        masks = {k: np.ones(kept[k][0].n_corners, bool) for k in order}
        rms, camera, std, errors = fit(order, masks)
        masks = {k: errors[k][0] <= opt.max_corner_error for k in order}
        if not all(m.all() for m in masks.values()) and all(m.sum() >= 6 for m in masks.values()):
            rms, camera, std, errors = fit(order, masks)
        fits = []
        for k in order:
            e, T = errors[k]
            e = e[masks[k]] if masks[k].sum() >= 6 else e
            fits.append(ImageFit(loaded[k][0], float(np.sqrt(np.mean(e ** 2))), int(len(e)), kept[k][1], T))
        worst = int(np.argmax([f.rms for f in fits]))
        if fits[worst].rms <= opt.max_image_rms:
            return done(camera, rms, tuple(fits), std[:9].copy())
        k = order[worst]
        rejected[k] = Rejection(fits[worst].name, "poor_fit", f"{fits[worst].name}: reprojection error {fits[worst].rms:.2f} px, "
                                                              f"at most {opt.max_image_rms:.2f} px allowed")
        del kept[k]
