"""The table plane from a board lying on it: sign convention, accuracy, thickness, failures."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import InputError
from geolevel.markers import BoardSpec
from geolevel.pose import Plane
from geolevel.pose.board_plane import plane_from_board, plane_from_camera_from_board
from geolevel.synth.board_render import BoardViewOptions, board_layout, sample_cameras, warp_views

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
CAMERA = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])
THICKNESS = 0.004


@pytest.fixture(scope="module")
def scene():
    layout = board_layout(SPEC, BoardViewOptions(thickness=THICKNESS))
    T = sample_cameras(layout, CAMERA, 5, rng=21)
    return layout, T, warp_views(layout, CAMERA, T, rng=21)


def test_sign_convention_matches_plane():
    # The board seen face on from above: its +z (into the print) points away, up is toward the camera.
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.5]
    p = plane_from_camera_from_board(T)
    assert isinstance(p, Plane) and p.normal.tolist() == pytest.approx([0, 0, -1]) and p.offset == pytest.approx(0.5)
    assert p.distance(np.zeros((1, 3)))[0] > 0  # the camera is above the table
    assert plane_from_camera_from_board(T, 0.01).offset == pytest.approx(0.51)


def test_accuracy_against_the_table(scene):
    layout, T, images = scene
    angles, offsets = [], []
    for camera_from_world, img in zip(T, images):
        fit = plane_from_board(img, CAMERA, SPEC, thickness=THICKNESS)
        assert fit.ok and fit.rms < 0.3 and fit.n_corners >= 16
        truth = Plane.from_camera_from_world(camera_from_world)
        angles.append(np.degrees(fit.plane.angle_to(truth)))
        offsets.append(abs(fit.plane.offset - truth.offset))
        assert fit.plane.offset > 0  # the camera is above the table: the normal points up, toward it
    assert np.median(angles) < 0.1 and np.max(angles) < 0.3
    assert np.median(offsets) < 0.3e-3 and np.max(offsets) < 1e-3


def test_without_thickness_the_plane_is_the_board_surface(scene):
    layout, T, images = scene
    fit = plane_from_board(images[0], CAMERA, SPEC)
    table = Plane.from_camera_from_world(T[0])
    assert fit.plane.offset - table.offset == pytest.approx(-THICKNESS, abs=5e-4)


def test_failures_are_values():
    fit = plane_from_board(np.full((480, 640, 3), 90, np.uint8), CAMERA, SPEC)
    assert not fit.ok and fit.plane is None and fit.status == "no_board" and fit.reason == "no marker found"
    img = np.full((480, 640), 255, np.uint8)
    from geolevel.markers import board_image

    b = board_image(SPEC, square_px=40, margin=0.0)
    img[100:100 + b.shape[0], 100:180] = b[:, :80]  # two columns of squares only
    fit = plane_from_board(img, CAMERA, SPEC)
    assert fit.status in ("too_few_corners", "no_board") and not fit.ok


def test_invalid_inputs():
    with pytest.raises(InputError, match="`thickness` must be >= 0"):
        plane_from_board(np.zeros((480, 640), np.uint8), CAMERA, SPEC, thickness=-0.001)
    with pytest.raises(InputError, match="`camera_from_board` must be rigid"):
        plane_from_camera_from_board(np.diag([1.0, 1, 2, 1]))
