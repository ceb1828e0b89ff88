"""``geolevel estimate`` with poses from the pose chain (fit on the plane, marker), and ``eval --pose estimated``."""

import json
from pathlib import Path

import numpy as np
import pytest

from geolevel.camera import save_camera
from geolevel.cli import main
from geolevel.cli.pose_args import parse_pose
from geolevel.dataset import Dataset
from geolevel.dataset.files import write_depth_raw, write_rgb
from geolevel.errors import InputError
from geolevel.pose import Plane
from geolevel.pose.plane_file import save_plane

SERIES = Path(__file__).resolve().parents[2] / "data" / "calibration" / "beaker-250ml"


@pytest.fixture(scope="module")
def frame():
    return next(iter(Dataset(SERIES).frames("val", load_depth=True)))


@pytest.fixture
def files(tmp_path, frame):
    write_rgb(tmp_path / "img.png", frame.rgb)
    save_camera(tmp_path / "cam.json", frame.camera)
    write_depth_raw(tmp_path / "depth.png", np.round(frame.depth * 1e3).astype(np.uint16))
    save_plane(tmp_path / "table.json", Plane.from_camera_from_world(frame.camera_from_world))
    return tmp_path


def _box(frame):
    x, y, w, h = frame.instances[0].info["bbox_obj"]
    return f"fit:{x},{y},{w},{h}"


@pytest.mark.parametrize("plane", ["depth", "table.json"])
def test_estimate_with_a_pose_fitted_from_a_box(files, frame, plane, capsys):
    args = ["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
            "--pose", _box(frame), "--plane", plane if plane == "depth" else str(files / plane),
            "--depth", str(files / "depth.png"), "--json", str(files / "out.json")]
    assert main(args) == 0, capsys.readouterr().err
    res = json.loads((files / "out.json").read_text())["results"][0]
    T_gt = frame.instances[0].camera_from_container
    T = np.asarray(res["camera_from_container_mm"]).reshape(4, 4)
    assert np.linalg.norm(T[:3, 3] - T_gt[:3, 3] * 1e3) < 5.0                  # mm
    assert res["status"] == "ok"
    assert res["liquid_h_mm"] == pytest.approx(frame.instances[0].truth.height * 1e3, abs=2.0)


def test_estimate_fit_without_a_plane_is_refused(files, frame, capsys):
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", _box(frame)]) == 2
    assert "give `--plane depth|board|FILE`" in capsys.readouterr().err


def test_estimate_depth_of_another_size_is_refused(files, frame, capsys):
    write_depth_raw(files / "small.png", np.ones((10, 12), np.uint16))
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", _box(frame), "--plane", "depth", "--depth", str(files / "small.png")]) == 2
    assert "is 12x10, the camera's image is 640x480" in capsys.readouterr().err


def test_estimate_all_zero_depth_gives_no_plane(files, frame, capsys):
    write_depth_raw(files / "zero.png", np.zeros((480, 640), np.uint16))
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", _box(frame), "--plane", "depth", "--depth", str(files / "zero.png")]) == 2
    assert "`--plane depth`: no support plane (no_depth" in capsys.readouterr().err


def test_estimate_missing_marker_is_no_pose_with_the_reason(files, capsys):
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", "marker:3:40", "--json", str(files / "m.json")]) == 0
    res = json.loads((files / "m.json").read_text())["results"][0]
    assert res["status"] == "no_pose" and res["reason"].startswith("marker 3: no_marker")
    assert res["camera_from_container_mm"] is None


@pytest.mark.parametrize("text, match", [("fit:1,2,3", "X,Y,W,H"), ("fit:1,2,3,0", "X,Y,W,H"), ("fit:1,2,3,4:upside", "lying"),
                                         ("marker:x:40", "marker:ID:LENGTH_MM"), ("marker:2:-1", "length > 0")])
def test_bad_pose_specs(text, match):
    with pytest.raises(InputError, match=match):
        parse_pose(text)


def test_eval_with_estimated_poses_reports_the_chain(tmp_path, capsys):
    out = tmp_path / "est.json"
    assert main(["eval", str(SERIES), "--split", "val", "--pose", "estimated", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["pose_source"] == "estimated"
    pose = data["metrics"]["pose"]
    assert pose["n"] == 12 and pose["ok"] >= 8
    assert pose["translation_err_mm"]["median"] < 3.0
    for r in data["instances"]:
        assert r["pose"]["status"] == "ok" or r["status"] == "no_pose"


def _tiny_detector(path, frame, classes=("tumbler-cylinder", "beaker-250ml")):
    """A tiny YOLOv8-layout ONNX graph that 'detects' the frame's container at its true box."""
    import importlib.util

    from geolevel.detect import Letterbox

    spec = importlib.util.spec_from_file_location("tiny_onnx", Path(__file__).resolve().parents[1] / "detect" / "tiny_onnx.py")
    tiny = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tiny)
    x0, y0, w, h = Letterbox.fit((frame.camera.width, frame.camera.height), (64, 64)).to_input([frame.instances[0].info["bbox_obj"]])[0]
    out = np.zeros((1, 4 + len(classes), 2), np.float32)
    out[0, :4, 0] = [x0 + w / 2, y0 + h / 2, w, h]
    out[0, 4 + classes.index("beaker-250ml") if "beaker-250ml" in classes else 4, 0] = 0.9
    out[0, :4, 1] = [5, 5, 4, 4]
    out[0, 4, 1] = 0.8
    return tiny.build_model(path, out)


def test_estimate_fit_with_boxes_from_a_detector(files, frame):
    model = _tiny_detector(files / "det.onnx", frame)
    args = ["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
            "--pose", "fit", "--plane", str(files / "table.json"), "--detector", str(model),
            "--detector-classes", "tumbler-cylinder", "beaker-250ml", "--json", str(files / "d.json")]
    assert main(args) == 0
    res = json.loads((files / "d.json").read_text())["results"][0]
    assert res["status"] == "ok"
    T = np.asarray(res["camera_from_container_mm"]).reshape(4, 4)
    assert np.linalg.norm(T[:3, 3] - frame.instances[0].camera_from_container[:3, 3] * 1e3) < 5.0


def test_estimate_fit_reports_a_class_the_detector_did_not_find(files, frame):
    model = _tiny_detector(files / "det.onnx", frame, classes=("tumbler-cylinder", "falcon-15ml-tube"))
    args = ["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
            "--pose", "fit", "--plane", str(files / "table.json"), "--detector", str(model),
            "--detector-classes", "tumbler-cylinder", "falcon-15ml-tube", "--json", str(files / "d.json")]
    assert main(args) == 0
    res = json.loads((files / "d.json").read_text())["results"][0]
    assert res["status"] == "no_pose" and "the detector found no 'beaker-250ml'" in res["reason"]


def test_estimate_fit_without_box_or_detector_is_refused(files, capsys):
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", "fit", "--plane", str(files / "table.json")]) == 2
    assert "takes it from a detector" in capsys.readouterr().err


def test_estimate_board_plane_without_a_board_says_so(files, frame, capsys):
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", _box(frame), "--plane", "board", "--board", "7x5", "--board-square-mm", "30",
                 "--board-marker-mm", "22"]) == 2
    assert "`--plane board`: no support plane (no_board" in capsys.readouterr().err


def test_estimate_box_off_the_table_is_no_pose_with_the_reason(files, capsys):
    assert main(["estimate", str(files / "img.png"), "--camera", str(files / "cam.json"), "--container", "beaker-250ml",
                 "--pose", "fit:300,-900,40,60", "--plane", str(files / "table.json"), "--json", str(files / "o.json")]) == 0
    res = json.loads((files / "o.json").read_text())["results"][0]
    assert res["status"] == "no_pose" and "pose refinement: no_start" in res["reason"]
