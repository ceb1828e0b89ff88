"""The image-only fill fraction: exact on projected cylinders, biased on frustums as documented."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import InputError, ShapeError
from geolevel.glasses.evidence import GlassEvidence
from geolevel.glasses.image_fill import height_fraction, image_height_fraction, side_lines_meet
from geolevel.glasses.lifting import glass_keypoints, glass_pose
from geolevel.glasses.model import outline_points
from geolevel.pose import Plane

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)


def _glass(el, x, y, r0, r1, h, z, wall=0.0):
    table = Plane([0.0, -math.cos(el), -math.sin(el)], 0.3)
    T = glass_pose(table, x, y)
    kp = glass_keypoints(CAM, T, r0, r1, h, z, wall)
    vp = CAM.K @ T[:3, 2]  # the container axis's vanishing point, homogeneous
    rim, base, sides = outline_points(CAM, T, r0, r1, h)
    return kp, vp, sides


@pytest.mark.parametrize("el", [0.25, 0.6, 0.95])
@pytest.mark.parametrize("x,y", [(0.0, 0.45), (0.12, 0.5), (-0.1, 0.35)])
@pytest.mark.parametrize("frac", [0.05, 0.4, 0.93])
def test_exact_on_projected_cylinders(el, x, y, frac):
    kp, vp, sides = _glass(el, x, y, 0.035, 0.035, 0.11, frac * 0.11)
    assert height_fraction(kp[[0, 4, 1]], vp) == pytest.approx(frac, abs=1e-9)
    # The side lines of a cylinder meet at the same vanishing point.
    ev = GlassEvidence(kp, side_points=sides)
    assert image_height_fraction(ev) == pytest.approx(frac, abs=1e-6)
    v = side_lines_meet(ev)
    assert abs(np.cross(v, vp / np.linalg.norm(vp))).max() < 1e-6


def test_perspective_correction_matters_and_the_pixel_ratio_is_biased():
    kp, vp, _ = _glass(0.9, 0.0, 0.3, 0.035, 0.035, 0.12, 0.06)
    B, L, T = kp[[0, 4, 1]]
    pixel_ratio = np.linalg.norm(L - B) / np.linalg.norm(T - B)
    assert abs(pixel_ratio - 0.5) > 0.01
    assert height_fraction([B, L, T], vp) == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("el", [0.3, 0.6, 0.9])
@pytest.mark.parametrize("frac", [0.2, 0.5, 0.8])
def test_frustum_bias_is_the_documented_function_and_the_radius_ratio_removes_it(el, frac):
    kp, vp, sides = _glass(el, 0.02, 0.45, 0.028, 0.04, 0.12, frac * 0.12)
    ev = GlassEvidence(kp, side_points=sides)
    a = 0.028 / 0.012
    assert image_height_fraction(ev) == pytest.approx(frac * (1 + a) / (frac + a), abs=1e-6)
    assert image_height_fraction(ev, radius_ratio=0.7) == pytest.approx(frac, abs=1e-6)


def test_the_wall_inset_raises_the_level_slightly():
    kp, vp, _ = _glass(0.6, 0.0, 0.45, 0.035, 0.035, 0.10, 0.05, wall=0.002)
    f = height_fraction(kp[[0, 4, 1]], vp)
    assert 0.0 < f - 0.5 < 0.002 * math.tan(0.6) / 0.10 * 1.5


def test_vanishing_point_at_infinity_and_in_pixels_agree():
    pts = [[0.0, 10.0], [0.0, 4.0], [0.0, 0.0]]
    assert height_fraction(pts, [0.0, 1.0, 0.0]) == pytest.approx(0.6)
    assert height_fraction(pts, [0.0, 1e12]) == pytest.approx(0.6)


def test_invalid_inputs_raise():
    with pytest.raises(ShapeError, match="points"):
        height_fraction(np.zeros((2, 2)), [0, 1, 0])
    with pytest.raises(ShapeError, match="vanishing_point"):
        height_fraction([[0, 10], [0, 5], [0, 0]], [0, 1, 0, 1])
    with pytest.raises(InputError, match="coincide"):
        height_fraction([[0, 10], [0, 5], [0, 10]], [0, 1, 0])
    with pytest.raises(InputError, match="off the bottom-top line"):
        height_fraction([[0, 100], [40, 50], [0, 0]], [0, 1, 0])
    with pytest.raises(InputError, match="between"):
        height_fraction([[0, 100], [0, 50], [0, 0]], [0, 40])
    with pytest.raises(InputError, match="radius_ratio"):
        height_fraction([[0, 100], [0, 50], [0, 0]], [0, 1, 0], radius_ratio=1.5)
    with pytest.raises(InputError, match="finite"):
        height_fraction([[0, 100], [0, np.nan], [0, 0]], [0, 1, 0])


def test_missing_evidence_gives_none():
    kp, vp, sides = _glass(0.6, 0.0, 0.45, 0.035, 0.035, 0.1, 0.05)
    no_fluid = kp.copy()
    no_fluid[4] = np.nan
    assert image_height_fraction(GlassEvidence(no_fluid, side_points=sides)) is None
    assert image_height_fraction(GlassEvidence(kp)) is None  # no side points
