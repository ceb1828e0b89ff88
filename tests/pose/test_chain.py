"""The pose chain: boxes to refined poses on the plane, and the pose errors it is scored with."""

import numpy as np
import pytest

from geolevel import Camera
from geolevel.container import box, cylinder
from geolevel.errors import DTypeError, InputError
from geolevel.pose import Plane, pose_from_position
from geolevel.pose.chain import pose_errors, poses_from_boxes
from geolevel.pose.refine import RefineOptions
from geolevel.transforms import rotation_about

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
TABLE = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.25)


def _draw(containers, poses):
    import cv2

    from geolevel.projection import silhouette_polygon

    img = np.full((480, 640, 3), 80, np.uint8)
    boxes = []
    for c, p in zip(containers, poses):
        hull = silhouette_polygon(CAM, p.camera_from_container, c)
        cv2.fillPoly(img, [np.round(16 * hull).astype(np.int32)], (200, 190, 180), lineType=cv2.LINE_AA, shift=4)
        lo, hi = hull.min(axis=0), hull.max(axis=0)
        boxes.append([*lo, *(hi - lo)])
    return img, boxes


def test_a_flask_turned_away_from_the_yaw_start_is_found():
    flask = box("f", width=0.077, depth=0.035, height=0.1, wall=0.001, bottom=0.001, closed=True)
    truth = pose_from_position([0.02, 0.5], TABLE, flask, yaw=1.2)
    img, boxes = _draw([flask], [truth])
    [fit] = poses_from_boxes(img, CAM, [flask], TABLE, [np.asarray(boxes[0]) + [3, -2, -4, 3]])
    assert fit.ok, fit.reason
    dt, ang = pose_errors(fit.camera_from_container, truth.camera_from_container, flask)
    assert dt < 2e-3 and np.degrees(ang) < 2.0


def test_a_box_above_the_horizon_has_no_start():
    c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    img = np.full((480, 640, 3), 80, np.uint8)
    [fit] = poses_from_boxes(img, CAM, [c], TABLE, [[300, -400, 40, 60]])
    assert fit.status == "no_start" and "above the horizon" in fit.reason and fit.camera_from_container is None


def test_a_lying_tube_whose_box_fits_another_yaw_only_is_fitted():
    # Seen side-on, a lying tube's box is 4 times too short for its outline at yaw 0: the
    # yaws that fit start the fit; the box gives no start only when no yaw fits.
    tube = cylinder("tube", outer_radius=0.0085, height=0.12, wall=0.001, bottom=0.002)
    truth = pose_from_position([0.0, 0.5], TABLE, tube, rest="lying", yaw=np.pi / 2)
    img, boxes = _draw([tube], [truth])
    [fit] = poses_from_boxes(img, CAM, [tube], TABLE, boxes, rests=["lying"])
    assert fit.status != "no_start", fit.reason
    [none] = poses_from_boxes(img, CAM, [tube], TABLE, [np.asarray(boxes[0]) * [1, 1, 1, 0.1]], rests=["lying"])
    assert none.status == "no_start" and "at any of" in none.reason and "times as tall as the box" in none.reason


def test_one_box_per_container():
    c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    with pytest.raises(InputError, match="one entry per container"):
        poses_from_boxes(np.zeros((480, 640, 3), np.uint8), CAM, [c, c], TABLE, [[1, 2, 3, 4]])


def test_the_image_is_checked_against_the_camera():
    # Regression: an image of another size surfaced as an error about `roi`, never passed.
    c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    with pytest.raises(InputError, match=r"`image` is 640x100, the camera is 640x480"):
        poses_from_boxes(np.zeros((100, 640, 3), np.uint8), CAM, [c], TABLE, [[290, 150, 60, 100]])


def test_sequence_arguments_are_checked():
    # Regression: None escaped as a bare TypeError, and a lone rest was split into letters.
    c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    img = np.full((480, 640, 3), 80, np.uint8)
    off = [300, -400, 40, 60]  # above the horizon: no start, no fit
    with pytest.raises(DTypeError, match=r"`containers` must be a sequence \(list or tuple\) of Containers, got NoneType"):
        poses_from_boxes(img, CAM, None, TABLE, [off])
    with pytest.raises(DTypeError, match=r"`boxes` must be a sequence \(list or tuple\) of \[x, y, w, h\] boxes, got NoneType"):
        poses_from_boxes(img, CAM, [c], TABLE, None)
    with pytest.raises(DTypeError, match="`rests` must be a sequence .* got str"):
        poses_from_boxes(img, CAM, [c], TABLE, [off], rests="standing")
    with pytest.raises(DTypeError, match="`plane` must be a geolevel.pose.Plane"):
        poses_from_boxes(img, CAM, [c], None, [off])
    [fit] = poses_from_boxes(img, CAM, [c], TABLE, np.array([off]), rests=("standing",))  # an (N, 4) array of boxes
    assert fit.status == "no_start"
    # Arrays and other collections taken apart, as before the checks: rests as (N, 3, 3) rotations or
    # an array of names, containers from a generator.
    for rests in (np.eye(3)[None], np.array(["standing"])):
        assert poses_from_boxes(img, CAM, (x for x in [c]), TABLE, [off], rests=rests)[0].status == "no_start"


def test_pose_errors_name_a_pose_that_is_not_one():
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    with pytest.raises(InputError, match="`camera_from_container_gt`"):
        pose_errors(np.eye(4), np.full((4, 4), np.nan), beaker)


def test_pose_errors_know_the_symmetries():
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    tray = box("t", width=0.06, depth=0.03, height=0.05, wall=0.001, bottom=0.001)
    flask = box("f", width=0.06, depth=0.03, height=0.1, wall=0.001, bottom=0.001, closed=True)
    G = np.eye(4)
    T = np.eye(4)
    T[:3, :3] = rotation_about([0, 0, 1], np.pi)          # a box turned half a turn is the same box
    assert pose_errors(T, G, tray)[1] == pytest.approx(0.0, abs=1e-9)
    T[:3, :3] = rotation_about([0, 0, 1], 0.3)            # a round container turned about its axis too
    assert pose_errors(T, G, beaker)[1] == pytest.approx(0.0, abs=1e-9)
    assert pose_errors(T, G, tray)[1] == pytest.approx(0.3)
    T[:3, :3] = rotation_about([1, 0, 0], 0.1)
    assert pose_errors(T, G, beaker)[1] == pytest.approx(0.1)
    flip = np.eye(4)
    flip[:3, :3] = rotation_about([1, 0, 0], np.pi)       # end over end about the centre
    flip[:3, 3] = [0.0, 0.0, 0.1]
    assert pose_errors(flip, G, flask) == pytest.approx((0.0, 0.0), abs=1e-9)
    flip[2, 3] = 0.05
    assert pose_errors(flip, G, tray)[1] == pytest.approx(np.pi)          # an open box is not the same upside down


def test_a_tilted_container_is_posed_tilted_not_as_standing():
    # Leaning 12 degrees sideways: the standing model is poorly supported (weak evidence); the
    # tilt probe finds the tilted outline clearly better supported and the search fits the tilt.
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.0, 0.5], TABLE, beaker, rest=rotation_about([1.0, 0.0, 0.0], np.radians(12.0)), yaw=1.0)
    img, boxes = _draw([beaker], [truth])
    [standing] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes, options=RefineOptions(tilt_probe_deg=0.0))
    assert standing.status == "weak_evidence"
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes)
    assert fit.ok, fit.reason
    dt, ang = pose_errors(fit.camera_from_container, truth.camera_from_container, beaker)
    assert dt < 1.5e-3 and np.degrees(ang) < 2.0
    assert abs(np.degrees(fit.tilt) - 12.0) < 2.5


@pytest.mark.parametrize("tilt_deg", [6.0, 8.0])
def test_a_small_tilt_is_fitted_coarsely(tilt_deg):
    # Along the view a tilt is foreshortened: tilt and its direction trade off, and the
    # outline's support is about flat over a few degrees. The pose comes within some mm.
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.0, 0.5], TABLE, beaker, rest=rotation_about([1.0, 0.0, 0.0], np.radians(tilt_deg)), yaw=1.0)
    img, boxes = _draw([beaker], [truth])
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes)
    assert fit.ok, fit.reason
    dt, ang = pose_errors(fit.camera_from_container, truth.camera_from_container, beaker)
    assert dt < 3.5e-3 and np.degrees(ang) < 9.0


def test_tilt_of_a_standing_and_a_lying_pose():
    c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    for rest, tilt in (("standing", 0.0), ("lying", np.pi / 2)):
        p = pose_from_position([0.0, 0.5], TABLE, c, rest=rest)
        assert _fit(p, 0.5).tilt == pytest.approx(tilt, abs=1e-9)


def test_with_the_tilt_search_off_a_tilted_container_is_refused():
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.0, 0.5], TABLE, beaker, rest=rotation_about([1.0, 0.0, 0.0], np.radians(5.0)))
    img, boxes = _draw([beaker], [truth])
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes, options=RefineOptions(max_tilt_deg=0.0))
    assert fit.status == "tilted" and not fit.ok and fit.camera_from_container is None
    assert "tilted by about 10 degrees" in fit.reason and "marker" in fit.reason and np.isnan(fit.tilt)


def test_a_tilt_along_the_line_of_sight_is_refused():
    # Leaning 12 degrees straight away from the camera: foreshortened, the outline is about that
    # of a standing container a little farther, so the tilt is not fitted.
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.0, 0.5], TABLE, beaker, rest=rotation_about([1.0, 0.0, 0.0], np.radians(12.0)), yaw=0.0)
    img, boxes = _draw([beaker], [truth])
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes)
    assert fit.status == "tilted" and not fit.ok and fit.camera_from_container is None
    assert "line of sight" in fit.reason and "marker" in fit.reason


def test_leaning_two_ways_about_equally_well_is_ambiguous():
    # Seen from the side, leaning 8 degrees one way or the other along the view fit the same
    # outline (foreshortened): which way the container leans is not in the image.
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.0, 0.5], TABLE, beaker, rest=rotation_about([1.0, 0.0, 0.0], np.radians(8.0)), yaw=4.0)
    img, boxes = _draw([beaker], [truth])
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes)
    assert fit.status == "ambiguous" and not fit.ok and "which way it leans" in fit.reason


def test_a_standing_container_passes_the_tilt_probe():
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.01, 0.45], TABLE, beaker)
    img, boxes = _draw([beaker], [truth])
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes)
    assert fit.ok, fit.reason
    [off] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes, options=RefineOptions(tilt_probe_deg=0.0))
    assert off.ok and np.allclose(off.camera_from_container, fit.camera_from_container)


def _fit(pose, support):
    from geolevel.pose.refine import PoseRefinement

    return PoseRefinement("ok", "", camera_from_container=pose.camera_from_container, plane_pose=pose, support=support,
                          inlier_fraction=0.8)


def test_two_distinct_poses_nearly_as_well_supported_are_ambiguous():
    from geolevel.pose.chain import _ambiguity_check

    flask = box("f", width=0.077, depth=0.035, height=0.1, wall=0.001, bottom=0.001, closed=True)
    a = pose_from_position([0.0, 0.5], TABLE, flask, rest="lying", yaw=0.0)
    b = pose_from_position([0.03, 0.52], TABLE, flask, rest="lying", yaw=np.pi / 2)
    opt = RefineOptions()
    out = _ambiguity_check(CAM, flask, _fit(a, 0.45), [_fit(a, 0.45), _fit(b, 0.44)], opt)
    assert out.status == "ambiguous" and not out.ok and "does not tell them apart" in out.reason
    clear = _fit(a, 0.65)
    assert _ambiguity_check(CAM, flask, clear, [clear, _fit(b, 0.44)], opt) is clear


def test_a_symmetric_turn_is_not_an_ambiguity():
    # A square bottle turned a quarter turn looks the same: one pose for the image.
    from geolevel.pose.chain import _ambiguity_check

    square = box("s", width=0.05, depth=0.05, height=0.1, wall=0.002, bottom=0.002)
    a = pose_from_position([0.0, 0.5], TABLE, square, yaw=0.0)
    b = pose_from_position([0.0, 0.5], TABLE, square, yaw=np.pi / 2)
    best = _fit(a, 0.6)
    assert _ambiguity_check(CAM, square, best, [best, _fit(b, 0.6)], RefineOptions()) is best


def test_a_rest_given_as_a_rotation_is_taken():
    # The tilt probe only concerns the named "standing" rest; a rotation matrix passes through.
    beaker = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    truth = pose_from_position([0.01, 0.45], TABLE, beaker)
    img, boxes = _draw([beaker], [truth])
    [fit] = poses_from_boxes(img, CAM, [beaker], TABLE, boxes, rests=[np.eye(3)])
    assert fit.ok, fit.reason
