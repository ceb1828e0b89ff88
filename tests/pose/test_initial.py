"""Poses on the plane and their initialisers: round trips, rest orientations, boxes, bad input."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.container import box, cylinder
from geolevel.errors import DTypeError, InputError
from geolevel.pose import (
    Plane,
    PlanePose,
    box_fit,
    box_start,
    pixel_on_plane,
    plane_frame,
    pose_from_box,
    pose_from_position,
    pose_on_plane,
    rest_rotation,
    rest_transform,
)
from geolevel.projection import silhouette_polygon
from geolevel.transforms import rotation_about

CAM = Camera.from_intrinsics(700, 700, 319.5, 239.5, 640, 480)
TABLE = Plane([0.0, -np.cos(0.6), -np.sin(0.6)], 0.3)
BEAKER = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
FLASK = box("t75", width=0.077, depth=0.035, height=0.10, wall=0.0012, bottom=0.0012, closed=True)


def test_plane_frame_is_rigid_and_on_the_plane():
    T = plane_frame(TABLE)
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3)) and np.linalg.det(T[:3, :3]) > 0
    assert TABLE.distance(T[:3, 3][None])[0] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(T[:3, 2], TABLE.normal) and T[0, 0] > 0.99  # x along the image's x


@pytest.mark.parametrize("container,rest", [(BEAKER, "standing"), (FLASK, "standing"), (FLASK, "lying")])
def test_round_trip_position_pose_plane(container, rest):
    p = pose_from_position([0.03, 0.45], TABLE, container, rest=rest, yaw=0.7)
    T = p.camera_from_container
    # It rests on the table: its lowest point on the plane, none below.
    v, _ = container.outer_mesh(64)
    d = TABLE.distance(v @ T[:3, :3].T + T[:3, 3])
    assert d.min() == pytest.approx(0.0, abs=2e-5)
    q = pose_on_plane(T, TABLE, container)
    assert np.allclose(q.params, p.params, atol=1e-9) and np.allclose(q.camera_from_container, T, atol=1e-9)


def test_tilted_pose_keeps_its_tilt():
    R = rotation_about([np.cos(1.0), np.sin(1.0), 0.0], np.radians(12)) @ rotation_about([0, 0, 1], 0.4)
    C = plane_frame(TABLE)
    T = C.copy()
    T[:3, :3] = C[:3, :3] @ R
    T[:3, 3] = C[:3, :3] @ np.array([0.0, 0.5, 0.02]) + C[:3, 3]
    p = pose_on_plane(T, TABLE, BEAKER)
    out = p.camera_from_container
    # Same orientation, set down to rest on the table.
    assert np.allclose(out[:3, :3], T[:3, :3], atol=1e-9)
    v, _ = BEAKER.outer_mesh(128)
    assert TABLE.distance(v @ out[:3, :3].T + out[:3, 3]).min() == pytest.approx(0.0, abs=1e-4)
    assert np.allclose(p.with_params(p.x, p.y, p.yaw).camera_from_container, out)


def test_rest_transform_centres_the_container():
    T = rest_transform(FLASK, rest_rotation("lying"))
    v, _ = FLASK.outer_mesh(8)
    Q = v @ T[:3, :3].T + T[:3, 3]
    assert Q[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(0.5 * (Q.min(axis=0) + Q.max(axis=0))[:2], 0.0, atol=1e-12)
    assert Q[:, 2].max() == pytest.approx(0.035)  # lying on its broad face: as tall as it is deep


def test_pose_from_box_meets_the_box():
    truth = pose_from_position([-0.02, 0.5], TABLE, FLASK, yaw=0.3)
    hull = silhouette_polygon(CAM, truth.camera_from_container, FLASK)
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    p = pose_from_box([lo[0], lo[1], *(hi - lo)], CAM, TABLE, FLASK, yaw=0.3)
    assert isinstance(p, PlanePose) and np.hypot(p.x - truth.x, p.y - truth.y) < 1e-3
    # A box whose bottom is above the horizon has no foot on the table.
    level = Plane([0.0, -1.0, 0.0], 0.3)
    assert pose_from_box([300, 10, 40, 50], CAM, level, FLASK) is None


def test_a_box_the_container_cannot_fit_gives_no_pose_and_says_why():
    # A table seen nearly edge-on: a box whose foot is just below the horizon would put the
    # beaker metres away, a dot of a few pixels in a 60 px box.
    flat = Plane([0.0, -np.cos(0.15), -np.sin(0.15)], 0.3)
    horizon = next(r for r in np.arange(0.0, 480.0, 0.25) if pixel_on_plane(CAM, flat, [319.5, r]) is not None)
    pose, why = box_start([300, horizon + 2 - 60, 40, 60], CAM, flat, BEAKER)
    assert pose is None and "times as tall as the box" in why
    assert pose_from_box([300, horizon + 2 - 60, 40, 60], CAM, flat, BEAKER) is None
    assert box_start([300, 10, 40, 50], CAM, Plane([0.0, -1.0, 0.0], 0.3), BEAKER) == (None, "its foot is above the horizon, not on the table")
    # Where the beaker there is as tall as the box, the pose stands.
    truth = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    hull = silhouette_polygon(CAM, truth.camera_from_container, BEAKER)
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    assert box_fit([*lo, *(hi - lo)], CAM, truth, BEAKER) is None
    assert box_start([*lo, *(hi - lo)], CAM, TABLE, BEAKER)[1] is None
    with pytest.raises(InputError, match="`box_xywh` must have width and height > 0"):
        box_fit([lo[0], lo[1], 10.0, 0.0], CAM, truth, BEAKER)
    assert box_fit([lo[0], lo[1], hi[0] - lo[0], 2 * (hi[1] - lo[1])], CAM, truth, BEAKER) is None  # a loose box
    assert "0.25 times as tall" in box_fit([lo[0], lo[1], hi[0] - lo[0], 4 * (hi[1] - lo[1])], CAM, truth, BEAKER)


def test_pixel_on_plane():
    level = Plane([0.0, -1.0, 0.0], 0.3)
    p = pixel_on_plane(CAM, level, [319.5, 239.5 + 70.0])
    assert np.allclose(p, [0.0, 0.3, 3.0])
    assert pixel_on_plane(CAM, level, [319.5, 100.0]) is None  # above the horizon
    assert pixel_on_plane(CAM, level, [319.5, 239.5]) is None  # on it


def test_invalid_input():
    with pytest.raises(InputError, match="`rest` must be one of"):
        rest_rotation("upside-down")
    with pytest.raises(InputError, match="`rest` must be a rotation"):
        rest_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DTypeError, match="`plane` must be"):
        plane_frame("table")
    with pytest.raises(DTypeError, match="`container` must be"):
        pose_from_position([0.0, 0.5], TABLE, "beaker")
    with pytest.raises(InputError, match="width and height > 0"):
        pose_from_box([10, 10, 0, 5], CAM, TABLE, BEAKER)
    with pytest.raises(InputError, match="`x` must be finite"):
        PlanePose(np.eye(4), np.eye(4), float("nan"), 0.0, 0.0)
    with pytest.raises(InputError, match="must be rigid"):
        pose_on_plane(np.diag([1.0, 2.0, 1.0, 1.0]), TABLE, BEAKER)
