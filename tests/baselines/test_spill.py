"""SPILL keypoint predictions: read with checks, scored with the ground-truth geometry."""

import json
from pathlib import Path

import numpy as np
import pytest

from geolevel.baselines.spill import level_from_fluid_keypoint, read_spill_predictions, score_spill, spill_fill_ratio
from geolevel.dataset import Dataset
from geolevel.errors import DatasetError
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
