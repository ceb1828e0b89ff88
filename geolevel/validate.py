"""Checks of user input that raise `geolevel.errors` naming the parameter; always on.

Every public function validates its arguments with these helpers, so the messages have one
form: "`name` must be <expected>, got <actual>".

Examples
--------
>>> as_points("xy_in_image", [[1, 2], [3, 4]], 2).shape
(2, 2)
>>> as_points("xy_in_image", [1, 2, 3], 2)
Traceback (most recent call last):
...
geolevel.errors.ShapeError: `xy_in_image` must be an (N, 2) array, got shape (3,)
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .errors import DTypeError, InputError, ShapeError


def _as_float_array(name: str, value) -> np.ndarray:
    if isinstance(value, (str, bytes)) or value is None:
        raise DTypeError(f"`{name}` must be a numeric array, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DTypeError(f"`{name}` must be a numeric array, got {type(value).__name__}") from err
    return arr


def as_array(name: str, value, expected: str, *, allow_bool: bool = False) -> np.ndarray:
    """``value`` as a numpy array of its own numeric dtype (bool excluded unless ``allow_bool``), or an error naming ``name``.

    ``expected`` completes the message: "`name` must be <expected>, got ...".

    Examples
    --------
    >>> as_array("faces", [[0, 1, 2]], "an (F, 3) integer array").dtype.kind
    'i'
    >>> as_array("depth", "2.0", "a numeric (N,) array")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `depth` must be a numeric (N,) array, got str
    """
    if isinstance(value, (str, bytes)) or value is None:
        raise DTypeError(f"`{name}` must be {expected}, got {type(value).__name__}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise DTypeError(f"`{name}` must be {expected}, got {type(value).__name__}") from err
    if arr.dtype.kind not in ("biuf" if allow_bool else "iuf"):
        raise DTypeError(f"`{name}` must be {expected}, got dtype {arr.dtype}")
    return arr


def as_points(name: str, value, dim: int, *, finite: bool = True) -> np.ndarray:
    """``value`` as an ``(N, dim)`` float64 array (a copy), or an error naming ``name``.

    A single point of shape ``(dim,)`` is not accepted: shapes are explicit.

    Examples
    --------
    >>> as_points("p", np.zeros((0, 3)), 3).shape
    (0, 3)
    """
    arr = _as_float_array(name, value)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ShapeError(f"`{name}` must be an (N, {dim}) array, got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite, got {int(np.sum(~np.isfinite(arr)))} non-finite values")
    return arr.copy()


def as_matrix(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a finite float64 array of exactly ``shape`` (a copy).

    Examples
    --------
    >>> as_matrix("K", np.eye(3), (3, 3)).dtype
    dtype('float64')
    >>> as_matrix("K", np.eye(4)[:3], (3, 3))
    Traceback (most recent call last):
    ...
    geolevel.errors.ShapeError: `K` must be a (3, 3) array, got (3, 4)
    """
    arr = _as_float_array(name, value)
    if arr.shape != tuple(shape):
        raise ShapeError(f"`{name}` must be a {tuple(shape)} array, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite, got {arr.tolist()}")
    return arr.copy()


def as_scalar(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite float, optionally > 0 or >= 0, or an error naming ``name``.

    Examples
    --------
    >>> as_scalar("height", 2)
    2.0
    >>> as_scalar("height", -1.0, positive=True)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `height` must be > 0, got -1.0
    """
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise DTypeError(f"`{name}` must be a real number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"`{name}` must be finite, got {v}")
    if positive and not v > 0:
        raise InputError(f"`{name}` must be > 0, got {v}")
    if nonnegative and not v >= 0:
        raise InputError(f"`{name}` must be >= 0, got {v}")
    return v


def as_int(name: str, value, *, minimum: int | None = None) -> int:
    """``value`` as an int (not a bool, not a float), optionally >= ``minimum``.

    Examples
    --------
    >>> as_int("width", 640, minimum=1)
    640
    """
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise DTypeError(f"`{name}` must be an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise InputError(f"`{name}` must be >= {minimum}, got {v}")
    return v


def as_range(name: str, value, lowest: float = -math.inf, highest: float = math.inf, bounds: str | None = None) -> tuple[float, float]:
    """``value`` as a finite ``(low, high)`` pair of floats with ``lowest < low < high < highest``.

    ``bounds`` words the condition in the error (default: from ``lowest`` and ``highest``).

    Examples
    --------
    >>> as_range("height_range", [0.03, 0.3], 0.0)
    (0.03, 0.3)
    >>> as_range("height_range", (0.3, 0.03), 0.0)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `height_range` must be (low, high) with 0 < low < high, got (0.3, 0.03)
    """
    try:
        pair = () if isinstance(value, (str, bytes)) else tuple(value)
    except TypeError:
        pair = ()
    if len(pair) != 2:
        raise InputError(f"`{name}` must be a (low, high) pair, got {value!r}")
    lo, hi = (as_scalar(name, v) for v in pair)
    if not lowest < lo < hi < highest:
        if bounds is None:
            bounds = (f"{lowest:g} < " if lowest > -math.inf else "") + "low < high" + (f" < {highest:g}" if highest < math.inf else "")
        raise InputError(f"`{name}` must be (low, high) with {bounds}, got {value!r}")
    return lo, hi


def as_size(name: str, value, maximum: int | None = None) -> tuple[int, int]:
    """``value`` as a ``(width, height)`` pair of ints >= 1 (and <= ``maximum`` px a side).

    Examples
    --------
    >>> as_size("image_size", (640, 480))
    (640, 480)
    """
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise DTypeError(f"`{name}` must be (width, height), got {type(value).__name__} {value!r}")
    if len(value) != 2:
        raise ShapeError(f"`{name}` must be (width, height), got {tuple(value)!r}"
                         + (": an image's shape is (H, W, 3)" if len(value) == 3 else ""))
    size = (as_int(name, value[0], minimum=1), as_int(name, value[1], minimum=1))
    if maximum is not None and max(size) > maximum:
        raise InputError(f"`{name}` must be at most {maximum} px a side, got {size}")
    return size


def as_direction(name: str, value) -> np.ndarray:
    """``value`` as a unit ``(3,)`` float64 vector; a zero or non-finite vector is an error.

    Examples
    --------
    >>> as_direction("up", [0, 0, 2])
    array([0., 0., 1.])
    """
    from .tolerances import NORM_EPS

    arr = _as_float_array(name, value)
    if arr.shape != (3,):
        raise ShapeError(f"`{name}` must be a (3,) vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"`{name}` must be finite, got {arr.tolist()}")
    n = float(np.linalg.norm(arr))
    if n < NORM_EPS:
        raise InputError(f"`{name}` must be a non-zero direction, got {arr.tolist()}")
    return arr / n


#: How far a float image may stray outside [0, 1]: cubic or Lanczos resizing overshoots edges by
#: 1-2 %; a 0-255 image is a hundred times over.
FLOAT_IMAGE_SLACK = 0.1


def as_image(name: str, value) -> np.ndarray:
    """``value`` as an ``(H, W)`` or ``(H, W, 3)`` uint8, uint16 or float image (not copied); floats finite, in [0, 1].

    Floats may stray `FLOAT_IMAGE_SLACK` outside [0, 1] (a resized image's overshoot).

    Examples
    --------
    >>> as_image("image", np.zeros((4, 5, 3), np.uint8)).shape
    (4, 5, 3)
    >>> as_image("image", np.zeros((4, 5, 4), np.uint8))
    Traceback (most recent call last):
    ...
    geolevel.errors.ShapeError: `image` must be an (H, W) or (H, W, 3) array, got shape (4, 5, 4)
    >>> as_image("image", np.full((4, 5, 3), 200.0))
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `image` as float64 must hold values in [0, 1], got 200 to 200; pass uint8, or divide by 255
    """
    if not isinstance(value, np.ndarray):
        raise DTypeError(f"`{name}` must be a numpy array, got {type(value).__name__}")
    if value.ndim not in (2, 3) or (value.ndim == 3 and value.shape[2] != 3):
        raise ShapeError(f"`{name}` must be an (H, W) or (H, W, 3) array, got shape {value.shape}")
    if value.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        raise DTypeError(f"`{name}` must be uint8, uint16, float32 or float64, got {value.dtype}")
    if value.shape[0] < 1 or value.shape[1] < 1:
        raise ShapeError(f"`{name}` must have at least one pixel, got shape {value.shape}")
    if value.dtype.kind == "f":
        # A float image is read as [0, 1] (`unit_float`): 0-255 values would all be white.
        lo, hi = float(np.min(value)), float(np.max(value))
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InputError(f"`{name}` must be finite, got {int(np.sum(~np.isfinite(value)))} non-finite pixel values")
        if lo < -FLOAT_IMAGE_SLACK or hi > 1.0 + FLOAT_IMAGE_SLACK:
            raise InputError(f"`{name}` as {value.dtype} must hold values in [0, 1], got {lo:g} to {hi:g}"
                             + ("; pass uint8, or divide by 255" if hi > 1.0 + FLOAT_IMAGE_SLACK else ""))
    return value



def as_camera_image(name: str, value, camera) -> np.ndarray:
    """`as_image`, and its size must be ``camera``'s (``width`` x ``height``): pixels are read with its intrinsics.

    Examples
    --------
    >>> from geolevel import Camera
    >>> as_camera_image("image", np.zeros((3, 4), np.uint8), Camera.from_intrinsics(1, 1, 0, 0, 5, 3))
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `image` is 4x3, the camera is 5x3
    """
    img = as_image(name, value)
    if img.shape[:2] != (camera.height, camera.width):
        raise InputError(f"`{name}` is {img.shape[1]}x{img.shape[0]}, the camera is {camera.width}x{camera.height}")
    return img

def unit_float(image: np.ndarray) -> np.ndarray:
    """An image of `as_image`'s dtypes as float32 in [0, 1]: uint8 / 255, uint16 / 65535, floats as they are.

    Examples
    --------
    >>> unit_float(np.array([[0, 65535]], np.uint16)).tolist(), unit_float(np.array([[255]], np.uint8)).tolist()
    ([[0.0, 1.0]], [[1.0]])
    """
    if np.issubdtype(image.dtype, np.integer):
        return image.astype(np.float32) / np.float32(np.iinfo(image.dtype).max)
    return image.astype(np.float32)


def as_bool(name: str, value) -> bool:
    """``value`` as a Python bool if it is one (numpy's too), else an error naming ``name``: "yes" and 1 are not.

    Examples
    --------
    >>> as_bool("closed", np.True_)
    True
    >>> as_bool("closed", "yes")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `closed` must be a bool, got 'yes'
    """
    if not isinstance(value, (bool, np.bool_)):
        raise DTypeError(f"`{name}` must be a bool, got {value!r}")
    return bool(value)


def as_instance(name: str, value, cls: type, what: str | None = None):
    """``value`` if it is a ``cls``, else a `DTypeError` naming ``name`` and what it got.

    ``what`` names the type in the message (default: the class's name).

    Examples
    --------
    >>> as_instance("camera", "cam.json", dict, "camera dict")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `camera` must be a camera dict, got str
    """
    if not isinstance(value, cls):
        raise DTypeError(f"`{name}` must be a {what or cls.__name__}, got {type(value).__name__}")
    return value


def as_sequence(name: str, value, what: str) -> tuple:
    """``value`` as a tuple if it is a list, tuple or other sequence, else an error naming ``name``.

    A string, or a single array or path, is iterable too (by characters or rows): refused, not taken
    apart. ``what`` completes the message: "a sequence (list or tuple) of <what>".

    Examples
    --------
    >>> as_sequence("images", ["a.png", "b.png"], "image paths")
    ('a.png', 'b.png')
    >>> as_sequence("images", "a.png", "image paths")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `images` must be a sequence (list or tuple) of image paths, got str
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise DTypeError(f"`{name}` must be a sequence (list or tuple) of {what}, got {type(value).__name__}")
    return tuple(value)


def as_items(name: str, value, what: str, array_ndim: tuple = ()) -> list:
    """``value`` as a list of items, or a `DTypeError` naming ``name``.

    Any iterable but a string, bytes or a mapping (a list, tuple, set, generator); an array
    whose number of dimensions is in ``array_ndim`` is taken apart along its first axis (boxes
    ``(N, 4)``: 2; poses ``(N, 4, 4)``: 3); another array, None or a lone item is refused.

    Examples
    --------
    >>> as_items("boxes", np.zeros((2, 4)), "[x, y, w, h] boxes", array_ndim=(2,))[1].tolist()
    [0.0, 0.0, 0.0, 0.0]
    >>> as_items("scenes", "000001", "scene names")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `scenes` must be a sequence (list or tuple) of scene names, got str
    """
    if isinstance(value, np.ndarray):
        if value.ndim in tuple(array_ndim):
            return list(value)
        raise DTypeError(f"`{name}` must be a sequence (list or tuple) of {what}, got a {value.ndim}-d array")
    if value is None or isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise DTypeError(f"`{name}` must be a sequence (list or tuple) of {what}, got {type(value).__name__}")
    return list(value)


def as_options(name: str, value, cls, default=None):
    """``value`` if it is a ``cls``, ``default`` (else ``cls()``) if it is None, else an error naming ``name``.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class FitOptions:
    ...     steps: int = 3
    >>> as_options("options", None, FitOptions).steps
    3
    >>> as_options("options", {"steps": 4}, FitOptions)
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `options` must be FitOptions or None, got dict
    """
    if value is None:
        return cls() if default is None else default
    if not isinstance(value, cls):
        raise DTypeError(f"`{name}` must be {cls.__name__} or None, got {type(value).__name__}")
    return value


def choice(name: str, value, allowed) -> str:
    """``value`` if it is one of ``allowed``, else an error listing them.

    Examples
    --------
    >>> choice("mode", "strict", ("strict", "dtld"))
    'strict'
    """
    if value not in allowed:
        raise InputError(f"`{name}` must be one of {sorted(allowed)}, got {value!r}")
    return value
