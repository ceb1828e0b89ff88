"""Tests of geolevel.estimate.regions: the outline, the background beside it, the container's own edges.

Named apart from tests/detect/test_regions.py: pytest imports test modules by their base name.
"""

import cv2
import numpy as np

from geolevel import Camera
from geolevel.container import box, cylinder
from geolevel.estimate.regions import region, structure_mask
from geolevel.projection import silhouette_polygon
from geolevel.transforms import invert, look_at

CAM = Camera.from_intrinsics(700, 700, 319.5, 239.5, 640, 480)
BEAKER = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)


def _pose(elev_deg=25.0, dist=0.35, x=0.0):
    e = np.radians(elev_deg)
    return invert(look_at([x, -dist * np.cos(e), 0.045 + dist * np.sin(e)], [x, 0.0, 0.045]))


def _distance_to_outline(reg, poly):
    """Distance (px) of every crop pixel from the outline's inside (0 inside)."""
    x0, y0, x1, y1 = reg.box
    inside = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(inside, [np.round(poly - [x0, y0]).astype(np.int32)], 1)
    return cv2.distanceTransform((1 - inside).astype(np.uint8), cv2.DIST_L2, 5)


def test_beside_is_a_band_off_the_outline():
    T = _pose()
    reg = region(CAM, T, BEAKER, margin_px=4, beside_px=12)
    poly = silhouette_polygon(CAM, T, BEAKER)
    d = _distance_to_outline(reg, poly)
    assert reg.beside.sum() > 1000
    assert d[reg.beside].min() >= 3.0 and d[reg.beside].max() <= 4 + 12 + 2.5
    assert not (reg.beside & reg.mask).any()
    assert region(CAM, T, BEAKER).beside is None  # only built when asked for


def test_beside_leaves_out_other_containers():
    T = _pose()
    other = silhouette_polygon(CAM, _pose(x=0.06), BEAKER)  # a neighbour to the right
    reg = region(CAM, T, BEAKER, behind=[other], beside_px=12)
    x0, y0, x1, y1 = reg.box
    m = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(m, [np.round(other - [x0, y0]).astype(np.int32)], 1)
    assert m.astype(bool).any() and not (reg.beside & m.astype(bool)).any()


def test_structure_mask_holds_the_rim_and_bottom_not_the_middle():
    T = _pose()
    reg = region(CAM, T, BEAKER, beside_px=12)
    m = structure_mask(CAM, T, BEAKER, reg.box, 2.5)
    origin = np.array(reg.box[:2])

    def hits(height_m):
        P = BEAKER.contact_curve(height_m, n=48).points_in_container
        xy = np.round(CAM.project(P @ T[:3, :3].T + T[:3, 3]) - origin).astype(int)
        return m[xy[:, 1], xy[:, 0]].mean()

    top = BEAKER.max_height()
    assert hits(top - 1e-4) == 1.0  # the inner rim, front and back halves
    assert hits(1e-4) > 0.9  # the inner bottom corner (a few points hide behind nothing: all projected)
    assert hits(0.5 * top) < 0.2  # the middle of the wall only where the rim's back half crosses it


def test_structure_mask_of_a_box_traces_its_top_edges():
    flask = box("f", width=0.09, depth=0.05, height=0.12, wall=0.0015, bottom=0.0015)
    T = _pose(dist=0.45)
    reg = region(CAM, T, flask)
    m = structure_mask(CAM, T, flask, reg.box, 2.0)
    assert 0 < m.mean() < 0.35
