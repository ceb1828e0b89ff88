"""Rays of pixels through a container's wall (`through_wall`), against the hand-written tracer."""

import numpy as np
import pytest
from conftest import trace_through_wall

from geolevel import Camera
from geolevel.container import box, cylinder
from geolevel.errors import InputError
from geolevel.physics import refract
from geolevel.projection import through_wall
from geolevel.transforms import invert, look_at

CAM = Camera.from_intrinsics(550.0, 550.0, 319.5, 239.5, 640, 480)
BEAKER = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
FLASK = box("flask", width=0.06, depth=0.03, height=0.09, wall=0.002, bottom=0.002, closed=True)


def _front_wall_pixels(container, T, n=40):
    """Pixels of outer-wall points on the front face (y < 0), 20 to 70 mm up, across 60 % of its width."""
    z = np.linspace(0.02, 0.07, n)
    if container.spec["kind"] == "cylinder":
        x = np.linspace(-0.6, 0.6, n) * container.outer.r0
        y = -np.sqrt(container.outer.r0**2 - x**2)
    else:
        x = np.linspace(-0.6, 0.6, n) * container.outer.half_x
        y = np.full(n, -container.outer.half_y)
    X = np.stack([x, y, z], axis=1)
    return CAM.project(X @ T[:3, :3].T + T[:3, 3])


@pytest.mark.parametrize("container", [BEAKER, FLASK], ids=["cylinder", "closed box"])
@pytest.mark.parametrize("elevation", [0.0, 30.0, 60.0])
def test_through_wall_matches_the_hand_tracer(container, elevation):
    e = np.radians(elevation)
    T = invert(look_at([0.0, -0.3 * np.cos(e), 0.045 + 0.3 * np.sin(e)], [0.0, 0.0, 0.045]))
    xy = _front_wall_pixels(container, T)
    got = through_wall(CAM, T, container, xy, 1.5)
    want = trace_through_wall(CAM, container, T, xy, 1.5)
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_through_wall_lands_lower_from_above_and_straight_head_on():
    T = invert(look_at([0.0, -0.3, 0.045], [0.0, 0.0, 0.045]))  # level with the point: no bend
    xy = CAM.project((T @ [0.0, -0.035, 0.045, 1.0])[None, :3])
    np.testing.assert_allclose(through_wall(CAM, T, BEAKER, xy, 1.5)[0], [0.0, -0.033, 0.045], atol=1e-9)
    T = invert(look_at([0.0, -0.335, 0.345], [0.0, -0.035, 0.045]))  # 45 degrees down onto the point
    xy = CAM.project((T @ [0.0, -0.035, 0.045, 1.0])[None, :3])
    straight = 0.045 - 0.002  # tan 45 = 1: a straight ray would drop the wall's thickness
    p = through_wall(CAM, T, BEAKER, xy, 1.5)[0]
    assert straight < p[2] < 0.045 and np.isclose(np.hypot(p[0], p[1]), 0.033)
    assert np.isclose(0.045 - p[2], 0.002 * np.tan(np.arcsin(np.sin(np.radians(45)) / 1.5)), atol=1e-9)


@pytest.mark.parametrize("elevation", [30.0, 60.0])
def test_a_closed_top_wall_bends_rays_like_a_side_wall(elevation):
    # Pixels on the closed flask's top wall, seen from above: glass, not an opening.
    e = np.radians(elevation)
    T = invert(look_at([0.0, -0.3 * np.cos(e), 0.09 + 0.3 * np.sin(e)], [0.0, 0.0, 0.09]))
    g = np.linspace(-0.6, 0.6, 7)
    X = np.array([[x * FLASK.outer.half_x, y * FLASK.outer.half_y, FLASK.outer.z1] for x in g for y in g])
    xy = CAM.project(X @ T[:3, :3].T + T[:3, 3])
    np.testing.assert_allclose(through_wall(CAM, T, FLASK, xy, 1.5), trace_through_wall(CAM, FLASK, T, xy, 1.5), atol=1e-9)


def test_the_rim_is_glass_and_the_opening_air():
    T = invert(look_at([0.0, -0.3, 0.35], [0.0, 0.0, 0.095]))
    rim = np.array([[0.0, -0.034, 0.095]])                      # on the rim's top, between 33 and 35 mm
    xy = CAM.project(rim @ T[:3, :3].T + T[:3, 3])
    p = through_wall(CAM, T, BEAKER, xy, 1.5)[0]
    d = (invert(T)[:3, :3] @ CAM.rays(xy)[0])
    bent = refract(d[None], np.array([[0.0, 0.0, 1.0]]), 1 / 1.5)[0]
    # On the inner wall, along the ray bent at the rim's top.
    assert np.hypot(p[0], p[1]) == pytest.approx(0.033, abs=1e-9) and p[2] < 0.095
    np.testing.assert_allclose(np.cross(p - rim[0], bent), 0.0, atol=1e-12)


def test_through_wall_bad_input_names_the_parameter():
    T = invert(look_at([0.0, -0.3, 0.35], [0.0, 0.0, 0.095]))
    with pytest.raises(InputError, match="`wall_ior` must be a refractive index >= 1"):
        through_wall(CAM, T, BEAKER, np.array([[320.0, 240.0]]), 0.5)
    with pytest.raises(InputError, match="`camera_from_container`"):
        through_wall(CAM, np.eye(3), BEAKER, np.array([[320.0, 240.0]]), 1.5)
    with pytest.raises(InputError, match="`xy_in_image`"):
        through_wall(CAM, T, BEAKER, np.array([[np.nan, 240.0]]), 1.5)


def test_through_wall_the_opening_is_air_and_misses_are_nan():
    T = invert(look_at([0.0, -0.05, 0.4], [0.0, 0.0, 0.0]))  # looking into the beaker from above
    inside = CAM.project((T @ [0.0, 0.02, 0.05, 1.0])[None, :3])  # through the opening to the back wall
    p = through_wall(CAM, T, BEAKER, inside, 1.5)[0]
    d = (invert(T) @ [*CAM.rays(inside)[0], 0.0])[:3]
    origin = invert(T)[:3, 3]
    # Straight on: the point lies on the pixel's own ray.
    np.testing.assert_allclose(np.cross(p - origin, d), 0.0, atol=1e-12)
    away = np.array([[5.0, 5.0]])
    assert np.all(np.isnan(through_wall(CAM, T, BEAKER, away, 1.5)))
    assert through_wall(CAM, T, BEAKER, np.zeros((0, 2)), 1.5).shape == (0, 3)


def test_a_clipped_polygon_rasterises_as_the_whole_one_inside_the_window():
    import cv2

    from geolevel.projection import clip_polygon

    def raster(p, shape=(80, 100)):
        m = np.zeros(shape, np.uint8)
        if len(p) >= 3:
            cv2.fillPoly(m, [np.round(p * 16).astype(np.int32).reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=4)
        return m

    rng = np.random.default_rng(3)
    for _ in range(20):
        pts = rng.uniform(-150, 250, size=(8, 2)).astype(np.float32)   # reaching well past a 100x80 canvas
        poly = cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)
        whole, part = raster(poly), raster(clip_polygon(poly, (-1.0, -1.0, 101.0, 81.0)))
        # The same pixels but where an edge passes: its raster depends on where the edge ends.
        edges = np.zeros_like(whole)
        cv2.polylines(edges, [np.round(poly * 16).astype(np.int32).reshape(-1, 1, 2)], True, 1, thickness=3, shift=4)
        assert not np.any((whole != part) & (edges == 0))
        assert abs(int(whole.sum()) - int(part.sum())) <= 0.05 * max(whole.sum(), 1) + 50
