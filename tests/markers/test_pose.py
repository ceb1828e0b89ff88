"""Board and single-marker poses against projected ground truth; failures as values; bad inputs."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.markers import BoardSpec, board_pose, detect_board, marker_image, marker_pose
from geolevel.markers.pose import marker_corners_in_marker, refine_marker_corners
from geolevel.synth.board_render import BoardViewOptions, board_layout, sample_cameras, warp_views
from geolevel.transforms import angle_between, invert, rigid, rotation_about

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
CAMERA = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])
MARKER_ID, MARKER_LENGTH = 42, 0.05


@pytest.fixture(scope="module")
def scene():
    layout = board_layout(SPEC, BoardViewOptions(marker_id=MARKER_ID, marker_length=MARKER_LENGTH))
    T = sample_cameras(layout, CAMERA, 6, rng=11)
    return layout, T, warp_views(layout, CAMERA, T, rng=11)


def rotation_error_deg(A, B):
    R = A[:3, :3].T @ B[:3, :3]
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def test_board_pose_accuracy(scene):
    layout, T, images = scene
    t_err, r_err = [], []
    for camera_from_world, img in zip(T, images):
        fit = board_pose(detect_board(img, SPEC, CAMERA), CAMERA)
        assert fit.ok and fit.rms < 0.3 and fit.n_corners >= 16
        truth = camera_from_world @ layout.world_from_board
        t_err.append(np.linalg.norm(fit.camera_from_board[:3, 3] - truth[:3, 3]))
        r_err.append(rotation_error_deg(fit.camera_from_board, truth))
    assert np.median(t_err) < 0.5e-3 and np.max(t_err) < 2e-3  # boards 0.3-0.5 m away
    assert np.median(r_err) < 0.1 and np.max(r_err) < 0.3


def test_board_pose_failures_are_values():
    found = detect_board(np.full((480, 640), 128, np.uint8), SPEC)
    fit = board_pose(found, CAMERA)
    assert not fit.ok and fit.camera_from_board is None and fit.reason == "no board: no marker found" and np.isnan(fit.rms)


def test_board_pose_invalid_inputs():
    found = detect_board(np.zeros((48, 64), np.uint8), SPEC)
    with pytest.raises(ShapeError, match="`detection` is of a 64x48 image, `camera` is 640x480"):
        board_pose(found, CAMERA)
    with pytest.raises(DTypeError, match="`detection` must be a BoardDetection"):
        board_pose({}, CAMERA)
    with pytest.raises(DTypeError, match="`camera` must be a Camera"):
        board_pose(found, np.eye(3))


def test_marker_pose_accuracy_with_an_offset(scene):
    layout, T, images = scene
    # The container stands 10 cm beside the marker, turned 30 degrees: a stored, measured offset.
    world_from_container = rigid(rotation_about([0, 0, 1], np.radians(30)), [0.2, 0.1, 0.0])
    container_from_marker = invert(world_from_container) @ layout.world_from_marker
    t_err, r_err = [], []
    for camera_from_world, img in zip(T, images):
        fit = marker_pose(img, CAMERA, MARKER_ID, MARKER_LENGTH, container_from_marker, "DICT_5X5_100")
        assert fit.ok, fit.reason
        truth = camera_from_world @ world_from_container
        t_err.append(np.linalg.norm(fit.camera_from_container[:3, 3] - truth[:3, 3]))
        r_err.append(rotation_error_deg(fit.camera_from_container, truth))
        np.testing.assert_allclose(fit.camera_from_marker @ invert(container_from_marker), fit.camera_from_container, atol=1e-12)
        assert 0 <= fit.ambiguity <= 1 and fit.rms < 0.5
    assert np.median(t_err) < 3e-3 and np.median(r_err) < 1.0  # a 5 cm marker 0.3-0.6 m away


def test_refined_corners_beat_the_detector(scene):
    import cv2

    from geolevel.markers.board import _dictionary, gray_u8

    layout, T, images = scene
    ours, theirs = [], []
    for camera_from_world, img in zip(T, images):
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        corners, ids, _ = cv2.aruco.ArucoDetector(_dictionary("DICT_5X5_100"), params).detectMarkers(gray_u8("image", img))
        xy = np.asarray(corners[list(ids.ravel()).index(MARKER_ID)], np.float64).reshape(4, 2)
        Tm = camera_from_world @ layout.world_from_marker
        truth = CAMERA.project(marker_corners_in_marker(MARKER_LENGTH) @ Tm[:3, :3].T + Tm[:3, 3])
        theirs.append(np.linalg.norm(xy - truth, axis=1))
        ours.append(np.linalg.norm(refine_marker_corners(img, xy, CAMERA, 7) - truth, axis=1))
    assert np.median(ours) < 0.15 and np.median(ours) < 0.6 * np.median(theirs)


def test_marker_absent_is_a_value(scene):
    img = scene[2][0]
    fit = marker_pose(img, CAMERA, 43, MARKER_LENGTH)
    assert fit.status == "no_marker" and fit.camera_from_container is None
    assert fit.reason.startswith("marker 43 of DICT_5X5_100 not found (seen: [") and fit.reason.endswith(", 16, 42])")
    fit = marker_pose(np.full((480, 640), 255, np.uint8), CAMERA, 1, MARKER_LENGTH)
    assert fit.reason == "marker 1 of DICT_5X5_100 not found (seen: [])"


def test_marker_seen_twice():
    one = marker_image(5, "DICT_4X4_50", side_px=40, margin_px=20)
    img = np.full((100, 200), 255, np.uint8)
    img[10:90, 10:90] = one
    img[10:90, 110:190] = one
    cam = Camera.from_intrinsics(200, 200, 99.5, 49.5, 200, 100)
    fit = marker_pose(img, cam, 5, 0.04, dictionary="DICT_4X4_50")
    assert fit.status == "no_marker" and "seen 2 times" in fit.reason


def test_marker_frame_convention():
    # Face on and upright: marker x right, y up, z out of the print toward the camera.
    img = marker_image(3, "DICT_4X4_50", side_px=60, margin_px=20)
    cam = Camera.from_intrinsics(100, 100, 49.5, 49.5, 100, 100)
    fit = marker_pose(img, cam, 3, 0.06, dictionary="DICT_4X4_50", srgb=False)
    R = fit.camera_from_marker[:3, :3]
    assert angle_between(R[:, 0], [1, 0, 0]) < 0.01 and angle_between(R[:, 1], [0, -1, 0]) < 0.01
    assert angle_between(R[:, 2], [0, 0, -1]) < 0.01
    np.testing.assert_allclose(fit.camera_from_marker[:3, 3], [0, 0, 0.1], atol=2e-4)


def test_marker_pose_invalid_inputs():
    img = np.zeros((480, 640), np.uint8)
    with pytest.raises(InputError, match=r"`marker_id` must be < 50 \(the size of DICT_4X4_50\), got 50"):
        marker_pose(img, CAMERA, 50, 0.05, dictionary="DICT_4X4_50")
    with pytest.raises(InputError, match="`marker_length` must be > 0"):
        marker_pose(img, CAMERA, 1, 0.0)
    with pytest.raises(InputError, match="`container_from_marker` must be rigid"):
        marker_pose(img, CAMERA, 1, 0.05, np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ShapeError, match="`image` is 64x48, `camera` is 640x480"):
        marker_pose(np.zeros((48, 64), np.uint8), CAMERA, 1, 0.05)
    with pytest.raises(InputError, match="`dictionary` must be a predefined ArUco dictionary"):
        marker_pose(img, CAMERA, 1, 0.05, dictionary="5X5")


@pytest.mark.parametrize(
    "xy, cells, camera, error, message",
    [
        (None, 0, None, InputError, r"`cells` must be >= 1, got 0"),
        (None, 6.0, None, DTypeError, r"`cells` must be an integer, got float 6.0"),
        (np.full((4, 2), 50.0), 6, None, InputError,
         r"`xy_in_image` must be the corners of a quadrilateral, got .*: two neighbouring ones coincide"),
        ([[20, 20], [40, 40], [60, 60], [80, 80]], 6, None, InputError, r"`xy_in_image` must be the corners of a quadrilateral, .*no area"),
        (np.full((4, 2), np.nan), 6, None, InputError, r"`xy_in_image` must be finite, got 8 non-finite values"),
        ("xy", 6, None, DTypeError, r"`xy_in_image` must be a numeric array"),
        ([[20.6, 20.4], [78.6, 20.6], [78.5, 78.7]], 6, None, ShapeError, r"`xy_in_image` must be a \(4, 2\) array .*got shape \(3, 2\)"),
        (None, 6, "cam", DTypeError, r"`camera` must be a Camera, got str"),
    ],
)
def test_refine_marker_corners_invalid_inputs(xy, cells, camera, error, message):
    # Regressions: these escaped as ZeroDivisionError, "arange: cannot compute length", a reshape
    # error and an AttributeError.
    img = marker_image(3, "DICT_4X4_50", side_px=60, margin_px=20)
    good = np.array([[20.6, 20.4], [78.6, 20.6], [78.5, 78.7], [20.3, 78.4]])
    cam = Camera.from_intrinsics(100, 100, 49.5, 49.5, 100, 100)
    with pytest.raises(error, match=message):
        refine_marker_corners(img, good if xy is None else xy, cam if camera is None else camera, cells)


def test_refine_marker_corners_takes_the_detectors_shape():
    # OpenCV's ArUco detector gives each marker's corners as (1, 4, 2) float32.
    img = marker_image(3, "DICT_4X4_50", side_px=60, margin_px=20)
    good = np.array([[20.6, 20.4], [78.6, 20.6], [78.5, 78.7], [20.3, 78.4]])
    cam = Camera.from_intrinsics(100, 100, 49.5, 49.5, 100, 100)
    assert np.allclose(refine_marker_corners(img, good[None].astype(np.float32), cam, 6), refine_marker_corners(img, good, cam, 6),
                       atol=1e-4)


def test_marker_image():
    img = marker_image(0, "DICT_5X5_100", side_px=70, margin_px=5)
    assert img.shape == (80, 80) and img.dtype == np.uint8
    assert img[:5].min() == 255 and img[5:15, 5:15].max() == 0  # white margin, black border cell
    with pytest.raises(InputError, match="`side_px` must be >= 7"):
        marker_image(0, "DICT_5X5_100", side_px=6)
