"""Tests of geolevel.metrics against hand-computed cases."""

import numpy as np
import pytest

from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.metrics import (
    THRESHOLDS,
    abs_error_stats,
    cl_iou,
    contact_line_scores,
    keypoint_errors,
    line_width_px,
    mape,
    prepare_line,
)


def _hline(y, x0=100.0, x1=500.0, n=20):
    return np.stack([np.linspace(x0, x1, n), np.full(n, float(y))], axis=1)


def test_identical_lines_iou_one():
    assert cl_iou(_hline(300), _hline(300), (720, 1280)) == pytest.approx(1.0)


@pytest.mark.parametrize("offset", [2, 4, 10, 20])
def test_parallel_offset_matches_band_overlap(offset):
    # Two horizontal bands of width 30 (cv2 draws thickness 30 as ~31 rows) offset by d rows:
    # IoU = (w - d) / (w + d); cv2's round caps change it by < 1 %.
    iou = cl_iou(_hline(300), _hline(300 + offset), (720, 1280))
    w = 31.0
    assert iou == pytest.approx((w - offset) / (w + offset), abs=0.02)


def test_sensitivity_quoted_by_dtld():
    # formats.md: IoU 0.5 ~ 10 px mean offset, IoU 0.75 ~ 4 px at 1280x720.
    assert 0.45 < cl_iou(_hline(300), _hline(310), (720, 1280)) < 0.55
    assert 0.72 < cl_iou(_hline(300), _hline(304), (720, 1280)) < 0.80


def test_far_lines_iou_zero():
    assert cl_iou(_hline(100), _hline(400), (720, 1280)) == 0.0


def test_width_scales_with_image_width():
    assert line_width_px(1280) == 30.0 and line_width_px(640) == 15.0


def test_visible_mask_restricts_both_lines():
    mask = np.zeros((720, 1280), bool)
    mask[:, :300] = True
    # Outside the mask the lines differ wildly; inside they agree.
    pred = _hline(300)
    gt = _hline(300).copy()
    gt[gt[:, 0] > 320, 1] = 600
    assert cl_iou(pred, gt, (720, 1280), visible_mask=mask) == pytest.approx(1.0)


def test_too_few_points_scores_zero():
    assert prepare_line(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) is None
    assert cl_iou(np.zeros((3, 2)), _hline(300), (720, 1280)) == 0.0


def test_prepare_line_sorts_and_dedupes():
    p = _hline(50)[::-1].copy()
    p = np.vstack([p, p[:1]])
    out = prepare_line(p)
    assert out.shape == (20, 2) and np.all(np.diff(out[:, 0]) > 0)


def test_scores_strict_vs_dtld_by_hand():
    ious = [0.9, 0.8, 0.6, 0.3, None]
    s = contact_line_scores(ious, "strict")
    # At 0.5: 3 hits of 4 detected, 5 instances.
    assert s.precision[0.5] == pytest.approx(0.75)
    assert s.recall[0.5] == pytest.approx(0.6)
    assert s.f1[0.5] == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    d = contact_line_scores(ious, "dtld")
    assert d.recall[0.5] == pytest.approx(0.75)
    assert s.mean_iou == pytest.approx(2.6 / 5) and d.mean_iou == pytest.approx(2.6 / 4)
    # mF1 is the mean over the ten thresholds.
    assert s.mf1 == pytest.approx(np.mean([s.f1[t] for t in THRESHOLDS]))


def test_scores_no_detection():
    s = contact_line_scores([None, None])
    assert s.f1[0.5] == 0.0 and s.mf1 == 0.0


def test_scores_bad_mode():
    with pytest.raises(InputError, match="mode"):
        contact_line_scores([0.5], mode="lenient")


def test_mape_by_hand():
    assert mape([12.0, 8.0, 10.0], [10.0, 10.0, 10.0]) == pytest.approx(0.4 / 3)
    with pytest.raises(InputError, match="true"):
        mape([1.0], [0.0])
    with pytest.raises(InputError, match="shape"):
        mape([1.0, 2.0], [1.0])


def test_abs_error_stats_by_hand():
    s = abs_error_stats([1.0, 2.0, 3.0, 10.0], [1.0, 1.0, 1.0, 1.0])
    assert (s.median, s.max, s.mean, s.n) == (1.5, 9.0, 3.0, 4)
    assert s.p95 == pytest.approx(np.percentile([0, 1, 2, 9], 95))
    assert abs_error_stats([], []).n == 0


def test_keypoint_errors():
    e = keypoint_errors([[0, 0], [3, 4]], [[0, 0], [0, 0]])
    assert e.tolist() == [0.0, 5.0]
    with pytest.raises(InputError, match="keypoints"):
        keypoint_errors([[0, 0]], [[0, 0], [1, 1]])


def test_uint8_mask_same_as_bool():
    # A 0/1 uint8 mask used to index rows with its values and give 0.0.
    mask = np.zeros((720, 1280), bool)
    mask[:, :300] = True
    iou = cl_iou(_hline(300), _hline(304), (720, 1280), visible_mask=mask)
    assert 0 < iou < 1
    assert cl_iou(_hline(300), _hline(304), (720, 1280), visible_mask=mask.astype(np.uint8)) == iou
    assert cl_iou(_hline(300), _hline(304), (720, 1280), visible_mask=mask * 255.0) == iou


def test_image_shape_at_the_largest_side_and_real_lines_as_lists():
    # The bound is inclusive; a thin image of that width still scores the line.
    line = _hline(3, x0=10.0, x1=2**15 - 11.0)
    assert cl_iou(line, line, (8, 2**15)) == 1.0
    assert cl_iou(_hline(300).tolist(), _hline(300), (720, 1280)) == 1.0


def test_image_shape_with_channels_and_tiny_image():
    assert cl_iou(_hline(300), _hline(300), (720, 1280, 3)) == pytest.approx(1.0)
    # Default width rounds to 0 px under 22 px wide: drawn at 1 px.
    assert cl_iou(_hline(5, 1, 15), _hline(5, 1, 15), (10, 16)) == pytest.approx(1.0)


def test_empty_and_nan_lines_score_zero():
    assert cl_iou(np.zeros((0, 2)), _hline(300), (720, 1280)) == 0.0
    assert cl_iou([], _hline(300), (720, 1280)) == 0.0
    assert cl_iou(np.full((20, 2), np.nan), _hline(300), (720, 1280)) == 0.0


@pytest.mark.parametrize("kwargs, error, match", [
    ({"visible_mask": np.ones((100, 100), bool)}, ShapeError, r"`visible_mask` must have the shape of `image_shape` \(720, 1280\)"),
    ({"visible_mask": np.ones(1280, bool)}, ShapeError, r"`visible_mask` must be a non-empty \(H, W\)"),
    ({"visible_mask": np.full((720, 1280), "a")}, DTypeError, "`visible_mask` must be a bool or numeric"),
    ({"visible_mask": np.full((720, 1280), np.nan)}, InputError, "`visible_mask` must be finite"),
    ({"image_shape": "720x1280"}, DTypeError, r"`image_shape` must be \(H, W\) or \(H, W, C\)"),
    ({"image_shape": (720,)}, ShapeError, r"`image_shape` must be \(H, W\) or \(H, W, C\), got 1"),
    ({"image_shape": (-720, 1280)}, InputError, r"`image_shape\[0\]` must be >= 1, got -720"),
    ({"image_shape": (0, 0)}, InputError, r"`image_shape\[0\]` must be >= 1"),
    ({"image_shape": (720.0, 1280)}, DTypeError, r"`image_shape\[0\]` must be an integer"),
    ({"image_shape": (10**6, 10**6)}, InputError, r"`image_shape` must be at most 32768 px a side .*got \(1000000, 1000000\)"),
    ({"image_shape": (720, 2**15 + 1, 3)}, InputError, r"`image_shape` must be at most 32768 px a side"),
    ({"width": 0}, InputError, "`width` must be > 0, got 0"),
    ({"width": -5}, InputError, "`width` must be > 0, got -5"),
    ({"width": float("nan")}, InputError, "`width` must be finite"),
    ({"width": 1e6}, InputError, "`width` must be <= 32767"),
    ({"width": "30"}, DTypeError, "`width` must be a real number"),
    ({"pred_xy": "abc"}, DTypeError, "`pred_xy` must be a numeric array"),
    ({"gt_xy": np.zeros((4, 5))}, ShapeError, r"`gt_xy` must be an \(N, 2\) array, got shape \(4, 5\)"),
    ({"pred_xy": _hline(300) * 1e10}, InputError, "`pred_xy` must have coordinates within"),
    ({"pred_xy": [[1, 2], [3]]}, ShapeError, r"`pred_xy` must be an \(N, 2\) array, got a ragged list"),
    ({"pred_xy": _hline(300).astype(complex)}, DTypeError, r"`pred_xy` must be an \(N, 2\) array of real numbers, got dtype complex128"),
    ({"gt_xy": _hline(300) + 1j}, DTypeError, r"`gt_xy` must be an \(N, 2\) array of real numbers"),
])
def test_cl_iou_bad_input(kwargs, error, match):
    args = {"pred_xy": _hline(300), "gt_xy": _hline(300), "image_shape": (720, 1280), **kwargs}
    with pytest.raises(error, match=match):
        cl_iou(**args)


def test_prepare_line_bad_input():
    with pytest.raises(ShapeError, match=r"`xy` must be an \(N, 2\) array"):
        prepare_line(np.zeros(8))
    with pytest.raises(ShapeError, match=r"`xy` must be an \(N, 2\) array, got a ragged list"):
        prepare_line([[1.0, 2.0], [3.0]])
    with pytest.raises(ShapeError, match="`visible_mask` must be a non-empty"):
        prepare_line(_hline(5), np.ones((0, 3), bool))
    with pytest.raises(InputError, match="`n` must be >= 2"):
        prepare_line(_hline(5), n=1)


@pytest.mark.parametrize("ious, kwargs, error, match", [
    (["0.5"], {}, DTypeError, r"`ious\[0\]` must be a real number"),
    ([True], {}, DTypeError, r"`ious\[0\]` must be a real number"),
    ([0.5, -3.0], {}, InputError, r"`ious\[1\]` must be in \[0, 1\], got -3.0"),
    ([5.0], {}, InputError, r"`ious\[0\]` must be in \[0, 1\], got 5.0"),
    ([float("nan")], {}, InputError, r"`ious\[0\]` must be finite"),
    (None, {}, DTypeError, "`ious` must be a sequence"),
    ([0.5], {"thresholds": "ab"}, DTypeError, "`thresholds` must be a sequence"),
    ([0.5], {"thresholds": None}, DTypeError, "`thresholds` must be a sequence"),
    ([0.5], {"thresholds": [0.0]}, InputError, r"`thresholds\[0\]` must be in \(0, 1\]"),
    ([0.5], {"thresholds": [0.5, 1.5]}, InputError, r"`thresholds\[1\]` must be in \(0, 1\]"),
    ([0.5], {"thresholds": []}, InputError, "`thresholds` must hold at least one"),
    ([0.5], {"thresholds": [0.5, 0.5]}, InputError, "`thresholds` must be distinct"),
])
def test_scores_bad_input(ious, kwargs, error, match):
    with pytest.raises(error, match=match):
        contact_line_scores(ious, **kwargs)


def test_scores_empty_and_array_input():
    assert contact_line_scores([]).mf1 == 0.0
    assert contact_line_scores(np.array([0.2, 0.9])).f1[0.5] == pytest.approx(0.5)


@pytest.mark.parametrize("fn", [mape, abs_error_stats])
@pytest.mark.parametrize("pred, true, error, match", [
    (["a"], [1.0], DTypeError, "`pred` must be a numeric array"),
    (1.0, 2.0, ShapeError, r"`pred` must be a 1-D array, got shape \(\)"),
    ([[1.0], [2.0], [3.0]], [1.0, 2.0, 3.0], ShapeError, r"`pred` must be a 1-D array, got shape \(3, 1\)"),
    ([1.0, 2.0], [1.0, 2.0, 3.0], InputError, r"`pred` and `true` must have the same shape, got \(2,\) and \(3,\)"),
    ([1.0, 2.0, 3.0], [1.0], InputError, "`pred` and `true` must have the same shape"),
    ([np.nan], [1.0], InputError, "`pred` must be finite"),
    ([1.0], [np.inf], InputError, "`true` must be finite"),
])
def test_errors_bad_input(fn, pred, true, error, match):
    with pytest.raises(error, match=match):
        fn(pred, true)


def test_keypoint_errors_nan_is_missing_and_bad_input():
    assert np.isnan(keypoint_errors([[np.nan, 0.0]], [[0.0, 0.0]])[0])
    with pytest.raises(ShapeError, match=r"`pred` must be an \(N, 2\) array, got shape \(3,\)"):
        keypoint_errors([1, 2, 3], [1, 2, 3])
    with pytest.raises(InputError, match="`true` must be finite or NaN"):
        keypoint_errors([[0.0, 0.0]], [[np.inf, 0.0]])


def test_line_width_bad_input():
    with pytest.raises(DTypeError, match="`image_width` must be an integer"):
        line_width_px("640")
    with pytest.raises(InputError, match="`image_width` must be >= 1, got -640"):
        line_width_px(-640)
