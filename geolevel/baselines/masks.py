"""Liquid masks (CMU-Liquid style) as contact lines: the top boundary of the liquid in the container.

Examples
--------
>>> liquid = np.zeros((10, 8), bool); liquid[6:, 1:7] = True
>>> container = np.zeros((10, 8), bool); container[2:, 1:7] = True
>>> line_from_liquid_mask(liquid, container)[:, 1].tolist()
[6.0, 6.0, 6.0, 6.0, 6.0, 6.0]
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, ShapeError
from ..validate import as_array


def _binary_mask(name: str, value) -> np.ndarray:
    """``value`` as an ``(H, W)`` bool array if it is bool, or numbers all 0/1 or all 0/255."""
    expected = "an (H, W) bool mask, or one of 0 and 1 (or 0 and 255)"
    arr = as_array(name, value, expected, allow_bool=True)
    if arr.ndim != 2:
        raise ShapeError(f"`{name}` must be an (H, W) array, got shape {arr.shape}")
    if arr.dtype.kind == "b":
        return arr
    # A probability map or a NaN mask is no mask: thresholding it here would hide the choice.
    values = np.unique(arr)
    if not (np.all(np.isin(values, (0, 1))) or np.all(np.isin(values, (0, 255)))):
        other = values[~np.isin(values, (0, 1, 255))]
        got = f"values such as {other[0]}" if other.size else "both 1 and 255"
        hint = "; threshold a probability map first" if values[0] >= 0 and values[-1] <= 1 else ""
        raise InputError(f"`{name}` must be {expected}, got {arr.dtype} {got}{hint}")
    return arr != 0


def line_from_liquid_mask(liquid_mask, container_mask=None) -> np.ndarray:
    """``(N, 2)`` points, left to right: per column, the topmost liquid pixel inside the container.

    Parameters
    ----------
    liquid_mask : (H, W) array
        bool, or integers/floats that are all 0 and 1 (or all 0 and 255): the liquid's pixels.
    container_mask : (H, W) array or None
        The same kinds: the container's pixels; None for the whole image.

    Returns
    -------
    (N, 2) float64 array
        ``(x, y)`` pixels, one per column holding liquid; ``(0, 2)`` when there is none.

    Raises
    ------
    DTypeError
        A mask that is not numeric (a string, None, objects).
    ShapeError
        A mask that is not 2-D, or masks of different shapes.
    InputError
        A numeric mask holding other values (a probability map, NaN, negative values).

    Examples
    --------
    >>> mask = np.zeros((4, 3), np.uint8); mask[2:, 1] = 255
    >>> line_from_liquid_mask(mask).tolist()
    [[1.0, 2.0]]
    >>> line_from_liquid_mask(np.full((4, 3), 0.1))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `liquid_mask` must be ... got float64 values such as 0.1; threshold a probability map first
    """
    liquid = _binary_mask("liquid_mask", liquid_mask)
    if container_mask is not None:
        cont = _binary_mask("container_mask", container_mask)
        if cont.shape != liquid.shape:
            raise ShapeError(f"`container_mask` must have the shape of `liquid_mask` {liquid.shape}, got {cont.shape}")
        liquid = liquid & cont
    cols = np.flatnonzero(liquid.any(axis=0))
    if len(cols) == 0:
        return np.zeros((0, 2))
    top = np.argmax(liquid[:, cols], axis=0)
    return np.stack([cols.astype(np.float64), top.astype(np.float64)], axis=1)
