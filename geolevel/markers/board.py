"""ChArUco calibration boards: their description, a printable image, and their detection.

The board frame is OpenCV's ``CharucoBoard`` frame: the origin is the outer corner of the top-left
square of the printed board, x runs to the right along the first row of squares, y down the
columns, z = x cross y points into the print (away from a viewer facing it). A board lying face
up on a table therefore has its z axis pointing down, against "up". Chessboard corner ``k`` (the
ids of `BoardDetection.ids`) is the inner corner at ``((k % (squares_x - 1) + 1) * square_length,
(k // (squares_x - 1) + 1) * square_length, 0)``.

Examples
--------
>>> spec = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
>>> spec.n_corners, spec.n_markers
(24, 17)
>>> image = board_image(spec, px_per_mm=2, margin=0.005)
>>> image.shape, image.dtype
((320, 440), dtype('uint8'))
>>> found = detect_board(image, spec)
>>> found.ok, found.n_corners, found.marker_count
(True, 24, 17)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..errors import DTypeError, InputError, ShapeError
from ..validate import as_bool, as_image, as_int, as_scalar

#: Whole-family dictionaries probed when no marker of the board's dictionary is seen, to tell
#: "another dictionary" from "no board": every smaller predefined dictionary is a prefix of one.
_PROBE_DICTIONARIES = ("DICT_4X4_1000", "DICT_5X5_1000", "DICT_6X6_1000", "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL",
                       "DICT_APRILTAG_36h11", "DICT_APRILTAG_25h9", "DICT_APRILTAG_16h5", "DICT_ARUCO_MIP_36h12")
#: Markers of another dictionary needed to call a board "of the wrong dictionary": one decoded
#: marker can be a false positive on a textured background.
_MIN_FOREIGN_MARKERS = 2
#: Board markers found but no chessboard corner interpolated from them: with this many the
#: markers are not laid out as this board's are (another size), rather than merely too few.
_MIN_MARKERS_LAYOUT = 4


def dictionary_names() -> tuple[str, ...]:
    """The predefined ArUco dictionary names OpenCV knows, e.g. ``"DICT_5X5_100"``.

    Examples
    --------
    >>> "DICT_5X5_100" in dictionary_names() and "DICT_APRILTAG_36h11" in dictionary_names()
    True
    """
    import cv2

    return tuple(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and isinstance(getattr(cv2.aruco, n), int)))


@functools.cache
def _dictionary(name: str):
    import cv2

    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def check_dictionary(name: str, parameter: str = "dictionary") -> str:
    """``name`` if it is a predefined ArUco dictionary, else an `InputError` naming ``parameter``.

    Examples
    --------
    >>> check_dictionary("DICT_4X4_50")
    'DICT_4X4_50'
    >>> check_dictionary("DICT_5x5_100")
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `dictionary` must be a predefined ArUco dictionary such as 'DICT_5X5_100', got 'DICT_5x5_100'
    """
    if not isinstance(name, str):
        raise DTypeError(f"`{parameter}` must be a dictionary name (str), got {type(name).__name__}")
    if name not in dictionary_names():
        raise InputError(f"`{parameter}` must be a predefined ArUco dictionary such as 'DICT_5X5_100', got {name!r}")
    return name


def dictionary_size(name: str) -> int:
    """Number of markers in a predefined dictionary.

    Examples
    --------
    >>> dictionary_size("DICT_5X5_100")
    100
    """
    return int(_dictionary(check_dictionary(name)).bytesList.shape[0])


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: squares, their size and the markers' dictionary.

    Parameters
    ----------
    squares_x, squares_y : int
        Squares along x (the rows, to the right) and y (down), each >= 2.
    square_length : float
        Side of a chessboard square (m), as printed (measure the print).
    marker_length : float
        Side of a marker, its black border included (m); less than ``square_length``.
    dictionary : str
        Predefined ArUco dictionary name (default ``"DICT_5X5_100"``); it must hold the board's
        ``squares_x * squares_y // 2`` markers (ids 0 to n - 1).
    legacy_pattern : bool
        The pattern of OpenCV < 4.6 and of some third-party generators (calib.io), which differs
        from today's for an even ``squares_y`` (default False).

    Examples
    --------
    >>> BoardSpec(7, 5, 0.03, 0.022).size
    (0.21, 0.15)
    >>> BoardSpec(7, 5, 0.03, 0.035)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `marker_length` must be less than `square_length` (0.03 m), got 0.035 m
    """

    squares_x: int
    squares_y: int
    square_length: float
    marker_length: float
    dictionary: str = "DICT_5X5_100"
    legacy_pattern: bool = False

    def __post_init__(self):
        object.__setattr__(self, "squares_x", as_int("squares_x", self.squares_x, minimum=2))
        object.__setattr__(self, "squares_y", as_int("squares_y", self.squares_y, minimum=2))
        sq = as_scalar("square_length", self.square_length, positive=True)
        mk = as_scalar("marker_length", self.marker_length, positive=True)
        if not mk < sq:
            raise InputError(f"`marker_length` must be less than `square_length` ({sq:g} m), got {mk:g} m")
        object.__setattr__(self, "square_length", sq)
        object.__setattr__(self, "marker_length", mk)
        check_dictionary(self.dictionary)
        object.__setattr__(self, "legacy_pattern", as_bool("legacy_pattern", self.legacy_pattern))
        available = dictionary_size(self.dictionary)
        if self.n_markers > available:
            raise InputError(f"`dictionary` {self.dictionary} has {available} markers, a {self.squares_x}x{self.squares_y} "
                             f"board needs {self.n_markers}")

    @property
    def n_markers(self) -> int:
        """Markers on the board (in the white squares), ids ``0 .. n_markers - 1``."""
        return self.squares_x * self.squares_y // 2

    @property
    def n_corners(self) -> int:
        """Inner chessboard corners, ids ``0 .. n_corners - 1``."""
        return (self.squares_x - 1) * (self.squares_y - 1)

    @property
    def size(self) -> tuple[float, float]:
        """``(width, height)`` of the squares' area (m)."""
        return (self.squares_x * self.square_length, self.squares_y * self.square_length)

    @property
    def corners_in_board(self) -> np.ndarray:
        """``(n_corners, 3)`` float64: every inner corner in the board frame (m), by id."""
        k = np.arange(self.n_corners)
        nx = self.squares_x - 1
        return np.stack([(k % nx + 1) * self.square_length, (k // nx + 1) * self.square_length, np.zeros(len(k))], axis=1)

    def describe(self) -> str:
        """One line for messages: ``7x5 DICT_5X5_100 board``."""
        return f"{self.squares_x}x{self.squares_y} {self.dictionary} board"


@functools.lru_cache(maxsize=32)
def _cv_board(spec: BoardSpec):
    import cv2

    board = cv2.aruco.CharucoBoard((spec.squares_x, spec.squares_y), spec.square_length, spec.marker_length,
                                   _dictionary(spec.dictionary))
    board.setLegacyPattern(spec.legacy_pattern)
    return board


def _check_spec(spec) -> BoardSpec:
    if not isinstance(spec, BoardSpec):
        raise DTypeError(f"`spec` must be a BoardSpec, got {type(spec).__name__}")
    return spec


#: Largest board image (pixels): an A0 sheet at 600 dpi is ~0.6 Gpx; more is a unit mistake, not a print.
MAX_BOARD_PIXELS = 1e9


def board_image(spec: BoardSpec, *, dpi: float | None = None, px_per_mm: float | None = None, square_px: int | None = None,
                margin: float = 0.01) -> np.ndarray:
    """A printable image of the board: black on white, the squares a whole number of pixels.

    Exactly one resolution is given: ``dpi`` (dots per inch, to print at 100 %), ``px_per_mm``,
    or ``square_px`` (pixels per square, for textures whose scale must be exact). Squares are
    ``round(square_length * resolution)`` pixels, so a print at ``dpi`` has squares within half a
    pixel (0.04 mm at 300 dpi) of ``square_length``; measure the print for the `BoardSpec`.

    Parameters
    ----------
    spec : BoardSpec
        The board.
    dpi, px_per_mm : float, optional
        Print resolution; 300 dpi if no resolution is given.
    square_px : int, optional
        Pixels per square side.
    margin : float
        White border around the squares (m, default 10 mm), rounded to whole pixels; both sides
        get the same number of pixels.

    Returns
    -------
    (H, W) uint8 array
        ``W = squares_x * s + 2 m`` and ``H = squares_y * s + 2 m`` for ``s`` pixels per square
        and ``m`` margin pixels; square ``(i, j)`` covers columns ``m + i s`` to ``m + (i + 1) s - 1``.

    Examples
    --------
    >>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
    >>> board_image(spec, square_px=20, margin=0.0).shape
    (80, 100)
    >>> board_image(spec, dpi=300).shape
    (2124, 2596)
    >>> board_image(spec, dpi=300, px_per_mm=10)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: give one of `dpi`, `px_per_mm`, `square_px`, got 2
    """
    spec = _check_spec(spec)
    given = [v for v in (dpi, px_per_mm, square_px) if v is not None]
    if len(given) > 1:
        raise InputError(f"give one of `dpi`, `px_per_mm`, `square_px`, got {len(given)}")
    if square_px is not None:
        s = as_int("square_px", square_px, minimum=1)
        px_per_m = s / spec.square_length
    else:
        if px_per_mm is not None:
            px_per_m = as_scalar("px_per_mm", px_per_mm, positive=True) * 1000.0
        else:
            px_per_m = as_scalar("dpi", 300.0 if dpi is None else dpi, positive=True) / 0.0254
        s = int(round(spec.square_length * px_per_m))
    margin_px = int(round(as_scalar("margin", margin, nonnegative=True) * px_per_m))
    bits = _dictionary(spec.dictionary).markerSize + 2
    marker_px = spec.marker_length / spec.square_length * s
    if marker_px < bits:
        raise InputError(f"the resolution gives markers of {marker_px:.1f} px, fewer than their {bits} cells: "
                         "raise `dpi`, `px_per_mm` or `square_px`")
    size = (spec.squares_x * s + 2 * margin_px, spec.squares_y * s + 2 * margin_px)
    if size[0] * size[1] > MAX_BOARD_PIXELS:
        raise InputError(f"the resolution gives a {size[0]}x{size[1]} px board, over {MAX_BOARD_PIXELS / 1e6:g} Mpx: "
                         "lower `dpi`, `px_per_mm` or `square_px`")
    return _cv_board(spec).generateImage(size, marginSize=margin_px, borderBits=1)


@dataclass(frozen=True, eq=False)
class BoardDetection:
    """The chessboard corners of a board found in an image, or the reason none were.

    Attributes
    ----------
    xy_in_image : (N, 2) float64 array
        Corner positions (px, ``(x, y)``), as seen (distorted).
    ids : (N,) int64 array
        Corner ids (see the module docstring).
    points_in_board : (N, 3) float64 array
        The same corners in the board frame (m).
    marker_ids : (M,) int64 array
        Ids of the board's markers found.
    marker_xy : (M, 4, 2) float64 array
        Their corners (px), clockwise from the top-left of the printed marker.
    image_size : (int, int)
        ``(width, height)`` of the image.
    status : str
        ``"ok"``, ``"no_board"``, ``"wrong_board"`` (markers of another dictionary, ids not on
        this board, or markers not laid out as on it) or ``"too_few_corners"``.
    reason : str
        Why the status is not ``"ok"``.
    """

    xy_in_image: np.ndarray
    ids: np.ndarray
    points_in_board: np.ndarray
    marker_ids: np.ndarray
    marker_xy: np.ndarray
    image_size: tuple[int, int]
    status: str
    reason: str = ""
    foreign_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def ok(self) -> bool:
        """True if enough corners of the right board were found."""
        return self.status == "ok"

    @property
    def n_corners(self) -> int:
        """Number of corners found."""
        return int(len(self.ids))

    @property
    def marker_count(self) -> int:
        """Number of the board's markers found."""
        return int(len(self.marker_ids))


def gray_u8(name: str, image) -> np.ndarray:
    """An image as ``(H, W)`` uint8 gray (RGB averaged by luma; floats read as [0, 1], uint16 scaled).

    Examples
    --------
    >>> gray_u8("image", np.full((2, 3, 3), 1.0)).tolist()
    [[255, 255, 255], [255, 255, 255]]
    """
    import cv2

    img = as_image(name, image)
    if img.dtype == np.uint16:
        img = (img / 257.0).round().astype(np.uint8)
    elif img.dtype != np.uint8:
        img = (np.clip(np.nan_to_num(img), 0.0, 1.0) * 255.0).round().astype(np.uint8)
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(img)


def _probe_other_dictionaries(gray, own: str):
    import cv2

    own_family = own.rsplit("_", 1)[0] if own.count("_") >= 2 else own
    found = []
    for name in _PROBE_DICTIONARIES:
        if name.rsplit("_", 1)[0] == own_family or name == own:
            continue
        _, ids, _ = cv2.aruco.ArucoDetector(_dictionary(name)).detectMarkers(gray)
        if ids is not None and len(ids) >= _MIN_FOREIGN_MARKERS:
            found.append((len(ids), name))
    return sorted(found, reverse=True)


def detect_board(image, spec: BoardSpec, camera=None, *, min_corners: int = 4) -> BoardDetection:
    """Find a ChArUco board's markers and chessboard corners (sub-pixel) in an image.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        RGB or gray, uint8, uint16 or float in [0, 1].
    spec : BoardSpec
        The board to look for.
    camera : Camera, optional
        If given (of the image's size), corners are interpolated through an approximate board
        pose with its distortion instead of local homographies.
    min_corners : int
        Fewest corners for ``ok`` (default 4, what a board pose needs); also not all on a line.

    Returns
    -------
    BoardDetection
        Corners, ids and board-frame points; ``status`` and ``reason`` when not ``ok``.

    Examples
    --------
    >>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
    >>> detect_board(np.full((60, 80), 255, np.uint8), spec).reason
    'no marker found'
    >>> other = board_image(BoardSpec(5, 4, 0.04, 0.03, "DICT_6X6_50"), square_px=30)
    >>> d = detect_board(other, spec)
    >>> d.status, d.reason
    ('wrong_board', 'no marker of DICT_4X4_50, but 10 of DICT_6X6_1000: a board of another dictionary?')
    """
    import cv2

    from ..camera import Camera

    spec = _check_spec(spec)
    gray = gray_u8("image", image)
    size = (gray.shape[1], gray.shape[0])
    min_corners = as_int("min_corners", min_corners, minimum=4)
    params = cv2.aruco.CharucoParameters()
    if camera is not None:
        if not isinstance(camera, Camera):
            raise DTypeError(f"`camera` must be a Camera, got {type(camera).__name__}")
        if camera.size != size:
            raise ShapeError(f"`camera` is {camera.width}x{camera.height}, the image {size[0]}x{size[1]}")
        params.cameraMatrix = camera.K
        params.distCoeffs = camera.dist.reshape(1, 5)
    detector = cv2.aruco.CharucoDetector(_cv_board(spec), params)
    corners, ids, marker_corners, marker_ids = detector.detectBoard(gray)

    mids = np.zeros(0, np.int64) if marker_ids is None else marker_ids.reshape(-1).astype(np.int64)
    mxy = np.zeros((0, 4, 2)) if not len(mids) else np.asarray(marker_corners, np.float64).reshape(-1, 4, 2)
    on = mids < spec.n_markers
    foreign = np.sort(mids[~on])
    mids, mxy = mids[on], mxy[on]
    order = np.argsort(mids, kind="stable")
    mids, mxy = mids[order], mxy[order]
    cids = np.zeros(0, np.int64) if ids is None else ids.reshape(-1).astype(np.int64)
    cxy = np.zeros((0, 2)) if ids is None else np.asarray(corners, np.float64).reshape(-1, 2)
    order = np.argsort(cids, kind="stable")
    cids, cxy = cids[order], cxy[order]
    pts = spec.corners_in_board[cids]

    def result(status, reason=""):
        return BoardDetection(cxy, cids, pts, mids, mxy, size, status, reason, foreign)

    if len(mids) == 0 and len(foreign) == 0:
        others = _probe_other_dictionaries(gray, spec.dictionary)
        if others:
            n, name = others[0]
            return result("wrong_board", f"no marker of {spec.dictionary}, but {n} of {name}: a board of another dictionary?")
        return result("no_board", "no marker found")
    if len(mids) == 0 or len(foreign) > len(mids):
        shown = foreign[:8].tolist()
        return result("wrong_board", f"markers {shown}{'...' if len(foreign) > 8 else ''} are not on the {spec.describe()} "
                                     f"(ids 0-{spec.n_markers - 1}); {len(mids)} of its markers found: a board of another size?")
    if len(cids) == 0 and len(mids) >= _MIN_MARKERS_LAYOUT:
        return result("wrong_board", f"{len(mids)} markers found but not laid out as on the {spec.describe()}: "
                                     "a board of another size or pattern?")
    if len(cids) < min_corners:
        return result("too_few_corners", f"{len(cids)} corners found ({len(mids)} markers), {min_corners} needed")
    if _cv_board(spec).checkCharucoCornersCollinear(cids.astype(np.int32).reshape(-1, 1)):
        return result("too_few_corners", f"the {len(cids)} corners found are all on one line")
    return result("ok")
