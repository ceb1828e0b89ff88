"""The metrics of the DTLD paper and its evaluation code, and geolevel's error statistics.

CL-IoU (contact-line IoU): the predicted and the ground-truth line are each restricted to the
instance's visible mask, sorted by x, near-duplicate x removed, resampled as a spline y(x) to 20
points (at least 4 needed), drawn as polylines of width ``e`` (30 px at 1280x720, scaled with
the image width), and the IoU of the two drawn masks is taken. A hit at threshold t is
``IoU >= t``; precision = hits / detected, recall = hits / instances, F1 = 2PR / (P + R),
mF1 = mean F1 over t = 0.50, 0.55, ..., 0.95.

Two modes: ``"strict"`` (default) counts an instance without a prediction as a miss in every
metric; ``"dtld"`` reproduces the released code, which skips such instances silently.

Examples
--------
>>> import numpy as np
>>> gt = np.stack([np.linspace(100, 500, 20), np.full(20, 300.0)], axis=1)
>>> round(cl_iou(gt + [0, 4], gt, (720, 1280)), 3)
0.768
>>> s = contact_line_scores([0.9, 0.6, None], mode="strict")
>>> round(s.f1[0.5], 3), round(s.recall[0.5], 3)
(0.8, 0.667)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .errors import DTypeError, InputError, ShapeError
from .validate import as_array, as_int, as_points, as_scalar, choice

#: CL-IoU line width (px) at 1280 px image width, as in the DTLD evaluation code.
CL_WIDTH_PX_AT_1280 = 30.0
#: Points of the resampled lines.
CL_POINTS = 20
THRESHOLDS = tuple(round(0.5 + 0.05 * k, 2) for k in range(10))
#: OpenCV's largest line thickness (``MAX_THICKNESS`` in imgproc/drawing.cpp).
_MAX_THICKNESS = 32767
#: Largest |coordinate| (px) of a line: drawn points are int32 for OpenCV, with room for the spline's overshoot.
_MAX_COORD_PX = 2.0**30
#: Largest image side (px) `cl_iou` draws on: above any camera's (8K video is 7680 px wide), and
#: the two masks of a square image this size already take 2 GiB, so a larger shape is a mistake.
MAX_IMAGE_SIDE_PX = 2**15


def _as_values(name: str, value) -> np.ndarray:
    """``value`` as a finite 1-D float64 array, or an error naming ``name``."""
    arr = as_array(name, value, "a numeric array").astype(np.float64)
    if arr.ndim != 1:
        raise ShapeError(f"`{name}` must be a 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite, got {int(np.sum(~np.isfinite(arr)))} non-finite values")
    return arr


def _as_mask(name: str, value, shape=None) -> np.ndarray:
    """``value`` as an ``(H, W)`` bool array (nonzero = True), of ``shape`` when given."""
    if isinstance(value, (str, bytes)):
        raise DTypeError(f"`{name}` must be a bool or numeric (H, W) array, got {type(value).__name__}")
    arr = np.asarray(value)
    if not (arr.dtype == bool or np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise DTypeError(f"`{name}` must be a bool or numeric (H, W) array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.size == 0:
        raise ShapeError(f"`{name}` must be a non-empty (H, W) array, got shape {arr.shape}")
    if shape is not None and arr.shape != tuple(shape):
        raise ShapeError(f"`{name}` must have the shape of `image_shape` {tuple(shape)}, got {arr.shape}")
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite, got {int(np.sum(~np.isfinite(arr)))} non-finite values")
    return arr if arr.dtype == bool else arr != 0


def _as_image_shape(value) -> tuple[int, int]:
    """``(H, W)`` of an ``(H, W)`` or ``(H, W, C)`` shape of positive integers, each side <= `MAX_IMAGE_SIDE_PX`."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list, np.ndarray)):
        raise DTypeError(f"`image_shape` must be (H, W) or (H, W, C) of positive integers, got {type(value).__name__} {value!r}")
    if len(value) not in (2, 3):
        raise ShapeError(f"`image_shape` must be (H, W) or (H, W, C), got {len(value)} values {tuple(value)!r}")
    dims = [as_int(f"image_shape[{i}]", v, minimum=1) for i, v in enumerate(value)]
    if max(dims[:2]) > MAX_IMAGE_SIDE_PX:
        raise InputError(f"`image_shape` must be at most {MAX_IMAGE_SIDE_PX} px a side (`MAX_IMAGE_SIDE_PX`), got {tuple(dims)}")
    return dims[0], dims[1]


def _as_line(name: str, value) -> np.ndarray:
    """``value`` as an ``(N, 2)`` float64 array of real numbers; non-finite rows are allowed (`prepare_line` drops them)."""
    if not isinstance(value, (str, bytes)) and value is not None:
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError) as err:  # ragged: [[1, 2], [3]]
            raise ShapeError(f"`{name}` must be an (N, 2) array, got a ragged {type(value).__name__}") from err
        if arr.dtype.kind not in "biufO":  # complex would lose its imaginary part in the cast
            raise DTypeError(f"`{name}` must be an (N, 2) array of real numbers, got dtype {arr.dtype}")
        if arr.size == 0:
            return np.zeros((0, 2))  # [] as well as a (0, 2) array: no line
        value = arr
    p = as_points(name, value, 2, finite=False)
    big = np.abs(p[np.isfinite(p)])
    if np.any(big > _MAX_COORD_PX):
        raise InputError(f"`{name}` must have coordinates within +-{_MAX_COORD_PX:.0f} px, got {big.max()}")
    return p


def line_width_px(image_width: int) -> float:
    """CL-IoU line width for an image of this width (30 px at 1280).

    Parameters
    ----------
    image_width : int
        Image width (px), >= 1.

    Examples
    --------
    >>> line_width_px(640)
    15.0
    >>> line_width_px(-640)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `image_width` must be >= 1, got -640
    """
    return CL_WIDTH_PX_AT_1280 * as_int("image_width", image_width, minimum=1) / 1280.0


def prepare_line(xy, visible_mask=None, n: int = CL_POINTS):
    """The DTLD preprocessing of a line: restrict, sort by x, dedupe x, spline y(x) to ``n`` points.

    Returns None when fewer than 4 points remain (no line can be scored).

    Parameters
    ----------
    xy : (N, 2) array, pixels
        The line, real numbers; rows with a non-finite coordinate are dropped. N may be 0.
    visible_mask : (H, W) bool or numeric array, optional
        Nonzero where visible; points outside it (or outside the image) are dropped.
    n : int
        Points of the resampled line, >= 2.

    Examples
    --------
    >>> prepare_line(np.array([[0.0, 1.0], [1.0, 1.0]])) is None
    True
    """
    from scipy.interpolate import make_interp_spline

    p = _as_line("xy", xy)
    n = as_int("n", n, minimum=2)
    if visible_mask is not None:
        visible_mask = _as_mask("visible_mask", visible_mask)
    p = p[np.all(np.isfinite(p), axis=1)]
    if visible_mask is not None and len(p):
        h, w = visible_mask.shape
        xi = np.clip(np.round(p[:, 0]).astype(int), 0, w - 1)
        yi = np.clip(np.round(p[:, 1]).astype(int), 0, h - 1)
        inside = (p[:, 0] > -0.5) & (p[:, 0] < w - 0.5) & (p[:, 1] > -0.5) & (p[:, 1] < h - 0.5)
        p = p[inside & visible_mask[yi, xi]]
    if len(p) < 4:
        return None
    p = p[np.argsort(p[:, 0], kind="stable")]
    keep = np.concatenate([[True], np.diff(p[:, 0]) > 1e-3])
    p = p[keep]
    if len(p) < 4:
        return None
    spline = make_interp_spline(p[:, 0], p[:, 1], k=3)
    x = np.linspace(p[0, 0], p[-1, 0], n)
    return np.stack([x, spline(x)], axis=1)


def _draw(line, shape, width):
    import cv2

    m = np.zeros(shape, dtype=np.uint8)
    # The spline may overshoot far outside the image: keep the cast to int32 defined.
    pts = np.clip(np.round(line), -(2.0**31), 2.0**31 - 1).astype(np.int32)
    # OpenCV draws at least 1 px (thickness 0 is an error there, hit by images under 22 px wide).
    thickness = min(max(int(round(width)), 1), _MAX_THICKNESS)
    for a, b in zip(pts[:-1], pts[1:]):
        cv2.line(m, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 1, thickness)
    return m.astype(bool)


def cl_iou(pred_xy, gt_xy, image_shape, visible_mask=None, width=None) -> float:
    """CL-IoU of a predicted and a ground-truth contact line (0 when either cannot be scored).

    Parameters
    ----------
    pred_xy, gt_xy : (N, 2) arrays, pixels
        N may be 0; rows with a non-finite coordinate are dropped (see `prepare_line`).
    image_shape : (H, W) or (H, W, C) of positive integers
        ``H, W <= MAX_IMAGE_SIDE_PX``: the lines are drawn on two masks of this size.
    visible_mask : (H, W) bool or numeric array, optional
        The instance's visible mask (nonzero = visible); both lines are restricted to it first.
    width : float, optional
        Line width (px), > 0; default `line_width_px` of the image width. Drawn with OpenCV
        thickness ``round(width)``, at least 1.

    Examples
    --------
    >>> gt = np.stack([np.linspace(10, 60, 20), np.full(20, 30.0)], axis=1)
    >>> cl_iou(gt, gt, (48, 64), visible_mask=np.ones((48, 64), np.uint8))
    1.0
    >>> cl_iou(gt, gt, "48x64")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `image_shape` must be (H, W) or (H, W, C) of positive integers, got str '48x64'
    >>> cl_iou(gt + 0j, gt, (48, 64))
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `pred_xy` must be an (N, 2) array of real numbers, got dtype complex128
    """
    h, w = _as_image_shape(image_shape)
    if width is None:
        e = line_width_px(w)
    else:
        e = as_scalar("width", width, positive=True)
        if e > _MAX_THICKNESS:
            raise InputError(f"`width` must be <= {_MAX_THICKNESS} px (OpenCV's largest line thickness), got {e}")
    pred_xy, gt_xy = _as_line("pred_xy", pred_xy), _as_line("gt_xy", gt_xy)
    if visible_mask is not None:
        visible_mask = _as_mask("visible_mask", visible_mask, (h, w))
    p = prepare_line(pred_xy, visible_mask)
    g = prepare_line(gt_xy, visible_mask)
    if p is None or g is None:
        return 0.0
    mp, mg = _draw(p, (h, w), e), _draw(g, (h, w), e)
    union = np.logical_or(mp, mg).sum()
    return float(np.logical_and(mp, mg).sum() / union) if union else 0.0


@dataclass(frozen=True)
class ContactLineScores:
    """Precision, recall and F1 per threshold, mF1, mean CL-IoU, and the counts behind them."""

    precision: dict
    recall: dict
    f1: dict
    mf1: float
    mean_iou: float
    n_instances: int
    n_detected: int
    mode: str


def contact_line_scores(ious, mode: str = "strict", thresholds=THRESHOLDS) -> ContactLineScores:
    """Scores from per-instance CL-IoUs; ``None`` marks an instance with no prediction.

    Parameters
    ----------
    ious : iterable of float in [0, 1] or None
        One CL-IoU per instance (`cl_iou`), None where there is no prediction.
    mode : {"strict", "dtld"}
    thresholds : non-empty iterable of distinct floats in (0, 1]
        Hit thresholds; the dicts of the result are keyed by them (as floats).

    Examples
    --------
    >>> contact_line_scores([0.9, None], mode="dtld").recall[0.5]
    1.0
    >>> contact_line_scores([0.9, 1.5])
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `ious[1]` must be in [0, 1], got 1.5
    """
    choice("mode", mode, ("strict", "dtld"))
    vals = [None if v is None else _in_interval(f"ious[{i}]", v, closed=True)
            for i, v in enumerate(_as_list("ious", ious, "CL-IoUs in [0, 1] or None"))]
    thresholds = [_in_interval(f"thresholds[{i}]", t, closed=False)
                  for i, t in enumerate(_as_list("thresholds", thresholds, "numbers in (0, 1]"))]
    if not thresholds:
        raise InputError("`thresholds` must hold at least one threshold, got none")
    if len(set(thresholds)) != len(thresholds):
        raise InputError(f"`thresholds` must be distinct, got {thresholds}")
    detected = [v for v in vals if v is not None]
    if mode == "dtld":
        vals = detected  # the released code skips instances without a prediction
    n_total, n_det = len(vals), len(detected)
    P, Rc, F = {}, {}, {}
    for t in thresholds:
        hits = sum(1 for v in detected if v >= t)
        p = hits / n_det if n_det else 0.0
        r = hits / n_total if n_total else 0.0
        P[t], Rc[t], F[t] = p, r, (2 * p * r / (p + r) if p + r > 0 else 0.0)
    mean_iou = float(np.mean([v if v is not None else 0.0 for v in vals])) if vals else 0.0
    return ContactLineScores(P, Rc, F, float(np.mean(list(F.values()))), mean_iou, n_total, n_det, mode)


def _as_list(name: str, value, what: str) -> list:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise DTypeError(f"`{name}` must be a sequence of {what}, got {type(value).__name__} {value!r}")
    return list(value)


def _in_interval(name: str, value, *, closed: bool) -> float:
    """``value`` as a float in [0, 1] (``closed``) or (0, 1]."""
    v = as_scalar(name, value)
    if not (0.0 <= v <= 1.0 if closed else 0.0 < v <= 1.0):
        raise InputError(f"`{name}` must be in {'[0, 1]' if closed else '(0, 1]'}, got {v}")
    return v


def mape(pred, true) -> float:
    """Mean absolute percentage error as a fraction: ``mean |p - t| / t`` (t > 0 required).

    Parameters
    ----------
    pred, true : (N,) finite arrays of the same length
        N = 0 gives NaN.

    Examples
    --------
    >>> mape([11.0, 9.0], [10.0, 10.0])
    0.1
    """
    p, t = _as_values("pred", pred), _as_values("true", true)
    if p.shape != t.shape:
        raise InputError(f"`pred` and `true` must have the same shape, got {p.shape} and {t.shape}")
    if np.any(t <= 0):
        raise InputError("`true` must be > 0 for MAPE (an empty container has no percentage error)")
    return float(np.mean(np.abs(p - t) / t)) if len(t) else float("nan")


@dataclass(frozen=True)
class ErrorStats:
    """Absolute error statistics: median, 95th percentile, max, mean, count."""

    median: float
    p95: float
    max: float
    mean: float
    n: int


def abs_error_stats(pred, true) -> ErrorStats:
    """Statistics of ``|pred - true|`` (same units as the inputs).

    Parameters
    ----------
    pred, true : (N,) finite arrays of the same length
        N = 0 gives NaN statistics with ``n = 0``.

    Examples
    --------
    >>> abs_error_stats([1.0, 2.0, 4.0], [1.0, 1.0, 1.0]).median
    1.0
    """
    p, t = _as_values("pred", pred), _as_values("true", true)
    if p.shape != t.shape:
        raise InputError(f"`pred` and `true` must have the same shape, got {p.shape} and {t.shape}")
    e = np.abs(p - t)
    if e.size == 0:
        return ErrorStats(float("nan"), float("nan"), float("nan"), float("nan"), 0)
    return ErrorStats(float(np.median(e)), float(np.percentile(e, 95)), float(e.max()), float(e.mean()), int(e.size))


def keypoint_errors(pred, true) -> np.ndarray:
    """Per-keypoint L2 errors (px) of matching ``(N, 2)`` arrays (SPILL's keypoint metric).

    A NaN coordinate marks a missing keypoint and gives a NaN error; infinities are errors.

    Examples
    --------
    >>> keypoint_errors([[0, 0], [3, 4]], [[0, 0], [0, 0]]).tolist()
    [0.0, 5.0]
    """
    p, t = as_points("pred", pred, 2, finite=False), as_points("true", true, 2, finite=False)
    for name, a in (("pred", p), ("true", t)):
        if np.any(np.isinf(a)):
            raise InputError(f"`{name}` must be finite or NaN (a missing keypoint), got {int(np.sum(np.isinf(a)))} infinite values")
    if p.shape != t.shape:
        raise InputError(f"`pred` and `true` must have the same number of keypoints, got {len(p)} and {len(t)}")
    return np.linalg.norm(p - t, axis=1)
