"""Pose refinement on the plane: synthetic drawings with known poses, bad input, failures as statuses, rendered fixtures."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from geolevel import Camera
from geolevel.container import box, cylinder
from geolevel.dataset import Dataset
from geolevel.errors import DTypeError, InputError, ShapeError
from geolevel.pose import (
    Plane,
    PoseRefinement,
    RefineOptions,
    edge_evidence,
    pose_from_position,
    pose_on_plane,
    refine_pose,
    refine_poses,
)
from geolevel.projection import silhouette_polygon

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"
CAM = Camera.from_intrinsics(700, 700, 319.5, 239.5, 640, 480)
TABLE = Plane([0.0, -np.cos(0.6), -np.sin(0.6)], 0.3)
BEAKER = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
FLASK = box("t75", width=0.077, depth=0.035, height=0.10, wall=0.0012, bottom=0.0012, closed=True)


def _draw(placements, rng=None, background=70):
    """A grey image with each container's outline filled brighter and its rim drawn darker, plus noise."""
    img = np.full((CAM.height, CAM.width, 3), background, np.uint8)
    for c, pose in placements:
        T = pose.camera_from_container
        hull = silhouette_polygon(CAM, T, c)
        cv2.fillPoly(img, [np.round(hull * 16).astype(np.int32)], (190, 185, 180), lineType=cv2.LINE_AA, shift=4)
    if rng is not None:
        img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    return img


def _err(fit, truth):
    return float(np.hypot(fit.x - truth.x, fit.y - truth.y)), float(abs(np.degrees(fit.yaw - truth.yaw)))


def test_smoke_round_container_has_two_unknowns(rng):
    truth = pose_from_position([0.02, 0.5], TABLE, BEAKER)
    img = _draw([(BEAKER, truth)], rng)
    fit = refine_pose(img, CAM, BEAKER, TABLE, truth.with_params(truth.x - 0.01, truth.y + 0.008, 0.3))
    assert isinstance(fit, PoseRefinement) and fit.ok, fit.reason
    assert fit.camera_from_container.shape == (4, 4) and fit.plane_pose is not None
    assert fit.identifiable == ("x", "y") and fit.yaw == pytest.approx(0.3)  # kept from the guess
    assert _err(fit, truth)[0] < 1e-3
    assert fit.residual_px < 4.0 and fit.inlier_fraction > 0.6 and fit.iterations > 0 and fit.n_points >= 20


@pytest.mark.parametrize("rest", ["standing", "lying"])
def test_box_position_and_yaw_recovered(rng, rest):
    truth = pose_from_position([-0.01, 0.48], TABLE, FLASK, rest=rest, yaw=0.5)
    img = _draw([(FLASK, truth)], rng)
    guess = truth.with_params(truth.x + 0.012, truth.y - 0.01, truth.yaw + np.radians(8))
    fit = refine_pose(img, CAM, FLASK, TABLE, guess)
    assert fit.ok, fit.reason
    assert fit.identifiable == ("x", "y", "yaw")
    dxy, dyaw = _err(fit, truth)
    assert dxy < 1.5e-3 and dyaw < 1.5
    # The rest orientation is the guess's: the container still lies (or stands) on the table.
    assert np.allclose(fit.plane_pose.plane_from_rest, truth.plane_from_rest)


def test_initial_pose_as_matrix_is_set_on_the_plane(rng):
    truth = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = _draw([(BEAKER, truth)], rng)
    rough = truth.with_params(truth.x + 0.008, truth.y, 0.0).camera_from_container.copy()
    rough[:3, 3] += 0.004 * TABLE.normal  # 4 mm above the table: set down
    fit = refine_pose(img, CAM, BEAKER, TABLE, rough)
    assert fit.ok and _err(fit, truth)[0] < 1e-3


def test_refine_poses_shapes_and_occlusion(rng):
    assert refine_poses(np.zeros((480, 640, 3), np.uint8), CAM, [], TABLE, []) == []
    near = pose_from_position([-0.03, 0.42], TABLE, BEAKER)
    far = pose_from_position([0.07, 0.6], TABLE, FLASK, yaw=0.3)
    img = _draw([(FLASK, far), (BEAKER, near)], rng)  # the nearer beaker drawn over the flask
    guesses = [near.with_params(near.x + 0.006, near.y - 0.006, 0.0), far.with_params(far.x - 0.008, far.y + 0.005, 0.4)]
    one = refine_poses(img, CAM, [BEAKER], TABLE, guesses[:1])
    assert len(one) == 1 and one[0].ok
    fits = refine_poses(img, CAM, [BEAKER, FLASK], TABLE, guesses)
    assert [f.status for f in fits] == ["ok", "ok"]
    assert _err(fits[0], near)[0] < 1e-3 and _err(fits[1], far)[0] < 1.5e-3


def test_projection_missing_the_image_is_a_status():
    away = pose_from_position([2.0, 0.5], TABLE, BEAKER)
    fit = refine_pose(np.zeros((480, 640), np.uint8), CAM, BEAKER, TABLE, away)
    assert fit.status == "out_of_view" and not fit.ok and fit.camera_from_container is None
    assert "misses the image" in fit.reason


def test_behind_the_camera_is_a_status():
    T = np.eye(4)
    T[2, 3] = -0.5
    fit = refine_pose(np.zeros((480, 640), np.uint8), CAM, BEAKER, Plane([0.0, -1.0, 0.0], 0.3), T)
    assert fit.status == "behind_camera" and fit.camera_from_container is None


def test_blank_image_is_weak_evidence():
    guess = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    fit = refine_pose(np.full((480, 640, 3), 100, np.uint8), CAM, BEAKER, TABLE, guess)
    assert fit.status == "weak_evidence" and fit.camera_from_container is None
    assert "does not support" in fit.reason and fit.inlier_fraction < 0.1


def test_divergence_is_reported(rng):
    # The container stands 40 mm from the guess, beyond the 25 mm search radius: the fit runs
    # to the edge of the search region and says so instead of handing out a pose.
    truth = pose_from_position([0.04, 0.5], TABLE, FLASK, yaw=0.2)
    img = _draw([(FLASK, truth)], rng)
    fit = refine_pose(img, CAM, FLASK, TABLE, truth.with_params(0.0, truth.y, truth.yaw))
    assert fit.status == "diverged" and fit.camera_from_container is None
    assert "edge of the search region" in fit.reason and abs(fit.x) > 0.02


def test_fully_hidden_container_is_occluded(rng):
    truth = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = _draw([(BEAKER, truth)], rng)
    cover = np.array([[0.0, 0.0], [639.0, 0.0], [639.0, 479.0], [0.0, 479.0]])
    fit = refine_pose(img, CAM, BEAKER, TABLE, truth, occluders=[cover])
    assert fit.status == "occluded" and "visible" in fit.reason


@pytest.mark.parametrize("size", [1e4, 3e9, 1e300])
def test_a_huge_occluder_still_hides_what_it_covers(rng, size):
    # Regression: vertices beyond int32 wrapped in the cast for cv2.fillPoly and the occluder vanished.
    truth = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = _draw([(BEAKER, truth)], rng)
    cover = np.array([[-size, -size], [size, -size], [size, size], [-size, size]])
    fit = refine_pose(img, CAM, BEAKER, TABLE, truth, occluders=[cover])
    assert fit.status == "occluded" and "visible" in fit.reason
    # Cut exactly, not clamped: a polygon reaching far off the image, left of the beaker's
    # centre, hides about half of its outline.
    u = CAM.project(truth.camera_from_container[None, :3, 3])[0, 0]
    left = np.array([[-size, -size], [u, -size], [u, size], [-size, size]])
    whole = refine_pose(img, CAM, BEAKER, TABLE, truth).n_points
    half = refine_pose(img, CAM, BEAKER, TABLE, truth, occluders=[left]).n_points
    assert 0.3 * whole < half < 0.7 * whole


def test_shared_evidence_gives_the_same_fit(rng):
    truth = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = _draw([(BEAKER, truth)], rng)
    guess = truth.with_params(truth.x + 0.005, truth.y, 0.0)
    ev = edge_evidence(img)
    a = refine_pose(img, CAM, BEAKER, TABLE, guess)
    b = refine_pose(None, CAM, BEAKER, TABLE, guess, evidence=ev)
    assert a.ok and b.ok and abs(a.x - b.x) < 2e-4 and abs(a.y - b.y) < 2e-4


def test_invalid_inputs_raise():
    guess = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(InputError, match="the camera is 640x480"):
        refine_pose(np.zeros((100, 100, 3), np.uint8), CAM, BEAKER, TABLE, guess)
    with pytest.raises(DTypeError, match="`camera` must be a geolevel Camera"):
        refine_pose(img, "cam", BEAKER, TABLE, guess)
    with pytest.raises(DTypeError, match="`plane` must be"):
        refine_pose(img, CAM, BEAKER, (0, 1, 0), guess)
    with pytest.raises(DTypeError, match="`initial` must be a PlanePose"):
        refine_pose(img, CAM, BEAKER, TABLE, "here")
    with pytest.raises(InputError, match="must be rigid"):
        refine_pose(img, CAM, BEAKER, TABLE, np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ShapeError, match="must be a \\(4, 4\\) array"):
        refine_pose(img, CAM, BEAKER, TABLE, np.eye(3))
    with pytest.raises(DTypeError, match="`options` must be RefineOptions"):
        refine_pose(img, CAM, BEAKER, TABLE, guess, {"bins": 4})
    with pytest.raises(ShapeError, match="`image` must be an \\(H, W\\)"):
        refine_pose(np.zeros((480, 640, 4), np.uint8), CAM, BEAKER, TABLE, guess)
    with pytest.raises(InputError, match="`image` must be given"):
        refine_pose(None, CAM, BEAKER, TABLE, guess)
    with pytest.raises(InputError, match="one entry per container"):
        refine_poses(img, CAM, [BEAKER, BEAKER], TABLE, [guess])
    with pytest.raises(ShapeError, match="occluders\\[0\\]"):
        refine_pose(img, CAM, BEAKER, TABLE, guess, occluders=[np.zeros((4, 3))])


def test_a_plane_pose_on_another_plane_is_refused(rng):
    # Regression: the PlanePose's own plane was used and `plane` ignored: an ok pose 3 mm off the table.
    truth = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = _draw([(BEAKER, truth)], rng)
    other = Plane([0.0, -np.cos(0.55), -np.sin(0.55)], 0.28)
    guess = pose_from_position([0.005, 0.5], other, BEAKER)
    with pytest.raises(InputError, match=r"`initial` is a PlanePose on another plane than `plane` \(normals 2.86 degrees apart"):
        refine_pose(img, CAM, BEAKER, TABLE, guess)
    with pytest.raises(InputError, match="on another plane"):
        refine_poses(img, CAM, [BEAKER], TABLE, [guess])
    # Its camera_from_container is set down on `plane`; the same plane built anew is the same plane.
    fit = refine_pose(img, CAM, BEAKER, TABLE, guess.camera_from_container)
    T = fit.camera_from_container
    v = BEAKER.outer_mesh(96)[0]
    assert fit.ok and abs(TABLE.distance(v @ T[:3, :3].T + T[:3, 3]).min()) < 1e-5  # its lowest point on the table
    assert refine_pose(img, CAM, BEAKER, Plane(list(TABLE.normal), TABLE.offset), truth).ok


def test_sequence_arguments_are_checked():
    # Regression: None escaped as a bare "'NoneType' object is not iterable".
    guess = pose_from_position([0.0, 0.5], TABLE, BEAKER)
    img = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(DTypeError, match=r"`initials` must be a sequence \(list or tuple\) of PlanePoses or \(4, 4\) arrays, got NoneType"):
        refine_poses(img, CAM, [BEAKER], TABLE, None)
    with pytest.raises(DTypeError, match="`containers` must be a sequence .* got NoneType"):
        refine_poses(img, CAM, None, TABLE, [guess])
    with pytest.raises(DTypeError, match="`occluders` must be a sequence .* got NoneType"):
        refine_pose(img, CAM, BEAKER, TABLE, guess, occluders=None)
    with pytest.raises(DTypeError, match="`occluders` must be a sequence .* got a 2-d array"):  # one outline, not a list of them
        refine_pose(img, CAM, BEAKER, TABLE, guess, occluders=np.zeros((4, 2)))
    away = pose_from_position([2.0, 0.5], TABLE, BEAKER).camera_from_container
    assert [f.status for f in refine_poses(img, CAM, [BEAKER, BEAKER], TABLE, np.stack([away, away]))] == ["out_of_view"] * 2


def test_options_are_validated():
    with pytest.raises(InputError, match="`bins` must be >= 2"):
        RefineOptions(bins=1)
    with pytest.raises(InputError, match="`search_radius` must be > 0"):
        RefineOptions(search_radius=0.0)
    with pytest.raises(InputError, match="`coarse_scale` <= `fine_scale` <= 1"):
        RefineOptions(coarse_scale=2.0)
    with pytest.raises(InputError, match="`canny_low` must be <= `canny_high`"):
        RefineOptions(canny_low=90.0, canny_high=50.0)
    with pytest.raises(DTypeError, match="`grid_search` must be a bool"):
        RefineOptions(grid_search=1)
    with pytest.raises(InputError, match="`tilt_probe_deg` must be in"):
        RefineOptions(tilt_probe_deg=60.0)
    with pytest.raises(InputError, match="`max_tilt_deg` must be in"):
        RefineOptions(max_tilt_deg=75.0)
    with pytest.raises((InputError, DTypeError), match="tilt_probe_deg"):
        RefineOptions(tilt_probe_deg="10")
    with pytest.raises(InputError, match="support_margin"):
        RefineOptions(support_margin=-0.1)


@pytest.mark.parametrize("kw", [{"search_radius": 10.0}, {"grid_step": 1e-9}, {"grid_step": 5e-324}, {"grid_yaw_step": 1e-12}])
def test_the_search_grid_is_bounded(kw):
    with pytest.raises(InputError, match="must give a grid of at most 20000 cells, got"):
        RefineOptions(**kw)


def test_search_yaw_and_point_counts_are_consistent():
    assert RefineOptions(search_radius=0.05, grid_step=0.002).search_radius == 0.05  # 51 x 51 x 5 cells
    assert RefineOptions(search_yaw=np.pi).search_yaw == np.pi  # 9 x 9 x 49
    with pytest.raises(InputError, match="`search_yaw` must be at most pi"):
        RefineOptions(search_yaw=4.0)
    with pytest.raises(InputError, match="`min_points` must be <= `max_points`, got 20 > 14"):
        RefineOptions(max_points=14)


def test_edge_evidence_shapes_and_roi():
    img = np.zeros((48, 64), np.uint8)
    img[:, 30:] = 200
    ev = edge_evidence(img)
    assert ev.origin == (0, 0) and ev.size == (64, 48) and ev.levels[-1].distances.shape == (6, 48, 64)
    assert ev.distance(-1, np.zeros((0, 2)), np.zeros(0, int)).shape == (0,)
    far = ev.distance(-1, np.array([[-50.0, 10.0], [np.nan, 3.0]]), np.array([0, 0]))
    assert np.all(far == RefineOptions().truncate_px)  # outside the region: no edge nearby
    # The vertical edge is in the vertical-edge bin (gradient along x: bin 0), not in the horizontal one.
    d = ev.distance(-1, np.array([[29.5, 20.0], [29.5, 20.0]]), np.array([0, 3]))
    assert d[0] < 1.0 and d[1] == RefineOptions().truncate_px
    with pytest.raises(InputError, match="`roi` must cover at least 4x4"):
        edge_evidence(img, roi=(10, 10, 12, 12))
    with pytest.raises(InputError, match="`roi` must be 4 finite numbers"):
        edge_evidence(img, roi=(0, 0, 10))


def test_edge_evidence_takes_the_strongest_colour_channel():
    # A vertical edge in the blue channel only (a tinted liquid's edge need not be a grey one),
    # a horizontal one in red and green: each pixel takes the direction of its strongest channel.
    img = np.full((48, 64, 3), 100, np.uint8)
    img[:, 30:, 2] = 200
    img[30:, :, :2] = 160
    ev = edge_evidence(img)
    d = ev.distance(-1, np.array([[29.5, 10.0], [29.5, 10.0], [10.0, 29.5], [10.0, 29.5]]), np.array([0, 3, 3, 0]))
    assert d[0] < 1.0 and d[1] == RefineOptions().truncate_px  # the blue edge, vertical
    assert d[2] < 1.0 and d[3] == RefineOptions().truncate_px  # the red-green one, horizontal
    grey = edge_evidence(img, RefineOptions(colour=False))  # on luminance the blue edge is weak (11 levels)
    assert grey.distance(-1, np.array([[29.5, 10.0]]), np.array([0]))[0] > d[0]
    blank = edge_evidence(np.full((40, 60, 3), 128, np.uint8))
    assert not any(lev.edges.any() for lev in blank.levels)
    assert np.all(blank.distance(-1, np.array([[30.0, 20.0]]), np.array([0])) == RefineOptions().truncate_px)


@pytest.mark.skipif(not (FIXTURES / "val").is_dir(), reason="fixtures not present")
def test_accuracy_on_rendered_fixtures():
    """Perturbed ground truth (+-15 mm, +-10 degrees) on rendered images: real thresholds."""
    ds = Dataset(FIXTURES)
    rng = np.random.default_rng(7)
    errs, yaws, n, ok = [], [], 0, 0
    for k, frame in enumerate(ds.frames("val", "000001")):
        if k >= 10:
            break
        plane = Plane.from_camera_from_world(frame.camera_from_world)
        gts = [pose_on_plane(i.camera_from_container, plane, i.container) for i in frame.instances]
        inits = [g.with_params(g.x + rng.uniform(-0.015, 0.015), g.y + rng.uniform(-0.015, 0.015),
                               g.yaw + np.radians(rng.uniform(-10, 10))) for g in gts]
        fits = refine_poses(frame.rgb, frame.camera, [i.container for i in frame.instances], plane, inits)
        for inst, g, f in zip(frame.instances, gts, fits):
            n += 1
            assert f.ok == (f.camera_from_container is not None)
            if f.ok:
                ok += 1
                errs.append(np.hypot(f.x - g.x, f.y - g.y))
                if "yaw" in f.identifiable:
                    period = np.pi if inst.container.kind == "box" else 2 * np.pi
                    yaws.append(abs((f.yaw - g.yaw + period / 2) % period - period / 2))
            else:
                assert f.reason
    assert ok >= 0.5 * n, f"only {ok} of {n} refined"
    assert np.median(errs) <= 3e-3
    assert np.degrees(np.median(yaws)) <= 2.0
