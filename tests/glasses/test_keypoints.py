"""Classical keypoints on drawn glasses: leaning in the image (a rotated rim ellipse), on plain and checker backgrounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import DTypeError, InputError
from geolevel.glasses import KeypointOptions, detect_keypoints, is_stemmed
from geolevel.glasses.lifting import glass_keypoints, glass_pose
from geolevel.glasses.model import outline_points
from geolevel.pose import Plane

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)


def _background(kind):
    if kind == "plain":
        return np.full((480, 640, 3), 30, np.uint8)
    yy, xx = np.mgrid[:480, :640]
    # A checker seen in perspective-ish: squares of 14 px, sheared so its edges are not the image's axes.
    c = ((np.floor((xx + 0.3 * yy) / 14) + np.floor(yy / 14)) % 2).astype(np.uint8)
    img = np.where(c[..., None] == 1, np.array([70, 150, 70], np.uint8), np.array([190, 190, 150], np.uint8))
    return img.astype(np.uint8)


def _drawn(x, y, el, r0=0.03, r1=0.04, h=0.11, background="plain"):
    import cv2

    table = Plane([0.0, -math.cos(el), -math.sin(el)], 0.3)
    T = glass_pose(table, x, y)
    rim, base, sides = outline_points(CAM, T, r0, r1, h, n=256)
    img = _background(background)
    m = len(sides) // 2
    for curve, closed in ((rim, True), (base, False), (sides[:m], False), (sides[m:], False)):
        cv2.polylines(img, [np.round(curve * 16).astype(np.int32)], closed, (240, 240, 240), 2, cv2.LINE_AA, shift=4)
    pts = np.concatenate([rim, base, sides])
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    box = [float(np.floor(x0 + 0.5)), float(np.floor(y0 + 0.5)), float(np.floor(x1 + 0.5) - np.floor(x0 + 0.5) + 1),
           float(np.floor(y1 + 0.5) - np.floor(y0 + 0.5) + 1)]
    return img, box, glass_keypoints(CAM, T, r0, r1, h, 0.05)


@pytest.mark.parametrize("background", ["plain", "checker"])
@pytest.mark.parametrize("x,y,el", [(0.0, 0.42, 0.5), (0.13, 0.40, 0.55), (-0.12, 0.45, 0.7)])
def test_keypoints_of_leaning_glasses(background, x, y, el):
    img, box, kp = _drawn(x, y, el, background=background)
    table = Plane([0.0, -math.cos(el), -math.sin(el)], 0.3)
    # The glass stands on the table: its axis's vanishing point pairs the side lines.
    ev = detect_keypoints(img, box, axis_point=CAM.K @ table.normal)
    assert ev.score == 1.0
    err = np.linalg.norm(ev.keypoints[:4] - kp[:4], axis=1)
    # Strokes 2 px wide around the true outline: about a pixel of ambiguity on every curve.
    assert err.max() < 6.0 and np.median(err) < 3.5, err
    # Without the plane the pair is symmetric about the rim ellipse's minor axis, which a rim
    # fitted a little off swings by degrees: a leaning glass can lose a side line by a few
    # degrees, which moves bottom_front most (it is the farthest from the rim).
    ev0 = detect_keypoints(img, box)
    err0 = np.linalg.norm(ev0.keypoints[:4] - kp[:4], axis=1)
    assert err0.max() < (6.0 if abs(x) < 0.1 else 16.0) and np.median(err0) < 3.5, err0
    # A leaning glass: the rim's side keypoints are not at one height, and the detector sees it.
    if abs(x) > 0.1:
        assert abs(kp[2, 1] - kp[3, 1]) > 3
        assert np.sign(ev.keypoints[2, 1] - ev.keypoints[3, 1]) == np.sign(kp[2, 1] - kp[3, 1])
    assert len(ev.rim_points) and len(ev.side_points) and len(ev.base_points)


def test_a_stemmed_outline_is_reported():
    import cv2

    img = np.full((300, 300, 3), 30, np.uint8)
    cv2.ellipse(img, (150, 60), (60, 15), 0, 0, 360, (230, 230, 230), 2)
    cv2.line(img, (90, 60), (146, 240), (230, 230, 230), 2)
    cv2.line(img, (210, 60), (154, 240), (230, 230, 230), 2)
    ev = detect_keypoints(img, [89, 45, 123, 200])
    assert is_stemmed(ev) or ev.score == 0.0


def test_blank_and_invalid_boxes():
    assert detect_keypoints(np.full((100, 100), 50, np.uint8), [10, 10, 50, 70]).score == 0.0
    with pytest.raises(InputError, match="bbox"):
        detect_keypoints(np.zeros((50, 50), np.uint8), [0, 0, 3, 3])
    with pytest.raises(InputError, match="side_quantile"):
        KeypointOptions(side_quantile=-1.0)


@pytest.mark.parametrize("kw, match", [({"side_quantile": 2.0}, r"`side_quantile` must be in \(0, 1\], got 2.0"),
                                       ({"min_side_inliers": 1.5}, r"`min_side_inliers` must be in \(0, 1\]"),
                                       ({"stem_ratio": 1.0}, r"`stem_ratio` must be in \(0, 1\)"),
                                       ({"max_side_asymmetry": 2.0}, r"`max_side_asymmetry` must be in \(0, pi/2\]"),
                                       ({"min_outline_edges": 1.0}, r"`min_outline_edges` must be in \[0, 1\), got 1.0")])
def test_keypoint_options_ranges(kw, match):
    with pytest.raises(InputError, match=match):
        KeypointOptions(**kw)


def test_noise_and_a_smooth_gradient_hold_no_glass():
    # Lines and an ellipse are found in any box; no glass's outline stands out of noise or a ramp.
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (480, 640, 3)).astype(np.uint8)
    ramp = np.tile(np.linspace(0, 255, 640)[None, :, None], (480, 1, 3)).astype(np.uint8)
    for img in (noise, ramp):
        ev = detect_keypoints(img, [250, 130, 141, 250])
        assert ev.score == 0.0 and not ev.has_keypoint.any()
        # Without the check, the same boxes gave a glass.
        assert detect_keypoints(img, [250, 130, 141, 250], KeypointOptions(min_outline_edges=0.0)).score == 1.0


def test_options_must_be_keypoint_options():
    assert KeypointOptions(side_quantile=1.0).side_quantile == 1.0
    with pytest.raises(DTypeError, match="`options` must be KeypointOptions or None, got dict"):
        detect_keypoints(np.zeros((50, 50), np.uint8), [5, 5, 30, 30], options={"rng": 1})


def test_a_box_off_the_image_is_named():
    img = np.zeros((480, 640, 3), np.uint8)
    for bad in ([1000, 100, 50, 50], [100, 1000, 50, 50], [-60, 100, 50, 50], [636, 100, 50, 50]):
        with pytest.raises(InputError, match=r"`bbox` \[x, y, w, h\] must overlap the 640x480 image"):
            detect_keypoints(img, bad)
    assert detect_keypoints(img, [620, 100, 50, 50]).score == 0.0  # partly inside: searched, nothing there


def test_a_bad_axis_point_is_named():
    img, box, _ = _drawn(0.0, 0.42, 0.5)
    for bad in ([0.0, 0.0, 0.0], [1.0, np.nan, 1.0], [1.0, 2.0]):
        with pytest.raises(InputError, match="axis_point"):
            detect_keypoints(img, box, axis_point=bad)


def test_side_lines_inside_the_rim_move_out_onto_its_tangents():
    # A wall's band: the side strokes drawn 1.5 mm inside the outline, the rim at it.
    import cv2

    el, r0, r1, h = 0.5, 0.03, 0.04, 0.11
    table = Plane([0.0, -math.cos(el), -math.sin(el)], 0.3)
    T = glass_pose(table, 0.0, 0.42)
    rim, base, sides = outline_points(CAM, T, r0, r1, h, n=256)
    _, _, inner = outline_points(CAM, T, r0 - 0.0015, r1 - 0.0015, h, n=256)
    img = _background("plain")
    m = len(sides) // 2
    # Step edges: a bright body between the inset side lines, the rim's ellipse at the outline.
    body = np.concatenate([inner[:m], inner[m:][::-1]])
    for poly in (body, rim):
        cv2.fillPoly(img, [np.round(poly * 16).astype(np.int32)], (200, 200, 200), cv2.LINE_AA, shift=4)
    pts = np.concatenate([rim, base, sides])
    (x0, y0), (x1, y1) = np.floor(pts.min(axis=0) + 0.5), np.floor(pts.max(axis=0) + 0.5)
    box = [x0, y0, x1 - x0 + 1, y1 - y0 + 1]

    def gap_px(ev):
        """Median distance (px) of the side points to the true silhouette lines, positive inside."""
        out = []
        for line in (sides[:m], sides[m:]):
            d = (line[-1] - line[0]) / np.linalg.norm(line[-1] - line[0])
            n = np.array([-d[1], d[0]])
            n = n if (np.array([x0 + x1, y0 + y1]) / 2 - line[0]) @ n > 0 else -n  # towards the axis
            mine = ev.side_points[np.abs((ev.side_points - line[0]) @ n) < 6]
            out.append(np.median((mine - line[0]) @ n))
        return np.array(out)

    axis = CAM.K @ table.normal
    left_in = gap_px(detect_keypoints(img, box, KeypointOptions(max_side_band_px=0.0), axis_point=axis))
    moved = gap_px(detect_keypoints(img, box, axis_point=axis))
    assert np.all(left_in > 1.0), left_in          # the body's edges, 1.5 mm (about 2 px) inside
    assert np.all(np.abs(moved) < 0.6), moved      # onto the rim's tangents
