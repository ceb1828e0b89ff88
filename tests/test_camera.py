import json

import cv2
import numpy as np
import pytest

from geolevel import Camera, load_camera, save_camera
from geolevel.camera import distort_normalized
from geolevel.errors import DatasetError, DTypeError, InputError, MissingFileError, ShapeError
from geolevel.transforms import apply, invert, look_at

K0 = np.array([[800.0, 0.0, 639.5], [0.0, 780.0, 359.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.12, 0.05, 0.001, -0.0015, -0.01])  # k1, k2, p1, p2, k3 all non-zero


@pytest.fixture
def cam():
    return Camera(K0, 1280, 720, DIST)


def points_in_view(rng, n):
    z = rng.uniform(0.3, 2.0, n)
    return np.column_stack([rng.uniform(-0.4, 0.4, n) * z, rng.uniform(-0.25, 0.25, n) * z, z])


def test_smoke_pinhole():
    c = Camera.from_intrinsics(fx=600, fy=600, cx=319.5, cy=239.5, width=640, height=480)
    assert not c.has_distortion and c.size == (640, 480)
    np.testing.assert_array_equal(c.project(np.array([[0.1, 0.0, 1.0]])), [[379.5, 239.5]])
    np.testing.assert_array_equal(c.dist, np.zeros(5))


@pytest.mark.parametrize("n", [0, 1, 50])
def test_shapes(cam, rng, n):
    P = points_in_view(rng, n)
    xy = cam.project(P)
    assert xy.shape == (n, 2)
    assert cam.unproject(xy, P[:, 2]).shape == (n, 3)
    assert cam.normalized(xy).shape == (n, 3)
    assert cam.rays(xy).shape == (n, 3)
    assert cam.in_image(xy).shape == (n,)


def test_project_matches_opencv_with_distortion(cam, rng):
    P = points_in_view(rng, 300)
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K0, DIST)
    np.testing.assert_allclose(cam.project(P), ref[:, 0], rtol=0, atol=1e-9)


def test_project_matches_opencv_four_coefficients(rng):
    d4 = DIST[:4]
    c = Camera(K0, 1280, 720, d4)
    np.testing.assert_array_equal(c.dist, np.r_[d4, 0.0])
    P = points_in_view(rng, 50)
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K0, d4)
    np.testing.assert_allclose(c.project(P), ref[:, 0], rtol=0, atol=1e-9)


def test_project_posed_points_matches_opencv(cam, rng):
    camera_from_world = invert(look_at([0.3, -0.8, 0.4], [0.0, 0.0, 0.05]))
    P_world = rng.normal(scale=0.05, size=(40, 3))
    rvec, _ = cv2.Rodrigues(camera_from_world[:3, :3])
    ref, _ = cv2.projectPoints(P_world, rvec, camera_from_world[:3, 3], K0, DIST)
    np.testing.assert_allclose(cam.project(apply(camera_from_world, P_world)), ref[:, 0], rtol=0, atol=1e-9)


def test_unproject_round_trip_with_distortion(cam, rng):
    P = points_in_view(rng, 300)
    back = cam.unproject(cam.project(P), P[:, 2])
    np.testing.assert_allclose(back, P, rtol=0, atol=1e-9)


def test_normalized_inverts_distortion_at_image_corners(cam):
    # The strongest distortion of the image is at its corners.
    xy = np.array([[-0.5, -0.5], [1279.5, 719.5], [-0.5, 719.5], [1279.5, -0.5], [639.5, 359.5]])
    n = cam.normalized(xy)
    np.testing.assert_array_equal(n[:, 2], 1.0)
    np.testing.assert_allclose(cam.project(n), xy, rtol=0, atol=1e-9)


def test_rays_are_unit_and_point_at_the_pixels(cam, rng):
    P = points_in_view(rng, 100)
    xy = cam.project(P)
    r = cam.rays(xy)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r, P / np.linalg.norm(P, axis=1, keepdims=True), atol=1e-12)


def test_skew_round_trip(rng):
    # OpenCV's projectPoints ignores skew; geolevel keeps it: u = fx x + s y + cx.
    K = K0.copy()
    K[0, 1] = 2.5
    c = Camera(K, 1280, 720)
    P = points_in_view(rng, 20)
    xy = c.project(P)
    x, y = P[:, 0] / P[:, 2], P[:, 1] / P[:, 2]
    np.testing.assert_allclose(xy[:, 0], K[0, 0] * x + K[0, 1] * y + K[0, 2], atol=1e-9)
    np.testing.assert_allclose(xy[:, 1], K[1, 1] * y + K[1, 2], atol=1e-9)
    np.testing.assert_allclose(c.unproject(xy, P[:, 2]), P, atol=1e-12)


def test_points_behind_the_camera_are_nan(cam):
    xy = cam.project(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.1, 0.1, -1.0]]))
    assert np.all(np.isfinite(xy[0]))
    assert np.all(np.isnan(xy[1:]))
    assert cam.in_image(xy).tolist() == [True, False, False]


def test_in_image_edges_and_margin():
    c = Camera.from_intrinsics(1, 1, 0, 0, 4, 3)
    xy = np.array([[-0.5, -0.5], [3.5, 2.5], [-0.51, 0.0], [0.0, 2.51], [1.0, 1.0]])
    assert c.in_image(xy).tolist() == [True, True, False, False, True]
    assert c.in_image(xy, margin=0.6).tolist() == [False, False, False, False, True]


def test_scaled_is_pixel_centre_aware(cam, rng):
    P = points_in_view(rng, 30)
    for f in (0.5, 2.0, 0.25):
        s = cam.scaled(f)
        assert s.size == (round(1280 * f), round(720 * f))
        np.testing.assert_allclose(s.project(P), (cam.project(P) + 0.5) * f - 0.5, atol=1e-9)
    with pytest.raises(InputError, match="`factor` must be > 0, got 0"):
        cam.scaled(0)


def test_camera_is_immutable_and_copies_inputs():
    K = K0.copy()
    c = Camera(K, 1280, 720)
    K[0, 0] = 1.0
    assert c.K[0, 0] == 800.0
    with pytest.raises(ValueError):
        c.K[0, 0] = 2.0
    with pytest.raises(ValueError):
        c.dist[0] = 0.1


@pytest.mark.parametrize(
    "K, err, message",
    [
        (np.zeros((3, 4)), ShapeError, r"`K` must be a \(3, 3\) array, got \(3, 4\)"),
        (np.diag([np.nan, 1.0, 1.0]), InputError, r"`K` must be finite"),
        (np.diag([np.inf, 1.0, 1.0]), InputError, r"`K` must be finite"),
        (np.diag([-800.0, 780.0, 1.0]), InputError, r"`K` must have fx >= 1 and fy >= 1 \(pixels\), got fx=-800"),
        (np.diag([800.0, 0.0, 1.0]), InputError, r"`K` must have fx >= 1 and fy >= 1"),
        (np.diag([1e-300, 1e-300, 1.0]), InputError, r"`K` must have fx >= 1 and fy >= 1 \(pixels\), got fx=1e-300"),
        (
            np.array([[800.0, 0, 1], [0, 800, 1], [0, 0, 2]]),
            InputError,
            r"`K` must be upper triangular with last row \[0, 0, 1\]",
        ),
        (np.array([[800.0, 0, 1], [3, 800, 1], [0, 0, 1]]), InputError, r"`K` must be upper triangular"),
        ("K", DTypeError, r"`K` must be a numeric array"),
    ],
)
def test_bad_intrinsics(K, err, message):
    with pytest.raises(err, match=message):
        Camera(K, 640, 480)


def test_bad_size_and_distortion():
    with pytest.raises(InputError, match=r"`width` must be >= 1, got 0"):
        Camera(K0, 0, 480)
    with pytest.raises(DTypeError, match=r"`height` must be an integer, got float"):
        Camera(K0, 640, 480.0)
    with pytest.raises(ShapeError, match=r"`dist` must have 4 or 5 coefficients \[k1, k2, p1, p2\(, k3\)\], got 3"):
        Camera(K0, 640, 480, [0.1, 0.0, 0.0])
    with pytest.raises(InputError, match=r"`dist` must be finite"):
        Camera(K0, 640, 480, [0.1, np.nan, 0.0, 0.0, 0.0])
    for bad in ("abc", {"k1": 0.0}):
        with pytest.raises(DTypeError, match=r"`dist` must be 4 or 5 numbers"):
            Camera(K0, 640, 480, bad)


def test_bad_points():
    c = Camera(K0, 1280, 720)
    with pytest.raises(ShapeError, match=r"`points_in_camera` must be an \(N, 3\) array, got shape \(3,\)"):
        c.project([0.0, 0.0, 1.0])
    with pytest.raises(InputError, match="`points_in_camera` must be finite"):
        c.project([[0.0, np.nan, 1.0]])
    with pytest.raises(ShapeError, match=r"`xy_in_image` must be an \(N, 2\) array"):
        c.rays(np.zeros((2, 3)))
    with pytest.raises(ShapeError, match=r"`depth` must have one value per pixel \(2\), got 3"):
        c.unproject(np.zeros((2, 2)), np.ones(3))


@pytest.mark.parametrize("depth, err, message", [
    ("a", DTypeError, r"`depth` must be a numeric \(N,\) array, got str"),
    (None, DTypeError, r"`depth` must be a numeric \(N,\) array, got NoneType"),
    ([True, True], DTypeError, r"`depth` must be a numeric \(N,\) array, got dtype bool"),
    (2.0, ShapeError, r"`depth` must be an \(N,\) array, one value per pixel, got shape \(\)"),
    (np.ones((2, 1)), ShapeError, r"`depth` must be an \(N,\) array, one value per pixel, got shape \(2, 1\)"),
    ([1.0, np.nan], InputError, r"`depth` must be finite and > 0, got \[nan\] at pixels \[1\]"),
    ([np.inf, 1.0], InputError, r"`depth` must be finite and > 0, got \[inf\] at pixels \[0\]"),
    ([-1.0, 1.0], InputError, r"`depth` must be finite and > 0, got \[-1.0\] at pixels \[0\]"),
    ([1.0, 0.0], InputError, r"`depth` must be finite and > 0, got \[0.0\] at pixels \[1\]"),
])
def test_bad_depth(cam, depth, err, message):
    with pytest.raises(err, match=message):
        cam.unproject(np.zeros((2, 2)), depth)
    np.testing.assert_array_equal(cam.unproject(np.zeros((2, 2)), [1, 2]), cam.unproject(np.zeros((2, 2)), np.array([1.0, 2.0])))


def test_bad_margin(cam):
    xy = np.zeros((1, 2))
    with pytest.raises(DTypeError, match=r"`margin` must be a real number, got str '1'"):
        cam.in_image(xy, margin="1")
    with pytest.raises(InputError, match=r"`margin` must be finite, got nan"):
        cam.in_image(xy, margin=np.nan)
    assert cam.in_image(np.array([[-1.0, 0.0]]), margin=-1).tolist() == [True]  # a negative margin grows the area


@pytest.mark.parametrize("factor, err, message", [
    (np.inf, InputError, r"`factor` must be finite, got inf"),
    (np.nan, InputError, r"`factor` must be finite, got nan"),
    ("2", DTypeError, r"`factor` must be a real number, got str '2'"),
    (True, DTypeError, r"`factor` must be a real number, got bool"),
    (-1.0, InputError, r"`factor` must be > 0, got -1.0"),
    (1e-4, InputError, r"`factor` must leave the image at least 1x1, got 0.0001 \(1280x720 becomes 0x0\)"),
    (1e306, InputError, r"`factor` must leave K and the image size finite, got 1e\+306"),
])
def test_bad_scale_factor(cam, factor, err, message):
    with pytest.raises(err, match=message):
        cam.scaled(factor)
    assert cam.scaled(1 / 720).size == (2, 1)


def test_a_scale_that_leaves_no_focal_length_names_the_factor():
    cam = Camera.from_intrinsics(500, 500, 319.5, 239.5, 640, 480)
    with pytest.raises(InputError, match=r"`factor` must leave the focal lengths at least 1 px, got 0.0019 \(fx 500 becomes 0.95\)"):
        cam.scaled(0.0019)


@pytest.mark.parametrize("name, value, err, message", [
    ("fx", "100", DTypeError, r"`fx` must be a real number, got str '100'"),
    ("cy", None, DTypeError, r"`cy` must be a real number, got NoneType"),
    ("fy", True, DTypeError, r"`fy` must be a real number, got bool"),
    ("cx", np.nan, InputError, r"`cx` must be finite, got nan"),
])
def test_bad_from_intrinsics(name, value, err, message):
    kw = {"fx": 100, "fy": 100, "cx": 50, "cy": 50, name: value}
    with pytest.raises(err, match=message):
        Camera.from_intrinsics(**kw, width=101, height=101)


def test_distort_normalized_closed_form():
    xn = np.array([[0.3, -0.2]])
    k1, k2, p1, p2, k3 = DIST
    x, y = xn[0]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    expected = [x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y]
    np.testing.assert_allclose(distort_normalized(DIST, xn)[0], expected, rtol=1e-15)
    np.testing.assert_array_equal(distort_normalized(np.zeros(5), xn), xn)


def test_camera_file_round_trip(tmp_path, cam):
    path = tmp_path / "cam.json"
    save_camera(path, cam)
    back = load_camera(path)
    np.testing.assert_array_equal(back.K, cam.K)
    np.testing.assert_array_equal(back.dist, cam.dist)
    assert back.size == cam.size
    data = json.loads(path.read_text())
    assert set(data) == {"width", "height", "K", "dist"}
    # Without distortion the field is left out.
    plain = Camera(K0, 1280, 720)
    save_camera(path, plain)
    assert "dist" not in json.loads(path.read_text())
    assert not load_camera(path).has_distortion


def test_camera_from_dict_forms_and_errors():
    c = Camera.from_dict({"width": 4, "height": 3, "fx": 2, "fy": 3, "cx": 1.5, "cy": 1})
    np.testing.assert_array_equal(c.K, [[2, 0, 1.5], [0, 3, 1], [0, 0, 1]])
    with pytest.raises(DatasetError, match=r"cam.json: unknown camera fields \['focal'\]"):
        Camera.from_dict({"width": 4, "height": 3, "K": np.eye(3).tolist(), "focal": 1}, source="cam.json")
    with pytest.raises(DatasetError, match=r"cam.json: camera field `height` is missing"):
        Camera.from_dict({"width": 4, "K": np.eye(3).tolist()}, source="cam.json")
    with pytest.raises(DatasetError, match=r"cam.json: camera needs `K` or all of fx, fy, cx, cy; missing \['cy'\]"):
        Camera.from_dict({"width": 4, "height": 3, "fx": 1, "fy": 1, "cx": 1}, source="cam.json")
    with pytest.raises(DatasetError, match=r"cam.json: invalid camera: .*`K` must have fx >= 1"):
        Camera.from_dict({"width": 4, "height": 3, "K": (-np.eye(3)).tolist()}, source="cam.json")
    with pytest.raises(DatasetError, match=r"cam.json: invalid camera"):
        Camera.from_dict({"width": 4, "height": 3, "K": [1, 2, 3]}, source="cam.json")
    with pytest.raises(DatasetError, match="cam.json: a camera must be a JSON object, got list"):
        Camera.from_dict([1], source="cam.json")


def test_load_camera_errors(tmp_path):
    with pytest.raises(MissingFileError, match=r"camera file .*nope.json does not exist"):
        load_camera(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"width": 4,')
    with pytest.raises(DatasetError, match=r"bad.json: not valid JSON"):
        load_camera(bad)


def _conic_distance_px(C, xy):
    """First-order (Sampson) distance in pixels of points from the conic ``p^T C p = 0``."""
    p = np.column_stack([xy, np.ones(len(xy))])
    algebraic = np.einsum("ni,ij,nj->n", p, C, p)
    grad = 2.0 * (p @ C.T)[:, :2]
    return np.abs(algebraic) / np.linalg.norm(grad, axis=1)


def test_horizontal_circle_projects_to_the_analytic_conic(tube):
    # The contact curve of an upright cylinder is a circle of the inner radius at the liquid
    # plane; its image is the conic C = H^-T diag(1, 1, -r^2) H^-1 with H = K [r1 r2 t'].
    cam = Camera(K0, 1280, 720)
    camera_from_container = invert(look_at([0.25, -0.3, 0.18], [0.0, 0.0, 0.04]))
    height = 0.03
    cc = tube.contact_curve(height, n=64)
    r = tube.cavity.r0
    z = tube.cavity.z0 + height
    xy = cam.project(apply(camera_from_container, cc.points_in_container))
    R, t = camera_from_container[:3, :3], camera_from_container[:3, 3]
    H = K0 @ np.column_stack([R[:, 0], R[:, 1], t + z * R[:, 2]])
    Hinv = np.linalg.inv(H)
    C = Hinv.T @ np.diag([1.0, 1.0, -r * r]) @ Hinv
    size_px = np.ptp(xy, axis=0).max()
    assert size_px > 50  # a sizeable ellipse, so the relative check below means something
    assert _conic_distance_px(C, xy).max() < 1e-9 * size_px
    # OpenCV's ellipse fit of the same points has the conic's centre.
    (cx, cy), _, _ = cv2.fitEllipse(xy.astype(np.float32))
    centre = np.linalg.solve(C[:2, :2], -C[:2, 2])
    np.testing.assert_allclose([cx, cy], centre, atol=0.05)
    # A circle 1 % larger is far off the conic: the check has teeth.
    bigger = cam.project(apply(camera_from_container, cc.points_in_container * [1.01, 1.01, 1.0]))
    assert _conic_distance_px(C, bigger).min() > 1e-3 * size_px


def test_functional_core_does_not_modify_inputs(cam, rng):
    from geolevel.camera import project_points, unproject_normalized

    P = points_in_view(rng, 10)
    P0 = P.copy()
    xy = project_points(cam.K, cam.dist, P)
    xy0 = xy.copy()
    unproject_normalized(cam.K, cam.dist, xy)
    cam.unproject(xy, P[:, 2])
    np.testing.assert_array_equal(P, P0)
    np.testing.assert_array_equal(xy, xy0)
