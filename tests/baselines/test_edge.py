"""The strongest-edge baseline: bad images, poses, occluders, margins and model classes are refused up front."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.baselines.edge import strongest_edge_line
from geolevel.container import cylinder
from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.transforms import invert, look_at

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
BEAKER = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
T = invert(look_at([0, -0.4, 0.05], [0, 0, 0.05]))


def _image():
    img = np.full((480, 640, 3), 120, np.uint8)
    img[250:] = 40
    return img


def test_valid_input_still_finds_the_edge():
    line = strongest_edge_line(_image(), CAM, BEAKER, T, occluders=[np.zeros((0, 2))], margin_px=0)
    assert len(line) >= 4 and np.all(np.abs(line[:, 1] - 249.5) < 1.0)
    assert strongest_edge_line(_image().astype(np.float32) / 255, CAM, BEAKER, T).shape[1] == 2


def test_an_image_not_of_the_camera_size_is_refused():
    with pytest.raises(InputError, match="`image` is 64x48, the camera is 640x480"):
        strongest_edge_line(_image()[:48, :64], CAM, BEAKER, T)


def test_a_nan_image_is_refused():
    with pytest.raises(InputError, match="`image` must be finite"):
        strongest_edge_line(np.full((480, 640, 3), np.nan), CAM, BEAKER, T)


@pytest.mark.parametrize("kwargs, err, match", [
    ({"margin_px": -5}, InputError, "`margin_px` must be >= 0"),
    ({"margin_px": np.nan}, InputError, "`margin_px` must be finite"),
    ({"occluders": [np.zeros(2)]}, ShapeError, r"`occluders\[0\]` must be an \(N, 2\) array"),
    ({"occluders": [[[np.nan, 0], [1, 1], [0, 1]]]}, InputError, r"`occluders\[0\]` must be finite"),
    ({"occluders": "abc"}, DTypeError, "`occluders` must be a sequence"),
    ({"model_class": int}, DTypeError, "`model_class` must be LineModel or CubicBezierModel"),
    ({"model_class": "CubicBezierModel"}, DTypeError, "`model_class` must be LineModel or CubicBezierModel"),
])
def test_bad_options_are_named(kwargs, err, match):
    with pytest.raises(err, match=match):
        strongest_edge_line(_image(), CAM, BEAKER, T, **kwargs)


def test_bad_camera_container_and_pose_are_named():
    with pytest.raises(DTypeError, match="`camera` must be a geolevel Camera"):
        strongest_edge_line(_image(), None, BEAKER, T)
    with pytest.raises(DTypeError, match="`container` must be a geolevel Container"):
        strongest_edge_line(_image(), CAM, "beaker", T)
    with pytest.raises(InputError, match="`camera_from_container` must be finite"):
        strongest_edge_line(_image(), CAM, BEAKER, np.full((4, 4), np.nan))
