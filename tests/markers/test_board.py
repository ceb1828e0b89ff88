"""ChArUco boards: the spec's checks, the printable image's scale, detection and its failures."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.markers import BoardSpec, board_image, detect_board, dictionary_size
from geolevel.synth.board_render import BoardViewOptions, board_layout, sample_cameras, warp_views

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
CAMERA = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])


@pytest.fixture(scope="module")
def views():
    layout = board_layout(SPEC)
    T = sample_cameras(layout, CAMERA, 4, rng=7)
    return layout, T, warp_views(layout, CAMERA, T, rng=7)


def test_spec_properties():
    assert (SPEC.n_corners, SPEC.n_markers) == (24, 17)
    assert SPEC.size == pytest.approx((0.21, 0.15))
    P = SPEC.corners_in_board
    assert P.shape == (24, 3) and P[0].tolist() == pytest.approx([0.03, 0.03, 0.0]) and P[6].tolist() == pytest.approx([0.03, 0.06, 0.0])


def test_corner_ids_are_opencvs():
    from geolevel.markers.board import _cv_board

    np.testing.assert_allclose(SPEC.corners_in_board, np.asarray(_cv_board(SPEC).getChessboardCorners()), atol=1e-7)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"squares_x": 1}, r"`squares_x` must be >= 2, got 1"),
    ({"squares_y": 2.5}, r"`squares_y` must be an integer"),
    ({"square_length": -0.03}, r"`square_length` must be > 0"),
    ({"marker_length": 0.03}, r"`marker_length` must be less than `square_length`"),
    ({"dictionary": "DICT_5X5_101"}, r"`dictionary` must be a predefined ArUco dictionary"),
    ({"squares_x": 12, "squares_y": 12, "dictionary": "DICT_4X4_50"}, r"DICT_4X4_50 has 50 markers, a 12x12 board needs 72"),
])
def test_spec_rejects_bad_values(kwargs, match):
    args = {"squares_x": 7, "squares_y": 5, "square_length": 0.03, "marker_length": 0.022, "dictionary": "DICT_5X5_100", **kwargs}
    with pytest.raises((InputError, DTypeError), match=match):
        BoardSpec(**args)


def test_dictionary_size():
    assert dictionary_size("DICT_4X4_1000") == 1000


def test_board_image_scale_is_whole_pixels():
    img = board_image(SPEC, px_per_mm=2, margin=0.005)
    assert img.shape == (5 * 60 + 20, 7 * 60 + 20) and img.dtype == np.uint8
    assert img[0, 0] == 255 and img[10, 10] == 0  # white margin, the first square black
    row = img[10 + 30].astype(int)  # through the first row of squares
    edges = np.nonzero(np.diff(row))[0] + 1
    assert edges[0] == 10 and 70 in edges  # squares start at the margin, 60 px each


def test_board_image_dpi_and_errors():
    assert board_image(SPEC).shape == board_image(SPEC, dpi=300).shape
    with pytest.raises(InputError, match="give one of"):
        board_image(SPEC, dpi=300, square_px=10)
    with pytest.raises(InputError, match="fewer than their 7 cells"):
        board_image(SPEC, square_px=8)
    with pytest.raises(InputError, match="`margin` must be >= 0"):
        board_image(SPEC, square_px=40, margin=-0.01)
    with pytest.raises(DTypeError, match="`spec` must be a BoardSpec"):
        board_image("7x5")


def test_detects_the_flat_board_exactly():
    img = board_image(SPEC, square_px=40, margin=0.0075)  # 10 px margin
    found = detect_board(img, SPEC)
    assert found.ok and found.n_corners == 24 and found.marker_count == 17
    expected = found.points_in_board[:, :2] / 0.03 * 40 + 10 - 0.5  # pixel centres at integers
    np.testing.assert_allclose(found.xy_in_image, expected, atol=0.3)
    assert found.xy_in_image.dtype == np.float64 and found.ids.dtype == np.int64 and found.image_size == (300, 220)


def test_accuracy_on_projected_views(views):
    layout, T, images = views
    errors = []
    for camera_from_world, img in zip(T, images):
        for camera in (None, CAMERA):
            found = detect_board(img, SPEC, camera)
            assert found.ok and found.n_corners >= 20
            Tb = camera_from_world @ layout.world_from_board
            truth = CAMERA.project(found.points_in_board @ Tb[:3, :3].T + Tb[:3, 3])
            errors.append(np.linalg.norm(found.xy_in_image - truth, axis=1))
    errors = np.concatenate(errors)
    assert np.median(errors) < 0.1 and np.percentile(errors, 95) < 0.5


def test_gray_float_and_uint16_inputs(views):
    img = views[2][0]
    ref = detect_board(img, SPEC)
    for other in (img[..., 0], img.astype(np.float32) / 255, img.astype(np.uint16) * 257):
        found = detect_board(other, SPEC)
        assert found.ok and found.n_corners == ref.n_corners


def test_ids_outside_the_board():
    bigger = board_image(BoardSpec(9, 7, 0.03, 0.022), square_px=40)
    corner = np.ascontiguousarray(bigger[-130:, -170:])  # the last markers only: ids 26 to 30
    found = detect_board(corner, SPEC)
    assert found.status == "wrong_board" and "are not on the 7x5 DICT_5X5_100 board (ids 0-16)" in found.reason


def test_no_board():
    found = detect_board(np.full((120, 160, 3), 200, np.uint8), SPEC)
    assert not found.ok and found.status == "no_board" and found.reason == "no marker found"
    assert found.xy_in_image.shape == (0, 2) and found.points_in_board.shape == (0, 3) and found.marker_count == 0


def test_wrong_dictionary():
    other = board_image(BoardSpec(7, 5, 0.03, 0.022, "DICT_4X4_50"), square_px=40)
    found = detect_board(other, SPEC)
    assert found.status == "wrong_board" and "DICT_4X4_1000" in found.reason and "another dictionary" in found.reason


def test_wrong_size():
    bigger = board_image(BoardSpec(9, 7, 0.03, 0.022), square_px=40)
    found = detect_board(bigger, SPEC)
    assert found.status == "wrong_board" and "another size" in found.reason and found.foreign_ids.tolist() == list(range(17, 31))
    transposed = board_image(BoardSpec(5, 7, 0.03, 0.022), square_px=40)
    found = detect_board(transposed, SPEC)
    assert found.status == "wrong_board" and "not laid out as on the 7x5" in found.reason


def test_foreign_marker_beside_the_board_is_ignored():
    layout = board_layout(SPEC, BoardViewOptions(marker_id=42))
    img = warp_views(layout, CAMERA, sample_cameras(layout, CAMERA, 1, rng=3), rng=3)[0]
    found = detect_board(img, SPEC)
    assert found.ok and found.foreign_ids.tolist() == [42]


def test_too_few_corners():
    img = board_image(SPEC, square_px=40, margin=0.0075)
    crop = np.ascontiguousarray(img[:, :95])  # the first two columns of squares
    found = detect_board(crop, SPEC, min_corners=6)
    assert found.status == "too_few_corners" and "6 needed" in found.reason
    assert 0 < found.n_corners < 6


def test_corners_on_one_line():
    img = board_image(SPEC, square_px=40, margin=0.0075)
    crop = np.ascontiguousarray(img[:100])  # the first row of squares and a sliver of the second
    found = detect_board(crop, SPEC)
    if found.n_corners >= 4:
        assert found.status == "too_few_corners" and "on one line" in found.reason
    else:
        assert found.status == "too_few_corners"


def test_invalid_inputs():
    with pytest.raises(ShapeError, match=r"`image` must be an \(H, W\) or \(H, W, 3\) array"):
        detect_board(np.zeros((10, 10, 4), np.uint8), SPEC)
    with pytest.raises(DTypeError, match="`image` must be a numpy array"):
        detect_board([[0, 1]], SPEC)
    with pytest.raises(ShapeError, match="`camera` is 640x480, the image 100x80"):
        detect_board(np.zeros((80, 100), np.uint8), SPEC, CAMERA)
    with pytest.raises(InputError, match="`min_corners` must be >= 4"):
        detect_board(np.zeros((80, 100), np.uint8), SPEC, min_corners=2)
    with pytest.raises(DTypeError, match="`spec` must be a BoardSpec"):
        detect_board(np.zeros((80, 100), np.uint8), None)


def test_does_not_modify_the_image(views):
    img = views[2][1]
    before = img.copy()
    detect_board(img, SPEC, CAMERA)
    np.testing.assert_array_equal(img, before)
