"""Support plane from depth: exact planes, outliers, transparent-object pixels, bad input."""

from pathlib import Path

import numpy as np
import pytest

from geolevel import Camera
from geolevel.dataset import Dataset
from geolevel.errors import ShapeError
from geolevel.pose import Plane, PlaneOptions, fit_plane_from_depth, fit_plane_ransac

CAM = Camera.from_intrinsics(300, 300, 79.5, 59.5, 160, 120)
FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"


def _table_depth(tilt=0.5, dist=0.4):
    ys, xs = np.mgrid[0:120, 0:160]
    n = np.array([0.0, -np.cos(tilt), -np.sin(tilt)])
    rays = CAM.rays(np.stack([xs.ravel(), ys.ravel()], 1).astype(float))
    t = dist / -(rays @ n)
    return np.where(t > 0, t * rays[:, 2], 0.0).reshape(120, 160), Plane(n, dist)


def test_exact_plane_recovered():
    depth, gt = _table_depth()
    fit = fit_plane_from_depth(depth, CAM, rng=1)
    assert fit.ok and fit.plane.angle_to(gt) < 1e-6 and abs(fit.plane.offset - gt.offset) < 1e-6
    assert fit.rms < 1e-6 and fit.inlier_fraction > 0.99


def test_glass_pixels_are_ignored_when_masked():
    depth, gt = _table_depth()
    mask = np.zeros(depth.shape, bool)
    mask[30:90, 40:120] = True
    corrupted = depth.copy()
    corrupted[mask] = depth[mask] * 0.8  # a sensor reads the glass, 20 % short
    fit = fit_plane_from_depth(corrupted, CAM, exclude_mask=mask, rng=2)
    assert fit.plane.angle_to(gt) < 1e-6
    # Unmasked, RANSAC still finds the table (the corrupted pixels are outliers).
    fit2 = fit_plane_from_depth(corrupted, CAM, rng=2)
    assert np.degrees(fit2.plane.angle_to(gt)) < 0.5


def test_no_depth_and_no_plane_are_statuses():
    assert fit_plane_from_depth(np.zeros((120, 160)), CAM).status == "no_depth"
    rng = np.random.default_rng(0)
    fit = fit_plane_ransac(rng.uniform(-1, 1, (500, 3)) + [0, 0, 3], PlaneOptions(threshold=1e-4), rng=0)
    assert not fit.ok and fit.status == "no_plane" and "support" in fit.reason
    assert fit_plane_ransac(np.zeros((2, 3))).status == "no_plane"


def test_wall_is_not_taken_for_the_table():
    # A vertical wall facing the camera is a bigger plane than the table, but not upward.
    ys, xs = np.mgrid[0:120, 0:160]
    depth = np.full((120, 160), 1.0)
    table, gt = _table_depth()
    depth[80:] = table[80:]
    fit = fit_plane_from_depth(depth, CAM, rng=0)
    assert fit.ok and np.degrees(fit.plane.angle_to(gt)) < 0.5


def test_bad_shapes():
    with pytest.raises(ShapeError, match="depth_m"):
        fit_plane_from_depth(np.zeros((10, 10)), CAM)
    with pytest.raises(ShapeError, match="exclude_mask"):
        fit_plane_from_depth(np.ones((120, 160)), CAM, exclude_mask=np.zeros((5, 5), bool))
    with pytest.raises(ShapeError, match="points_in_camera"):
        fit_plane_ransac(np.zeros((5, 2)))


def test_plane_from_extrinsics_matches_depth_on_fixtures():
    frame = next(Dataset(FIXTURES).frames("val", load_depth=True, load_images=False))
    gt = Plane.from_camera_from_world(frame.camera_from_world)
    fit = fit_plane_from_depth(frame.depth, frame.camera, rng=0)
    assert fit.ok
    assert np.degrees(fit.plane.angle_to(gt)) < 0.5 and abs(fit.plane.offset - gt.offset) < 2e-3


# ---- backends ---------------------------------------------------------------------------------

#: Both backends end with the same least-squares refit on re-selected inliers; with the same
#: inliers the planes are equal to rounding, so 1e-9 rad / 1e-9 m leaves room only for that.
BACKENDS_AGREE_RAD = 1e-9
BACKENDS_AGREE_M = 1e-9


def _noisy_scene(seed):
    """The table with 1 mm noise, a wall filling the top third, 10 % of pixels random outliers."""
    rng = np.random.default_rng(seed)
    depth, gt = _table_depth()
    depth = depth + rng.normal(0, 1e-3, depth.shape)
    depth[:40] = 1.2  # a wall facing the camera: a plane, but not upward
    out = rng.random(depth.shape) < 0.1
    depth[out] = rng.uniform(0.2, 2.0, int(out.sum()))
    depth[rng.random(depth.shape) < 0.05] = 0.0  # no reading
    return depth, gt


def test_numpy_backend_is_the_fit_it_always_was():
    # Pinned from the numpy RANSAC as it was before backends existed (bit-identical on 48 scenes).
    depth, _ = _noisy_scene(0)
    fit = fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="numpy"), rng=0)
    assert fit.backend == "numpy" and fit.ok
    np.testing.assert_allclose(fit.plane.normal, [4.2694910893887155e-05, -0.8775306329555452, -0.47952057974792367], rtol=0, atol=1e-12)
    assert abs(fit.plane.offset - 0.4000714439965818) < 1e-12 and abs(fit.inlier_fraction - 0.6149841061054477) < 1e-12


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_backends_agree_on_the_same_depth(seed):
    pytest.importorskip("open3d", exc_type=ImportError)
    depth, gt = _noisy_scene(seed)
    a = fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="numpy"), rng=seed)
    b = fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="open3d"), rng=seed)
    assert (a.backend, b.backend) == ("numpy", "open3d") and a.ok and b.ok
    assert np.degrees(a.plane.angle_to(gt)) < 0.5 and abs(a.plane.offset - gt.offset) < 2e-3
    assert a.plane.angle_to(b.plane) < BACKENDS_AGREE_RAD
    assert abs(a.plane.offset - b.plane.offset) < BACKENDS_AGREE_M
    assert a.inlier_fraction == b.inlier_fraction
    # Same seed, same result: Open3D is seeded from the generator and runs on one thread (its
    # parallel early stop depends on thread timing: 2 results in 15 runs of seed 0 before).
    for _ in range(5):
        c = fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="open3d"), rng=seed)
        assert np.array_equal(c.plane.normal, b.plane.normal) and c.plane.offset == b.plane.offset


def test_open3d_backend_rejects_the_wall_and_reports_no_plane():
    pytest.importorskip("open3d", exc_type=ImportError)
    # Only the wall: Open3D finds it, it is not upward, and what is left has no support.
    fit = fit_plane_from_depth(np.full((120, 160), 1.0), CAM, options=PlaneOptions(backend="open3d"), rng=0)
    assert not fit.ok and fit.status == "no_plane" and fit.backend == "open3d"
    assert fit_plane_ransac(np.zeros((2, 3)), PlaneOptions(backend="open3d")).status == "no_plane"


def test_auto_backend_takes_open3d_when_it_imports(monkeypatch):
    import sys

    depth, _ = _table_depth()
    monkeypatch.setitem(sys.modules, "open3d", None)  # an import of open3d now fails
    assert fit_plane_from_depth(depth, CAM, rng=0).backend == "numpy"
    monkeypatch.undo()
    try:
        import open3d  # noqa: F401
    except ImportError:
        return
    assert fit_plane_from_depth(depth, CAM, rng=0).backend == "open3d"


def test_open3d_backend_without_open3d_names_the_extra(monkeypatch):
    import sys

    from geolevel.errors import OptionalDependencyError

    monkeypatch.setitem(sys.modules, "open3d", None)
    depth, _ = _table_depth()
    with pytest.raises(OptionalDependencyError, match=r"geolevel\[depth\]"):
        fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="open3d"))
    with pytest.raises(ImportError, match="open3d"):
        fit_plane_ransac(np.zeros((5, 3)), PlaneOptions(backend="open3d"))


def test_bad_options_name_the_parameter():
    from geolevel.errors import DTypeError, InputError

    with pytest.raises(InputError, match="`backend` must be one of"):
        PlaneOptions(backend="pcl")
    with pytest.raises(InputError, match="`threshold` must be > 0"):
        PlaneOptions(threshold=0.0)
    with pytest.raises(DTypeError, match="`max_trials` must be an integer"):
        PlaneOptions(max_trials=2.5)
    with pytest.raises(InputError, match="`min_inliers`"):
        PlaneOptions(min_inliers=1.5)
    with pytest.raises(InputError, match="`max_tilt`"):
        PlaneOptions(max_tilt=4.0)


def test_open3d_backend_skips_a_bigger_wall():
    pytest.importorskip("open3d", exc_type=ImportError)
    # The wall (2/3 of the pixels) is Open3D's first plane; it is not upward, so it is removed.
    depth = np.full((120, 160), 1.0)
    table, gt = _table_depth()
    depth[80:] = table[80:]
    a = fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="open3d"), rng=0)
    b = fit_plane_from_depth(depth, CAM, options=PlaneOptions(backend="numpy"), rng=0)
    # Wall pixels next to the table lie within the threshold of it: both refits include them.
    assert a.ok and np.degrees(a.plane.angle_to(gt)) < 0.1 and abs(a.plane.offset - gt.offset) < 1e-3
    assert a.plane.angle_to(b.plane) < BACKENDS_AGREE_RAD and abs(a.plane.offset - b.plane.offset) < BACKENDS_AGREE_M


# ---- bad input --------------------------------------------------------------------------------


def test_fit_plane_from_depth_bad_arguments_name_the_parameter():
    from geolevel.errors import DTypeError, InputError

    depth, _ = _table_depth()
    with pytest.raises(DTypeError, match=r"`depth_m` must be an \(H, W\) numeric array .* got the path 'd.png'; .*read_depth_raw"):
        fit_plane_from_depth("d.png", CAM)
    with pytest.raises(DTypeError, match=r"`depth_m` must be an \(H, W\) numeric array .* got NoneType"):
        fit_plane_from_depth(None, CAM)
    with pytest.raises(ShapeError, match=r"`depth_m` must be an \(H, W\) array of depths \(m\), got shape \(5,\)"):
        fit_plane_from_depth(np.zeros(5), CAM)
    with pytest.raises(DTypeError, match="`camera` must be a geolevel.Camera, got str"):
        fit_plane_from_depth(depth, "cam")
    with pytest.raises(DTypeError, match="`options` must be PlaneOptions or None, got dict"):
        fit_plane_from_depth(depth, CAM, options={"backend": "numpy"})
    with pytest.raises(DTypeError, match="`rng` must be None, a non-negative int or a numpy.random.Generator, got str 'a'"):
        fit_plane_from_depth(depth, CAM, rng="a")
    with pytest.raises(InputError, match="`rng` must be None, a non-negative int .*, got -1"):
        fit_plane_from_depth(depth, CAM, rng=-1)
    with pytest.raises(DTypeError, match="`rng` .* got bool True"):
        fit_plane_from_depth(depth, CAM, rng=True)


def test_rng_accepts_a_seed_or_a_generator_alike():
    depth, _ = _table_depth()
    opt = PlaneOptions(backend="numpy")
    a = fit_plane_from_depth(depth, CAM, options=opt, rng=3)
    b = fit_plane_from_depth(depth, CAM, options=opt, rng=np.random.default_rng(3))
    c = fit_plane_from_depth(depth, CAM, options=opt, rng=np.int64(3))
    for other in (b, c):
        assert np.array_equal(other.plane.normal, a.plane.normal) and other.plane.offset == a.plane.offset


def test_fit_plane_ransac_bad_arguments_name_the_parameter():
    from geolevel.errors import DTypeError

    with pytest.raises(DTypeError, match="`points_in_camera` must be a numeric array, got str"):
        fit_plane_ransac("abc")
    with pytest.raises(DTypeError, match="`options` must be PlaneOptions or None, got str"):
        fit_plane_ransac(np.zeros((5, 3)), options="fast")
    with pytest.raises(DTypeError, match="`rng` must be None, a non-negative int"):
        fit_plane_ransac(np.zeros((5, 3)), rng=1.5)


def test_plane_methods_bad_arguments():
    from geolevel.errors import DTypeError

    p = Plane([0, 0, 1], -1.0)
    with pytest.raises(DTypeError, match="`points_in_camera` must be a numeric array, got str"):
        p.distance("abc")
    with pytest.raises(ShapeError, match=r"`points_in_camera` must be an \(N, 3\) array, got shape \(4, 2\)"):
        p.distance(np.zeros((4, 2)))
    assert p.distance(np.zeros((0, 3))).shape == (0,)
    with pytest.raises(DTypeError, match="`other` must be a Plane, got str"):
        p.angle_to("x")


@pytest.mark.parametrize("scale, message", [(0.0, "must be > 0, got 0.0"), (-1.0, "must be > 0, got -1.0"),
                                            (float("nan"), "must be finite, got nan")])
def test_cli_depth_scale_must_be_positive_and_finite(tmp_path, scale, message):
    from types import SimpleNamespace

    from geolevel.cli.pose_args import support_plane
    from geolevel.dataset.files import write_depth_raw
    from geolevel.errors import InputError

    depth, _ = _table_depth()
    write_depth_raw(tmp_path / "d.png", np.round(depth * 1000).astype(np.uint16))
    args = SimpleNamespace(plane="depth", depth=str(tmp_path / "d.png"), depth_scale=scale)
    with pytest.raises(InputError, match=f"`--depth-scale` {message}"):
        support_plane(args, None, CAM)
    plane = support_plane(SimpleNamespace(plane="depth", depth=str(tmp_path / "d.png"), depth_scale=1.0), None, CAM)
    assert abs(plane.offset - 0.4) < 2e-3
