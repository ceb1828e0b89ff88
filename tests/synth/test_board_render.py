"""Mitsuba renders of a board on a table: what the detector finds is where the ground truth puts it."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import DTypeError, InputError
from geolevel.markers import BoardSpec, board_pose, detect_board, marker_pose
from geolevel.pose.board_plane import plane_from_board
from geolevel.synth.board_render import BoardRenderOptions, BoardViewOptions, board_layout, board_texture, marker_texture, sample_cameras, warp_views

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
CAMERA = Camera.from_intrinsics(560, 560, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])
LAYOUT = board_layout(SPEC, BoardViewOptions(marker_id=42, marker_length=0.05))


@pytest.fixture(scope="module")
def views():
    pytest.importorskip("mitsuba")
    from geolevel.synth.board_render import render_board_views

    return render_board_views(LAYOUT, CAMERA, 3, rng=4, options=BoardRenderOptions(spp=16))


@pytest.mark.render
def test_rendered_corners_are_where_the_projection_puts_them(views):
    assert len(views.images) == 3 and views.images[0].shape == (480, 640, 3) and views.images[0].dtype == np.uint8
    errors = []
    for img, Tb in zip(views.images, views.camera_from_board_gt):
        found = detect_board(img, SPEC)
        assert found.ok and found.n_corners >= 20
        truth = CAMERA.project(found.points_in_board @ Tb[:3, :3].T + Tb[:3, 3])
        e = found.xy_in_image - truth
        errors.append(np.linalg.norm(e, axis=1))
        assert np.linalg.norm(e.mean(axis=0)) < 0.1  # no shift of the texture (half a texel would be 0.4 px)
    assert np.median(np.concatenate(errors)) < 0.25


@pytest.mark.render
def test_rendered_poses_and_plane(views):
    for k, img in enumerate(views.images):
        fit = board_pose(detect_board(img, SPEC, CAMERA), CAMERA)
        assert fit.ok and np.linalg.norm(fit.camera_from_board[:3, 3] - views.camera_from_board_gt[k][:3, 3]) < 2e-3
        plane = plane_from_board(img, CAMERA, SPEC, thickness=LAYOUT.options.thickness)
        assert np.degrees(plane.plane.angle_to(views.table_plane_gt(k))) < 0.3
        assert abs(plane.plane.offset - views.table_plane_gt(k).offset) < 2e-3
        assert np.degrees(plane.plane.angle_to(views.board_plane_gt(k))) < 0.3
        m = marker_pose(img, CAMERA, 42, 0.05)
        assert m.ok and np.linalg.norm(m.camera_from_marker[:3, 3] - views.camera_from_marker_gt[k][:3, 3]) < 8e-3


def test_textures_have_exact_scale():
    t = board_texture(SPEC, square_px=40, margin=0.01)
    assert t.pixel_size == pytest.approx(0.03 / 40) and t.image.dtype == np.float32
    assert 0.0 < t.image.min() < 0.1 and 0.8 < t.image.max() <= 1.0
    m = marker_texture(42, 0.05, "DICT_5X5_100", side_px=70)
    assert m.image.shape == (104, 104) and m.pixel_size == pytest.approx(0.05 / 70)


def test_sample_cameras_keep_the_layout_inside():
    T = sample_cameras(LAYOUT, CAMERA, 5, rng=0)
    assert T.shape == (5, 4, 4)
    for camera_from_world in T:
        P = LAYOUT.points_in_world @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
        assert np.all(CAMERA.in_image(CAMERA.project(P), margin=16))
    np.testing.assert_array_equal(T, sample_cameras(LAYOUT, CAMERA, 5, rng=0))  # seeded
    assert sample_cameras(LAYOUT, CAMERA, 0, rng=0).shape == (0, 4, 4)


def test_invalid_options():
    with pytest.raises(InputError, match="`marker_id` 3 is on the board"):
        board_layout(SPEC, BoardViewOptions(marker_id=3))
    with pytest.raises(InputError, match="`elevation_deg` must be"):
        BoardViewOptions(elevation_deg=(50, 20))
    with pytest.raises(InputError, match="`spp` must be >= 1"):
        BoardRenderOptions(spp=0)
    with pytest.raises(DTypeError, match="`camera` must be a Camera"):
        sample_cameras(LAYOUT, None, 1)
    narrow = Camera.from_intrinsics(5000, 5000, 319.5, 239.5, 640, 480)
    with pytest.raises(InputError, match="no camera pose in 5 draws"):
        sample_cameras(board_layout(SPEC, BoardViewOptions(fill=(3.0, 3.0))), narrow, 1, rng=0, max_tries=5)
    with pytest.raises(InputError, match="`blur_sigma` must be >= 0"):
        warp_views(LAYOUT, CAMERA, np.eye(4)[None], blur_sigma=-1)
