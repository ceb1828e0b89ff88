"""Tests of geolevel.estimate.background: the part above a level against the background beside it."""

import numpy as np
import pytest

from geolevel.estimate.background import DELTA_E_FLOOR, background_check, beside_index, row_background


def _scene(air_tint=0.0, liquid_tint=30.0, level_row=25):
    """A 40x30 crop: background rows vary in lightness (a table's horizon); the container spans
    columns 10-19 and its liquid (tinted along a*) starts at ``level_row``."""
    lab = np.zeros((40, 30, 3), np.float32)
    lab[..., 0] = np.linspace(40.0, 80.0, 40)[:, None]  # lightness changes down the image
    lab[:level_row, 10:20, 1] += air_tint
    lab[level_row:, 10:20, 1] += liquid_tint
    usable = np.zeros((40, 30), bool)
    usable[3:38, 11:19] = True
    beside = np.zeros((40, 30), bool)
    beside[:, 2:7] = beside[:, 23:28] = True
    env = np.full(30, np.nan)
    env[10:20] = level_row
    return lab, beside, usable, env


def test_air_like_the_background_agrees():
    chk = background_check(*_scene())
    assert chk.delta_e_air == pytest.approx(0.0, abs=1e-4)
    assert chk.delta_e_liquid == pytest.approx(30.0, abs=1e-4)
    assert chk.agreement == pytest.approx(1.0)


def test_air_tinted_like_the_liquid_disagrees():
    # A brimful container read low: what the level calls air is liquid as well.
    chk = background_check(*_scene(air_tint=30.0))
    assert chk.agreement == pytest.approx(0.0)


def test_faint_differences_do_not_make_agreement():
    # A clear liquid or an empty container: both parts within noise of the background.
    chk = background_check(*_scene(air_tint=0.5, liquid_tint=2.0))
    assert chk.agreement == pytest.approx((2.0 - 0.5) / DELTA_E_FLOOR, abs=1e-4)


def test_row_background_follows_the_rows_and_fills_gaps():
    lab, beside, _, _ = _scene()
    beside[10:20] = False  # no background beside these rows (another object there)
    bg = row_background(lab, beside)
    np.testing.assert_allclose(bg[:, 0], lab[:, 0, 0], atol=1e-4)  # linear in rows: interpolation is exact
    assert row_background(lab, np.zeros_like(beside)) is None


def test_no_check_without_background_or_parts():
    lab, beside, usable, env = _scene()
    assert background_check(lab, None, usable, env) is None
    assert background_check(lab, np.zeros_like(beside), usable, env) is None
    assert background_check(lab, beside, usable, np.full(30, 2.0)) is None  # no air part
    assert background_check(lab, beside, usable, np.full(30, np.nan)) is None  # level covers no column


def test_the_inside_against_the_background_words_the_missing_line():
    from geolevel.estimate.background import inside_delta_e, no_line_hint

    lab, beside, usable, _ = _scene(air_tint=30.0, liquid_tint=30.0)  # tinted all the way up
    d = inside_delta_e(lab, beside, usable)
    assert d == pytest.approx(30.0, abs=1e-3)
    assert "full to the brim" in no_line_hint(d)
    assert "a little" in no_line_hint(10.0) and no_line_hint(None) == ""
    assert inside_delta_e(lab, None, usable) is None


def test_an_index_made_once_reads_like_the_mask():
    lab, beside, usable, env = _scene()
    idx = beside_index(beside)
    np.testing.assert_array_equal(row_background(lab, idx), row_background(lab, beside))
    assert background_check(lab, idx, usable, env) == background_check(lab, beside, usable, env)
    assert beside_index(np.zeros_like(beside)) is None
