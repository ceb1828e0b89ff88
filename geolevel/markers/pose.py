"""Poses from fiducials: a ChArUco board's, and a container's from one ArUco marker on it or its rack.

The board frame is described in `geolevel.markers.board`. A single marker's frame is OpenCV's
(that of ``SOLVEPNP_IPPE_SQUARE``): the origin at the marker's centre, x to the right and y up
on the printed marker, z = x cross y out of its printed face, toward a viewer facing it. Its
corners, clockwise from the printed top-left, are ``(-L/2, L/2, 0)``, ``(L/2, L/2, 0)``,
``(L/2, -L/2, 0)``, ``(-L/2, -L/2, 0)`` for a side ``L`` (black border included).

A container (or its rack) carries a marker at a fixed, measured offset ``container_from_marker``;
`marker_pose` returns ``camera_from_container = camera_from_marker @ inv(container_from_marker)``.

Examples
--------
>>> from geolevel import Camera
>>> from geolevel.markers import BoardSpec, board_image, detect_board
>>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
>>> image = board_image(spec, square_px=30, margin=0.0)        # 150 x 120 px, 0.75 px per mm
>>> camera = Camera.from_intrinsics(100, 100, 74.5, 59.5, 150, 120)
>>> fit = board_pose(detect_board(image, spec), camera)        # the board seen face on
>>> fit.ok, np.round(fit.camera_from_board[:3, 3], 3).tolist()  # origin at the top-left, 0.133 m away
(True, [-0.1, -0.08, 0.133])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..camera import Camera
from ..errors import DTypeError, InputError, ShapeError
from ..transforms import as_rigid, invert
from ..validate import as_bool, as_int, as_points, as_scalar
from .board import BoardDetection, _dictionary, check_dictionary, gray_u8


@dataclass(frozen=True, eq=False)
class BoardPose:
    """A board's pose in the camera frame, or None with the reason.

    Attributes
    ----------
    camera_from_board : (4, 4) float64 array or None
        The pose (m).
    rms : float
        Reprojection RMS (px) over the corners used; NaN without a pose.
    n_corners : int
        Corners used.
    status : str
        ``"ok"`` or ``"no_pose"``.
    reason : str
        Why there is no pose.
    """

    camera_from_board: np.ndarray | None
    rms: float
    n_corners: int
    status: str
    reason: str = ""

    @property
    def ok(self) -> bool:
        """True if there is a pose."""
        return self.status == "ok"


def _check_camera(camera) -> Camera:
    if not isinstance(camera, Camera):
        raise DTypeError(f"`camera` must be a Camera, got {type(camera).__name__}")
    return camera


def _rigid_from_rvec(rvec, tvec) -> np.ndarray:
    import cv2

    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3))[0]
    T[:3, 3] = np.asarray(tvec, np.float64).reshape(3)
    return T


def _rms(camera: Camera, camera_from_x: np.ndarray, points_in_x: np.ndarray, xy: np.ndarray) -> float:
    P = points_in_x @ camera_from_x[:3, :3].T + camera_from_x[:3, 3]
    err = camera.project(P) - xy
    return float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))


def board_pose(detection: BoardDetection, camera: Camera) -> BoardPose:
    """``camera_from_board`` from detected corners: planar PnP (IPPE), then Levenberg-Marquardt.

    Parameters
    ----------
    detection : BoardDetection
        From `geolevel.markers.detect_board`, of an image of the camera's size.
    camera : Camera
        Intrinsics and distortion of the image.

    Returns
    -------
    BoardPose
        The pose and its reprojection RMS (px), or ``status="no_pose"`` with the reason (no
        board, too few corners, board behind the camera).

    Raises
    ------
    ShapeError
        The detection's image is not of the camera's size.

    Examples
    --------
    >>> from geolevel.markers import BoardSpec, detect_board
    >>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
    >>> camera = Camera.from_intrinsics(100, 100, 39.5, 29.5, 80, 60)
    >>> fit = board_pose(detect_board(np.zeros((60, 80), np.uint8), spec), camera)
    >>> fit.status, fit.reason
    ('no_pose', 'no board: no marker found')
    """
    import cv2

    if not isinstance(detection, BoardDetection):
        raise DTypeError(f"`detection` must be a BoardDetection, got {type(detection).__name__}")
    camera = _check_camera(camera)
    if detection.image_size != camera.size:
        raise ShapeError(f"`detection` is of a {detection.image_size[0]}x{detection.image_size[1]} image, "
                         f"`camera` is {camera.width}x{camera.height}")
    if not detection.ok:
        what = "no board" if detection.status in ("no_board", "wrong_board") else "too few corners"
        return BoardPose(None, float("nan"), detection.n_corners, "no_pose", f"{what}: {detection.reason}")
    obj = detection.points_in_board.astype(np.float64)
    xy = detection.xy_in_image.astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, xy, camera.K, camera.dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return BoardPose(None, float("nan"), len(obj), "no_pose", "PnP found no pose")
    rvec, tvec = cv2.solvePnPRefineLM(obj, xy, camera.K, camera.dist, rvec, tvec)
    T = _rigid_from_rvec(rvec, tvec)
    if np.any((obj @ T[:3, :3].T + T[:3, 3])[:, 2] <= 0):
        return BoardPose(None, float("nan"), len(obj), "no_pose", "the pose puts the board behind the camera")
    return BoardPose(T, _rms(camera, T, obj, xy), len(obj), "ok")


def marker_image(marker_id: int, dictionary: str = "DICT_5X5_100", *, side_px: int = 200, margin_px: int = 0) -> np.ndarray:
    """A printable ``(H, W)`` uint8 image of one ArUco marker, ``margin_px`` of white around it.

    The marker (black border included) is ``side_px`` wide; print it so that this side is the
    ``marker_length`` given to `marker_pose`. Keep a white margin of at least one cell.

    Examples
    --------
    >>> img = marker_image(7, "DICT_4X4_50", side_px=60, margin_px=10)
    >>> img.shape, img[0, 0].item(), img[10, 10].item()
    ((80, 80), 255, 0)
    """
    import cv2

    check_dictionary(dictionary)
    d = _dictionary(dictionary)
    marker_id = as_int("marker_id", marker_id, minimum=0)
    if marker_id >= d.bytesList.shape[0]:
        raise InputError(f"`marker_id` must be < {d.bytesList.shape[0]} (the size of {dictionary}), got {marker_id}")
    side_px = as_int("side_px", side_px, minimum=d.markerSize + 2)
    margin_px = as_int("margin_px", margin_px, minimum=0)
    img = cv2.aruco.generateImageMarker(d, marker_id, side_px, borderBits=1)
    return np.pad(img, margin_px, constant_values=255)


@dataclass(frozen=True, eq=False)
class MarkerPose:
    """A container's pose from one marker, or None with the reason.

    Attributes
    ----------
    camera_from_container : (4, 4) float64 array or None
        ``camera_from_marker @ inv(container_from_marker)`` (m).
    camera_from_marker : (4, 4) float64 array or None
        The marker's pose (frame in the module docstring).
    rms : float
        Reprojection RMS (px) of the four corners; NaN without a pose.
    ambiguity : float
        RMS of the best pose over that of the mirrored (second IPPE) one, in [0, 1]: near 1 the
        two are as good and the tilt of a small or far marker may be flipped. NaN without a pose.
    xy_in_image : (4, 2) float64 array
        The marker's corners (px), clockwise from the printed top-left; ``(0, 2)`` if not found.
    status : str
        ``"ok"``, ``"no_marker"`` (absent, or seen more than once) or ``"no_pose"``.
    reason : str
        Why there is no pose.
    """

    camera_from_container: np.ndarray | None
    camera_from_marker: np.ndarray | None
    rms: float
    ambiguity: float
    status: str
    reason: str = ""
    xy_in_image: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def ok(self) -> bool:
        """True if there is a pose."""
        return self.status == "ok"


def marker_corners_in_marker(marker_length: float) -> np.ndarray:
    """``(4, 3)`` float64: a marker's corners in its frame (m), clockwise from the printed top-left.

    Examples
    --------
    >>> marker_corners_in_marker(0.02)[0].tolist()
    [-0.01, 0.01, 0.0]
    """
    h = as_scalar("marker_length", marker_length, positive=True) / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


#: Sub-pixel step (px) of the intensity profiles across a marker's sides.
_PROFILE_STEP_PX = 0.2
#: Profiles per side, spread over its middle 60 % (away from the corners, where sides meet).
_PROFILES_PER_SIDE = 9


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _check_corners(xy_in_image) -> np.ndarray:
    """A marker's corners as a ``(4, 2)`` float64 array, or an error: not four finite points, or of no quadrilateral."""
    raw = np.asarray(xy_in_image) if isinstance(xy_in_image, (np.ndarray, list, tuple)) else xy_in_image
    # As OpenCV's ArUco detector gives them, (1, 4, 2), too.
    c = as_points("xy_in_image", raw.reshape(4, 2) if isinstance(raw, np.ndarray) and raw.shape == (1, 4, 2) else raw, 2)
    if c.shape != (4, 2):
        raise ShapeError(f"`xy_in_image` must be a (4, 2) array (a marker's four corners), got shape {c.shape}")
    sides = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
    area = 0.5 * abs(float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])))
    if not (sides.min() > 0 and area > 0):
        why = "two neighbouring ones coincide" if not sides.min() > 0 else "they enclose no area"
        raise InputError(f"`xy_in_image` must be the corners of a quadrilateral, got {c.tolist()}: {why}")
    return c


def refine_marker_corners(image, xy_in_image, camera: Camera, cells: int, *, srgb: bool = True) -> np.ndarray:
    """A marker's four corners from straight lines fitted to its four outer edges.

    Corner detectors (``cornerSubPix`` and ArUco's own) pull a convex black-on-white corner
    toward the black by a few tenths of a pixel, which scales a small marker's pose. Here
    profiles across each side locate the edge where the intensity, made linear (the inverse
    sRGB curve unless ``srgb`` is False), is halfway from the black border to the white margin;
    lines through the undistorted edge points meet at the corners, which are distorted back.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        The image the marker was found in.
    xy_in_image : (4, 2) array
        Its corners (px), clockwise, from a detector.
    camera : Camera
        For the undistortion of the edge points.
    cells : int
        Cells across the marker, border included (the dictionary's marker size + 2).

    Returns
    -------
    (4, 2) float64 array
        Refined corners (px); the input corners where an edge could not be measured.

    Raises
    ------
    DTypeError, InputError, ShapeError
        Not four finite corners, corners of no quadrilateral (two that coincide, all on one
        line), ``cells`` not an integer >= 1, ``camera`` not a Camera.

    Examples
    --------
    >>> img = marker_image(3, "DICT_4X4_50", side_px=60, margin_px=20)
    >>> camera = Camera.from_intrinsics(100, 100, 49.5, 49.5, 100, 100)
    >>> xy = np.array([[20.6, 20.4], [78.6, 20.6], [78.5, 78.7], [20.3, 78.4]])
    >>> refine_marker_corners(img, xy, camera, 6, srgb=False).round(2)
    array([[19.5, 19.5],
           [79.5, 19.5],
           [79.5, 79.5],
           [19.5, 79.5]])
    """
    import cv2

    gray = gray_u8("image", image).astype(np.float32) / 255.0
    c = _check_corners(xy_in_image)
    camera = _check_camera(camera)
    cells = as_int("cells", cells, minimum=1)
    lin = _srgb_to_linear(gray).astype(np.float32) if as_bool("srgb", srgb) else gray
    centre = c.mean(axis=0)
    lines = []
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        d = b - a
        u = d / np.linalg.norm(d)
        n = np.array([u[1], -u[0]])
        if n @ ((a + b) / 2 - centre) < 0:
            n = -n
        across = float(np.max(np.abs((c - a) @ n)))  # the marker's width across this side
        w = 0.6 * across / cells  # within the black border cell inside, the white margin outside
        if w < 1.5:
            return c.copy()
        ts = np.linspace(0.2, 0.8, _PROFILES_PER_SIDE)
        ss = np.arange(-w, w + 1e-9, _PROFILE_STEP_PX)
        P = a + ts[:, None, None] * d + ss[None, :, None] * n
        vals = cv2.remap(lin, P[..., 0].astype(np.float32), P[..., 1].astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
        edge = []
        for t, prof in zip(ts, vals):
            dark, bright = prof[:3].mean(), prof[-3:].mean()
            if not bright - dark > 0.05:
                continue
            level = (dark + bright) / 2
            above = np.nonzero(prof >= level)[0]
            if not len(above) or above[0] == 0:
                continue
            j = above[0]
            s = ss[j - 1] + (level - prof[j - 1]) / (prof[j] - prof[j - 1]) * _PROFILE_STEP_PX
            edge.append(a + t * d + s * n)
        if len(edge) < 3:
            return c.copy()
        xn = camera.normalized(np.array(edge))[:, :2]
        m = xn.mean(axis=0)
        _, _, vt = np.linalg.svd(xn - m)
        normal = vt[-1]
        lines.append((normal, float(normal @ m)))
    out = np.empty((4, 2))
    for k in range(4):
        (n1, d1), (n2, d2) = lines[k - 1], lines[k]
        A = np.array([n1, n2])
        if abs(np.linalg.det(A)) < 1e-9:
            return c.copy()
        x = np.linalg.solve(A, [d1, d2])
        out[k] = camera.project(np.array([[x[0], x[1], 1.0]]))[0]
    return out


def marker_pose(image, camera: Camera, marker_id: int, marker_length: float, container_from_marker=None,
                dictionary: str = "DICT_5X5_100", *, srgb: bool = True) -> MarkerPose:
    """``camera_from_container`` from one ArUco marker fixed on a container or its rack.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        RGB or gray image of the camera's size.
    camera : Camera
        Its intrinsics and distortion.
    marker_id : int
        The marker's id in ``dictionary``.
    marker_length : float
        Side of the marker, black border included (m).
    container_from_marker : (4, 4) array, optional
        The marker's pose in the container (or rack) frame, measured once (m); identity if
        omitted, i.e. the marker's own pose is returned.
    dictionary : str
        Predefined ArUco dictionary (default ``"DICT_5X5_100"``).
    srgb : bool
        The image is sRGB-encoded, as cameras write them (default True); False for linear
        images. Used to place the marker's edges (`refine_marker_corners`).

    Returns
    -------
    MarkerPose
        The pose, or ``status="no_marker"`` with the ids that were seen instead.

    Examples
    --------
    >>> img = marker_image(3, "DICT_4X4_50", side_px=60, margin_px=20)    # 100 x 100 px
    >>> camera = Camera.from_intrinsics(100, 100, 49.5, 49.5, 100, 100)
    >>> fit = marker_pose(img, camera, 3, 0.06, dictionary="DICT_4X4_50", srgb=False)  # 1 mm per px: 0.1 m away
    >>> fit.ok, np.round(fit.camera_from_container[:3, 3], 3).tolist()
    (True, [0.0, 0.0, 0.1])
    >>> marker_pose(img, camera, 4, 0.06, dictionary="DICT_4X4_50").reason
    'marker 4 of DICT_4X4_50 not found (seen: [3])'
    """
    import cv2

    camera = _check_camera(camera)
    gray = gray_u8("image", image)
    if (gray.shape[1], gray.shape[0]) != camera.size:
        raise ShapeError(f"`image` is {gray.shape[1]}x{gray.shape[0]}, `camera` is {camera.width}x{camera.height}")
    check_dictionary(dictionary)
    d = _dictionary(dictionary)
    marker_id = as_int("marker_id", marker_id, minimum=0)
    if marker_id >= d.bytesList.shape[0]:
        raise InputError(f"`marker_id` must be < {d.bytesList.shape[0]} (the size of {dictionary}), got {marker_id}")
    obj = marker_corners_in_marker(marker_length)
    marker_from_container = np.eye(4) if container_from_marker is None else invert(as_rigid("container_from_marker", container_from_marker))

    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(d, params).detectMarkers(gray)
    seen = [] if ids is None else sorted(int(i) for i in ids.reshape(-1))
    hits = [] if ids is None else [k for k, i in enumerate(ids.reshape(-1)) if int(i) == marker_id]
    nan = float("nan")
    if not hits:
        return MarkerPose(None, None, nan, nan, "no_marker", f"marker {marker_id} of {dictionary} not found (seen: {seen})")
    if len(hits) > 1:
        return MarkerPose(None, None, nan, nan, "no_marker", f"marker {marker_id} of {dictionary} seen {len(hits)} times")
    xy = refine_marker_corners(gray, np.asarray(corners[hits[0]], np.float64).reshape(4, 2), camera, d.markerSize + 2, srgb=srgb)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, xy, camera.K, camera.dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not n:
        return MarkerPose(None, None, nan, nan, "no_pose", "PnP found no pose", xy)
    errs = np.asarray(errs, np.float64).reshape(-1)
    best = int(np.argmin(errs))
    rvec, tvec = cv2.solvePnPRefineLM(obj, xy, camera.K, camera.dist, rvecs[best], tvecs[best])
    T = _rigid_from_rvec(rvec, tvec)
    if T[2, 3] <= 0:
        return MarkerPose(None, None, nan, nan, "no_pose", "the pose puts the marker behind the camera", xy)
    amb = 1.0 if len(errs) < 2 or errs.max() <= 0 else float(errs.min() / errs.max())
    return MarkerPose(T @ marker_from_container, T, _rms(camera, T, obj, xy), amb, "ok", "", xy)
