"""Tests of geolevel.estimate.hypotheses: scoring level hypotheses along their projected curves."""

import cv2
import numpy as np

from geolevel import Camera
from geolevel.container import cylinder
from geolevel.estimate import EstimatorOptions
from geolevel.estimate.evidence import evidence
from geolevel.estimate.hypotheses import plan_scores, project_curves, score_curves
from geolevel.transforms import invert, look_at

CAM = Camera.from_intrinsics(700, 700, 319.5, 239.5, 640, 480)
BEAKER = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
UP = np.array([0.0, 0.0, 1.0])


def _pose(elev_deg=30.0, dist=0.35):
    e = np.radians(elev_deg)
    return invert(look_at([0.0, -dist * np.cos(e), 0.045 + dist * np.sin(e)], [0.0, 0.0, 0.045]))


def test_a_line_on_one_half_only_scores_below_a_closed_level():
    # A closed level (front and back halves drawn) and an object's edge drawn along the front half
    # of another height only: summed, the halves rate them alike; both halves asked, the closed
    # level wins clearly.
    T = _pose()
    opt = EstimatorOptions()
    heights = np.array([0.02, 0.07])  # apart enough that no half of one runs along the other's
    curves = project_curves(CAM, T, BEAKER, heights, UP, opt)
    img = np.full((480, 640, 3), 120, np.uint8)
    for j, halves in ((0, ("front",)), (1, ("front", "back"))):
        for half in halves:
            sel = curves.front[j] if half == "front" else ~curves.front[j]
            pts = curves.xy[j][sel & np.all(np.isfinite(curves.xy[j]), axis=1)]
            pts = pts[np.argsort(pts[:, 0])]
            cv2.polylines(img, [np.round(pts).astype(np.int32)], False, (30, 30, 30), 2)
    ev = evidence(img, (0, 0, 640, 480), None)

    def visible(xy):
        return np.all(np.isfinite(xy), axis=-1)

    summed, _, _ = score_curves(ev, curves, visible, EstimatorOptions(both_halves=False))
    both, _, _ = score_curves(ev, curves, visible, opt)
    assert both[1] / both[0] > 1.5 * summed[1] / summed[0]
    assert both[0] < 0.5 * both[1]


def test_back_half_not_counted_from_below_the_surface():
    # With the back half switched off (camera below the surface) only the front half counts:
    # both ways of combining agree.
    T = _pose()
    curves = project_curves(CAM, T, BEAKER, np.array([0.04]), UP, EstimatorOptions())
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (480, 640, 3)).astype(np.uint8)
    ev = evidence(img, (0, 0, 640, 480), None)

    def visible(xy):
        return np.all(np.isfinite(xy), axis=-1)

    a, _, n = score_curves(ev, curves, visible, EstimatorOptions(), back_ok=False)
    b, _, _ = score_curves(ev, curves, visible, EstimatorOptions(both_halves=False), back_ok=False)
    np.testing.assert_allclose(a, b, rtol=1e-6)
    assert n[0] == curves.front[0].sum()


def _flat_curves(rows, x0=10.0, x1=30.0, n=16):
    """Closed curves that are flat segments from (x0, row) to (x1, row) and back: one per row."""
    from geolevel.estimate.hypotheses import CurveSet

    xs = np.concatenate([np.linspace(x0, x1, n // 2), np.linspace(x1, x0, n // 2)])
    xy = np.stack([np.broadcast_to(xs, (len(rows), n)), np.broadcast_to(np.asarray(rows, float)[:, None], (len(rows), n))], axis=-1)
    z = np.zeros(xy.shape[:2] + (3,))
    return CurveSet(xy.copy(), np.zeros_like(xy), np.ones(xy.shape[:2], bool), z)


def test_upper_envelopes_give_the_top_row_per_column():
    from geolevel.estimate.hypotheses import upper_envelopes

    env = upper_envelopes(_flat_curves([30.0, 20.5]), (0, 0, 40, 50))
    assert env.shape == (2, 40)
    np.testing.assert_allclose(env[:, 10:31], [[30.0] * 21, [20.5] * 21])
    assert np.all(np.isnan(env[:, :10])) and np.all(np.isnan(env[:, 31:]))


def test_region_split_peaks_where_the_colour_changes():
    from geolevel.estimate.evidence import Evidence
    from geolevel.estimate.hypotheses import region_split_scores, split_index, upper_envelopes

    rows = np.arange(45.0, 4.0, -2.0)  # levels rising: 45, 43, ..., 5
    env = upper_envelopes(_flat_curves(rows), (0, 0, 40, 50))
    ch = np.zeros((50, 40, 3), np.float32)
    ch[25:] = 3.0  # the liquid below row 25
    ev = Evidence(np.array([0, 0]), ch, np.zeros((50, 40, 3), np.float32))
    mask = np.zeros((50, 40), bool)
    mask[:, 10:31] = True
    split = region_split_scores(ev, split_index(env, mask))
    assert rows[int(np.argmax(split))] == 25.0


def test_a_planned_score_is_the_direct_one_on_every_image():
    # The plan holds everything image-free: scoring it on any image gives score_curves' result.
    T = _pose()
    opt = EstimatorOptions()
    heights = np.linspace(0.0, 0.09, 40)
    curves = project_curves(CAM, T, BEAKER, heights, UP, opt)
    origin = np.array([100, 50])

    def visible(xy):
        return np.all(np.isfinite(xy), axis=-1) & (xy[..., 1] < 300)  # a lower part hidden

    back_ok = heights < 0.06
    plan = plan_scores(origin, curves, visible, opt, back_ok=back_ok)
    rng = np.random.default_rng(3)
    for _ in range(2):
        img = rng.integers(0, 255, (480, 640, 3)).astype(np.uint8)
        ev = evidence(img, (100, 50, 540, 430), None)
        direct = score_curves(ev, curves, visible, opt, back_ok=back_ok)
        planned = score_curves(ev, plan, options=opt)
        for a, b in zip(direct, planned):
            np.testing.assert_allclose(a, b, rtol=1e-12)
