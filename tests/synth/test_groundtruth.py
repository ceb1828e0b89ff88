"""The analytic ground truth: contact lines seen through the wall, DTLD labels,
depth by ray casting and the liquid-surface mask, each against an independent computation."""

import numpy as np
import pytest
from conftest import trace_through_wall

from geolevel import Camera
from geolevel.container import SIDE, box, cylinder
from geolevel.container.solids import BoxSolid, FrustumSolid
from geolevel.projection import front_half
from geolevel.synth.groundtruth import (
    SceneSolid,
    dtld_label,
    liquid_surface_mask,
    raycast,
    seen_contact_line,
    seen_through_wall,
)
from geolevel.transforms import invert, look_at, rotation_about

GLASS = 1.5
CAM = Camera.from_intrinsics(550.0, 550.0, 319.5, 239.5, 640, 480)
#: 2 mm glass wall, as the issue's figures.
BEAKER = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
FLASK = box("flask", width=0.06, depth=0.03, height=0.09, wall=0.002, bottom=0.002, closed=True)
LEVEL = 0.04
#: The brute-force ray must land on the contact point to this (m): Gauss-Newton stops at 1e-6 px.
LANDING_TOL_M = 1e-6


def pose_at_elevation(container, elevation_deg, distance=0.35, yaw_deg=0.0, height=LEVEL):
    """camera_from_container for a camera ``distance`` from the front of the liquid surface."""
    e = np.radians(elevation_deg)
    target = np.array([0.0, 0.0, container.inner_bottom() + height])
    eye = target + distance * np.array([0.0, -np.cos(e), np.sin(e)])
    world_from_container = np.eye(4)
    world_from_container[:3, :3] = rotation_about([0, 0, 1], np.radians(yaw_deg))
    return invert(look_at(eye, target)) @ world_from_container


def front_contact_points(container, T, height=LEVEL, n=256):
    curve = container.contact_curve(height, n=n)
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    fh = front_half(CAM.project(P), P, T[:3, 2], curve.parts)
    side = fh.parts == SIDE
    X = (fh.points_in_camera[side] - T[:3, 3]) @ T[:3, :3]
    return X, fh.xy[side]


# ---- seen_through_wall against the brute-force tracer ------------------------------------------


@pytest.mark.parametrize(("container", "yaw"), [(BEAKER, 0.0), (FLASK, 30.0), (FLASK, -65.0)], ids=["cylinder", "box-30", "box-65"])
@pytest.mark.parametrize("elevation", [10.0, 20.0, 35.0])
def test_seen_through_wall_rays_land_on_the_contact_points(container, yaw, elevation):
    T = pose_at_elevation(container, elevation, yaw_deg=yaw)
    X, pinhole = front_contact_points(container, T)
    seen = seen_through_wall(CAM, T, container, X, wall_ior=GLASS)
    assert seen.shape == X[:, :2].shape
    ok = np.all(np.isfinite(seen), axis=1)
    # Points near the silhouette, seen at grazing incidence, may stay unsolved (NaN); most are solved.
    assert ok.mean() > 0.8
    landed = trace_through_wall(CAM, container, T, seen[ok], GLASS)
    err = np.linalg.norm(landed - X[ok], axis=1)
    assert err.max() < LANDING_TOL_M
    # Refraction moves the image by a pixel or so, never by much more.
    assert np.all(np.linalg.norm(seen[ok] - pinhole[ok], axis=1) < 5.0)


def test_seen_through_wall_shift_grows_with_elevation():
    shifts = []
    for elevation in (10.0, 20.0, 35.0):
        T = pose_at_elevation(BEAKER, elevation)
        X, pinhole = front_contact_points(BEAKER, T)
        front = np.argmin((X @ T[:3, :3].T + T[:3, 3])[:, 2])  # the point nearest the camera
        seen = seen_through_wall(CAM, T, BEAKER, X[front:front + 1], wall_ior=GLASS)[0]
        dxy = seen - pinhole[front]
        assert dxy[1] > 0 and abs(dxy[0]) < 0.1 * dxy[1]  # the contact line appears lower, not sideways
        shifts.append(float(np.linalg.norm(dxy)))
    # About 0.2 / 0.5 / 0.9 px here (0.35 m away, f = 550 px): rising, and a pixel's order of magnitude.
    assert shifts[0] < shifts[1] < shifts[2]
    assert 0.1 < shifts[0] and shifts[2] < 3.0
    assert shifts[2] > 2.5 * shifts[0]


def test_seen_through_wall_no_wall_no_shift():
    T = pose_at_elevation(BEAKER, 25.0)
    X, pinhole = front_contact_points(BEAKER, T)
    seen = seen_through_wall(CAM, T, BEAKER, X, wall_ior=1.0)  # a wall of air bends nothing
    ok = np.all(np.isfinite(seen), axis=1)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(seen[ok], pinhole[ok], atol=1e-4)


def test_seen_through_wall_shapes_and_invalid_pose():
    T = pose_at_elevation(BEAKER, 20.0)
    X, _ = front_contact_points(BEAKER, T)
    assert seen_through_wall(CAM, T, BEAKER, X[:0], wall_ior=GLASS).shape == (0, 2)
    assert seen_through_wall(CAM, T, BEAKER, X[:1], wall_ior=GLASS).shape == (1, 2)
    bad = T.copy()
    bad[:3, :3] *= 2.0
    with pytest.raises(ValueError, match="camera_from_container"):
        seen_through_wall(CAM, bad, BEAKER, X, wall_ior=GLASS)


def test_seen_through_wall_point_behind_the_container_is_not_solved():
    T = pose_at_elevation(BEAKER, 20.0)
    curve = BEAKER.contact_curve(LEVEL, n=64)
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    back = curve.points_in_container[np.argmax(P[:, 2])][None]  # seen through the liquid, not the wall
    assert np.all(np.isnan(seen_through_wall(CAM, T, BEAKER, back, wall_ior=GLASS)))


def test_seen_contact_line_keeps_the_points_on_the_bottom_wall():
    # A flask lying on its side (up is its +x) seen from beyond its bottom end wall: the level
    # meets that wall as well as the side walls, and both are seen through a wall.
    up = np.array([1.0, 0.0, 0.0])
    curve = FLASK.contact_curve(0.01, up, n=256)
    T = invert(look_at([0.25, -0.15, -0.25], [0.015, 0.0, 0.045], up=up))
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    fh = front_half(CAM.project(P), P, T[:3, :3] @ up, curve.parts)
    on_side = int((fh.parts == SIDE).sum())
    assert 0 < on_side < len(fh.xy)
    seen, pinhole = seen_contact_line(CAM, T, FLASK, curve, wall_ior=GLASS)
    assert len(seen) >= len(fh.xy) - 2 > on_side
    np.testing.assert_allclose(pinhole, fh.xy)
    # Refraction through a 2 mm wall moves a point by a few pixels at most, never to another face.
    d = np.min(np.linalg.norm(seen[:, None, :] - pinhole[None, :, :], axis=2), axis=1)
    assert d.max() < 5.0



def test_seen_contact_line_at_the_brim_is_the_rim_seen_directly():
    # Regression: a brimful beaker (its meniscus pinned at the rim) had no ground-truth line.
    T = pose_at_elevation(BEAKER, 20.0)
    hmax = BEAKER.max_height()
    seen, pinhole = seen_contact_line(CAM, T, BEAKER, BEAKER.contact_curve(hmax, n=128), wall_ior=GLASS)
    assert len(seen) == len(pinhole) > 50
    np.testing.assert_allclose(seen, pinhole)
    # It continues the line seen through the wall just below the brim.
    near, _ = seen_contact_line(CAM, T, BEAKER, BEAKER.contact_curve(hmax - 2e-4, n=128), wall_ior=GLASS)
    d = np.min(np.linalg.norm(seen[:, None, :] - near[None, :, :], axis=2), axis=1)
    assert np.median(d) < 1.5


def test_a_tilted_brimful_line_below_the_rim_is_still_seen_through_the_wall():
    # Review: a tilted container at its max height touches the rim at one point only; the rest of
    # its line lies on the wall below the rim and must keep its refraction.
    tilt = rotation_about([1, 0, 0], np.radians(15))[:3, :3]
    u = tilt.T @ np.array([0.0, 0.0, 1.0])
    world_from_container = np.eye(4)
    world_from_container[:3, :3] = tilt
    target = np.array([0.0, 0.0, 0.07])
    T = invert(look_at(target + 0.35 * np.array([0.0, -np.cos(np.radians(20)), np.sin(np.radians(20))]), target)) @ world_from_container
    curve = BEAKER.contact_curve(BEAKER.max_height(u), u, n=256)
    seen, pinhole = seen_contact_line(CAM, T, BEAKER, curve, wall_ior=GLASS)
    assert len(seen) > 0.8 * len(pinhole)
    d = np.min(np.linalg.norm(seen[:, None, :] - pinhole[None, :, :], axis=2), axis=1)
    assert np.median(d) > 0.3          # refracted, not the pinhole projection


def test_a_brimful_line_seen_from_below_the_brim_is_whole():
    # Review: a camera 1 mm below the brim plane got a fragment of the line (14 of 121 points).
    hmax = BEAKER.max_height()
    rim = BEAKER.inner_bottom() + hmax
    T = invert(look_at([0.0, -0.35, rim - 1e-3], [0.0, 0.0, rim]))
    seen, pinhole = seen_contact_line(CAM, T, BEAKER, BEAKER.contact_curve(hmax, n=256), wall_ior=GLASS)
    assert len(seen) > 0.8 * len(pinhole)
    span = np.ptp(seen[:, 0]) / np.ptp(pinhole[:, 0])
    assert 0.95 < span < 1.1

# ---- DTLD labels ---------------------------------------------------------------------------------


def distance_to_polyline(xy, loop):
    a, b = loop, np.roll(loop, -1, axis=0)
    ab = b - a
    s = np.clip(np.einsum("pkj,kj->pk", xy[:, None, :] - a[None], ab) / np.einsum("kj,kj->k", ab, ab), 0, 1)
    closest = a[None] + s[..., None] * ab[None]
    return np.linalg.norm(xy[:, None, :] - closest, axis=2).min(axis=1)


def test_dtld_label_box_corners_on_the_contact_curve():
    T = pose_at_elevation(FLASK, 30.0, yaw_deg=25.0)
    curve = FLASK.contact_curve(LEVEL, n=64)
    label = dtld_label(FLASK, CAM, T, curve)
    assert sorted(label) == ["A", "B", "C", "D"]
    xy = np.array([label[k] for k in "ABCD"])
    dense = CAM.project(FLASK.contact_curve(LEVEL, n=8192).points_in_container @ T[:3, :3].T + T[:3, 3])
    assert distance_to_polyline(xy, dense).max() < 0.02  # px
    # The corners of the cavity's section, in the documented order.
    c = FLASK.cavity
    z = c.z0 + LEVEL
    corners = np.array([[x, y, z] for x in (-c.half_x, c.half_x) for y in (-c.half_y, c.half_y)])
    Pc = corners @ T[:3, :3].T + T[:3, 3]
    pc = CAM.project(Pc)
    for k in "ABCD":
        assert np.min(np.linalg.norm(pc - label[k], axis=1)) < 1e-9
    depth = {k: Pc[np.argmin(np.linalg.norm(pc - label[k], axis=1)), 2] for k in "ABCD"}
    assert max(label["A"][0], label["B"][0]) < min(label["C"][0], label["D"][0])  # A, B left
    assert depth["A"] < depth["B"] and depth["C"] < depth["D"]  # A, C front


def test_dtld_label_cylinder_sixteen_points_on_the_contact_curve():
    T = pose_at_elevation(BEAKER, 30.0)
    curve = BEAKER.contact_curve(LEVEL, n=256)
    label = dtld_label(BEAKER, CAM, T, curve)
    assert sorted(label, key=int) == [str(i) for i in range(16)]
    xy = np.array([label[str(i)] for i in range(16)])
    dense = CAM.project(BEAKER.contact_curve(LEVEL, n=8192).points_in_container @ T[:3, :3].T + T[:3, 3])
    assert distance_to_polyline(xy, dense).max() < 0.02  # px
    # Evenly spaced around the interface: 22.5 degrees apart about the axis.
    X = CAM.unproject(xy, np.ones(16))  # rays; intersect them with the liquid plane
    n_c, off = T[:3, :3] @ np.array([0, 0, 1.0]), (T[:3, :3] @ np.array([0, 0, BEAKER.inner_bottom() + LEVEL])) + T[:3, 3]
    P = X * ((n_c @ off) / (X @ n_c))[:, None]
    Pc = (P - T[:3, 3]) @ T[:3, :3]
    phi = np.unwrap(np.arctan2(Pc[:, 1], Pc[:, 0]))
    np.testing.assert_allclose(np.abs(np.diff(phi)), 2 * np.pi / 16, atol=1e-6)


def test_dtld_label_empty_curve_and_non_quadrilateral_box():
    T = pose_at_elevation(FLASK, 30.0, yaw_deg=25.0)
    assert dtld_label(FLASK, CAM, T, FLASK.contact_curve(0.0)) == {}
    # Tipped far over, a low level cuts off a corner of the cavity: a triangle, not four corners.
    up = rotation_about([1, 1, 0], np.radians(50)) @ np.array([0, 0, 1.0])
    curve = FLASK.contact_curve(0.002, up=up, n=64)
    assert not curve.empty
    assert dtld_label(FLASK, CAM, T, curve) == {}


# ---- raycast -----------------------------------------------------------------------------------


SMALL = Camera.from_intrinsics(80.0, 80.0, 39.5, 29.5, 80, 60)


def pixel_grid(camera, bbox=None):
    x0, y0, x1, y1 = bbox or (0, 0, camera.width, camera.height)
    ys, xs = np.mgrid[y0:y1, x0:x1]
    K = camera.K
    return (xs - K[0, 2]) / K[0, 0], (ys - K[1, 2]) / K[1, 1]


def test_raycast_plane_depth_is_analytic():
    tilt = np.radians(25.0)
    n = np.array([0.0, -np.sin(tilt), np.cos(tilt)])  # a plane 0.8 m away, tilted about x
    plane = np.array([*n, -0.8])
    depth_each, depth = raycast(SMALL, [], plane)
    assert depth_each.shape == (0, 60, 80) and depth.shape == (60, 80)
    xn, yn = pixel_grid(SMALL)
    np.testing.assert_allclose(depth, 0.8 / (n[0] * xn + n[1] * yn + n[2]), rtol=1e-12)
    # Behind the camera: nothing is hit, depth 0.
    _, none = raycast(SMALL, [], np.array([0.0, 0.0, 1.0, 0.5]))
    assert np.all(none == 0.0)


def test_raycast_box_front_face_depth_is_analytic():
    solid = BoxSolid.make(0.05, 0.04, 0.0, 0.1)
    T = np.eye(4)
    T[:3, 3] = [0.01, -0.02, 0.4]
    depth_each, depth = raycast(SMALL, [SceneSolid(solid, T, "opaque")], np.array([0.0, 0.0, 1.0, -1.0]))
    xn, yn = pixel_grid(SMALL)
    # The camera's x and y lie within the box's: only its front face (z = 0.4) is visible.
    on_face = (np.abs(0.4 * xn - 0.01) <= 0.05) & (np.abs(0.4 * yn + 0.02) <= 0.04)
    assert 0 < on_face.sum() < on_face.size
    np.testing.assert_allclose(depth_each[0][on_face], 0.4, rtol=1e-12)
    assert np.all(np.isinf(depth_each[0][~on_face]))
    np.testing.assert_allclose(depth, np.where(on_face, 0.4, 1.0), rtol=1e-12)  # the table behind at z = 1


def test_raycast_rotated_box_matches_face_planes():
    solid = BoxSolid.make(0.03, 0.02, -0.05, 0.05)
    T = np.eye(4)
    T[:3, :3] = rotation_about([0.2, 1.0, 0.3], np.radians(40.0))
    T[:3, 3] = [0.02, 0.01, 0.35]
    depth_each, _ = raycast(SMALL, [SceneSolid(solid, T, "container", 0)])
    xn, yn = pixel_grid(SMALL)
    rays = np.stack([xn.ravel(), yn.ravel(), np.ones(xn.size)], axis=1)  # z = 1: t is the depth
    lo, hi = np.array([-0.03, -0.02, -0.05]), np.array([0.03, 0.02, 0.05])
    best = np.full(len(rays), np.inf)
    R, t0 = T[:3, :3], T[:3, 3]
    for axis in range(3):
        for value in (lo[axis], hi[axis]):
            # Face plane in the camera frame: R[:, axis] . (x - t0) = value.
            nrm = R[:, axis]
            z = (value + nrm @ t0) / (rays @ nrm)
            p = (rays * z[:, None] - t0) @ R  # back to the box frame
            on = np.all((p >= lo - 1e-12) & (p <= hi + 1e-12), axis=1) & (z > 0)
            best = np.where(on, np.minimum(best, z), best)
    got = depth_each[0].ravel()
    assert np.isfinite(best).sum() > 100
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(best))
    np.testing.assert_allclose(got[np.isfinite(got)], best[np.isfinite(best)], rtol=1e-12)


def test_raycast_bbox_is_a_window_of_the_full_cast():
    solid = FrustumSolid(0.0, 0.1, 0.03, 0.03)
    T = invert(look_at([0.0, -0.3, 0.15], [0.0, 0.0, 0.05]))
    solids = [SceneSolid(solid, T, "container", 0)]
    full_each, full = raycast(SMALL, solids)
    win_each, win = raycast(SMALL, solids, bbox=(10, 5, 50, 40))
    assert win.shape == (35, 40) and win_each.shape == (1, 35, 40)
    np.testing.assert_array_equal(win, full[5:40, 10:50])
    np.testing.assert_array_equal(win_each, full_each[:, 5:40, 10:50])


# ---- liquid_surface_mask ---------------------------------------------------------------------


def test_liquid_surface_mask_inside_the_silhouette():
    T = pose_at_elevation(BEAKER, 35.0)
    curve = BEAKER.contact_curve(LEVEL, n=256)
    mask = liquid_surface_mask(CAM, T, BEAKER, curve)
    assert mask.shape == (480, 640) and mask.dtype == bool
    each, _ = raycast(CAM, [SceneSolid(BEAKER.outer, T, "container", 0)])
    silhouette = np.isfinite(each[0])
    assert mask.sum() > 1000
    assert not np.any(mask & ~silhouette)
    # Every pixel of the mask sees the liquid plane inside the cavity (within a pixel of its edge).
    ys, xs = np.nonzero(mask)
    rays = CAM.unproject(np.stack([xs, ys], axis=1).astype(float), np.ones(len(xs)))
    n_c = T[:3, 2]
    p0 = T[:3, :3] @ np.array([0.0, 0.0, BEAKER.inner_bottom() + LEVEL]) + T[:3, 3]
    P = rays * ((n_c @ p0) / (rays @ n_c))[:, None]
    Pc = (P - T[:3, 3]) @ T[:3, :3]
    px_m = 0.35 / 550.0  # about a pixel on the surface
    assert np.all(np.hypot(Pc[:, 0], Pc[:, 1]) < BEAKER.cavity.r0 + 2 * px_m)


def test_liquid_surface_mask_empty_at_height_zero_and_when_hidden():
    T = pose_at_elevation(BEAKER, 35.0)
    assert not liquid_surface_mask(CAM, T, BEAKER, BEAKER.contact_curve(0.0)).any()
    curve = BEAKER.contact_curve(LEVEL, n=128)
    assert liquid_surface_mask(CAM, T, BEAKER, curve).any()
    hidden = liquid_surface_mask(CAM, T, BEAKER, curve, occluder_depth=np.full((480, 640), 0.05))
    assert not hidden.any()
    far = liquid_surface_mask(CAM, T, BEAKER, curve, occluder_depth=np.full((480, 640), np.inf))
    np.testing.assert_array_equal(far, liquid_surface_mask(CAM, T, BEAKER, curve))
