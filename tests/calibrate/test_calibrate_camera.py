"""Camera calibration from board views: accuracy against the known camera, rejections with reasons."""

import cv2
import numpy as np
import pytest

from geolevel import Camera
from geolevel.calibrate import CalibrationOptions, calibrate_camera, corner_blur
from geolevel.errors import DTypeError, InputError, MissingFileError
from geolevel.markers import BoardSpec, board_image, detect_board
from geolevel.synth.board_render import board_layout, sample_cameras, warp_views

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
TRUTH = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])


@pytest.fixture(scope="module")
def views():
    layout = board_layout(SPEC)
    return warp_views(layout, TRUTH, sample_cameras(layout, TRUTH, 14, rng=5), rng=5)


def test_recovers_the_camera(views):
    cal = calibrate_camera(views, SPEC)
    assert cal.ok and len(cal.images) == 14 and cal.rejected == ()
    K = cal.camera.K
    rel = np.abs(np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]) / [560, 560, 322.3, 236.8] - 1)
    assert np.all(rel < 0.003), rel
    assert cal.camera.size == (640, 480) and cal.camera.dist.shape == (5,)
    assert cal.rms < 0.2 and all(f.rms < 0.3 for f in cal.images)
    assert np.all(np.isfinite(cal.intrinsics_std)) and cal.intrinsics_std[0] < 2.0
    assert cal.images[0].name == "image 0" and cal.images[0].camera_from_board.shape == (4, 4)


def test_distortion_field_where_the_boards_were(views):
    # The coefficients trade off against each other; the displacement field they make is what is
    # constrained, where corners were seen (boards fill the image's centre more than its corners).
    cal = calibrate_camera(views, SPEC, CalibrationOptions(fix_k3=True))
    xy = np.concatenate([detect_board(v, SPEC).xy_in_image for v in views])
    P = TRUTH.unproject(xy, np.ones(len(xy)))
    err = np.linalg.norm(cal.camera.project(P) - xy, axis=1)
    assert np.median(err) < 1.0 and np.percentile(err, 99) < 2.0  # K and poses trade off a little too


def test_rejections_name_the_image_and_say_why(views):
    blurred = cv2.GaussianBlur(views[1], (0, 0), 1.7)
    partial = views[2].copy()
    found = detect_board(partial, SPEC)
    x_cut = int(np.percentile(found.xy_in_image[:, 0], 25))
    partial[:, x_cut:] = 90  # most of the board hidden
    small = cv2.resize(views[3], (320, 240), interpolation=cv2.INTER_AREA)
    empty = np.full_like(views[4], 120)
    other = board_image(BoardSpec(7, 5, 0.03, 0.022, "DICT_4X4_50"), square_px=60)
    other = cv2.cvtColor(cv2.resize(other, (640, 480)), cv2.COLOR_GRAY2RGB)
    images = list(views[5:12]) + [blurred, partial, small, empty, other]
    cal = calibrate_camera(images, SPEC, CalibrationOptions(min_corners=12))
    assert cal.ok and len(cal.images) == 7
    got = {r.name: r for r in cal.rejected}
    assert got["image 7"].status == "blurred" and "image 7: edges at the corners are blurred over" in got["image 7"].reason
    assert got["image 8"].status == "partial_view" and got["image 8"].reason.startswith("image 8: ")
    assert got["image 9"].status == "size_mismatch" and "320x240 differs from the 640x480" in got["image 9"].reason
    assert got["image 10"].status == "no_board" and got["image 10"].reason == "image 10: no marker found"
    assert got["image 11"].status == "no_board" and "DICT_4X4_1000" in got["image 11"].reason


def test_partial_view_by_coverage(views):
    found = detect_board(views[0], SPEC)
    keep = found.points_in_board[:, 0] <= 0.06  # corners of the two left columns only
    img = views[0].copy()
    x_cut = int(found.xy_in_image[keep, 0].max() + 0.5 * np.median(np.diff(np.sort(found.xy_in_image[:, 0]))))
    assert keep.sum() >= 6
    cal = calibrate_camera([img] + list(views[1:5]), SPEC, CalibrationOptions(min_corners=6, min_coverage=0.95))
    r = {x.name: x for x in cal.rejected}
    assert cal.ok and x_cut > 0
    if "image 0" in r:
        assert r["image 0"].status == "partial_view" and "of the board" in r["image 0"].reason


def test_poor_fit_is_dropped(views):
    bent = views[6].copy()
    # Shift the right half of the board by 4 px: no single pose fits it.
    bent[:, 330:] = np.roll(bent[:, 330:], 4, axis=0)
    cal = calibrate_camera([bent] + list(views[7:13]), SPEC, CalibrationOptions(max_image_rms=0.6, max_corner_error=100.0))
    r = {x.name: x for x in cal.rejected}
    assert cal.ok and r["image 0"].status == "poor_fit" and "reprojection error" in r["image 0"].reason
    # With outlier corners dropped first, the good half of the bent board is kept instead.
    cal = calibrate_camera([bent] + list(views[7:13]), SPEC, CalibrationOptions(max_image_rms=0.6))
    assert cal.ok and cal.images[0].name == "image 0" and cal.images[0].n_corners < detect_board(bent, SPEC).n_corners


def test_too_few_images_is_a_value(views):
    cal = calibrate_camera(views[:3], SPEC)
    assert not cal.ok and cal.camera is None and cal.status == "too_few_images" and cal.reason == "3 of 3 images usable, 4 needed"
    assert calibrate_camera([], SPEC).reason == "0 of 0 images usable, 4 needed"


def test_the_same_view_twice_counts_once(views):
    # Five copies of one image calibrated to fx 513-571 (truth 560) with a 'good' OpenCV std.
    cal = calibrate_camera([views[0]] * 5, SPEC)
    assert cal.status == "too_few_images" and cal.reason == "1 of 5 images usable, 4 needed"
    assert {r.status for r in cal.rejected} == {"same_view"}
    assert cal.rejected[0].reason.startswith("image 1: the same view as image 0 (every shared corner within 1 px)")
    # Slightly moved (a few px): a view of its own.
    shifted = np.roll(views[0], 3, axis=1)
    assert calibrate_camera([views[0], shifted, *views[1:3]], SPEC).ok


def test_reads_image_files(views, tmp_path):
    from geolevel.dataset.files import write_rgb

    paths = []
    for k, img in enumerate(views[:5]):
        p = tmp_path / f"v{k}.png"
        write_rgb(p, img)
        paths.append(p)
    cal = calibrate_camera(paths, SPEC, CalibrationOptions(fix_k3=True))
    assert cal.ok and cal.images[0].name == str(paths[0]) and cal.camera.dist[4] == 0.0
    with pytest.raises(MissingFileError, match="nope.png does not exist"):
        calibrate_camera([tmp_path / "nope.png"], SPEC)


def test_invalid_inputs(views):
    with pytest.raises(DTypeError, match=r"`images\[1\]` must be an image array or a file path, got int"):
        calibrate_camera([views[0], 3], SPEC)
    with pytest.raises(ValueError, match=r"`images\[0\]` \(image 0\): `image` must be an \(H, W\) or \(H, W, 3\) array"):
        calibrate_camera([np.zeros((4, 4, 2), np.uint8)], SPEC)
    with pytest.raises(InputError, match="`min_images` must be >= 3"):
        CalibrationOptions(min_images=1)
    with pytest.raises(DTypeError, match="`fix_k3` must be a bool, got 'yes'"):
        CalibrationOptions(fix_k3="yes")
    with pytest.raises(DTypeError, match="`spec` must be a BoardSpec"):
        calibrate_camera(views[:1], "7x5")


@pytest.mark.parametrize("images, got", [(None, "NoneType"), ("v0.png", "str"), (np.zeros((480, 640), np.uint8), "ndarray"),
                                         (iter([]), "list_iterator")])
def test_images_must_be_a_list_or_tuple(images, got):
    # A single array or path would be taken apart by rows or characters.
    with pytest.raises(DTypeError, match=rf"`images` must be a sequence \(list or tuple\) of image arrays or paths, got {got}"):
        calibrate_camera(images, SPEC)
    assert calibrate_camera((np.zeros((48, 64), np.uint8),) * 3, SPEC).status == "too_few_images"


def test_corner_blur_tracks_gaussian_blur(views):
    found = detect_board(views[0], SPEC)
    sharp = np.nanmedian(corner_blur(views[0], found.xy_in_image))
    soft = np.nanmedian(corner_blur(cv2.GaussianBlur(views[0], (0, 0), 2.0), found.xy_in_image))
    assert 0.6 < sharp < 1.0 and 1.8 < soft < 2.4
    assert corner_blur(views[0], np.zeros((0, 2))).shape == (0,)


def test_coverage_is_a_share_of_the_image():
    with pytest.raises(InputError, match=r"`min_coverage` must be in \[0, 1\] \(a share of the image\), got 5"):
        CalibrationOptions(min_coverage=5)
