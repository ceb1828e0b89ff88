"""Tests of geolevel.glasses.thickness: the wall from the rim's inner edge, the bottom from the solid base's edge."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import draw_liquid

from geolevel import Camera
from geolevel.container import frustum
from geolevel.errors import DTypeError, InputError
from geolevel.glasses import result as R
from geolevel.glasses.evidence import GlassEvidence
from geolevel.glasses.lifting import LiftOptions, glass_keypoints, glass_pose, lift_glass
from geolevel.glasses.model import outline_points
from geolevel.glasses.pipeline import estimate_glass
from geolevel.glasses.result import failure
from geolevel.glasses.thickness import BottomOptions, ThicknessReading, WallOptions, measure_bottom, measure_wall, with_thickness
from geolevel.pose import Plane

CAM = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
TABLE = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.3)
R0, R1, HEIGHT = 0.03, 0.04, 0.11
WALL = LiftOptions.wall


#: Where the glass stands (plane frame, m): 150 px wide at 640x480, seen 29 degrees from above.
AT = (0.0, 0.35)


NO_MENISCUS = LiftOptions(meniscus=0.0)


def _scene(bottom, liquid_h, seed=3, tint=(60, -20, -30), lift=NO_MENISCUS, wall=WALL):
    """A glass lifted from its exact outline (bottom assumed), and an image of its liquid over a ``bottom`` base."""
    T = glass_pose(TABLE, *AT)
    xy = glass_keypoints(CAM, T, R0, R1, HEIGHT, bottom + liquid_h)
    rim, base, sides = outline_points(CAM, T, R0, R1, HEIGHT)
    est = lift_glass(GlassEvidence(xy, rim_points=rim, base_points=base, side_points=sides), CAM, TABLE, lift)
    assert est.ok, est.reason
    glass = frustum("g", bottom_outer_radius=R0, top_outer_radius=R1, height=HEIGHT, wall=wall, bottom=bottom)
    # The liquid's body is tinted down to draw_liquid's lower curve, 0.5 mm above the inner
    # bottom; seen through the wall, that edge reads within 0.2 mm of the bottom itself.
    img = draw_liquid(CAM, glass, T, liquid_h, np.random.default_rng(seed), tint=tint, meniscus=False)
    return est, img


@pytest.mark.parametrize("bottom, tint", [(0.004, (60, -20, -30)), (0.0065, (-60, -50, -40)), (0.0095, (60, -20, -30)),
                                          (0.012, (-60, -50, -40))])
def test_the_edge_of_a_drawn_base_gives_the_bottom(bottom, tint):
    # A red liquid changes hue more than brightness (2.8 grey levels): the colour gradient sees it.
    est, img = _scene(bottom, 0.05, tint=tint)
    reading = measure_bottom(img, CAM, est)
    assert reading.status == R.FITTED, reading.reason
    assert reading.value == pytest.approx(bottom, abs=0.3e-3)
    assert reading.prominence >= BottomOptions.min_prominence
    assert reading.candidates.shape == reading.scores.shape
    new = with_thickness(est, bottom=reading)
    assert new.bottom == reading.value and new.quantity_status["bottom"] == R.FITTED
    # The liquid line stays; the level under it is the measured bottom's.
    assert new.contact_height == est.contact_height
    assert new.liquid_height == pytest.approx(est.contact_height - reading.value)
    assert new.volume == pytest.approx(new.to_container().volume(new.liquid_height))
    assert new.fill_fraction == pytest.approx(new.liquid_height / new.to_container().max_height())
    assert new.std["bottom"] == BottomOptions.fitted_std


def test_a_blank_image_keeps_the_assumed_bottom_with_a_reason():
    est, _ = _scene(0.008, 0.05)
    reading = measure_bottom(np.full((480, 640, 3), 128, np.uint8), CAM, est)
    assert reading.status == R.ASSUMED and reading.value is None and reading.reason
    new = with_thickness(est, bottom=reading)
    assert new.bottom == est.bottom and new.liquid_height == est.liquid_height
    assert new.diagnostics["bottom"]["status"] == R.ASSUMED


def test_the_search_stops_below_the_liquid_line():
    # A line 4 mm up leaves less than the 3 mm margin above the 3 mm lowest bottom (the lift
    # finds lines from its assumed bottom up: assume a thin one).
    est, img = _scene(0.002, 0.002, lift=LiftOptions(meniscus=0.0, bottom=0.002))
    reading = measure_bottom(img, CAM, est)
    assert reading.status == R.ASSUMED and "the liquid line (4.0 mm up) leaves fewer than" in reading.reason
    # Within the range that is left, the liquid line's own edge is not taken for the bottom.
    est, img = _scene(0.005, 0.010)
    reading = measure_bottom(img, CAM, est)
    assert reading.candidates.max() <= est.contact_height - BottomOptions.liquid_margin + 1e-9
    assert reading.status == R.FITTED and reading.value == pytest.approx(0.005, abs=0.3e-3)


def test_a_failed_estimate_has_nothing_to_measure():
    est = failure(R.NO_GLASS, "none")
    reading = measure_bottom(np.zeros((480, 640, 3), np.uint8), CAM, est)
    assert reading.status == R.ASSUMED and "no_glass" in reading.reason
    assert with_thickness(est, bottom=reading).status == R.NO_GLASS


class _ExactOutline:
    """A keypoint model (the `estimate_glass` interface) that sees the glass's exact outline."""

    def __init__(self, z_contact):
        T = glass_pose(TABLE, *AT)
        rim, base, sides = outline_points(CAM, T, R0, R1, HEIGHT)
        self.evidence = GlassEvidence(glass_keypoints(CAM, T, R0, R1, HEIGHT, z_contact), rim_points=rim, base_points=base,
                                      side_points=sides, score=1.0)

    def predict(self, image, bbox):
        return self.evidence


def test_estimate_glass_reads_the_bottom_unless_told_not_to():
    bottom, liquid_h = 0.0095, 0.05
    _, img = _scene(bottom, liquid_h)
    model, lift = _ExactOutline(bottom + liquid_h), LiftOptions(meniscus=0.0)
    on = estimate_glass(img, CAM, TABLE, [200, 100, 200, 300], keypoint_model=model, lift_options=lift, refine_level=False)
    off = estimate_glass(img, CAM, TABLE, [200, 100, 200, 300], keypoint_model=model, lift_options=lift, refine_level=False,
                         read_thickness=False)
    assert on.quantity_status["bottom"] == R.FITTED and on.bottom == pytest.approx(bottom, abs=0.3e-3)
    assert on.diagnostics["thickness_ms"] > 0
    assert off.quantity_status["bottom"] == R.ASSUMED and off.bottom == LiftOptions.bottom and "bottom" not in off.diagnostics
    assert on.liquid_height == pytest.approx(off.liquid_height + off.bottom - on.bottom)
    # A 3 mm wall, its rim's ring in the image too: the wall is measured first, the bottom with it.
    _, img3 = _scene(bottom, liquid_h, wall=0.003)
    both = estimate_glass(_rim_ring(on, 0.003, image=img3), CAM, TABLE, [200, 100, 200, 300], keypoint_model=model, lift_options=lift,
                          refine_level=False)
    assert both.quantity_status["wall"] == R.FITTED and both.wall == pytest.approx(0.003 / np.sqrt(1 + np.tan(both.taper) ** 2), abs=0.15e-3)
    assert both.quantity_status["bottom"] == R.FITTED and both.bottom == pytest.approx(bottom, abs=0.3e-3)
    assert both.volume < on.volume  # a thicker wall than the assumed 2 mm holds less
    with pytest.raises(DTypeError, match="`bottom_options`"):
        estimate_glass(img, CAM, TABLE, [200, 100, 200, 300], keypoint_model=model, bottom_options="thin")


def test_bad_input_names_the_parameter():
    est, img = _scene(0.008, 0.05)
    with pytest.raises(InputError, match="`image` is 320x240"):
        measure_bottom(img[::2, ::2], CAM, est)
    with pytest.raises(DTypeError, match="`estimate`"):
        measure_bottom(img, CAM, "glass")
    with pytest.raises(DTypeError, match="`camera`"):
        measure_bottom(img, None, est)
    with pytest.raises(DTypeError, match="`bottom` must be a ThicknessReading"):
        with_thickness(est, bottom=0.008)
    with pytest.raises(InputError, match="`search_range`"):
        BottomOptions(search_range=(0.01, 0.005))
    with pytest.raises(InputError, match="`search_range`"):
        BottomOptions(search_range=0.01)
    with pytest.raises(InputError, match="`min_points`"):
        BottomOptions(min_points=2)
    with pytest.raises(InputError, match="`step`"):
        BottomOptions(step=-1e-3)
    with pytest.raises(DTypeError, match="`options`"):
        measure_bottom(img, CAM, est, options={"step": 1e-3})


def test_a_reading_is_a_value_with_defaults():
    r = ThicknessReading(R.ASSUMED, "why")
    assert not r.fitted and r.value is None and r.candidates.shape == (0,)
    assert replace(r, status=R.FITTED, value=0.007).fitted


def _rim_ring(est, wall_across, seed=5, image=None):
    """A textured image (or ``image``) with the glass's rim top drawn: the ring from the outer radius in by ``wall_across`` (m)."""
    import cv2

    from geolevel.transforms import apply

    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.integers(90, 150, size=(480, 640, 3)).astype(np.float32), (0, 0), 2.0) if image is None \
        else image.astype(np.float32)
    a = np.linspace(0, 2 * np.pi, 360, endpoint=False)

    def ring(r):
        # Drawn 8x finer and averaged down: the pixel (x, y) covers the fine pixels around 8x + 3.5.
        P = np.stack([r * np.cos(a), r * np.sin(a), np.full_like(a, est.height)], axis=1)
        return np.round((CAM.project(apply(est.camera_from_container, P)) * 8 + 3.5) * 16).astype(np.int32)

    fine = np.zeros((480 * 8, 640 * 8), np.float32)
    cv2.fillPoly(fine, [ring(est.radius)], 1.0, shift=4)
    cv2.fillPoly(fine, [ring(est.radius - wall_across)], 0.0, shift=4)
    mask = cv2.resize(fine, (640, 480), interpolation=cv2.INTER_AREA)
    img = img + mask[..., None] * np.float32([70, 70, 70])
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("wall_across, low, high", [(0.0012, 0.0, 0.4e-3), (0.0018, -0.15e-3, 0.15e-3), (0.0025, -0.15e-3, 0.15e-3),
                                                     (0.004, -0.15e-3, 0.15e-3)])
def test_the_rim_ring_gives_the_wall(wall_across, low, high):
    # The ring is seen 1.5 px per mm wide here: at 1.2 mm (1.8 px) its two edges blur together
    # and the inner one reads up to 0.4 mm further in (WallOptions says so).
    est, _ = _scene(0.007, 0.05)
    reading = measure_wall(_rim_ring(est, wall_across), CAM, est)
    assert reading.status == R.FITTED, reading.reason
    # Measured across the rim, given normal to the tapered wall (as frustum() takes it).
    normal = wall_across / np.sqrt(1 + np.tan(est.taper) ** 2)
    assert normal + low <= reading.value <= normal + high
    assert reading.std == WallOptions.fitted_std
    new = with_thickness(est, wall=reading)
    assert new.wall == reading.value and new.quantity_status["wall"] == R.FITTED and new.bottom == est.bottom
    # A thinner wall holds more under the same line.
    assert new.liquid_height == pytest.approx(est.liquid_height)
    assert (new.volume > est.volume) == (reading.value < est.wall)
    assert new.capacity == pytest.approx(new.to_container().volume(new.to_container().max_height()))


def test_the_wall_stays_assumed_when_the_rim_is_not_seen():
    est, img = _scene(0.007, 0.05)
    # The drawn liquid has no rim ring: no edge stands out, or the strongest is the outer one.
    reading = measure_wall(img, CAM, est)
    assert reading.status == R.ASSUMED and reading.value is None and reading.reason
    # From below the rim, its top is not seen at all.
    from geolevel.transforms import invert, look_at

    low = replace(est, camera_from_container=invert(look_at([0.0, -0.4, 0.05], [0.0, 0.0, 0.05])))
    reading = measure_wall(img, CAM, low)
    assert reading.status == R.ASSUMED and "not above the rim" in reading.reason
    # Just above it, the top is a sliver: 0.4 m away and 3 cm above (4.3 degrees).
    grazing = replace(est, camera_from_container=invert(look_at([0.0, -0.4, est.height + 0.03], [0.0, 0.0, est.height])))
    reading = measure_wall(img, CAM, grazing)
    assert reading.status == R.ASSUMED and "sliver" in reading.reason


def test_wall_options_are_checked():
    with pytest.raises(InputError, match="`arc`"):
        WallOptions(arc=(2.0, 1.0))
    with pytest.raises(InputError, match="`min_elevation`"):
        WallOptions(min_elevation=2.0)
    with pytest.raises(InputError, match="`arc`"):
        WallOptions(arc=45.0)
    with pytest.raises(InputError, match="`search_range`"):
        WallOptions(search_range=(0.004, 0.001))
    with pytest.raises(InputError, match="`samples`"):
        WallOptions(samples=4)
    with pytest.raises(DTypeError, match="`wall` must be a ThicknessReading"):
        with_thickness(_scene(0.007, 0.05)[0], wall="thin")


def test_candidates_outside_the_image_do_not_make_a_peak_stand_out():
    # The glass's base below the image's bottom: a cut camera sees no inner bottom in noise.
    est, img = _scene(0.008, 0.05)
    rng = np.random.default_rng(0)
    for rows in (376, 380, 384):
        cut = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, rows)
        reading = measure_bottom(rng.integers(100, 140, (rows, 640, 3)).astype(np.uint8), cut, est)
        assert reading.status == R.ASSUMED and np.isfinite(reading.prominence) or "fewer than" in reading.reason, reading


def test_many_points_and_candidates_within_the_limits():
    est, _ = _scene(0.007, 0.05)
    img = _rim_ring(est, 0.0025)
    fine = measure_wall(img, CAM, est, WallOptions(samples=4096, step=2e-5))   # 104,000 points, one remap each
    assert fine.status == R.FITTED and fine.value == pytest.approx(measure_wall(img, CAM, est).value, abs=0.1e-3)
    with pytest.raises(InputError, match="more than 2000"):
        WallOptions(step=1e-6)
    with pytest.raises(InputError, match="`samples` must be at most"):
        WallOptions(samples=10_000)


def test_an_estimate_without_a_finite_glass_is_named():
    est, img = _scene(0.007, 0.05)
    with pytest.raises(InputError, match="`estimate.radius` must be a positive"):
        measure_wall(img, CAM, replace(est, radius=float("nan")))
    with pytest.raises(InputError, match="`estimate.camera_from_container` must be a finite"):
        measure_bottom(img, CAM, replace(est, camera_from_container=np.full((4, 4), np.nan)))
    with pytest.raises(InputError, match="`estimate.contact_height` must be finite"):
        measure_bottom(img, CAM, replace(est, contact_height=float("nan")))
    with pytest.raises(InputError, match="`wall` is fitted but its value"):
        with_thickness(est, wall=ThicknessReading(R.FITTED, "seen", value=None))


def test_a_wall_the_glass_cannot_hold_is_not_applied():
    # A flared glass on a 4.7 mm base: 7 mm up, where its inner bottom is, a 9 mm wall leaves nothing inside.
    est, _ = _scene(0.007, 0.05)
    flared = replace(est, bottom_radius=0.0047)
    new = with_thickness(flared, wall=ThicknessReading(R.FITTED, "seen", value=0.009, std=0.0003))
    assert new.wall == flared.wall and new.volume == flared.volume
    assert new.diagnostics["wall"]["status"] == R.ASSUMED and "cannot hold" in new.diagnostics["wall"]["reason"]


def test_a_measured_wall_is_lifted_again_so_the_line_meets_its_inner_radius():
    bottom, liquid_h = 0.007, 0.05
    model, lift = _ExactOutline(bottom + liquid_h), LiftOptions(meniscus=0.0)
    _, img = _scene(bottom, liquid_h, wall=0.0035)
    on = estimate_glass(_rim_ring(_scene(bottom, liquid_h)[0], 0.0035, image=img), CAM, TABLE, [200, 100, 200, 300],
                        keypoint_model=model, lift_options=lift, refine_level=False, read_thickness=True)
    assert on.quantity_status["wall"] == R.FITTED
    direct = lift_glass(model.evidence, CAM, TABLE, LiftOptions(meniscus=0.0, wall=on.wall))
    assert on.contact_height == pytest.approx(direct.contact_height, abs=1e-9)
    assert "measured" in on.quantity_reason["liquid"] or on.quantity_status["bottom"] == R.ASSUMED
