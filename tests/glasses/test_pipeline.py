"""Tests of geolevel.glasses.pipeline: the lifted glass's level from the contact-line estimator."""

import numpy as np
import pytest
from conftest import draw_liquid

from geolevel import Camera
from geolevel.errors import DTypeError, InputError
from geolevel.glasses import result as R
from geolevel.glasses.evidence import GlassEvidence
from geolevel.glasses.lifting import WEAK_LIQUID_CONFIDENCE, glass_keypoints, glass_pose, lift_glass
from geolevel.glasses.model import outline_points
from geolevel.glasses.pipeline import estimate_glass, refine_with_contact_line, relevel_confidence
from geolevel.pose import Plane

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
TABLE = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.3)
R0, R1, HEIGHT = 0.03, 0.04, 0.11


def _lifted(z_contact):
    """A glass lifted from exact keypoints and outline points, and its true pose."""
    T = glass_pose(TABLE, 0.02, 0.45)
    xy = glass_keypoints(CAM, T, R0, R1, HEIGHT, z_contact)
    rim, base, sides = outline_points(CAM, T, R0, R1, HEIGHT)
    est = lift_glass(GlassEvidence(xy, rim_points=rim, base_points=base, side_points=sides), CAM, TABLE)
    assert est.ok, est.reason
    return est, T


def test_the_contact_line_gives_the_level_of_a_drawn_liquid():
    est, _ = _lifted(0.06)
    glass = est.to_container()
    h = 0.045  # above the (assumed) inner bottom of the lifted glass
    img = draw_liquid(CAM, glass, est.camera_from_container, h, np.random.default_rng(3))
    out = refine_with_contact_line(img, CAM, TABLE, est)
    assert out.diagnostics["level_source"] == "contact_line"
    # This drawn glass (5 degrees of taper, step edges moved by the wall's refraction) reads
    # 0.4-0.8 mm high at 30-60 mm, with or without the meniscus and with either top margin;
    # rendered glass containers read 0.04 mm low in median (151 readings, seven sets).
    assert out.liquid_height == pytest.approx(h, abs=0.8e-3)
    assert out.volume == pytest.approx(glass.volume(out.liquid_height))
    assert out.quantity_status["liquid"] in (R.FITTED, R.WEAK)
    # The glass's confidence is the lift's, with the factor of the new level's status.
    assert out.confidence == pytest.approx(relevel_confidence(est.confidence, est.quantity_status["liquid"], out.quantity_status["liquid"]))


def test_a_weak_level_lowers_the_glass_confidence_and_a_sure_one_restores_it():
    assert relevel_confidence(0.8, R.FITTED, R.WEAK) == pytest.approx(0.8 * WEAK_LIQUID_CONFIDENCE)
    assert relevel_confidence(0.8 * WEAK_LIQUID_CONFIDENCE, R.WEAK, R.FITTED) == pytest.approx(0.8)
    assert relevel_confidence(0.8 * WEAK_LIQUID_CONFIDENCE, R.WEAK, R.WEAK) == pytest.approx(0.8 * WEAK_LIQUID_CONFIDENCE)
    assert relevel_confidence(0.8, R.NOT_SEEN, R.NOT_SEEN) == 0.8
    assert relevel_confidence(0.8 * WEAK_LIQUID_CONFIDENCE, R.WEAK, R.NOT_SEEN) == pytest.approx(0.8)


def test_no_line_means_no_level_not_the_keypoints_guess():
    # An empty glass shows no liquid line: the fluid keypoint (some other edge) is not reported.
    est, _ = _lifted(0.06)
    blank = np.full((480, 640, 3), 128, np.uint8)
    out = refine_with_contact_line(blank, CAM, TABLE, est)
    assert out.ok and out.diagnostics["level_source"] == "keypoints"
    assert out.liquid_height is None and out.fill_fraction is None and out.volume is None and out.free_volume() is None
    assert out.quantity_status["liquid"] == R.NOT_SEEN
    assert out.quantity_reason["liquid"].startswith("no liquid line: the contact-line estimator found no level (no_edge")
    assert out.diagnostics["keypoint_liquid_height"] == est.liquid_height
    assert np.all(np.isnan(out.keypoints[4])) and np.all(np.isfinite(out.keypoints[:4]))
    assert "contact_height" not in out.std
    assert out.diagnostics["contact_line"]["status"] == "no_edge"


def test_a_trusted_keypoint_model_keeps_its_level_as_weak():
    est, _ = _lifted(0.06)
    blank = np.full((480, 640, 3), 128, np.uint8)
    out = refine_with_contact_line(blank, CAM, TABLE, est, keep_keypoint_level=True)
    assert out.liquid_height == est.liquid_height
    assert out.quantity_status["liquid"] == R.WEAK
    assert est.quantity_status["liquid"] == R.FITTED and out.confidence == pytest.approx(0.7 * est.confidence)
    assert out.quantity_reason["liquid"].startswith("fluid keypoint only: the contact-line estimator found no level (no_edge")


def test_a_failed_lift_passes_through():
    from geolevel.glasses.result import failure

    bad = failure("no_glass", "nothing there")
    assert refine_with_contact_line(None, CAM, TABLE, bad) is bad


def test_estimate_glass_refuses_an_empty_region():
    blank = np.full((480, 640, 3), 128, np.uint8)
    out = estimate_glass(blank, CAM, TABLE, [200, 100, 150, 250])
    assert out.status == R.NO_GLASS and not out.ok


def test_estimate_glass_bad_input_names_the_parameter():
    blank = np.full((480, 640, 3), 128, np.uint8)
    box = [200, 100, 150, 250]
    with pytest.raises(InputError, match="`image` is 600x440, the camera is 640x480"):
        estimate_glass(blank[:440, :600], CAM, TABLE, box)
    with pytest.raises(DTypeError, match="`plane` must be a geolevel Plane"):
        estimate_glass(blank, CAM, None, box)
    with pytest.raises(DTypeError, match=r"`keypoint_model` must have a predict\(image, bbox\) method, got str"):
        estimate_glass(blank, CAM, TABLE, box, keypoint_model="model.onnx")

    class Wrong:
        def predict(self, image, bbox):
            return np.zeros((5, 2))

    with pytest.raises(DTypeError, match="`keypoint_model.predict` must return a GlassEvidence, got ndarray"):
        estimate_glass(blank, CAM, TABLE, box, keypoint_model=Wrong())
    with pytest.raises(DTypeError, match="`refine_level` must be a bool"):
        estimate_glass(blank, CAM, TABLE, box, refine_level="no")
