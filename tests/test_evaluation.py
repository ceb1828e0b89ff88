"""Tests of geolevel.evaluation: what is scored, what is counted as skipped, and what is refused."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from geolevel.dataset import Dataset
from geolevel.errors import DTypeError, InputError, MissingFileError
from geolevel.evaluation import evaluate, score_lines
from geolevel.jsonfile import json_text
from geolevel.report import markdown_report

DATA = Path(__file__).resolve().parents[1] / "data" / "fixtures"


def _truth_lines(ds, split="val", limit=None):
    out = {}
    for k, frame in enumerate(ds.frames(split, load_images=False)):
        if limit is not None and k >= limit:
            break
        for inst in frame.instances:
            if inst.truth is not None and inst.truth.contact_line is not None and len(inst.truth.contact_line) >= 4:
                out[(frame.scene, frame.im_id, inst.gt_idx)] = np.asarray(inst.truth.contact_line)
    return out


def test_a_line_that_gives_no_level_still_counts_as_a_prediction():
    # Regression: a line off the image gave no level and so was "no prediction": precision stayed 1.0.
    ds = Dataset(DATA)
    good = _truth_lines(ds, limit=1)
    keys = sorted(good)[:2]
    lines = {keys[0]: good[keys[0]], keys[1]: good[keys[1]] + [2000.0, 0.0]}
    m = score_lines(ds, "val", lines).metrics
    assert m["statuses"].get("no_level") == 1
    assert m["cl"]["p50"] == pytest.approx(0.5)           # one of the two predictions is right
    assert m["cl_dtld_mode"]["n"] == 2                     # both are scored in DTLD's mode too


def test_score_lines_checks_its_lines():
    ds = Dataset(DATA)
    key = sorted(_truth_lines(ds, limit=1))[0]
    with pytest.raises(DTypeError, match="`lines` must be a dict"):
        score_lines(ds, "val", [np.zeros((5, 2))])
    with pytest.raises(DTypeError, match=r"`lines\[\('000001', 0, 0\)\]`|`lines\["):
        score_lines(ds, "val", {key: "abcdefg"})


def _scene_with_liquid_edit(tmp_path, edit, name="ds"):
    """A copy of fixture scene 000003 whose liquid truth ``edit(data, first)`` changed: (root, first im_id)."""
    root = tmp_path / name
    shutil.copytree(DATA / "models", root / "models")
    shutil.copytree(DATA / "val" / "000003", root / "val" / "000003")
    liquid = root / "val" / "000003" / "scene_gt_liquid.json"
    data = json.loads(liquid.read_text())
    first = sorted(data, key=int)[0]
    edit(data, first)
    liquid.write_text(json.dumps(data))
    return root, int(first)


def _scene_without_one_liquid_entry(tmp_path):
    """Fixture scene 000003 whose first image has no entry in scene_gt_liquid.json: (root, that im_id)."""
    return _scene_with_liquid_edit(tmp_path, lambda data, first: data.pop(first))


def test_instances_without_liquid_truth_are_counted_and_reported(tmp_path):
    root, first = _scene_without_one_liquid_entry(tmp_path)
    run = evaluate(Dataset(root), "val", limit=2)
    sk = run.metrics["skipped_no_truth"]
    assert sk["n"] >= 1 and sk["first"][0][:2] == ["000003", first]
    text = markdown_report({"instances": run.instances, "metrics": run.metrics, "split": "val"}, "ds", "val")
    assert f"{sk['n']} instances have no liquid ground truth" in text
    with pytest.raises(InputError, match="`results` are of split 'val', the report was asked for split 'test'"):
        markdown_report({"instances": [], "metrics": {}, "split": "val"}, "ds", "test")


def test_a_missing_visibility_mask_is_an_error_not_an_unmasked_score(tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(DATA / "models", root / "models")
    shutil.copytree(DATA / "val" / "000003", root / "val" / "000003")
    masks = sorted((root / "val" / "000003" / "mask_visib").glob("000000_*.png"))
    masks[0].unlink()
    with pytest.raises(MissingFileError, match=f"{masks[0].name} does not exist"):
        evaluate(Dataset(root), "val", limit=1)
    # Found before any image is estimated, with one worker or several.
    seen = []
    with pytest.raises(MissingFileError, match=f"{masks[0].name} does not exist"):
        evaluate(Dataset(root), "val", progress=lambda k, n: seen.append(k))
    assert seen == []
    with pytest.raises(MissingFileError, match=f"{masks[0].name} does not exist"):
        evaluate(Dataset(root), "val", workers=2, progress=lambda k, n: seen.append(k))
    assert seen == []


def test_a_missing_image_stops_the_run_before_it_starts(tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(DATA / "models", root / "models")
    shutil.copytree(DATA / "val" / "000003", root / "val" / "000003")
    last = sorted((root / "val" / "000003" / "rgb").iterdir())[-1]
    last.unlink()
    seen = []
    with pytest.raises(MissingFileError, match=f"{last.stem}.png, .jpg, .jpeg or .tif does not exist"):
        evaluate(Dataset(root), "val", workers=2, progress=lambda k, n: seen.append(k))
    assert seen == []


def test_evaluate_checks_its_arguments():
    with pytest.raises(DTypeError, match="`dataset` must be a geolevel Dataset"):
        evaluate(str(DATA), "val")
    with pytest.raises(DTypeError, match="`limit` must be an integer"):
        evaluate(Dataset(DATA), "val", limit=1.5)
    with pytest.raises(InputError, match="`limit` must be >= 0"):
        evaluate(Dataset(DATA), "val", limit=-1)


def test_results_json_is_strict_json_when_nothing_is_answered():
    from geolevel.estimate import EstimatorOptions

    run = evaluate(Dataset(DATA), "val", EstimatorOptions(height_range=(0.0, 2e-3)), limit=1)
    text = json_text({"metrics": run.metrics})
    assert "NaN" not in text and json.loads(text)["metrics"]["mape_answered"] is None


def test_an_empty_line_is_no_prediction_and_missing_counts_only_those():
    ds = Dataset(DATA)
    good = _truth_lines(ds, limit=1)
    keys = sorted(good)
    lines = {keys[0]: [], keys[1]: good[keys[1]] + [2000.0, 0.0]}   # TCLD's "no detection", and a line off the image
    m = score_lines(ds, "val", lines).metrics
    assert m["statuses"]["no_level"] == 1
    assert m["missing"] == m["statuses"]["no_prediction"]            # the off-image line is a prediction, not missing


def test_a_line_for_an_instance_without_liquid_truth_is_skipped_not_foreign(tmp_path):
    root, first = _scene_without_one_liquid_entry(tmp_path)
    run = score_lines(Dataset(root), "val", {("000003", first, 0): []})   # it said "not in the dataset"
    assert run.metrics["skipped_no_truth"]["n"] >= 1


def _hide_first_line(data, first):
    data[first][0]["visible"] = False


def _scene_with_first_line_hidden(tmp_path):
    """Fixture scene 000003 whose first image's first instance is marked hidden: (root, that im_id)."""
    return _scene_with_liquid_edit(tmp_path, _hide_first_line)


def test_a_hidden_interface_is_counted_not_scored(tmp_path):
    # Regression: a container fully behind another was a 100 % MAPE miss and a CL miss for every system.
    root, first = _scene_with_first_line_hidden(tmp_path)
    shown, _ = _scene_with_liquid_edit(tmp_path, lambda data, first: None, "shown")
    before = evaluate(Dataset(shown), "val", limit=1).metrics
    run = evaluate(Dataset(root), "val", limit=1)
    m = run.metrics
    assert before["not_visible"]["n"] == 0
    assert m["not_visible"]["n"] == 1 and m["not_visible"]["first"] == [["000003", first, 0]]
    assert m["filled"] == before["filled"] - 1 and m["cl"]["n"] == before["cl"]["n"] - 1
    assert m["instances"] == before["instances"] and sum(m["statuses"].values()) == m["instances"] - 1
    text = markdown_report({"instances": run.instances, "metrics": m, "split": "val"}, "ds", "val")
    assert "1 filled instances show no part of their liquid interface" in text
    assert f"({m['filled']} with liquid scored, 1 more with a hidden interface)" in text


def test_a_hidden_interface_still_counts_for_the_pose_and_not_as_missing(tmp_path):
    root, first = _scene_with_first_line_hidden(tmp_path)
    m = evaluate(Dataset(root), "val", limit=1, pose="estimated").metrics
    assert m["not_visible"]["n"] == 1 and m["pose"]["n"] == m["instances"]   # its pose is scored all the same
    run = score_lines(Dataset(root), "val", {})   # no line for any instance
    assert run.metrics["missing"] == len(run.instances) - 1 == sum(run.metrics["statuses"].values())
    assert run.metrics["not_visible"]["statuses"] == {"no_prediction": 1}
