"""Liquid masks as lines: only binary masks are read; probability maps, NaN and text are refused."""

import numpy as np
import pytest

from geolevel.baselines.masks import line_from_liquid_mask
from geolevel.errors import DTypeError, InputError, ShapeError


def _liquid():
    m = np.zeros((10, 8), np.uint8)
    m[6:, 1:7] = 1
    return m


@pytest.mark.parametrize("mask", [_liquid().astype(bool), _liquid(), _liquid() * 255, _liquid().astype(np.float32),
                                  _liquid().astype(np.int64) * 255])
def test_binary_masks_of_any_numeric_dtype_give_the_same_line(mask):
    line = line_from_liquid_mask(mask)
    assert line[:, 0].tolist() == [1, 2, 3, 4, 5, 6] and set(line[:, 1]) == {6.0}


@pytest.mark.parametrize("mask, match", [
    (np.full((10, 8), 0.1), "values such as 0.1; threshold a probability map first"),
    (np.full((10, 8), np.nan), "values such as nan"),
    (-_liquid().astype(np.int8), "values such as -1"),
    (np.where(_liquid() > 0, 255, 1).astype(np.uint8), "uint8 both 1 and 255"),
])
def test_non_binary_masks_are_refused(mask, match):
    with pytest.raises(InputError, match=r"`liquid_mask` must be an \(H, W\) bool mask.*" + match):
        line_from_liquid_mask(mask)


@pytest.mark.parametrize("mask", ["abc", None, np.array([[None]]), np.full((10, 8), "a")])
def test_non_numeric_masks_are_refused(mask):
    with pytest.raises(DTypeError, match="`liquid_mask` must be"):
        line_from_liquid_mask(mask)
    if mask is not None:      # no container mask: the whole image
        with pytest.raises(DTypeError, match="`container_mask` must be"):
            line_from_liquid_mask(_liquid(), mask)


def test_container_mask_is_checked_like_the_liquid_mask():
    with pytest.raises(InputError, match="`container_mask` must be"):
        line_from_liquid_mask(_liquid(), np.full((10, 8), 0.5))
    with pytest.raises(ShapeError, match=r"`container_mask` must be an \(H, W\) array"):
        line_from_liquid_mask(_liquid(), np.ones((10, 8, 3), bool))
    cont = np.zeros((10, 8), np.uint8)
    cont[:, 3:5] = 255
    assert line_from_liquid_mask(_liquid(), cont)[:, 0].tolist() == [3.0, 4.0]


def test_empty_masks_give_no_points():
    assert line_from_liquid_mask(np.zeros((0, 0))).shape == (0, 2)
    assert line_from_liquid_mask(np.zeros((3, 4), np.uint8)).shape == (0, 2)
