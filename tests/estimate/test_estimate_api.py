"""Tests of geolevel.estimate: accuracy on images drawn from known geometry, statuses, bad input."""

import numpy as np
import pytest
from conftest import draw_liquid

from geolevel import Camera
from geolevel.container import cylinder
from geolevel.errors import DTypeError, InputError
from geolevel.estimate import BezierOptions, EstimatorOptions, estimate_level, estimate_levels
from geolevel.transforms import invert, look_at

CAM = Camera.from_intrinsics(700, 700, 319.5, 239.5, 640, 480)


def _beaker(material="polystyrene"):
    return cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003, extra={"material": material})


def _pose(elev_deg=25.0, dist=0.35, target_z=0.045):
    e = np.radians(elev_deg)
    return invert(look_at([0.0, -dist * np.cos(e), target_z + dist * np.sin(e)], [0.0, 0.0, target_z]))


def _liquid_image(container, T, h, rng, tint=(60, -20, -30), draw_meniscus=True):
    return draw_liquid(CAM, container, T, h, rng, tint=tint, meniscus=draw_meniscus)


@pytest.mark.parametrize("h", [0.02, 0.045, 0.07])
@pytest.mark.parametrize("elev", [12.0, 35.0])
def test_level_recovered_from_drawn_liquid(h, elev):
    c = _beaker()
    T = _pose(elev)
    img = _liquid_image(c, T, h, np.random.default_rng(int(h * 1e4)))
    est = estimate_level(img, CAM, c, T)
    assert est.ok, est.reason
    assert abs(est.height - h) < 0.4e-3
    assert est.volume == pytest.approx(c.volume(est.height))
    assert 0 < est.fill_fraction < 1
    assert est.contact_line.shape[1] == 2 and len(est.contact_line) > 10
    assert np.all(np.diff(est.contact_line[:, 0]) > 0)  # left to right
    assert 0.0 <= est.confidence <= 1.0


def test_meniscus_on_glass_is_modelled():
    # Glass: the line seen is the meniscus, 2.125 mm above the flat level (physics.meniscus_seen).
    c = _beaker("glass")
    T = _pose(25.0)
    img = _liquid_image(c, T, 0.04, np.random.default_rng(1), draw_meniscus=False)  # a line at 40 mm...
    est = estimate_level(img, CAM, c, T)
    assert est.ok and est.height == pytest.approx(0.04 - 2.125e-3, abs=0.4e-3)  # ...read as its meniscus
    flat = estimate_level(img, CAM, c, T, options=EstimatorOptions(meniscus=False))
    assert flat.height == pytest.approx(0.04, abs=0.4e-3)


def test_bezier_and_second_estimate_agree():
    c = _beaker()
    T = _pose(30.0)
    # A strongly tinted liquid: its edge dominates the texture, so edge points are clean.
    est = estimate_level(_liquid_image(c, T, 0.05, np.random.default_rng(2), tint=(100, -50, -60)), CAM, c, T)
    assert est.bezier is not None and est.bezier.shape == (4, 2)
    assert est.curve_agreement_px < 1.5
    assert est.height_from_bezier == pytest.approx(est.height, abs=1.5e-3)


def test_without_the_bezier_the_level_is_the_same():
    c = _beaker()
    T = _pose(30.0)
    img = _liquid_image(c, T, 0.05, np.random.default_rng(2), tint=(100, -50, -60))
    full, lean = estimate_level(img, CAM, c, T), estimate_level(img, CAM, c, T, options=EstimatorOptions(bezier=None))
    assert lean.ok and lean.height == full.height and lean.confidence == full.confidence
    np.testing.assert_array_equal(lean.contact_line, full.contact_line)
    assert lean.bezier is None and lean.height_from_bezier is None and lean.curve_agreement_px is None


def test_blank_image_gives_no_estimate_with_reason():
    c = _beaker()
    est = estimate_level(np.full((480, 640, 3), 128, np.uint8), CAM, c, _pose())
    assert not est and est.status == "no_edge" and est.height is None and est.reason


def test_behind_camera_and_out_of_view():
    c = _beaker()
    T = _pose()
    behind = T.copy()
    behind[:3, 3] = -behind[:3, 3]
    assert estimate_level(np.zeros((480, 640, 3), np.uint8), CAM, c, behind).status in ("behind_camera", "out_of_view")
    aside = T.copy()
    aside[0, 3] += 5.0
    assert estimate_level(np.zeros((480, 640, 3), np.uint8), CAM, c, aside).status == "out_of_view"


def test_tiny_region_is_reported():
    c = _beaker()
    far = _pose(dist=40.0)
    est = estimate_level(np.zeros((480, 640, 3), np.uint8), CAM, c, far)
    assert est.status in ("too_small", "occluded") and "pixels" in est.reason


def test_camera_inside_container_is_an_error():
    c = _beaker()
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, -0.05]  # camera at the container's mid-height, on its axis
    with pytest.raises(InputError, match=r"inside the container \(0.05 m away; translations are metres"):
        estimate_level(np.zeros((480, 640, 3), np.uint8), CAM, c, T)


def test_bad_image_inputs():
    c = _beaker()
    with pytest.raises(DTypeError, match="image"):
        estimate_level(np.zeros((480, 640, 3), np.int32), CAM, c, _pose())
    with pytest.raises(InputError, match="image"):
        estimate_level(np.zeros((240, 320, 3), np.uint8), CAM, c, _pose())
    with pytest.raises(DTypeError, match="image"):
        estimate_level([[0]], CAM, c, _pose())


def test_bad_pose_and_types():
    c = _beaker()
    img = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(InputError, match="camera_from_container"):
        estimate_level(img, CAM, c, np.diag([2.0, 1, 1, 1]))
    with pytest.raises(DTypeError, match="camera"):
        estimate_level(img, "cam", c, _pose())
    with pytest.raises(DTypeError, match="container"):
        estimate_level(img, CAM, "beaker", _pose())
    with pytest.raises(InputError, match="up_in_camera"):
        estimate_level(img, CAM, c, _pose(), up_in_camera=[0, 0, 0])


def test_options_validation():
    with pytest.raises(InputError, match="height_step"):
        EstimatorOptions(height_step=0.0)
    with pytest.raises(InputError, match="generators"):
        EstimatorOptions(generators=2)


@pytest.mark.parametrize("kw, match", [({"background_agreement": 0.0}, "background_agreement"),
                                       ({"background_agreement": "0.5"}, "background_agreement"),
                                       ({"background_px": -1}, "background_px"), ({"background_px": True}, "background_px"),
                                       ({"background_px": 2.5}, "background_px"), ({"structure_px": 1e6}, "structure_px"),
                                       ({"structure_px": "2"}, "structure_px"), ({"both_halves": "no"}, "both_halves"),
                                       ({"rectify": 1}, "rectify"), ({"back_weight": -0.1}, "back_weight"),
                                       ({"min_points": 0}, "min_points")])
def test_option_errors_name_the_option(kw, match):
    with pytest.raises((InputError, DTypeError), match=match):
        EstimatorOptions(**kw)


@pytest.mark.parametrize("kw, err, match", [({"search_px": -4}, InputError, "`search_px` must be 0.5 to 50 px, got -4"),
                                            ({"search_px": 0}, InputError, "`search_px` must be 0.5 to 50"),
                                            ({"search_px": 1e6}, InputError, "`search_px` must be 0.5 to 50"),
                                            ({"search_px": "4"}, DTypeError, "`search_px` must be a real number"),
                                            ({"search_px": float("nan")}, InputError, "`search_px` must be finite"),
                                            ({"threshold_px": 0.0}, InputError, "`threshold_px` must be > 0"),
                                            ({"max_trials": 2.5}, DTypeError, "`max_trials` must be an integer"),
                                            ({"max_trials": 0}, InputError, "`max_trials` must be >= 1"),
                                            ({"max_trials": -5}, InputError, "`max_trials` must be >= 1")])
def test_bezier_options_are_validated(kw, err, match):
    with pytest.raises(err, match=match):
        BezierOptions(**kw)


def test_bezier_must_be_bezier_options():
    assert EstimatorOptions(bezier=BezierOptions(search_px=0.5, max_trials=1)).bezier.search_px == 0.5
    with pytest.raises(DTypeError, match="`bezier` must be a BezierOptions or None, got str"):
        EstimatorOptions(bezier="x")


def test_numpy_scalars_are_options_too():
    opt = EstimatorOptions(background_px=np.int64(12), both_halves=np.bool_(False), structure_px=np.float32(2.0))
    assert opt.background_px == 12 and not opt.both_halves


def test_a_faint_liquid_is_refused_rather_than_misread():
    # A tint of a few Delta E against a textured background: the level does not stand out of
    # the profile, and the estimator says so instead of picking a texture edge.
    c = _beaker()
    T = _pose(25.0)
    for seed in range(3):
        img = draw_liquid(CAM, c, T, 0.05, np.random.default_rng(seed), tint=(4, -1.5, -2))
        est = estimate_level(img, CAM, c, T)
        assert (not est.ok and est.status == "no_edge" and "stands out" in est.reason) or abs(est.height - 0.05) < 1e-3


def test_estimate_levels_orders_and_occludes():
    c = _beaker()
    T_near = _pose(25.0, dist=0.35)
    T_far = T_near.copy()
    T_far[2, 3] += 0.15  # straight behind along the optical axis
    img = _liquid_image(c, T_near, 0.04, np.random.default_rng(3))
    near, far = estimate_levels(img, CAM, [(c, T_near), (c, T_far)])
    assert near.ok and abs(near.height - 0.04) < 0.4e-3
    assert far.status in ("occluded", "too_small", "no_edge", "ok")
    assert far.status != "ok" or far.confidence < 0.5


def test_estimate_levels_names_a_bad_placement():
    img = np.zeros((CAM.height, CAM.width, 3), np.uint8)
    with pytest.raises(DTypeError, match=r"`placements\[0\]` must be a \(Container, camera_from_container\) pair, got tuple of 1"):
        estimate_levels(img, CAM, [(_beaker(),)])
    with pytest.raises(DTypeError, match="`placements` must be a sequence of"):
        estimate_levels(img, CAM, None)


def test_height_range_bounds_the_choice_only():
    rng = np.random.default_rng(7)
    c, T = _beaker(), _pose()
    img = _liquid_image(c, T, 0.04, rng)
    free = estimate_level(img, CAM, c, T)
    around = estimate_level(img, CAM, c, T, options=EstimatorOptions(height_range=(0.03, 0.05)))
    assert free.ok and around.ok
    assert around.height == pytest.approx(free.height, abs=1e-6)
    away = estimate_level(img, CAM, c, T, options=EstimatorOptions(height_range=(0.055, 0.08)))
    assert not away.ok or 0.055 - 1e-9 <= away.height <= 0.08 + 1e-9
    none = estimate_level(img, CAM, c, T, options=EstimatorOptions(height_range=(0.2, 0.3)))
    assert none.status == "no_edge" and "`height_range` 200.0-300.0 mm leaves no level" in none.reason


@pytest.mark.parametrize("rng_value, match", [((0.05, 0.01), "low < high"), ((-0.01, 0.02), "low < high"),
                                              (("a", 0.02), r"\(low, high\)"), ((0.01,), r"\(low, high\)")])
def test_height_range_validation(rng_value, match):
    with pytest.raises(InputError, match=match):
        EstimatorOptions(height_range=rng_value)


def test_a_mesh_container_is_read_like_its_parametric_twin():
    # Mesh entries (CAD files) have no generators: their wall normals come from the sections.
    from geolevel.container import from_mesh

    c = _beaker()
    mesh = from_mesh("m", *c.outer_mesh(64), *c.cavity_mesh(64), extra={"material": "polystyrene"})
    T = _pose(25.0)
    img = _liquid_image(c, T, 0.04, np.random.default_rng(0))
    est = estimate_level(img, CAM, mesh, T)
    assert est.ok, est.reason
    assert abs(est.height - 0.04) < 1.0e-3


def test_a_uint16_image_is_read_like_its_uint8_copy():
    c = _beaker()
    T = _pose(25.0)
    img = _liquid_image(c, T, 0.04, np.random.default_rng(1))
    a, b = estimate_level(img, CAM, c, T), estimate_level(img.astype(np.uint16) * 257, CAM, c, T)
    assert a.ok and b.ok and abs(a.height - b.height) < 1e-4


def test_outlines_with_nan_are_an_error_naming_them():
    c = _beaker()
    T = _pose(25.0)
    img = np.full((480, 640, 3), 128, np.uint8)
    with pytest.raises(InputError, match=r"occluders\[0\]"):
        estimate_level(img, CAM, c, T, occluders=[np.array([[0.0, 0.0], [np.nan, 5.0], [5.0, 5.0]])])


def test_a_prepared_container_reads_each_frame_as_estimate_level_does():
    from geolevel.estimate import prepare_level, read_level

    c = _beaker()
    T = _pose(25.0)
    prep = prepare_level(CAM, c, T)
    for h, seed in ((0.03, 0), (0.06, 1)):  # the same container filling up, seen twice
        img = _liquid_image(c, T, h, np.random.default_rng(seed))
        a, b = read_level(img, prep), estimate_level(img, CAM, c, T)
        assert a.ok and a.height == b.height and a.confidence == b.confidence
        np.testing.assert_array_equal(a.contact_line, b.contact_line)


def test_prepare_failures_pass_through_and_bad_reads_are_errors():
    from geolevel.estimate import prepare_level, read_level

    c = _beaker()
    behind = np.eye(4)
    behind[2, 3] = -1.0
    prep = prepare_level(CAM, c, behind)
    assert prep.status == "behind_camera" and read_level(np.zeros((480, 640, 3), np.uint8), prep) is prep
    ok = prepare_level(CAM, c, _pose(25.0))
    with pytest.raises(InputError, match="the camera is 640x480"):
        read_level(np.zeros((240, 320, 3), np.uint8), ok)
    with pytest.raises(DTypeError, match="prepare_level"):
        read_level(np.zeros((480, 640, 3), np.uint8), "not prepared")


def test_no_line_says_what_the_inside_looks_like():
    c = _beaker()
    T = _pose(25.0)
    blank = np.full((480, 640, 3), 128, np.uint8)
    est = estimate_level(blank, CAM, c, T)
    assert est.status == "no_edge" and "looks like the background beside it" in est.reason
    assert est.diagnostics["inside_delta_e"] == pytest.approx(0.0, abs=0.5)


def test_a_refused_level_names_its_best_candidate(monkeypatch):
    import geolevel.estimate.api as api

    c, T, h = _beaker(), _pose(25.0), 0.045
    img = _liquid_image(c, T, h, np.random.default_rng(7))
    monkeypatch.setattr(api, "_MIN_SNR", 1e9)  # no level stands out that much
    est = estimate_level(img, CAM, c, T)
    assert est.status == "no_edge" and est.height is None
    assert est.diagnostics["candidate_height"] == pytest.approx(h, abs=1e-3)
    assert 0 <= est.diagnostics["candidate_peak_ratio"] < 0.5
    assert "the best level, 45 mm, is not taken" in est.reason
    blank = estimate_level(np.full((480, 640, 3), 128, np.uint8), CAM, c, T)
    assert "candidate_height" not in blank.diagnostics and "best level" not in blank.reason


def test_a_lying_flask_line_covers_its_whole_front():
    # Lying flat (up is its +y), a thin layer meets the long front face, the end walls and the
    # back face; the loop's first generators fall on the front face, so its front-facing points
    # wrap around the loop's end. The line must still be the whole front arc, left to right.
    from geolevel.container import box

    flask = box("flask", width=0.045, depth=0.022, height=0.059, wall=0.001, bottom=0.001, closed=True)
    up = np.array([0.0, 1.0, 0.0])
    W = np.eye(4)  # world_from_container: its +y up, its bottom end wall (z = 0) toward the camera
    W[:3, :3] = np.array([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    W[:3, 3] = [0.0, 0.0, 0.011]
    e = np.radians(35.0)
    T = invert(look_at([0.02, -0.25 * np.cos(e), 0.25 * np.sin(e)], [0.0, 0.03, 0.01])) @ W
    h = 0.004
    img = draw_liquid(CAM, flask, T, h, np.random.default_rng(3), up_in_container=up)
    est = estimate_level(img, CAM, flask, T, up_in_camera=T[:3, :3] @ up)
    assert est.ok, est.reason
    assert abs(est.height - h) < 0.5e-3
    line = est.contact_line
    assert len(line) >= 10
    assert np.all(np.diff(line[:, 0]) > 0)
    # It spans the front of the seen level (all but a face seen at a grazing angle).
    from geolevel.projection import contact_line_in_image

    ref = contact_line_in_image(CAM, T, flask, h, up_in_camera=T[:3, :3] @ up, n=256).xy
    assert np.ptp(line[:, 0]) > 0.9 * np.ptp(ref[:, 0])


def test_an_up_that_spills_everything_says_how_far_it_is_from_the_axis():
    c, T = _beaker(), _pose()
    img = np.zeros((CAM.height, CAM.width, 3), np.uint8)
    est = estimate_level(img, CAM, c, T, up_in_camera=-T[:3, 2])
    assert est.status == "no_edge" and "up is 180 degrees from its axis" in est.reason and "up_in_camera" in est.reason


# ---- level_from_line: the DTLD method, with the wall's refraction ---------------------------


@pytest.mark.parametrize("elev", [0.0, 20.0, 40.0, 60.0])
@pytest.mark.parametrize("h", [0.015, 0.05])
def test_level_from_line_reads_the_seen_line_at_its_height(elev, h):
    from geolevel.estimate import level_from_line
    from geolevel.synth.groundtruth import seen_contact_line

    c = _beaker("glass")
    T = _pose(elev, target_z=0.003 + h)
    seen, pinhole = seen_contact_line(CAM, T, c, c.contact_curve(h, n=128), wall_ior=1.5)
    # The line as the camera sees it (Snell at the outer wall, solved exactly) reads its height.
    assert level_from_line(CAM, T, c, seen) == pytest.approx(h, abs=2e-6)
    # Straight rays through the seen line meet the inner wall low, by what the glass bends:
    # nothing when level with it; from above, at least the 2 (tan a - tan g) mm of the line's
    # middle point, more at its sides, where the wall is met obliquely (4.8 mm at 60 degrees).
    straight = level_from_line(CAM, T, c, seen, refraction=False)
    a = np.radians(elev)
    drop = 0.002 * (np.tan(a) - np.tan(np.arcsin(np.sin(a) / 1.5)))
    if elev == 0:
        assert straight == pytest.approx(h, abs=1e-9)
    else:
        assert drop < h - straight < 3 * drop
    # A meniscus lift is subtracted as given.
    assert level_from_line(CAM, T, c, seen, meniscus=0.001) == pytest.approx(h - 0.001, abs=2e-6)
    assert len(pinhole) >= len(seen)


def test_a_mesh_container_with_its_wall_is_seen_through_the_wall_like_a_cylinder():
    from geolevel.container import from_mesh
    from geolevel.estimate import level_from_line
    from geolevel.estimate.hypotheses import project_curves

    c = _beaker("glass")
    vo, fo = c.outer_mesh(256)
    vi, fi = c.cavity_mesh(256)
    T, opt = _pose(45.0), EstimatorOptions(meniscus=False)
    for extra, off in (({"material": "glass", "wall": 2.0}, 0.1e-3), ({"material": "glass"}, None)):
        m = from_mesh("b", vo, fo, vi, fi, extra=extra)
        seen = project_curves(CAM, T, m, [0.04], [0, 0, 1], opt)
        h = level_from_line(CAM, T, m, seen.xy[0][seen.front[0]])
        if off is not None:  # the forward model and the exact read-back agree, as for the cylinder
            assert h == pytest.approx(0.04, abs=off)
        else:  # no wall given: the hypotheses are drawn unbent, and read back through glass high
            assert h - 0.04 > 1e-3


def test_level_from_line_bad_refraction_flag_and_too_few_points():
    from geolevel.estimate import level_from_line

    c, T = _beaker("glass"), _pose(30.0)
    line = np.array([[300.0, 300.0], [320.0, 301.0], [340.0, 300.0], [360.0, 299.0]])
    with pytest.raises(DTypeError, match="`refraction`"):
        level_from_line(CAM, T, c, line, refraction="yes")
    assert level_from_line(CAM, T, c, np.array([[5.0, 5.0]] * 6)) is None  # rays that miss the container


def test_level_from_line_refuses_what_holds_no_level():
    from geolevel.estimate import level_from_line

    c, T = _beaker("glass"), _pose(30.0)
    line = np.array([[300.0, 300.0], [320.0, 301.0], [340.0, 300.0], [360.0, 299.0]])
    with pytest.raises(InputError, match="180 degrees from the container's axis: in this orientation it holds no liquid"):
        level_from_line(CAM, T, c, line, up_in_camera=-T[:3, 2])   # upside down: it was read as 0 mm
    for bad, err, match in [(float("nan"), InputError, "`meniscus` must be finite"), (-1e-3, InputError, "`meniscus` must be >= 0"),
                            (2.0, InputError, r"`meniscus` 2000 mm is not below the brim \(92.0 mm"),
                            ("1", DTypeError, "`meniscus` must be a real number")]:
        with pytest.raises(err, match=match):
            level_from_line(CAM, T, c, line, meniscus=bad)
    with pytest.raises(DTypeError, match="`camera` must be a geolevel Camera, got str"):
        level_from_line("cam", T, c, line)
    with pytest.raises(DTypeError, match="`container` must be a geolevel Container, got str"):
        level_from_line(CAM, T, "beaker-250ml", line)


@pytest.mark.parametrize("kw, match", [
    ({"height_step": 1e-9}, r"`height_step` must be at least 0.01 mm \(m in the library"),
    ({"fine_step": 1e-9}, "`fine_step` must be at least 0.01 mm"),
    ({"fine_step": 2e-3}, r"`fine_step` \(0.002 m\) must be at most `height_step` \(0.001 m\)"),
    ({"min_points": 100}, r"`min_points` \(100\) must be at most `generators` \(64\)"),
])
def test_steps_and_counts_that_cannot_work_are_refused(kw, match):
    with pytest.raises(InputError, match=match):
        EstimatorOptions(**kw)


def test_margins_that_leave_no_level_say_so():
    est = estimate_level(np.full((480, 640, 3), 128, np.uint8), CAM, _beaker(), _pose(), options=EstimatorOptions(end_margin=0.2))
    assert est.status == "no_edge"   # it said "occluded"
    assert "`end_margin` 200 mm and `top_margin` 1.5 mm, with levels every 1 mm (`height_step`), leave no level" in est.reason


def test_estimate_levels_checks_the_camera_first():
    with pytest.raises(DTypeError, match="`camera` must be a geolevel Camera, got str"):
        estimate_levels(np.zeros((480, 640, 3), np.uint8), "cam", [(_beaker(), _pose())])


def test_an_occluder_far_outside_the_image_still_hides_what_it_covers():
    from geolevel.estimate import prepare_level

    big = np.array([[-3e8, -3e8], [3e8, -3e8], [3e8, 3e8], [-3e8, 3e8]])   # past int32 once in 1/16 px
    assert prepare_level(CAM, _beaker(), _pose(), occluders=[big]).status == "occluded"
