"""COCO reader, keypoint detection on a drawn glass, the glasses command."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from geolevel import Camera
from geolevel.camera import save_camera
from geolevel.cli import glasses_cmds
from geolevel.dataset.files import write_rgb
from geolevel.errors import DatasetError, InputError, MissingFileError, ShapeError
from geolevel.glasses import detect_keypoints, estimate_glass, read_glasses_in_the_wild, score_keypoints
from geolevel.glasses.lifting import glass_keypoints, glass_pose
from geolevel.glasses.model import outline_points
from geolevel.pose import Plane

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
TABLE = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.3)


def _coco(tmp_path, names, kps):
    (tmp_path / "val" / "images").mkdir(parents=True)
    data = {"images": [{"id": 1, "file_name": "x.png"}], "categories": [{"id": 4, "name": "glass", "keypoints": names}],
            "annotations": [{"id": 9, "image_id": 1, "category_id": 4, "keypoints": kps}]}
    (tmp_path / "val" / "images" / "annotations.json").write_text(json.dumps(data))


def test_coco_maps_by_name(tmp_path):
    names = ["fluid_level", "top_right", "top_left", "top_front", "bottom_front"]
    _coco(tmp_path, names, [5, 5, 2, 4, 4, 2, 3, 3, 2, 2, 2, 1, 1, 1, 2])
    g = read_glasses_in_the_wild(tmp_path, "val")
    assert len(g) == 1
    assert g[0].keypoints.tolist() == [[1, 1], [2, 2], [3, 3], [4, 4], [5, 5]]
    s = score_keypoints([g[0].keypoints + [0, 2.0]], [g[0].keypoints])
    assert s["median_px"] == 2.0 and s["count"] == 5


def test_coco_errors(tmp_path):
    with pytest.raises(MissingFileError, match="annotations.json"):
        read_glasses_in_the_wild(tmp_path, "val")
    _coco(tmp_path, ["a", "b"], [0] * 6)
    with pytest.raises(DatasetError, match="lacks keypoints"):
        read_glasses_in_the_wild(tmp_path, "val")


def _valid_coco():
    cat = {"id": 1, "name": "glass", "keypoints": ["top-left", "top-right", "top-front", "bottom-front", "fluid-level"]}
    ann = {"id": 7, "image_id": 3, "category_id": 1, "keypoints": [10, 20, 2, 90, 20, 2, 50, 30, 2, 50, 200, 2, 0, 0, 0]}
    return {"images": [{"id": 3, "file_name": "a.png"}], "annotations": [ann], "categories": [cat]}


def _set(field, value):
    """A change to `_valid_coco`'s data: ``field`` is a path of keys and indices; `_DELETE` removes it."""
    def change(data):
        obj = data
        for key in field[:-1]:
            obj = obj[key]
        if value is _DELETE:
            del obj[field[-1]]
        else:
            obj[field[-1]] = value
    return change


_DELETE = object()
_FIVE = ["top-left", "top-right", "top-front", "bottom-front", "fluid-level"]


@pytest.mark.parametrize("change, match", [
    (_set(["categories"], {"id": 1}), r"`categories` must be a list, got dict"),
    (_set(["categories"], ["glass"]), r"categories\[0\] must be an object, got str 'glass'"),
    (_set(["categories", 0, "id"], _DELETE), r"categories\[0\] lacks `id`"),
    (_set(["categories", 0, "id"], [1]), r"categories\[0\]\.id must be an integer, got \[1\]"),
    (_set(["categories", 0, "keypoints"], None), r"categories\[0\]\.keypoints must be a list of names, got None"),
    (_set(["categories", 0, "keypoints"], [*_FIVE, "top_left"]), r"categories\[0\] \(id 1\) names keypoints \['top_left'\] more than once"),
    (_set(["images"], None), r"`images` must be a list, got NoneType"),
    (_set(["images", 0, "id"], _DELETE), r"images\[0\] lacks `id`"),
    (_set(["images", 0, "file_name"], _DELETE), r"images\[0\] lacks `file_name`"),
    (_set(["images", 0, "file_name"], 5), r"images\[0\]\.file_name must be a file name \(a string\), got 5"),
    (lambda data: data["images"].append({"id": 3, "file_name": "b.png"}), r"images\[1\] repeats id 3"),
    (_set(["annotations", 0], 5), r"annotations\[0\] must be an object, got int 5"),
    (_set(["annotations", 0, "id"], "x7"), r"annotations\[0\]\.id must be an integer, got 'x7'"),
    (_set(["annotations", 0, "id"], 7.5), r"annotations\[0\]\.id must be an integer, got 7\.5"),
    (_set(["annotations", 0, "image_id"], 4), r"annotations\[0\] \(id 7\): unknown image 4"),
    (_set(["annotations", 0, "category_id"], [1]), r"annotations\[0\] \(id 7\): unknown category \[1\]"),
    (_set(["annotations", 0, "keypoints"], ["a"] * 15), r"annotations\[0\] \(id 7\): `keypoints` must be a flat list of x, y, v numbers, got 'a' at 0"),
    (_set(["annotations", 0, "keypoints"], None), r"`keypoints` must be a flat list of x, y, v numbers, got NoneType"),
    (_set(["annotations", 0, "keypoints"], [[10, 20, 2]] * 5), r"`keypoints` must be a flat list of x, y, v numbers, got \[10, 20, 2\] at 0"),
    (_set(["annotations", 0, "keypoints", 0], float("inf")), r"`keypoints` of top_left must be finite where labelled \(v > 0\), got x, y, v = \[inf, 20\.0, 2\.0\]"),
    (_set(["annotations", 0, "keypoints", 4], float("nan")), r"`keypoints` of top_right must be finite where labelled"),
    (_set(["annotations", 0, "keypoints", 5], float("nan")), r"`keypoints` of top_right must be finite where labelled"),
])
def test_coco_malformed_fields_name_the_file_and_the_field(tmp_path, change, match):
    data = _valid_coco()
    change(data)
    (tmp_path / "val" / "images").mkdir(parents=True)
    path = tmp_path / "val" / "images" / "annotations.json"
    path.write_text(json.dumps(data))   # json writes inf and nan as Infinity and NaN, as a sloppy writer would
    with pytest.raises(DatasetError, match=match) as err:
        read_glasses_in_the_wild(tmp_path, "val")
    assert str(path) in str(err.value)


def test_coco_unlabelled_points_may_hold_anything_finite_or_not(tmp_path):
    data = _valid_coco()
    data["annotations"][0]["keypoints"][12:] = [float("nan"), float("nan"), 0]
    (tmp_path / "val" / "images").mkdir(parents=True)
    (tmp_path / "val" / "images" / "annotations.json").write_text(json.dumps(data))
    (g,) = read_glasses_in_the_wild(tmp_path, "val")
    assert g.annotation_id == 7 and g.file_name == "a.png"
    assert np.isnan(g.keypoints[4]).all() and np.isfinite(g.keypoints[:4]).all()


def test_score_keypoints_refuses_wrong_shapes_and_lengths():
    kp = np.zeros((5, 2))
    with pytest.raises(ShapeError, match=r"`predicted\[0\]` must be a \(5, 2\) array .* got \(4, 2\)"):
        score_keypoints([np.zeros((4, 2))], [kp])
    with pytest.raises(ShapeError, match=r"`truth\[1\]` must be a \(5, 2\) array .* got \(5, 3\)"):
        score_keypoints([kp, kp], [kp, np.zeros((5, 3))])
    with pytest.raises(InputError, match=r"`predicted` and `truth` must have the same length, got 1 and 2"):
        score_keypoints([kp], [kp, kp])
    assert score_keypoints([], [])["count"] == 0


def _drawn_glass():
    """A transparent glass drawn as its outline strokes (rim, sides, base) on a dark table: its keypoints are known."""
    import cv2

    T = glass_pose(TABLE, 0.01, 0.42)
    r0, r1, h = 0.03, 0.04, 0.11
    rim, base, sides = outline_points(CAM, T, r0, r1, h, n=256)
    img = np.full((480, 640, 3), 30, np.uint8)
    hull = cv2.convexHull(np.concatenate([rim, base, sides]).astype(np.float32))
    m = len(sides) // 2
    for curve, closed in ((rim, True), (base, False), (sides[:m], False), (sides[m:], False)):
        cv2.polylines(img, [np.round(curve * 16).astype(np.int32)], closed, (220, 220, 220), 2, cv2.LINE_AA, shift=4)
    x, y = hull.reshape(-1, 2).min(axis=0)
    X, Y = hull.reshape(-1, 2).max(axis=0)
    return img, [float(x), float(y), float(X - x + 1), float(Y - y + 1)], glass_keypoints(CAM, T, r0, r1, h, 0.05)


def test_detect_keypoints_on_a_drawn_glass():
    img, box, kp = _drawn_glass()
    ev = detect_keypoints(img, box)
    assert np.isfinite(ev.keypoints[:4]).all()
    err = np.linalg.norm(ev.keypoints[:4] - kp[:4], axis=1)
    # The rim is searched with any tilt now: on these strokes a 0.2-correlated ellipse along the side
    # strokes' ends scores a little higher than the level one, which costs top_left ~6 px here.
    assert np.median(err) < 5.0, err


def test_no_glass_and_the_command(tmp_path):
    blank = np.full((480, 640, 3), 90, np.uint8)
    assert estimate_glass(blank, CAM, TABLE, [200, 100, 120, 200]).status == "no_glass"
    img, box, _ = _drawn_glass()
    write_rgb(tmp_path / "img.png", img)
    save_camera(tmp_path / "cam.json", CAM)
    (tmp_path / "plane.json").write_text(json.dumps({"normal": TABLE.normal.tolist(), "offset_mm": 300.0}))
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command")
    glasses_cmds.register(sub)
    args = p.parse_args(["glasses", str(tmp_path / "img.png"), "--camera", str(tmp_path / "cam.json"), "--plane",
                         str(tmp_path / "plane.json"), "--box", *map(str, box), "--json", str(tmp_path / "out.json"),
                         "--overlay", str(tmp_path / "ov.png")])
    assert args.func(args) == 0
    out = json.loads((tmp_path / "out.json").read_text())["glasses"][0]
    assert set(out) >= {"status", "confidence", "radius_mm", "height_mm", "taper_deg", "liquid_h_mm", "fill_fraction", "volume_ml",
                        "camera_from_container", "keypoints", "bbox"}
    assert out["status"] == "ok", out["reason"]
    assert out["radius_mm"] == pytest.approx(40.0, rel=0.05)
    assert len(out["camera_from_container"]) == 16
    # The level's own confidence only where the contact line read it.
    assert (out["level_confidence"] is None) == (out["level_source"] != "contact_line")
    assert (out["volume_std_ml"] is None) == (out["volume_ml"] is None)
    assert (tmp_path / "ov.png").is_file()


def _glasses_args(tmp_path, *extra):
    """The parsed ``geolevel glasses`` command on a drawn glass saved in ``tmp_path``, with ``extra`` options."""
    img, box, _ = _drawn_glass()
    write_rgb(tmp_path / "img.png", img)
    save_camera(tmp_path / "cam.json", CAM)
    p = argparse.ArgumentParser()
    glasses_cmds.register(p.add_subparsers(dest="command"))
    return p.parse_args(["glasses", str(tmp_path / "img.png"), "--camera", str(tmp_path / "cam.json"), "--box", *map(str, box),
                         "--json", str(tmp_path / "out.json"), *extra])


def test_the_command_without_a_plane_is_image_only(tmp_path):
    args = _glasses_args(tmp_path)
    assert args.func(args) == 0
    out = json.loads((tmp_path / "out.json").read_text())["glasses"][0]
    assert out["status"] == "image_only"
    assert "cylinder" in out["assumption"]
    assert set(out["keypoints"]) == {"bottom_front", "top_front", "top_left", "top_right", "fluid_level"}
    assert out["keypoints"]["top_left"] is not None


def test_the_command_checks_its_overlay_before_any_output(tmp_path, capsys):
    args = _glasses_args(tmp_path, "--overlay", str(tmp_path / "ov.txt"))
    with pytest.raises(DatasetError, match=r"ov.txt: no image format for the extension '.txt'"):
        args.func(args)
    assert not (tmp_path / "out.json").exists() and capsys.readouterr().out == ""   # nothing written first


def test_the_command_checks_its_json_before_the_work(tmp_path):
    args = _glasses_args(tmp_path)
    args.json = str(tmp_path)                # a folder
    args.box = [[5000.0, 5000.0, 80.0, 80.0]]  # the work would fail on this box: the output is found wrong first
    with pytest.raises(DatasetError, match="is a folder: give a file path to write"):
        args.func(args)
