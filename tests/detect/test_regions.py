"""Classical detectors: user-given boxes and posed containers' silhouettes."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.container import cylinder
from geolevel.detect import Detector, RegionDetector, SilhouetteDetector, box_around
from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.projection import silhouette_polygon
from geolevel.transforms import invert, look_at

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
BEAKER = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
TUBE = cylinder("tube", outer_radius=0.01, height=0.1, wall=0.001, bottom=0.002)


def _upright(x, y_bottom, z):
    """camera_from_container of a container standing with its bottom centre at (x, y_bottom, z)."""
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # container +z = camera -y (up in the image)
    T[:3, 3] = [x, y_bottom, z]
    return T


def test_box_around_points():
    assert box_around(np.array([[3.0, 4.0]])).tolist() == [3, 4, 0, 0]
    assert box_around(np.array([[0.0, 0.0], [10.0, 5.0], [4.0, -2.0]]), margin=1).tolist() == [-1, -3, 12, 9]
    with pytest.raises(ShapeError, match="at least one point"):
        box_around(np.zeros((0, 2)))
    with pytest.raises(InputError, match="`margin` must be >= 0"):
        box_around(np.zeros((1, 2)), margin=-1)


def test_region_detector_clips_and_drops():
    det = RegionDetector([[10, 10, 20, 20], [-10, -10, 15, 15], [700, 0, 5, 5]], class_ids=[1, 0, 0], class_names=["beaker", "flask"])
    assert isinstance(det, Detector)
    out = det.detect(np.zeros((480, 640, 3), np.uint8))
    assert [(d.class_name, d.box.tolist(), d.score) for d in out] == [
        ("flask", [10, 10, 20, 20], 1.0),
        ("beaker", [-0.5, -0.5, 5.5, 5.5], 1.0),
    ]
    assert RegionDetector(np.zeros((0, 4))).detect(np.zeros((4, 4), np.uint8)) == []
    # The user's boxes are not changed by a detection on a smaller image.
    assert det.boxes[0].tolist() == [10, 10, 20, 20] and not det.boxes.flags.writeable


def test_region_detector_bad_input():
    with pytest.raises(ShapeError, match="`boxes` must be an \\(N, 4\\) array"):
        RegionDetector([[0, 0, 1]])
    with pytest.raises(ShapeError, match="`class_ids` must be a \\(1,\\) array"):
        RegionDetector([[0, 0, 1, 1]], class_ids=[0, 0])
    with pytest.raises(InputError, match="`class_ids` must be integers indexing `class_names` \\(0..0\\)"):
        RegionDetector([[0, 0, 1, 1]], class_ids=[1])
    with pytest.raises(DTypeError, match="`class_names`"):
        RegionDetector([[0, 0, 1, 1]], class_names="beaker")
    with pytest.raises(ShapeError, match="`image`"):
        RegionDetector([[0, 0, 1, 1]]).detect(np.zeros((4, 4, 2), np.uint8))


def test_silhouette_box_of_an_upright_cylinder_by_hand():
    # Bottom centre 5 cm below the optical axis, 0.5 m away. Left and right: the rays tangent
    # to the wall, x = f r / sqrt(z^2 - r^2); bottom and top: the rims' nearest points (depth z - r).
    r, h, z, yb = 0.035, 0.095, 0.5, 0.05
    det = SilhouetteDetector(CAM, [(BEAKER, _upright(0.0, yb, z))], segments=256)
    (d,) = det.detect(np.zeros((480, 640, 3), np.uint8))
    x0, y0, x1, y1 = d.xyxy
    assert d.class_name == "beaker" and d.class_id == 0 and d.score == 1.0
    f, c = 600, (319.5, 239.5)
    np.testing.assert_allclose([x0, x1], [c[0] - f * r / np.sqrt(z**2 - r**2), c[0] + f * r / np.sqrt(z**2 - r**2)], atol=0.05)
    np.testing.assert_allclose(y1, c[1] + f * yb / (z - r), atol=0.05)  # near bottom rim
    np.testing.assert_allclose(y0, c[1] + f * (yb - h) / (z - r), atol=0.05)  # near top rim (above the axis)


def test_silhouette_detector_several_containers_margin_and_clipping():
    placements = [(BEAKER, _upright(-0.1, 0.05, 0.6)), (TUBE, _upright(0.32, 0.05, 0.6)), (TUBE, _upright(0.0, 0.0, -0.5))]
    det = SilhouetteDetector(CAM, placements, margin=5)
    out = det.detect(np.zeros((480, 640), np.uint8))
    assert [(d.class_name, d.class_id) for d in out] == [("beaker", 0), ("tube", 1)]  # the third is behind
    hull = silhouette_polygon(CAM, placements[0][1], BEAKER)
    expected = [hull[:, 0].min() - 5, hull[:, 1].min() - 5, np.ptp(hull[:, 0]) + 10, np.ptp(hull[:, 1]) + 10]
    np.testing.assert_allclose(out[0].box, expected, atol=1e-9)
    assert out[1].xyxy[2] == 639.5  # the tube at x = 0.32 m runs off the right edge: clipped


def test_silhouette_detector_with_a_look_at_pose():
    camera_from_container = invert(look_at([0, -0.4, 0.25], [0, 0, 0.04]))
    (d,) = SilhouetteDetector(CAM, [(BEAKER, camera_from_container)]).detect(np.zeros((480, 640, 3), np.uint8))
    assert d.xyxy[0] < 319.5 < d.xyxy[2] and d.xyxy[1] < 239.5 < d.xyxy[3]  # looked at: centred


def test_silhouette_detector_bad_input():
    with pytest.raises(ShapeError, match="`image` must be 480x640 like the camera"):
        SilhouetteDetector(CAM, [(BEAKER, _upright(0, 0.05, 0.5))]).detect(np.zeros((48, 64), np.uint8))
    with pytest.raises(InputError, match="`placements` must hold at least one"):
        SilhouetteDetector(CAM, [])
    with pytest.raises(DTypeError, match="`placements\\[0\\]` must be a \\(Container, camera_from_container\\) pair, got Container"):
        SilhouetteDetector(CAM, [BEAKER])
    with pytest.raises(ValueError, match="placements\\[0\\]"):
        SilhouetteDetector(CAM, [(BEAKER, np.eye(3))])
    with pytest.raises(DTypeError, match="`camera` must be a geolevel Camera, got str"):
        SilhouetteDetector("cam", [(BEAKER, np.eye(4))])
    with pytest.raises(DTypeError, match="`placements\\[1\\]\\[0\\]` must be a geolevel Container, got str"):
        SilhouetteDetector(CAM, [(BEAKER, np.eye(4)), ("beaker", np.eye(4))])
    with pytest.raises(DTypeError, match="`placements` must be a sequence of \\(Container, camera_from_container\\) pairs, got NoneType"):
        SilhouetteDetector(CAM, None)
    with pytest.raises(DTypeError, match="`placements` must be a sequence .* got str"):
        SilhouetteDetector(CAM, "beaker")
