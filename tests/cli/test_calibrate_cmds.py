"""The board and calibrate camera subcommands on real files, and their errors."""

import json

import numpy as np
import pytest

from geolevel import Camera
from geolevel.camera import load_camera
from geolevel.cli import main
from geolevel.dataset.files import write_rgb
from geolevel.markers import BoardSpec, detect_board
from geolevel.synth.board_render import board_layout, sample_cameras, warp_views

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
TRUTH = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])
BOARD = ["--square-mm", "30", "--marker-mm", "22", "--dictionary", "DICT_5X5_100"]


def test_board_writes_a_printable_png(tmp_path, capsys):
    import cv2
    from PIL import Image

    out = tmp_path / "board.png"
    assert main(["board", "--out", str(out), "--squares", "7x5", *BOARD, "--dpi", "200"]) == 0
    assert "7x5 DICT_5X5_100 board" in capsys.readouterr().out
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (5 * 236 + 2 * 79, 7 * 236 + 2 * 79)
    with Image.open(out) as im:
        assert im.info["dpi"][0] == pytest.approx(200, abs=0.01)
    assert detect_board(img, SPEC).n_corners == 24


def test_board_errors(tmp_path, capsys):
    assert main(["board", "--out", str(tmp_path / "b.png"), "--squares", "7x5", "--square-mm", "30", "--marker-mm", "40"]) == 2
    assert "`marker_length` must be less than `square_length`" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["board", "--out", "b.png", "--squares", "7", *BOARD])
    assert "squares must be XxY" in capsys.readouterr().err


@pytest.fixture(scope="module")
def image_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("views")
    layout = board_layout(SPEC)
    paths = []
    for k, img in enumerate(warp_views(layout, TRUTH, sample_cameras(layout, TRUTH, 12, rng=8), rng=8)):
        p = root / f"view{k:02d}.png"
        write_rgb(p, img)
        paths.append(str(p))
    blank = root / "blank.png"
    write_rgb(blank, np.full((480, 640, 3), 100, np.uint8))
    return paths, str(blank)


def test_calibrate_camera(image_files, tmp_path, capsys):
    paths, blank = image_files
    out, report = tmp_path / "camera.json", tmp_path / "report.json"
    assert main(["calibrate", "camera", *paths, blank, "--board", "7x5", *BOARD, "--out", str(out), "--json", str(report)]) == 0
    text = capsys.readouterr().out
    assert f"rejected {blank}: no marker found" in text and "view00.png" in text and "rms" in text
    cam = load_camera(out)
    assert cam.size == (640, 480) and abs(cam.K[0, 0] / 560 - 1) < 0.005
    data = json.loads(report.read_text())
    assert data["status"] == "ok" and len(data["images"]) == 12 and data["rejected"][0]["status"] == "no_board"


def test_calibrate_camera_too_few_images(image_files, tmp_path, capsys):
    paths, blank = image_files
    out = tmp_path / "camera.json"
    assert main(["calibrate", "camera", paths[0], blank, "--board", "7x5", *BOARD, "--out", str(out)]) == 1
    assert "1 of 2 images usable, 4 needed" in capsys.readouterr().err and not out.exists()


def test_calibrate_camera_missing_file(tmp_path, capsys):
    assert main(["calibrate", "camera", str(tmp_path / "none.png"), "--board", "7x5", *BOARD, "--out", str(tmp_path / "c.json")]) == 2
    assert "none.png does not exist" in capsys.readouterr().err


def test_calibrate_needs_a_subcommand(capsys):
    with pytest.raises(SystemExit):
        main(["calibrate"])
    assert "camera" in capsys.readouterr().err
