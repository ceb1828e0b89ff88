"""SPILL keypoint predictions: read with checks, scored with the ground-truth geometry."""

import json
from pathlib import Path

import numpy as np
import pytest

from geolevel.baselines.spill import level_from_fluid_keypoint, read_spill_predictions, score_spill, spill_fill_ratio
from geolevel.dataset import Dataset
from geolevel.errors import DatasetError, DTypeError, InputError, ShapeError
from geolevel.glasses.keypoints_gt import instance_keypoints

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"


@pytest.fixture(scope="module")
def ds():
    return Dataset(FIXTURES)


def _round_upright(ds):
    for f in ds.frames("val", load_images=False):
        for i in f.instances:
            if i.truth is not None and i.container.kind in ("cylinder", "frustum") and i.up_in_container[2] > 0.9994 and i.truth.height > 0:
                yield f, i


def _entries(ds, shift=0.0, limit=6):
    out = []
    for f, i in list(_round_upright(ds))[:limit]:
        kp = instance_keypoints(f.camera, i) + shift
        out.append({"scene": f.scene, "im_id": f.im_id, "gt_idx": i.gt_idx,
                    "keypoints": {n: [float(x), float(y)] for n, (x, y) in zip(("bottom_front", "top_front", "top_left", "top_right", "fluid_level"), kp)}})
    return out


def test_perfect_keypoints_score_zero_and_give_the_level(ds, tmp_path):
    (tmp_path / "p.json").write_text(json.dumps(_entries(ds)))
    s = score_spill(ds, "val", read_spill_predictions(tmp_path / "p.json", ds, "val"))
    assert s["keypoint_px"]["all"]["median"] == pytest.approx(0.0, abs=1e-6)
    assert s["n"] > 6 and s["missing"] == s["n"] - 6 and s["not_applicable"] > 0
    # the fluid keypoint is the meniscus top on glass: the one-point level sits up to its rise above
    assert s["height_abs_err_mm"]["median"] < 3.5


def test_shifted_keypoints_score_their_shift(ds, tmp_path):
    (tmp_path / "p.json").write_text(json.dumps(_entries(ds, shift=np.array([3.0, 4.0]))))
    s = score_spill(ds, "val", read_spill_predictions(tmp_path / "p.json", ds, "val"))
    assert s["keypoint_px"]["all"]["median"] == pytest.approx(5.0)


@pytest.mark.parametrize("mutate, match", [
    (lambda e: {"x": 1}, "must be a list"),
    (lambda e: [{**e[0], "scene": "999999"}], "names no instance"),
    (lambda e: [e[0], e[0]], "given twice"),
    (lambda e: [{**e[0], "keypoints": {"rim": [1, 2]}}], r"unknown keypoints \['rim'\]"),
    (lambda e: [{**e[0], "keypoints": {"top_front": [1, 2, 3]}}], "`top_front` must be"),
    (lambda e: [{k: v for k, v in e[0].items() if k != "gt_idx"}], "exactly scene"),
    (lambda e: [{**e[0], "im_id": "zero"}], "entry 0: `im_id` must be an integer, got str 'zero'"),
    (lambda e: [{**e[0], "im_id": None}], "entry 0: `im_id` must be an integer"),
    (lambda e: [{**e[0], "im_id": 0.7}], "entry 0: `im_id` must be an integer, got float 0.7"),
    (lambda e: [{**e[0], "gt_idx": True}], "entry 0: `gt_idx` must be an integer"),
    (lambda e: [{**e[0], "keypoints": {"top_front": "ab"}}], "entry 0: `top_front` must be \\[x, y\\]"),
    (lambda e: [{**e[0], "keypoints": {"top_front": [1, [2]]}}], "entry 0: `top_front` must be \\[x, y\\]"),
    (lambda e: [{**e[0], "keypoints": {"top_front": {"x": 1}}}], "entry 0: `top_front` must be \\[x, y\\]"),
    (lambda e: [{**e[0], "keypoints": {"top_front": [True, False]}}], "entry 0: `top_front` must be \\[x, y\\]"),
    (lambda e: [{**e[0], "keypoints": {"top_front": [float("inf"), 2]}}], "entry 0: `top_front` must be finite"),
    (lambda e: [{**e[0], "keypoints": {"top_front": [float("nan"), 2]}}], "entry 0: `top_front` must be finite"),
])
def test_bad_prediction_files_name_the_entry(ds, tmp_path, mutate, match):
    (tmp_path / "p.json").write_text(json.dumps(mutate(_entries(ds, limit=1))))
    with pytest.raises(DatasetError, match=match):
        read_spill_predictions(tmp_path / "p.json", ds, "val")


def test_fill_ratio_and_missing_points():
    assert spill_fill_ratio({"bottom_front": [0, 10], "top_front": [0, 0], "fluid_level": [0, 7.5]}) == pytest.approx(0.25)
    assert spill_fill_ratio({"bottom_front": [0, 10], "top_front": [0, 10], "fluid_level": [0, 7]}) is None
    assert spill_fill_ratio({"bottom_front": [0, 10]}) is None


def test_a_fluid_ray_that_misses_gives_no_level(ds):
    f, i = next(_round_upright(ds))
    assert level_from_fluid_keypoint(f.camera, i.camera_from_container, i.container, [-1e4, -1e4]) is None
    assert level_from_fluid_keypoint(f.camera, i.camera_from_container, i.container, [np.nan, 1.0]) is None


def test_null_keypoints_are_missing(ds, tmp_path):
    e = _entries(ds, limit=1)
    e[0]["keypoints"]["fluid_level"] = None
    (tmp_path / "p.json").write_text(json.dumps(e))
    (pts,) = read_spill_predictions(tmp_path / "p.json", ds, "val").values()
    assert np.isnan(pts[4]).all() and np.isfinite(pts[:4]).all()


def test_fill_ratio_refuses_infinite_and_misshapen_points():
    with pytest.raises(InputError, match=r"`keypoints\['top_front'\]` must be finite"):
        spill_fill_ratio({"bottom_front": [0, 0], "top_front": [0, np.inf], "fluid_level": [0, 1]})
    with pytest.raises(ShapeError, match=r"`keypoints\['bottom_front'\]` must be an \[x, y\] point, got shape \(3,\)"):
        spill_fill_ratio({"bottom_front": [0, 0, 0], "top_front": [0, 1], "fluid_level": [0, 1]})
    with pytest.raises(DTypeError, match="`keypoints` must be a dict"):
        spill_fill_ratio([[0, 0], [0, 1], [0, 1]])
    assert spill_fill_ratio({"bottom_front": [np.nan, 0], "top_front": [0, 1], "fluid_level": [0, 1]}) is None
    assert spill_fill_ratio({"bottom_front": [0, 10], "top_front": [0, 0], "fluid_level": None}) is None


def test_score_spill_refuses_instances_not_in_the_split(ds):
    with pytest.raises(DatasetError, match=r"1 predicted instances are not in .* \[val\]; first: \('999999', 0, 0\)"):
        score_spill(ds, "val", {("999999", 0, 0): np.zeros((5, 2))})


@pytest.mark.parametrize("predictions, err, match", [
    (None, DTypeError, "`predictions` must be a dict"),
    ([np.zeros((5, 2))], DTypeError, "`predictions` must be a dict"),
    ({("000001", 0, 0): np.zeros((4, 2))}, ShapeError, r"`predictions\[\('000001', 0, 0\)\]` must be \(5, 2\) keypoints"),
    ({("000001", 0, 0): np.full((5, 2), np.inf)}, InputError, r"`predictions\[\('000001', 0, 0\)\]` must be finite or NaN"),
    ({("000001", 0, 0): "abc"}, DTypeError, r"`predictions\[\('000001', 0, 0\)\]` must be a numeric array"),
])
def test_score_spill_refuses_malformed_predictions(ds, predictions, err, match):
    with pytest.raises(err, match=match):
        score_spill(ds, "val", predictions)


def test_score_spill_takes_lists_and_none(ds):
    f, i = next(_round_upright(ds))
    kp = instance_keypoints(f.camera, i)
    key = (f.scene, f.im_id, i.gt_idx)
    s = score_spill(ds, "val", {key: kp.tolist()})
    assert s["keypoint_px"]["all"]["median"] == pytest.approx(0.0, abs=1e-6) and s["missing"] == s["n"] - 1
    assert score_spill(ds, "val", {key: None})["missing"] == s["n"]
