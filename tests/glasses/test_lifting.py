"""Lifting on exact and noisy projected keypoints of known frustums."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import DTypeError, InputError
from geolevel.glasses.evidence import GlassEvidence
from geolevel.glasses.lifting import LiftOptions, glass_keypoints, glass_pose, lift_glass
from geolevel.glasses.model import outline_points
from geolevel.glasses.result import liquid_volume_std
from geolevel.pose import Plane

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)


def _scene(el=0.5, x=0.02, y=0.45, r0=0.03, r1=0.04, h=0.11, z=0.06, hc=0.3):
    table = Plane([0.0, -math.cos(el), -math.sin(el)], hc)
    T = glass_pose(table, x, y)
    kp = glass_keypoints(CAM, T, r0, r1, h, z)
    rim, base, sides = outline_points(CAM, T, r0, r1, h)
    return table, T, kp, rim, base, sides


@pytest.mark.parametrize("el", [0.35, 0.6, 0.9])
@pytest.mark.parametrize("r0,r1,h", [(0.035, 0.035, 0.09), (0.028, 0.042, 0.13)])
def test_exact_evidence_recovers_the_frustum(el, r0, r1, h):
    table, T, kp, rim, base, sides = _scene(el, r0=r0, r1=r1, h=h, z=0.5 * h)
    est = lift_glass(GlassEvidence(kp, rim_points=rim, base_points=base, side_points=sides), CAM, table)
    assert est.ok, est.reason
    assert est.radius == pytest.approx(r1, abs=1e-6)
    assert est.height == pytest.approx(h, abs=1e-6)
    assert est.taper == pytest.approx(math.atan2(r1 - r0, h), abs=1e-5)
    assert est.contact_height == pytest.approx(0.5 * h, abs=2e-4)
    assert np.allclose(est.camera_from_container, T, atol=1e-6)
    assert np.nanmax(np.abs(est.keypoints - kp)) < 1e-3
    assert est.quantity_status["taper"] == "fitted"
    assert est.quantity_status["wall"] == "assumed"


def test_four_keypoints_leave_the_taper_unidentified_and_say_so():
    table, T, kp, *_ = _scene()
    est = lift_glass(GlassEvidence(kp), CAM, table)
    assert est.ok
    assert est.quantity_status["taper"] == "prior"
    assert "not identifiable" in est.quantity_reason["taper"]
    assert est.diagnostics["taper_unconstrained_std_deg"] > 2.0
    # Without the prior the exact keypoints give the exact taper back.
    assert est.diagnostics["taper_unconstrained_deg"] == pytest.approx(math.degrees(math.atan2(0.01, 0.11)), abs=1e-3)


def test_top_front_is_optional():
    # The start search lifts only the keypoints that are there: without top_front the outlines
    # still give the exact glass, and the three other keypoints alone a rough one.
    table, T, kp, rim, base, sides = _scene()
    kp[1] = np.nan
    est = lift_glass(GlassEvidence(kp, rim_points=rim, base_points=base, side_points=sides), CAM, table)
    assert est.ok, est.reason
    assert est.radius == pytest.approx(0.04, abs=1e-6) and est.height == pytest.approx(0.11, abs=1e-6)
    rough = lift_glass(GlassEvidence(kp), CAM, table)
    assert rough.ok, rough.reason
    assert rough.radius == pytest.approx(0.04, rel=0.05) and rough.height == pytest.approx(0.11, rel=0.05)


def test_noise_gives_small_errors_and_honest_uncertainties():
    rng = np.random.default_rng(0)
    errs = []
    for _ in range(20):
        table, T, kp, rim, base, sides = _scene(el=rng.uniform(0.4, 0.8), x=rng.uniform(-0.1, 0.1), y=rng.uniform(0.35, 0.6))
        noisy = [a + rng.normal(0, 0.7, a.shape) for a in (kp, rim, base, sides)]
        est = lift_glass(GlassEvidence(noisy[0], rim_points=noisy[1], base_points=noisy[2], side_points=noisy[3]), CAM, table)
        assert est.ok, est.reason
        errs.append([abs(est.radius / 0.04 - 1), abs(est.height / 0.11 - 1), abs(est.fill_fraction - (0.06 - 0.007 - 0.0025) / 0.103)])
    med = np.median(errs, axis=0)
    assert med[0] < 0.02 and med[1] < 0.02 and med[2] < 0.02


def test_outliers_are_downweighted():
    table, T, kp, rim, base, sides = _scene()
    rim = rim.copy()
    rim[[3, 9, 20]] += [0, 35.0]  # known outliers
    est = lift_glass(GlassEvidence(kp, rim_points=rim, base_points=base, side_points=sides), CAM, table)
    assert est.ok
    assert est.radius == pytest.approx(0.04, rel=0.01)


def test_ipopt_agrees_with_gauss_newton():
    table, T, kp, rim, base, sides = _scene()
    ev = GlassEvidence(kp, rim_points=rim, base_points=base, side_points=sides)
    a = lift_glass(ev, CAM, table)
    b = lift_glass(ev, CAM, table, LiftOptions(solver="ipopt"))
    assert b.ok and b.radius == pytest.approx(a.radius, rel=1e-4) and b.height == pytest.approx(a.height, rel=1e-4)


def test_bad_inputs_are_statuses():
    table, T, kp, *_ = _scene()
    assert lift_glass(GlassEvidence(kp), CAM, Plane(table.normal, -0.3)).status == "camera_below_plane"
    missing = kp.copy()
    missing[2] = np.nan
    assert lift_glass(GlassEvidence(missing), CAM, table).status == "too_few_keypoints"
    # A glass lying on its side: base-to-rim runs across the image.
    lying = kp.copy()
    lying[1] = kp[0] + [120.0, -5.0]
    assert lift_glass(GlassEvidence(lying), CAM, table).status == "not_upright"
    # A base keypoint above the horizon.
    sky = kp.copy()
    sky[0] = [320.0, 0.0]
    level = Plane([0.0, -1.0, 0.0], 0.3)
    assert lift_glass(GlassEvidence(sky), CAM, level).status == "base_off_plane"
    # Keypoints no tapered cylinder explains (a stemmed glass: rim far wider than the base row suggests).
    odd = kp.copy()
    odd[2] -= [60, 0]
    odd[3] += [60, -80]
    assert lift_glass(GlassEvidence(odd), CAM, table).status in ("model_mismatch", "not_upright")


def test_results_and_helpers():
    table, T, kp, rim, base, sides = _scene()
    est = lift_glass(GlassEvidence(kp, rim_points=rim, base_points=base, side_points=sides), CAM, table)
    c = est.to_container("g")
    assert c.volume(est.liquid_height) == pytest.approx(est.volume)
    assert est.free_volume(0.75) == pytest.approx(c.volume(0.75 * c.max_height()) - est.volume)
    assert est.free_volume(0.0) == 0.0
    assert np.allclose(est.pour_target, T[:3, :3] @ [0, 0, 0.11] + T[:3, 3], atol=1e-6)
    with pytest.raises(InputError, match="target_fraction"):
        est.free_volume(1.5)
    # The volume's std: the fit's (1.5 px keypoint noise), the contact height's and the assumed bottom's.
    assert est.std["bottom"] == LiftOptions().bottom_std
    assert est.std["volume"] == pytest.approx(liquid_volume_std(est, est.std["bottom"], est.std["contact_height"]))
    assert est.std["volume"] > math.pi * c.cavity.r0**2 * est.std["bottom"]


def test_invalid_arguments_raise():
    table, T, kp, *_ = _scene()
    with pytest.raises(DTypeError, match="camera"):
        lift_glass(GlassEvidence(kp), "cam", table)
    with pytest.raises(DTypeError, match="plane"):
        lift_glass(GlassEvidence(kp), CAM, (0, 1, 0))
    with pytest.raises(InputError, match="solver"):
        LiftOptions(solver="lbfgs")
    with pytest.raises(InputError, match="wall"):
        LiftOptions(wall=-1.0)


@pytest.mark.parametrize("kw, match", [({"radius_range": (0, 0.09)}, r"`radius_range` must be \(low, high\) with 0 < low < high"),
                                       ({"radius_range": (-0.01, 0.09)}, "`radius_range` must be .* 0 < low < high"),
                                       ({"radius_range": (0.05, 0.01)}, "`radius_range` must be .* 0 < low < high"),
                                       ({"height_range": (-1, 0.3)}, "`height_range` must be .* 0 < low < high"),
                                       ({"radius_range": (0.01,)}, r"`radius_range` must be a \(low, high\) pair"),
                                       ({"height_range": 0.1}, r"`height_range` must be a \(low, high\) pair"),
                                       ({"radius_range": (0.01, float("inf"))}, "`radius_range` must be finite"),
                                       ({"taper_range": (0.0, 2.0)}, "`taper_range` must be .* -pi/2 < low < high < pi/2"),
                                       ({"taper_prior": -0.5}, "`taper_prior` must be within `taper_range`"),
                                       ({"max_axis_angle": 10}, r"`max_axis_angle` must be in \(0, pi\]"),
                                       ({"meniscus": 0.5}, "`meniscus` must be at most 0.01 m")])
def test_lift_options_ranges_are_validated(kw, match):
    with pytest.raises(InputError, match=match):
        LiftOptions(**kw)


def test_lift_ranges_may_be_lists():
    opt = LiftOptions(radius_range=[0.01, 0.05], max_axis_angle=math.pi, meniscus=0.0)
    assert opt.radius_range == (0.01, 0.05)
