"""Tests of geolevel.fitting: the model protocol, lines, cubic Beziers, RANSAC."""

import numpy as np
import pytest

from geolevel.errors import InputError
from geolevel.fitting import SAMPLE_EXTEND, CubicBezierModel, EllipseModel, FitFailure, LineModel, bezier_basis, ransac


def _curve(n=60, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    ctrl = np.array([[100.0, 300.0], [250.0, 340.0], [450.0, 345.0], [600.0, 310.0]])
    t = np.sort(rng.uniform(0, 1, n))
    return ctrl, bezier_basis(t) @ ctrl + rng.normal(0, noise, (n, 2))


def test_failure_is_falsy_with_message():
    f = FitFailure("too few")
    assert not f and f.message == "too few"


@pytest.mark.parametrize("n", [0, 1, 3])
def test_bezier_needs_four_points(n):
    assert not CubicBezierModel.from_estimate(np.zeros((n, 2)))


def test_bezier_coincident_points_fail():
    assert not CubicBezierModel.from_estimate(np.ones((10, 2)))


def test_bezier_recovers_exact_curve():
    ctrl, pts = _curve()
    m = CubicBezierModel.from_estimate(pts)
    assert np.abs(m.residuals(pts)).max() < 0.05
    # Same curve: the fitted curve's points lie on the true one.
    true = CubicBezierModel(ctrl)
    assert true.residuals(m.points(100)).max() < 0.1


def test_bezier_minimal_sample_interpolates():
    _, pts = _curve(4)
    m = CubicBezierModel.from_estimate(pts)
    assert m.residuals(pts).max() < 0.03  # the residual polyline has 32 segments


def test_bezier_points_shape():
    _, pts = _curve()
    assert CubicBezierModel.from_estimate(pts).points(50).shape == (50, 2)


def test_ransac_bezier_with_outliers_at_known_indices():
    _, pts = _curve(80, noise=0.3, seed=1)
    bad = [5, 22, 41, 60, 77]
    pts[bad] += np.array([0.0, 35.0])
    for seed in range(5):
        model, inliers = ransac(pts, CubicBezierModel, min_samples=4, residual_threshold=1.5, max_trials=60, rng=seed)
        assert model
        # Exactly the outliers are out: the good points past a minimal sample's ends too.
        assert np.flatnonzero(~inliers).tolist() == bad
        assert np.median(model.residuals(pts[inliers])) < 0.5


def test_ransac_line_outliers():
    x = np.linspace(0, 10, 30)
    pts = np.stack([x, 2 * x + 1], axis=1)
    pts[[0, 10]] += [0.0, 5.0]
    model, inliers = ransac(pts, LineModel, min_samples=2, residual_threshold=0.1, rng=0)
    assert np.flatnonzero(~inliers).tolist() == [0, 10]
    assert model.residuals(pts[inliers]).max() < 1e-9


def test_ransac_too_few_points_is_a_failure_value():
    model, inliers = ransac(np.zeros((2, 2)), CubicBezierModel, min_samples=4, residual_threshold=1.0)
    assert not model and "needed" in model.message and not inliers.any()


def test_ransac_bad_input():
    with pytest.raises(InputError, match="residual_threshold"):
        ransac(np.zeros((5, 2)), LineModel, min_samples=2, residual_threshold=0.0)
    with pytest.raises(InputError, match="data"):
        ransac(np.zeros(5), LineModel, min_samples=2, residual_threshold=1.0)


def test_ransac_is_deterministic_for_a_seed():
    _, pts = _curve(50, noise=0.5, seed=4)
    a, _ = ransac(pts, CubicBezierModel, min_samples=4, residual_threshold=1.0, rng=7)
    b, _ = ransac(pts, CubicBezierModel, min_samples=4, residual_threshold=1.0, rng=7)
    assert np.array_equal(a.control_points, b.control_points)


def _ellipse_points(n=40, noise=0.0, seed=0, c=(200.0, 150.0), a=60.0, b=18.0, phi=0.3):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    return np.asarray(c) + np.stack([a * np.cos(t), b * np.sin(t)], axis=1) @ R.T + rng.normal(0, noise, (n, 2))


def test_ellipse_recovers_a_rotated_ellipse():
    from geolevel.fitting import EllipseModel

    pts = _ellipse_points()
    m = EllipseModel.from_estimate(pts)
    assert m
    assert np.allclose(m.center, [200.0, 150.0], atol=1e-6)
    assert np.allclose(m.axes, [60.0, 18.0], atol=1e-6)
    assert m.residuals(pts).max() < 1e-6
    assert EllipseModel(m.conic).residuals(m.points(np.linspace(0, 6, 7))).max() < 1e-6


@pytest.mark.parametrize("n", [0, 1, 4])
def test_ellipse_needs_five_points(n):
    from geolevel.fitting import EllipseModel

    assert not EllipseModel.from_estimate(np.zeros((n, 2)))


def test_ellipse_degenerate_and_bad_input():
    from geolevel.fitting import EllipseModel

    assert not EllipseModel.from_estimate(np.ones((8, 2)))
    assert not EllipseModel.from_estimate(np.stack([np.arange(8.0), 2 * np.arange(8.0)], axis=1))
    with pytest.raises(InputError, match=r"\(N, 2\)"):
        EllipseModel.from_estimate(np.zeros((6, 3)))


def test_ransac_ellipse_with_outliers_at_known_indices():
    from geolevel.fitting import EllipseModel

    pts = _ellipse_points(60, noise=0.3, seed=2)
    bad = [4, 19, 33, 50]
    centre = np.array([200.0, 150.0])
    pts[bad] = centre + 1.6 * (pts[bad] - centre)  # pushed radially outward: off the curve
    assert EllipseModel.from_estimate(np.delete(pts, bad, axis=0)).residuals(pts[bad]).min() > 5
    model, inliers = ransac(pts, EllipseModel, min_samples=5, residual_threshold=1.5, max_trials=100, rng=0)
    assert model
    assert set(np.flatnonzero(~inliers)) >= set(bad)
    assert inliers.sum() >= 54
    assert np.allclose(model.center, [200.0, 150.0], atol=0.5)


@pytest.mark.parametrize("model, k", [(CubicBezierModel, 4), (EllipseModel, 5), (LineModel, 2)])
def test_batched_sample_residuals_are_the_one_by_one_fits(model, k):
    # Smooth curves with outliers, integer grids with repeats, collinear runs and line pairs:
    # both paths must fail on the same samples and agree elsewhere.
    rng = np.random.default_rng(7)
    t = rng.random(40) * (1.0 if model is CubicBezierModel else 2 * np.pi)
    smooth = (bezier_basis(t) @ np.array([[0.0, 0.0], [30, 25], [70, 20], [100, 0]]) if model is CubicBezierModel
              else np.stack([50 + 30 * np.cos(t), 40 + 10 * np.sin(t)], axis=1)) + rng.normal(0, 0.3, (40, 2))
    grid = rng.integers(0, 6, (40, 2)).astype(float)
    pairs = np.stack([np.repeat([3.0, 5.0], 20), rng.random(40) * 10], axis=1)  # points on x = 3 and x = 5
    for data in (smooth, grid, pairs):
        samples = np.array([rng.choice(len(data), k, replace=False) for _ in range(300)])
        res, ok = model.sample_residuals(data, samples)
        for i, smp in enumerate(samples):
            one = model.from_estimate(data[smp])
            assert bool(one) == bool(ok[i]), (data[smp], one)
            if one:  # far residuals (at a conic's centre the Sampson distance is 1/0) compared clipped
                ref = one.residuals(data, extend=SAMPLE_EXTEND) if model is CubicBezierModel else one.residuals(data)
                np.testing.assert_allclose(np.minimum(res[i], 1e3), np.minimum(ref, 1e3), rtol=1e-5, atol=1e-6)
            else:
                assert np.all(np.isinf(res[i]))


def test_a_line_pair_is_no_ellipse():
    pts = np.array([[5.0, 4.0], [3.0, 4.0], [3.0, 3.0], [5.0, 5.0], [3.0, 0.0]])
    assert not EllipseModel.from_estimate(pts)
    _, ok = EllipseModel.sample_residuals(pts, np.arange(5)[None])
    assert not ok[0]


def test_ransac_batches_stop_early_and_skip_bad_rows():
    rng = np.random.default_rng(0)
    t = np.sort(rng.random(2000))
    pts = bezier_basis(t) @ np.array([[0.0, 0.0], [40, 30], [80, 25], [120, 5]])
    pts[5] = np.nan  # one bad row must not sink every trial
    model, inl = ransac(pts, CubicBezierModel, min_samples=4, residual_threshold=1.0, max_trials=500,
                        stop_inlier_fraction=0.9, rng=1)
    assert model and inl.sum() >= 0.9 * 1999 and not inl[5]
    # A sample size the batch does not take goes one by one; no trials at all is a failure.
    model5, _ = ransac(pts[~np.isnan(pts[:, 0])][:200], CubicBezierModel, min_samples=5, residual_threshold=1.0, max_trials=5, rng=0)
    assert model5
    none, inl0 = ransac(pts, CubicBezierModel, min_samples=4, residual_threshold=1.0, max_trials=0, rng=0)
    assert not none and not inl0.any()
