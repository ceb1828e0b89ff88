"""What every container detector returns: `Detection`, the `Detector` protocol, boxes and NMS.

The contract of a detector
    ``detect(image) -> list[Detection]``. ``image`` is an image as `geolevel.conventions`
    defines it: an ``(H, W)`` or ``(H, W, 3)`` RGB array indexed ``image[y, x]``, uint8
    (0..255), uint16 (0..65535) or float (0..1). The list is ordered by descending score (ties
    keep the detector's order) and holds at most one box per object after non-maximum
    suppression.

Boxes
    A box is ``[x, y, w, h]`` float64 pixels in the conventions' pixel frame: ``(x, y)`` its
    top-left corner and ``w, h >= 0`` its size, with ``(0, 0)`` the centre of the top-left
    pixel. Pixel ``(i, j)`` covers ``[i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]``, so the box
    covering a whole ``W x H`` image is ``[-0.5, -0.5, W, H]``; detectors clip their boxes to
    it (`clip_boxes`) and drop those left empty. Arrays of boxes are ``(N, 4)``.

Classes and scores
    ``class_id`` indexes the detector's ``class_names``; ``class_name`` repeats the name.
    ``score`` is a confidence in ``[0, 1]`` (1 for a box the user gave).

Examples
--------
>>> d = Detection([10.0, 20.0, 30.0, 40.0], 0, "beaker", 0.9)
>>> d.xyxy.tolist(), d.center.tolist()
([10.0, 20.0, 40.0, 60.0], [25.0, 40.0])
>>> boxes = np.array([[0, 0, 10, 10], [1, 0, 10, 10], [30, 30, 5, 5]], float)
>>> nms(boxes, [0.9, 0.8, 0.7], iou_threshold=0.5).tolist()
[0, 2]
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import DTypeError, InputError, ShapeError
from ..validate import as_array, as_bool, as_int, as_matrix, as_points, as_scalar


def as_boxes(name: str, boxes) -> np.ndarray:
    """``boxes`` as a finite ``(N, 4)`` float64 ``[x, y, w, h]`` array (a copy), ``w, h >= 0``.

    Examples
    --------
    >>> as_boxes("boxes", [[0, 0, 2, 3]]).tolist()
    [[0.0, 0.0, 2.0, 3.0]]
    >>> as_boxes("boxes", [[0, 0, -2, 3]])
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `boxes` must have sizes w, h >= 0, got 1 negative
    """
    b = as_points(name, boxes, 4)
    neg = int(np.sum(np.any(b[:, 2:] < 0, axis=1)))
    if neg:
        raise InputError(f"`{name}` must have sizes w, h >= 0, got {neg} negative")
    return b


def box_iou(boxes_a, boxes_b) -> np.ndarray:
    """Intersection over union of every pair of boxes: ``(N, M)`` in ``[0, 1]``.

    Two boxes without area (or disjoint ones) have IoU 0.

    Parameters
    ----------
    boxes_a : (N, 4) float64 array
        ``[x, y, w, h]`` pixels.
    boxes_b : (M, 4) float64 array
        ``[x, y, w, h]`` pixels.

    Returns
    -------
    (N, M) float64 array

    Examples
    --------
    >>> box_iou([[0, 0, 2, 2]], [[1, 0, 2, 2], [5, 5, 1, 1]]).round(4).tolist()
    [[0.3333, 0.0]]
    """
    a = as_boxes("boxes_a", boxes_a)
    b = as_boxes("boxes_b", boxes_b)
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 0] + a[:, None, 2], b[None, :, 0] + b[None, :, 2])
    y1 = np.minimum(a[:, None, 1] + a[:, None, 3], b[None, :, 1] + b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def clip_boxes(boxes, width: int, height: int) -> np.ndarray:
    """Boxes cut to a ``width x height`` image, ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.

    A box outside the image comes back with zero width or height.

    Examples
    --------
    >>> clip_boxes([[-5.0, 2.0, 10.0, 100.0]], 8, 6).tolist()
    [[-0.5, 2.0, 5.5, 3.5]]
    """
    b = as_boxes("boxes", boxes)
    W = as_int("width", width, minimum=1)
    H = as_int("height", height, minimum=1)
    x0 = np.clip(b[:, 0], -0.5, W - 0.5)
    y0 = np.clip(b[:, 1], -0.5, H - 0.5)
    x1 = np.clip(b[:, 0] + b[:, 2], -0.5, W - 0.5)
    y1 = np.clip(b[:, 1] + b[:, 3], -0.5, H - 0.5)
    return np.stack([x0, y0, x1 - x0, y1 - y0], axis=1)


def nms(boxes, scores, class_ids=None, iou_threshold: float = 0.45, max_detections: int | None = None) -> np.ndarray:
    """Greedy non-maximum suppression, per class: indices of the boxes kept, best first.

    A box is dropped when its IoU with a kept box of higher score (and, with ``class_ids``, of
    the same class) is above ``iou_threshold``. Boxes of different classes never suppress each
    other; ``class_ids=None`` puts all boxes in one class. Equal scores keep input order.

    Parameters
    ----------
    boxes : (N, 4) float64 array
        ``[x, y, w, h]`` pixels.
    scores : (N,) float array
        Confidences.
    class_ids : (N,) int array, optional
        Class of each box.
    iou_threshold : float
        In ``[0, 1]``.
    max_detections : int, optional
        Keep at most this many (of all classes).

    Returns
    -------
    (K,) int64 array
        Indices into ``boxes``, by descending score.

    Examples
    --------
    >>> boxes = np.array([[0, 0, 10, 10], [1, 0, 10, 10], [1, 1, 10, 10]], float)
    >>> nms(boxes, [0.9, 0.8, 0.7], class_ids=[0, 0, 1]).tolist()
    [0, 2]
    >>> nms(np.zeros((0, 4)), np.zeros(0)).tolist()
    []
    >>> nms(boxes, ["high", "low", "low"])
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `scores` must be a real (N,) array, got dtype <U4
    """
    b = as_boxes("boxes", boxes)
    s = as_array("scores", scores, "a real (N,) array").astype(np.float64)
    if s.shape != (len(b),):
        raise ShapeError(f"`scores` must be a ({len(b)},) array like `boxes`, got shape {s.shape}")
    if not np.all(np.isfinite(s)):
        raise InputError(f"`scores` must be finite, got {int(np.sum(~np.isfinite(s)))} non-finite values")
    if class_ids is None:
        c = np.zeros(len(b), dtype=np.int64)
    else:
        c = np.asarray(class_ids)
        if c.shape != (len(b),):
            raise ShapeError(f"`class_ids` must be a ({len(b)},) array like `boxes`, got shape {c.shape}")
        if c.size and not np.issubdtype(c.dtype, np.integer):
            raise DTypeError(f"`class_ids` must be integers, got dtype {c.dtype}")
        c = c.astype(np.int64)
    thr = as_scalar("iou_threshold", iou_threshold, nonnegative=True)
    if thr > 1:
        raise InputError(f"`iou_threshold` must be in [0, 1], got {thr}")
    cap = len(b) if max_detections is None else as_int("max_detections", max_detections, minimum=0)
    kept = []
    for cls in np.unique(c):
        idx = np.flatnonzero(c == cls)
        idx = idx[np.argsort(-s[idx], kind="stable")]
        iou = box_iou(b[idx], b[idx])
        alive = np.ones(len(idx), dtype=bool)
        for i in range(len(idx)):
            if alive[i]:
                kept.append(idx[i])
                alive[i + 1:] &= iou[i, i + 1:] <= thr
    kept = np.asarray(kept, dtype=np.int64)
    kept = kept[np.lexsort((kept, -s[kept]))] if len(kept) else kept
    return kept[:cap]


@dataclass(frozen=True, eq=False)
class Detection:
    """One detected container: its box, class and score.

    Attributes
    ----------
    box : (4,) float64 array
        ``[x, y, w, h]`` pixels: top-left corner and size, in the conventions' pixel frame
        (see the module docstring). Read-only.
    class_id : int
        Index into the detector's ``class_names``.
    class_name : str
        That class's name.
    score : float
        Confidence in ``[0, 1]``.

    Examples
    --------
    >>> Detection([0, 0, 4, 2], 1, "flask", 1.0).area
    8.0
    >>> Detection([0, 0, 4], 1, "flask", 1.0)
    Traceback (most recent call last):
    ...
    geolevel.errors.ShapeError: `box` must be a (4,) array, got (3,)
    """

    box: np.ndarray
    class_id: int
    class_name: str
    score: float

    def __post_init__(self):
        box = as_boxes("box", as_matrix("box", self.box, (4,))[None])[0]
        box.setflags(write=False)
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "class_id", as_int("class_id", self.class_id, minimum=0))
        if not isinstance(self.class_name, str):
            raise DTypeError(f"`class_name` must be a str, got {type(self.class_name).__name__}")
        score = as_scalar("score", self.score)
        if not 0.0 <= score <= 1.0:
            raise InputError(f"`score` must be in [0, 1], got {score}")
        object.__setattr__(self, "score", score)

    @property
    def xyxy(self) -> np.ndarray:
        """``[x0, y0, x1, y1]``: the top-left and bottom-right corners (pixels)."""
        x, y, w, h = self.box
        return np.array([x, y, x + w, y + h])

    @property
    def center(self) -> np.ndarray:
        """``(2,)`` centre ``(x, y)`` of the box (pixels)."""
        x, y, w, h = self.box
        return np.array([x + w / 2, y + h / 2])

    @property
    def area(self) -> float:
        """``w * h`` (square pixels)."""
        return float(self.box[2] * self.box[3])


@runtime_checkable
class Detector(Protocol):
    """Anything with ``detect(image) -> list[Detection]`` under the contract of this module.

    Examples
    --------
    >>> from geolevel.detect import RegionDetector
    >>> isinstance(RegionDetector([[0, 0, 5, 5]]), Detector)
    True
    """

    def detect(self, image) -> list[Detection]:
        """Containers in ``image``, by descending score."""
        ...


@dataclass(frozen=True)
class DetectorOptions:
    """Thresholds of a scoring detector.

    Attributes
    ----------
    score_threshold : float
        Keep a candidate when its score is >= this (0.25, YOLO's usual confidence cut).
    iou_threshold : float
        NMS drops a box overlapping a better one of its class by more than this (0.45).
    max_detections : int
        At most this many detections per image (100).
    class_agnostic : bool
        NMS across classes (False: a beaker never suppresses a flask).

    Examples
    --------
    >>> DetectorOptions(score_threshold=0.5).iou_threshold
    0.45
    >>> DetectorOptions(iou_threshold=1.5)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `iou_threshold` must be in [0, 1], got 1.5
    """

    score_threshold: float = 0.25
    iou_threshold: float = 0.45
    max_detections: int = 100
    class_agnostic: bool = False

    def __post_init__(self):
        for name in ("score_threshold", "iou_threshold"):
            v = as_scalar(name, getattr(self, name), nonnegative=True)
            if v > 1:
                raise InputError(f"`{name}` must be in [0, 1], got {v}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "max_detections", as_int("max_detections", self.max_detections, minimum=1))
        object.__setattr__(self, "class_agnostic", as_bool("class_agnostic", self.class_agnostic))


def as_class_names(name: str, class_names) -> tuple[str, ...]:
    """``class_names`` as a non-empty tuple of str, or an error naming ``name``.

    Examples
    --------
    >>> as_class_names("class_names", ["beaker", "flask"])
    ('beaker', 'flask')
    """
    if isinstance(class_names, str) or not hasattr(class_names, "__iter__"):
        raise DTypeError(f"`{name}` must be a sequence of str, got {type(class_names).__name__}")
    names = tuple(class_names)
    if not names:
        raise InputError(f"`{name}` must name at least one class, got none")
    bad = [n for n in names if not isinstance(n, str)]
    if bad:
        raise DTypeError(f"`{name}` must be a sequence of str, got {bad[0]!r}")
    return names


def detections_from_arrays(boxes, scores, class_ids, class_names) -> list[Detection]:
    """`Detection` records from parallel arrays, in the given order.

    Examples
    --------
    >>> dets = detections_from_arrays([[0, 0, 1, 1]], [0.5], [1], ("a", "b"))
    >>> dets[0].class_name, dets[0].score
    ('b', 0.5)
    >>> detections_from_arrays([[0, 0, 1, 1]], ["0.5"], [1], ("a", "b"))
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `scores` must be a real (N,) array, got dtype <U3
    """
    b = as_boxes("boxes", boxes)
    s = as_array("scores", scores, "a real (N,) array").astype(np.float64).reshape(-1)
    c = np.asarray(class_ids).reshape(-1)
    if len(s) != len(b) or len(c) != len(b):
        raise ShapeError(f"`scores` and `class_ids` must have {len(b)} entries like `boxes`, got {len(s)} and {len(c)}")
    names = as_class_names("class_names", class_names)
    out = []
    for box, score, cid in zip(b, s, c):
        if not isinstance(cid, (numbers.Integral, np.integer)) or not 0 <= cid < len(names):
            raise InputError(f"`class_ids` must index `class_names` (0..{len(names) - 1}), got {cid!r}")
        out.append(Detection(box, int(cid), names[int(cid)], float(score)))
    return out
