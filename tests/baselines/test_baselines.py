"""Baseline adapters (TCLD files, liquid masks) and scoring other systems' lines."""

import json
from pathlib import Path

import numpy as np
import pytest

from geolevel.baselines.masks import line_from_liquid_mask
from geolevel.baselines.tcld import CROP, read_predictions, uncrop
from geolevel.dataset import Dataset
from geolevel.errors import DatasetError, ShapeError
from geolevel.evaluation import score_lines

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"


@pytest.fixture(scope="module")
def ds():
    return Dataset(FIXTURES)


def _instances(ds):
    out = []
    for f in ds.frames("val", load_images=False):
        for i in f.instances:
            out.append((f, i))
    return out


def test_uncrop_inverts_tcld_crop():
    box = [300, 120, 180, 240]  # long side 240 -> scale 512/240
    p_img = np.array([[390.0, 200.0], [300.0, 120.0]])
    p_crop = (p_img - box[:2]) * (CROP / 240)
    assert np.allclose(uncrop(p_crop, box), p_img)
    with pytest.raises(DatasetError, match="w, h > 0"):
        uncrop(p_crop, [0, 0, 0, 10])


def test_read_tcld_file_round_trip(ds, tmp_path):
    (f, inst), (f2, inst2) = _instances(ds)[:2]
    box = inst.info["bbox_obj"]
    gt = inst.truth.contact_line
    crop = (gt - box[:2]) * (CROP / max(box[2:]))
    key = f"{FIXTURES}/val/{f.scene}/mask_visib/{f.im_id:06d}_{inst.gt_idx:06d}.png"
    key2 = f"val/{f2.scene}/mask_visib/{f2.im_id:06d}_{inst2.gt_idx:06d}.png"
    p = tmp_path / "pred.json"
    p.write_text(json.dumps({key: [crop.tolist()], key2: []}))
    pred = read_predictions(p, ds, "val")
    assert np.allclose(pred[(f.scene, f.im_id, inst.gt_idx)], gt)
    assert pred[(f2.scene, f2.im_id, inst2.gt_idx)] is None


def test_read_tcld_rejects_foreign_keys(ds, tmp_path):
    p = tmp_path / "pred.json"
    p.write_text(json.dumps({"val/999999/mask_visib/000000_000000.png": []}))
    with pytest.raises(DatasetError, match="names no instance"):
        read_predictions(p, ds, "val")
    p.write_text(json.dumps({"somewhere/rgb/000000.png": []}))
    with pytest.raises(DatasetError, match="mask_visib"):
        read_predictions(p, ds, "val")
    p.write_text(json.dumps({"test/000001/mask_visib/000000_000000.png": []}))
    with pytest.raises(DatasetError, match="split 'test'"):
        read_predictions(p, ds, "val")


def test_liquid_mask_top_boundary():
    liquid = np.zeros((20, 10), bool)
    liquid[12:, 2:8] = True
    liquid[3, 5] = True  # a speck outside the container
    cont = np.zeros((20, 10), bool)
    cont[5:, 2:8] = True
    line = line_from_liquid_mask(liquid, cont)
    assert line[:, 0].tolist() == [2, 3, 4, 5, 6, 7] and set(line[:, 1]) == {12.0}
    assert line_from_liquid_mask(np.zeros((4, 4), bool)).shape == (0, 2)
    with pytest.raises(ShapeError, match="container_mask"):
        line_from_liquid_mask(liquid, cont[:5])


def test_scoring_ground_truth_lines_is_near_perfect(ds):
    lines = {(f.scene, f.im_id, i.gt_idx): i.truth.contact_line for f, i in _instances(ds)}
    m = score_lines(ds, "val", lines, meniscus_top=True).metrics
    # The DTLD level method (rays onto the wall, no refraction, a mean meniscus) has its own
    # error floor even for perfect lines: sub-millimetre median, a few mm at worst.
    assert m["cl"]["f1_50"] > 0.9
    assert m["height_abs_err_mm"]["median"] < 0.8


def test_scoring_counts_missing_and_rejects_unknown(ds):
    m = score_lines(ds, "val", {}).metrics
    # Every scored instance is missing; the fixtures' two hidden interfaces are not scored.
    assert m["missing"] == m["instances"] - m["not_visible"]["n"] and m["cl"]["f1_50"] == 0.0
    with pytest.raises(DatasetError, match="not in"):
        score_lines(ds, "val", {("999999", 0, 0): np.zeros((5, 2))})


def test_strongest_edge_line_and_free_bezier():
    from geolevel import Camera
    from geolevel.baselines.edge import strongest_edge_line
    from geolevel.container import cylinder
    from geolevel.fitting import CubicBezierModel
    from geolevel.transforms import invert, look_at

    cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    T = invert(look_at([0, -0.4, 0.05], [0, 0, 0.05]))
    img = np.full((480, 640, 3), 120, np.uint8)
    img[250:] = 40
    line = strongest_edge_line(img, cam, c, T)
    curve = strongest_edge_line(img, cam, c, T, model_class=CubicBezierModel)
    assert curve.shape == (50, 2) and np.all(np.abs(curve[:, 1] - 249.5) < 1.5)
    assert np.all(np.abs(line[:, 1] - 249.5) < 1.0)
    blank = strongest_edge_line(np.full((480, 640, 3), 120, np.uint8), cam, c, T)
    assert blank.shape[1] == 2
