"""TCLD prediction files: malformed values, keys and points are refused, naming the file and key."""

import json
from pathlib import Path

import numpy as np
import pytest

from geolevel.baselines.tcld import CROP, CROP_SLACK_PX, read_predictions, uncrop
from geolevel.dataset import Dataset
from geolevel.errors import DatasetError, InputError, ShapeError

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"
KEY = "val/000001/mask_visib/000000_000000.png"
CURVE = [[float(10 * i), 100.0] for i in range(50)]


@pytest.fixture(scope="module")
def ds():
    return Dataset(FIXTURES)


def _read(ds, tmp_path, obj=None, text=None):
    p = tmp_path / "pred.json"
    p.write_text(json.dumps(obj) if text is None else text)
    return read_predictions(p, ds, "val")


@pytest.mark.parametrize("value", ["abc", 5, {"a": 1}, [[[1, 2], [3]]], [[["a", "b"]]], [[[True, False]] * 4],
                                   [[[None, None]] * 4], [[1, 2, 3, 4]], [[]]])
def test_malformed_values_name_the_file_and_key(ds, tmp_path, value):
    with pytest.raises(DatasetError, match=rf"pred\.json: key '{KEY}'"):
        _read(ds, tmp_path, {KEY: value})


def test_non_finite_points_are_refused(ds, tmp_path):
    with pytest.raises(DatasetError, match="finite"):
        _read(ds, tmp_path, text=f'{{"{KEY}": [[[NaN, 1], [2, 3]]]}}')


def test_two_curves_for_one_instance_are_refused(ds, tmp_path):
    with pytest.raises(DatasetError, match="holds 2 curves"):
        _read(ds, tmp_path, {KEY: [CURVE, CURVE]})


def test_backslash_keys_are_split_checked(ds, tmp_path):
    with pytest.raises(DatasetError, match="from split 'test'"):
        _read(ds, tmp_path, {KEY.replace("val", "test").replace("/", "\\"): []})
    assert _read(ds, tmp_path, {KEY.replace("/", "\\"): []}) == {("000001", 0, 0): None}


@pytest.mark.parametrize("key", ["val/1000001/mask_visib/000000_000000.png", "val/x000001/mask_visib/000000_000000.png"])
def test_scene_is_a_whole_path_component(ds, tmp_path, key):
    with pytest.raises(DatasetError, match="is not a .../SCENE/mask_visib"):
        _read(ds, tmp_path, {key: []})


@pytest.mark.parametrize("x", [5000.0, -3000.0, CROP + 2 * CROP_SLACK_PX])
def test_points_outside_the_crop_are_refused(ds, tmp_path, x):
    curve = [[x, 100.0]] + CURVE[1:]
    with pytest.raises(DatasetError, match=rf"key '{KEY}': points must lie in the 512x512 crop.*1 of 50 points outside"):
        _read(ds, tmp_path, {KEY: [curve]})


def test_points_within_the_slack_are_read(ds, tmp_path):
    curve = [[-CROP_SLACK_PX, 0.0], [CROP + CROP_SLACK_PX, CROP]] + CURVE[2:]
    assert _read(ds, tmp_path, {KEY: [curve]})[("000001", 0, 0)].shape == (50, 2)


def test_one_instance_given_twice_is_refused(ds, tmp_path):
    with pytest.raises(DatasetError, match=f"keys '{KEY}' and '{FIXTURES}/{KEY}' both name instance"):
        _read(ds, tmp_path, {KEY: [CURVE], f"{FIXTURES}/{KEY}": []})
    with pytest.raises(DatasetError, match=f"key '{KEY}' is given twice"):
        _read(ds, tmp_path, text=f'{{"{KEY}": [], "{KEY}": {json.dumps([CURVE])}}}')


@pytest.mark.parametrize("box, err, match", [
    ([0, 0, np.inf, 10], InputError, "`box` must be finite"),
    ([np.nan, 0, 10, 10], InputError, "`box` must be finite"),
    ([0, 0, 10], ShapeError, r"`box` must be a \(4,\) array"),
])
def test_uncrop_refuses_bad_boxes(box, err, match):
    with pytest.raises(err, match=match):
        uncrop([[1.0, 2.0]], box)


def test_uncrop_refuses_bad_points():
    with pytest.raises(ShapeError, match=r"`points_in_crop` must be an \(N, 2\) array, got shape \(3,\)"):
        uncrop([1.0, 2.0, 3.0], [0, 0, 10, 10])
    with pytest.raises(InputError, match="`points_in_crop` must be finite"):
        uncrop([[np.nan, 2.0]], [0, 0, 10, 10])
    with pytest.raises(InputError, match="`points_in_crop` must lie in the 512x512 crop"):
        uncrop([[5000.0, 2.0]], [0, 0, 10, 10])
    assert uncrop([1.0, 2.0, 3.0, 4.0], [0, 0, 512, 256]).tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert uncrop(np.zeros((0, 2)), [0, 0, 10, 10]).shape == (0, 2)


def test_a_line_a_little_past_a_small_box_is_read(ds, tmp_path):
    # A line just outside its box lies crop pixels outside the crop (6 crop px per image px of a
    # 78 px box): it is scored, not refused; only another frame (thousands of px out) is.
    curve = [[-40.0, 10.0], [CROP + 40.0, 20.0]] + CURVE[2:]
    assert _read(ds, tmp_path, {KEY: [curve]})[("000001", 0, 0)] is not None
