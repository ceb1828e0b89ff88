"""The estimator on the bundled rendered fixtures (data/fixtures): accuracy that can regress.

These are the development set's figures (they were looked at while building the estimator);
reported figures come from the held-out split (data/README.md). Thresholds sit a little below
what the estimator reaches, so a real regression fails them.
"""

from pathlib import Path

import numpy as np
import pytest

from geolevel.dataset import Dataset
from geolevel.estimate import EstimatorOptions
from geolevel.evaluation import evaluate

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"


@pytest.fixture(scope="module")
def run():
    return evaluate(Dataset(FIXTURES), "val")


def test_fixture_set_is_complete(run):
    m = run.metrics
    assert m["instances"] >= 60 and m["filled"] >= 55


def test_height_accuracy(run):
    m = run.metrics
    # Some filled ones are not read: brimful ones (the rim hides the line) and those where no
    # level stands out of the profile; both come back with a reason instead of a guess.
    assert m["estimated"] >= 0.8 * m["filled"]
    assert m["height_abs_err_mm"]["median"] < 0.6


def test_confident_estimates_are_right(run):
    m = run.metrics
    assert m["confident_n"] >= 15
    # Brimful ones included: read low, their "air" is liquid, and the background check says so.
    assert m["confident_max_err_mm"] < 5.0


def test_a_level_seen_on_few_points_is_read(run):
    # A lying T25 seen past its narrow end: at its level only 10 of the 32 front points are
    # clear of the silhouette margin (11 at most, at any level); such a level is still read.
    (r,) = [x for x in run.instances if (x["scene"], x["im_id"], x["gt_idx"]) == ("000002", 2, 0)]
    assert r["gt"]["container"] == "t25-flask" and r["status"] == "ok"
    assert abs(r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]) < 1.0


def test_an_empty_container_read_at_an_edge_is_not_confident(run):
    # An empty T75 at table height: a line is found, but what it calls liquid looks like the
    # background beside the flask (a liquid column would tint or refract it).
    (r,) = [x for x in run.instances if (x["scene"], x["im_id"], x["gt_idx"]) == ("000001", 1, 3)]
    assert r["gt"]["container"] == "t75-flask" and r["gt"]["liquid_h_mm"] == 0.0
    assert r["diagnostics"]["delta_e_liquid"] < 4.0 and r["confidence"] < 0.2


def test_glass_with_a_meniscus_is_read_without_a_bias(run):
    # The line a camera sees on glass is the edge of the meniscus band, below the very contact
    # point (physics.MENISCUS_SEEN_FRACTION). Taking it for the full rise read these 0.27 mm low
    # (median), the plastic ones 0.03 mm.
    meniscus = {(f.scene, f.im_id, i.gt_idx): i.truth.extra.get("meniscus_mm", 0.0)
                for f in Dataset(FIXTURES).frames("val", load_images=False) for i in f.instances if i.truth is not None}
    err = [x["liquid_h_mm"] - x["gt"]["liquid_h_mm"] for x in run.instances
           if x["status"] == "ok" and meniscus[(x["scene"], x["im_id"], x["gt_idx"])] > 0]
    err = [e for e in err if abs(e) < 3.0]  # readings of the level, not of another edge
    assert len(err) >= 15
    assert abs(np.median(err)) < 0.25


def test_contact_line_scores(run):
    cl = run.metrics["cl"]
    assert cl["f1_50"] > 0.65 and cl["mf1"] > 0.6


def test_results_follow_the_eval_schema(run):
    r = run.instances[0]
    for key in ("scene", "im_id", "gt_idx", "obj_id", "status", "liquid_h_mm", "volume_ml", "confidence", "contact_line", "bezier"):
        assert key in r
    ok = [x for x in run.instances if x["status"] == "ok"]
    assert all(0.0 <= x["confidence"] <= 1.0 for x in ok)
    assert all(np.asarray(x["bezier"]).shape == (4, 2) for x in ok if x["bezier"] is not None)


def test_each_part_helps():
    # The ablation of the DTLD paper's table: switching off a part must not help.
    full = evaluate(Dataset(FIXTURES), "val", limit=12).metrics
    for change in ({"refraction": False}, {"meniscus": False}, {"region_weight": 0.0}):
        ablated = evaluate(Dataset(FIXTURES), "val", EstimatorOptions(**change), limit=12).metrics
        assert ablated["height_abs_err_mm"]["median"] >= full["height_abs_err_mm"]["median"] - 0.05, change


def test_workers_give_the_same_results(run):
    par = evaluate(Dataset(FIXTURES), "val", workers=2)
    assert [(r["scene"], r["im_id"], r["gt_idx"]) for r in par.instances] == [(r["scene"], r["im_id"], r["gt_idx"]) for r in run.instances]
    assert [r["liquid_h_mm"] for r in par.instances] == [r["liquid_h_mm"] for r in run.instances]


def test_limit_needs_one_worker():
    from geolevel.errors import InputError

    with pytest.raises(InputError, match="limit"):
        evaluate(Dataset(FIXTURES), "val", limit=2, workers=2)
