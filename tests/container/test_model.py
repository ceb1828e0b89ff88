import numpy as np
import pytest
import trimesh
from conftest import tilted_up
from hypothesis import given, settings
from hypothesis import strategies as st

from geolevel.container import BOTTOM, SIDE, TOP, UPRIGHT, ContactCurve, box, cylinder, from_mesh, frustum, meshes
from geolevel.errors import DTypeError, GeometryError, InputError, ShapeError

Z = np.array(UPRIGHT)
HYPO = settings(max_examples=15, deadline=None, database=None, derandomize=True)
# Hypothesis re-runs a test body many times; it wants module-level data, not fixtures.
TUBE = cylinder("tube", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
CUP = frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.045, height=0.12, wall=0.002, bottom=0.005)
FLASK = box("flask", width=0.1, depth=0.04, height=0.15, wall=0.001, bottom=0.001, closed=True)


def on_box_cavity_boundary(container, p, atol=1e-15):
    c = container.cavity
    lo, hi = np.array([-c.half_x, -c.half_y, c.z0]), np.array([c.half_x, c.half_y, c.z1])
    inside = np.all((p >= lo - atol) & (p <= hi + atol), axis=1)
    return inside & (np.minimum(np.abs(p - lo), np.abs(p - hi)).min(axis=1) <= atol)


def signed_area_about(points, u):
    closed = np.vstack([points, points[:1]])
    return 0.5 * np.dot(np.cross(closed[:-1], closed[1:]).sum(axis=0), u)


# ---- volumes --------------------------------------------------------------------------------


def test_smoke(tube):
    assert tube.kind == "cylinder" and tube.name == "tube"
    assert tube.height == pytest.approx(0.1, abs=1e-15)
    assert tube.inner_bottom() == pytest.approx(0.002, abs=1e-15)
    assert tube.max_height() == pytest.approx(0.098, abs=1e-15)
    assert tube.volume(0.0) == 0.0


def test_upright_cylinder_volume_closed_form(tube):
    r = 0.019
    for h in (1e-6, 0.01, 0.05, 0.098):
        assert tube.volume(h) == pytest.approx(np.pi * r * r * h, rel=1e-12)
    assert tube.capacity() == pytest.approx(np.pi * r * r * 0.098, rel=1e-12)


def test_upright_frustum_volume_closed_form(cup):
    c = cup.cavity
    for h in (0.001, 0.04, cup.max_height()):
        r1 = c.radius_at(c.z0 + h)
        assert cup.volume(h) == pytest.approx(np.pi * h * (c.r0**2 + c.r0 * r1 + r1**2) / 3, rel=1e-12)


def test_box_volumes_closed_form(open_box, flask):
    c = open_box.cavity
    area = 4 * c.half_x * c.half_y
    assert open_box.volume(0.03) == pytest.approx(area * 0.03, rel=1e-12)
    # Tilted: a level plane meeting only the side walls holds area x its height at the axis.
    u = tilted_up(0.1, 0.5)
    h = 0.05
    z_axis = (open_box.inner_bottom(u) + h) / u[2]
    assert open_box.volume(h, up=u) == pytest.approx(area * (z_axis - c.z0), rel=1e-12)
    # A closed box lying flat on its broad side: a slab of the cavity.
    fc = flask.cavity
    assert flask.volume(0.01, up=[0, 1, 0]) == pytest.approx(2 * fc.half_x * 0.01 * (fc.z1 - fc.z0), rel=1e-12)


def test_tilted_cylinder_volume_closed_form(tube):
    # The plane meets only the wall: V = pi r^2 (axial height of the plane at the axis).
    r, z0 = tube.cavity.r0, tube.cavity.z0
    for angle, az in ((0.1, 0.0), (0.3, 1.0), (0.6, 4.0)):
        u = tilted_up(angle, az)
        reach = r * np.tan(angle)
        for h in (2 * reach + 1e-4, 0.05):
            axial = (tube.inner_bottom(u) + h) / u[2] - z0
            assert axial - reach > 0 and axial + reach < tube.cavity.z1 - z0
            assert tube.volume(h, up=u) == pytest.approx(np.pi * r * r * axial, rel=1e-10)


@pytest.mark.parametrize("angle", [0.2, 0.7, 1.3])
def test_tilted_frustum_volume_against_fine_meshes_and_trimesh(cup, rng, angle):
    u = tilted_up(angle, rng.uniform(0, 2 * np.pi))
    coarse, fine = cup.cavity_mesh(4096), cup.cavity_mesh(16384)
    hmax = cup.max_height(u)
    for frac in (0.3, 0.8):
        h = frac * hmax
        offset = cup.inner_bottom(u) + h
        exact = cup.volume(h, up=u)
        v4 = meshes.volume_below(*coarse, u, offset)
        v16 = meshes.volume_below(*fine, u, offset)
        assert v4 < v16 < exact  # inscribed meshes lie inside the solid
        assert exact == pytest.approx(v4, rel=1e-5)
        # The inscribed n-gon's error falls as 1/n^2: Richardson's extrapolation is the limit.
        assert exact == pytest.approx(v16 + (v16 - v4) / 15, rel=1e-9)
        liquid = trimesh.Trimesh(*cup.liquid_mesh(h, up=u, segments=4096))
        assert liquid.is_watertight and liquid.is_winding_consistent
        assert liquid.volume == pytest.approx(v4, rel=1e-9)
    assert trimesh.Trimesh(*coarse).volume == pytest.approx(cup.cavity.volume, rel=1e-6)


def test_tilted_cylinder_volume_near_the_bottom_closed_form(tube, rng):
    # A plane through the bottom disk cuts a cylindrical wedge (an ungula): with a the distance
    # of its chord beyond the axis, V = tan(angle) * integral over x < a of (a - x) dA. Thin
    # wedges are summed by Gauss-Legendre in y = r + x = (r + a) s^2, which has no cancellation.
    r, z0 = tube.cavity.r0, tube.cavity.z0
    s, w = np.polynomial.legendre.leggauss(40)
    s, w = (s + 1) / 2, w / 2
    for _ in range(20):
        angle = rng.uniform(0.05, 1.4)
        u = tilted_up(angle, rng.uniform(0, 2 * np.pi))
        # delta = r + a, the chord's distance from the lowest rim point: the plane meets the
        # bottom (delta < 2r) and stays below the opening (its rise tan(angle) delta < L).
        L = tube.cavity.z1 - z0
        delta = min(2 * r, 0.9 * L / np.tan(angle)) * 10.0 ** rng.uniform(-6, 0)
        h = delta * np.sin(angle)
        expected = np.tan(angle) * 4 * delta**2.5 * np.sum(w * (1 - s * s) * s * s * np.sqrt(2 * r - delta * s * s))
        assert tube.volume(h, up=u) == pytest.approx(expected, rel=1e-10)
        assert tube.height_for_volume(expected, up=u) == pytest.approx(h, abs=1e-9)


def test_upside_down_open_frustum_holds_nothing(cup):
    assert cup.max_height(tilted_up(2.0, 0.3)) == 0.0
    assert cup.volume(0.0, up=tilted_up(2.0, 0.3)) == 0.0


def test_tilted_box_volume_against_trimesh(open_box, rng):
    for _ in range(5):
        u = tilted_up(rng.uniform(0.1, 1.2), rng.uniform(0, 2 * np.pi))
        h = rng.uniform(0.2, 0.9) * open_box.max_height(u)
        liquid = trimesh.Trimesh(*open_box.liquid_mesh(h, up=u))
        assert liquid.is_watertight
        assert liquid.volume == pytest.approx(open_box.volume(h, up=u), rel=1e-12)
    assert trimesh.Trimesh(*open_box.cavity_mesh()).volume == pytest.approx(open_box.capacity(), rel=1e-12)


def test_volume_is_monotone(cup):
    u = tilted_up(0.5, 0.3)
    hs = np.linspace(0, cup.max_height(u), 25)
    vols = cup.volume_table(hs, up=u)
    assert np.all(np.diff(vols) > 0)


@pytest.mark.parametrize("n", [0, 1, 5])
def test_volume_table_shapes(tube, n):
    hs = np.linspace(0, 0.09, n)
    out = tube.volume_table(hs)
    assert out.shape == (n,)
    np.testing.assert_array_equal(out, [tube.volume(h) for h in hs])


# ---- the inverse ----------------------------------------------------------------------------


@pytest.mark.parametrize("up", [UPRIGHT, tuple(tilted_up(0.4, 1.0)), tuple(tilted_up(1.2, 2.0))])
def test_height_for_volume_round_trip(tube, cup, open_box, up):
    for c in (tube, cup, open_box):
        hmax = c.max_height(up)
        for frac in (0.01, 0.5, 0.97):
            h = frac * hmax
            assert c.height_for_volume(c.volume(h, up=up), up=up) == pytest.approx(h, abs=1e-9)
        assert c.height_for_volume(0.0, up=up) == 0.0
        assert c.height_for_volume(c.capacity(up), up=up) == pytest.approx(hmax, abs=1e-9)


@HYPO
@given(angle=st.floats(0.0, 1.4), azimuth=st.floats(0.0, 2 * np.pi), frac=st.floats(0.01, 0.99))
def test_height_for_volume_inverse_any_up(angle, azimuth, frac):
    cup = CUP
    u = tilted_up(angle, azimuth)
    h = frac * cup.max_height(u)
    assert cup.height_for_volume(cup.volume(h, up=u), up=u) == pytest.approx(h, abs=1e-9)


def test_height_for_volume_errors(tube):
    with pytest.raises(InputError, match=r"`volume` .* mL is more than 'tube' holds for this up"):
        tube.height_for_volume(tube.capacity() * 1.001)
    with pytest.raises(InputError, match="`volume` must be >= 0"):
        tube.height_for_volume(-1e-6)
    with pytest.raises(DTypeError, match="`volume` must be a real number"):
        tube.height_for_volume("10 mL")


# ---- max height, spill, bad heights ---------------------------------------------------------


def test_spill_above_the_opening(tube):
    with pytest.raises(InputError, match=r"`height` 98.100 mm is above the opening of 'tube' .* spill"):
        tube.volume(0.0981)
    with pytest.raises(InputError, match="spill"):
        tube.contact_curve(0.2)
    with pytest.raises(InputError, match="spill"):
        tube.liquid_mesh(0.2)


def test_tilted_open_cylinder_max_height_analytic(tube):
    # The lowest point of the rim and of the bottom are on the same side: h_max = L cos(angle).
    L = tube.cavity.z1 - tube.cavity.z0
    for angle in (0.0, 0.3, 1.0, 1.5):
        u = tilted_up(angle, 2.0)
        assert tube.max_height(u) == pytest.approx(L * np.cos(angle), abs=1e-15)
        tube.volume(tube.max_height(u), up=u)  # brimful does not spill
        with pytest.raises(InputError, match="spill"):
            tube.volume(tube.max_height(u) + 1e-6, up=u)
    assert tube.max_height([1.0, 0.0, 0.0]) == 0.0  # lying on its side, open: holds nothing
    assert tube.max_height([0.0, 0.0, -1.0]) == 0.0  # upside down


def test_tilted_frustum_max_height_analytic(cup):
    c = cup.cavity
    u = tilted_up(0.5, 0.0)
    s = np.sin(0.5)
    lowest_rim = u[2] * c.z1 - c.r1 * s
    lowest_bottom = u[2] * c.z0 - c.r0 * s
    assert cup.max_height(u) == pytest.approx(lowest_rim - lowest_bottom, abs=1e-15)


def test_closed_box_lying_flat_can_be_filled(flask):
    fc = flask.cavity
    inner_depth = 2 * fc.half_y
    up = [0.0, 1.0, 0.0]
    assert flask.max_height(up) == pytest.approx(inner_depth, abs=1e-15)
    assert flask.capacity(up) == pytest.approx(fc.volume, rel=1e-12)
    assert flask.capacity(up) == pytest.approx(flask.capacity(), rel=1e-12)  # same liquid either way
    assert flask.height_for_volume(fc.volume / 2, up=up) == pytest.approx(inner_depth / 2, abs=1e-9)
    # Upside down, a closed vessel holds everything too.
    assert flask.capacity([0, 0, -1.0]) == pytest.approx(fc.volume, rel=1e-12)


def test_open_box_lying_flat_holds_nothing(open_box):
    assert open_box.max_height([0.0, 1.0, 0.0]) == 0.0
    with pytest.raises(InputError, match="spill"):
        open_box.volume(0.001, up=[0.0, 1.0, 0.0])


@pytest.mark.parametrize(
    "height, err, message",
    [
        (-0.001, InputError, r"`height` must be >= 0, got -0.001"),
        (float("nan"), InputError, "`height` must be finite"),
        ("10", DTypeError, "`height` must be a real number"),
        (None, DTypeError, "`height` must be a real number"),
    ],
)
def test_bad_heights(tube, height, err, message):
    for call in (tube.volume, tube.contact_curve, tube.liquid_mesh, tube.liquid_plane):
        with pytest.raises(err, match=message):
            call(height)


def test_bad_up(tube):
    with pytest.raises(InputError, match="`up` must be a non-zero direction"):
        tube.volume(0.01, up=[0, 0, 0])
    with pytest.raises(ShapeError, match=r"`up` must be a \(3,\) vector"):
        tube.volume(0.01, up=[0, 1])


# ---- contact curves -------------------------------------------------------------------------


def check_contact_curve(container, cc: ContactCurve, u, h):
    P = cc.points_in_container
    assert cc.height == h
    np.testing.assert_allclose(cc.up_in_container, u / np.linalg.norm(u), atol=1e-15)
    assert cc.offset == pytest.approx(container.inner_bottom(u) + h, abs=1e-15)
    assert np.abs(P @ cc.up_in_container - cc.offset).max() < 1e-12
    np.testing.assert_allclose(container.heights_of(P, up=u), h, atol=1e-12)
    assert signed_area_about(P, cc.up_in_container) > 0  # counter-clockwise seen from above
    np.testing.assert_array_equal(cc.on_wall, cc.parts == SIDE)


def check_on_frustum_cavity(container, cc, atol=1e-12):
    c, P = container.cavity, cc.points_in_container
    side = cc.parts == SIDE
    r = np.hypot(P[:, 0], P[:, 1])
    assert np.abs(r[side] - c.radius_at(P[side, 2])).max(initial=0) < atol
    assert np.all((P[side, 2] >= c.z0 - atol) & (P[side, 2] <= c.z1 + atol))
    bottom = cc.parts == BOTTOM
    assert np.abs(P[bottom, 2] - c.z0).max(initial=0) < atol and np.all(r[bottom] <= c.r0 + atol)
    top = cc.parts == TOP
    assert np.abs(P[top, 2] - c.z1).max(initial=0) < atol and np.all(r[top] <= c.r1 + atol)


def test_upright_cylinder_contact_curve_is_the_inner_circle(tube):
    for n in (3, 100, 256):
        cc = tube.contact_curve(0.03, n=n)
        assert cc.points_in_container.shape == (n, 3) and cc.parts.shape == (n,)
        check_contact_curve(tube, cc, Z, 0.03)
        np.testing.assert_allclose(np.hypot(*cc.points_in_container[:, :2].T), tube.cavity.r0, rtol=1e-14)
        assert cc.on_wall.all()


def test_contact_curve_at_an_upright_brim_is_the_rim(tube, cup, open_box):
    # Regression: at the brim the plane is the opening's own, and the loop came back empty; a
    # brimful container then had no contact line in the rendered ground truth.
    for c in (tube, cup, open_box):
        hmax = c.max_height()
        cc = c.contact_curve(hmax, n=64)
        assert not cc.empty and cc.on_wall.all() and cc.height == hmax
        np.testing.assert_allclose(cc.points_in_container[:, 2], c.inner_bottom(Z) + hmax, atol=2e-9)
        below = c.contact_curve(hmax - 1e-6, n=64).points_in_container
        assert np.abs(cc.points_in_container - below).max() < 1e-5


@HYPO
@given(angle=st.floats(0.0, np.pi), azimuth=st.floats(0.0, 2 * np.pi), frac=st.floats(0.02, 0.98))
def test_contact_curve_any_up_round(angle, azimuth, frac):
    u = tilted_up(angle, azimuth)
    for c in (TUBE, CUP):
        hmax = c.max_height(u)
        if hmax == 0.0:  # upside down and open: no liquid
            continue
        h = frac * hmax
        cc = c.contact_curve(h, up=u, n=64)
        assert not cc.empty
        check_contact_curve(c, cc, u, h)
        check_on_frustum_cavity(c, cc)  # for the tube: radius == inner radius on SIDE points


def test_tilted_frustum_surface_meeting_the_bottom(cup):
    u = tilted_up(0.6, 0.8)
    cc = cup.contact_curve(0.01, up=u, n=200)
    check_contact_curve(cup, cc, u, 0.01)
    check_on_frustum_cavity(cup, cc)
    counts = np.bincount(cc.parts, minlength=3)
    assert counts[BOTTOM] > 10 and counts[SIDE] > 10 and counts[TOP] == 0
    # Higher up the same tilt meets the wall only.
    cc = cup.contact_curve(0.06, up=u, n=200)
    check_on_frustum_cavity(cup, cc)
    assert np.all(cc.parts == SIDE)


@HYPO
@given(angle=st.floats(0.0, np.pi), azimuth=st.floats(0.0, 2 * np.pi), frac=st.floats(0.02, 0.98))
def test_contact_curve_any_up_closed_box(angle, azimuth, frac):
    flask = FLASK
    u = tilted_up(angle, azimuth)
    h = frac * flask.max_height(u)
    cc = flask.contact_curve(h, up=u, n=64)
    check_contact_curve(flask, cc, u, h)
    assert np.all(on_box_cavity_boundary(flask, cc.points_in_container, atol=1e-12))
    assert TOP not in cc.parts  # a closed box has no opening


def test_contact_curve_box_lying_flat(flask):
    u = np.array([0.0, 1.0, 0.0])
    cc = flask.contact_curve(0.01, up=u, n=128)
    check_contact_curve(flask, cc, u, 0.01)
    P, fc = cc.points_in_container, flask.cavity
    assert np.all(on_box_cavity_boundary(flask, P))
    np.testing.assert_allclose(P[:, 1], -fc.half_y + 0.01, atol=1e-15)
    bottom = cc.parts == BOTTOM
    assert bottom.sum() > 5 and np.all(P[bottom, 2] == fc.z0)
    # The rest is wall: the long sides, and the top wall of the closed flask.
    wall = P[cc.on_wall]
    on_sides = np.abs(np.abs(wall[:, 0]) - fc.half_x) < 1e-15
    on_top = np.abs(wall[:, 2] - fc.z1) < 1e-15
    assert np.all(on_sides | on_top) and on_sides.any() and on_top.any()


def test_contact_curve_empty_at_height_zero(tube, cup, flask):
    for c, u in ((tube, Z), (cup, tilted_up(0.5)), (flask, np.array([0, 1.0, 0]))):
        cc = c.contact_curve(0.0, up=u)
        assert cc.empty and cc.points_in_container.shape == (0, 3) and cc.parts.shape == (0,)
        assert cc.offset == pytest.approx(c.inner_bottom(u), abs=1e-15)


def test_contact_curve_bad_n(tube):
    with pytest.raises(InputError, match="`n` must be >= 3, got 0"):
        tube.contact_curve(0.01, n=0)
    with pytest.raises(DTypeError, match="`n` must be an integer"):
        tube.contact_curve(0.01, n=10.0)


def test_is_open_sees_a_sealed_mesh():
    so = trimesh.creation.icosphere(2, radius=0.05)
    sealed = from_mesh("ball", so.vertices + [0, 0, 0.05], so.faces, so.vertices * 0.9 + [0, 0, 0.05], so.faces)
    assert not sealed.is_open
    assert cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002).is_open
    assert not box("f", width=0.06, depth=0.03, height=0.09, wall=0.002, bottom=0.002, closed=True).is_open


def test_contact_curve_of_a_mesh_container():
    ro, ri = 0.05, 0.045
    so, si = trimesh.creation.icosphere(3, radius=ro), trimesh.creation.icosphere(3, radius=ri)
    ball = from_mesh("ball", so.vertices + [0, 0, ro], so.faces, si.vertices + [0, 0, ro], si.faces)
    u = tilted_up(0.7, 0.2)
    cc = ball.contact_curve(0.03, up=u, n=50)
    check_contact_curve(ball, cc, u, 0.03)
    d = np.linalg.norm(cc.points_in_container - [0, 0, ro], axis=1)
    assert d.max() <= ri + 1e-15 and d.min() > ri * 0.99  # on the inscribed polyhedron


# ---- other queries --------------------------------------------------------------------------


def test_liquid_plane_and_inner_bottom(cup):
    u = tilted_up(0.4, 0.0)
    n, offset = cup.liquid_plane(0.02, up=u)
    np.testing.assert_allclose(n, u, atol=1e-15)
    lowest = u[2] * cup.cavity.z0 - cup.cavity.r0 * np.sin(0.4)
    assert cup.inner_bottom(u) == pytest.approx(lowest, abs=1e-15)
    assert offset == pytest.approx(lowest + 0.02, abs=1e-15)


@pytest.mark.parametrize("n", [0, 1, 6])
def test_heights_of_shapes(tube, n, rng):
    P = rng.normal(size=(n, 3)) * 0.01
    out = tube.heights_of(P, up=[0, 0, 2.0])
    assert out.shape == (n,)
    np.testing.assert_allclose(out, P[:, 2] - 0.002, atol=1e-15)
    with pytest.raises(ShapeError, match=r"`points_in_container` must be an \(N, 3\) array"):
        tube.heights_of(np.zeros(3))


def test_ray_through_wall_meets_outer_then_inner(tube):
    o = np.array([[-1.0, 0.005, 0.05]])
    d = np.array([[1.0, 0.0, 0.0]])
    outer = tube.intersect_outer(o, d)
    inner = tube.intersect_inner(o, d)
    R, r = tube.outer.r0, tube.cavity.r0
    assert outer.t[0] == pytest.approx(1.0 - np.sqrt(R * R - 0.005**2), abs=1e-13)
    assert inner.t[0] == pytest.approx(1.0 - np.sqrt(r * r - 0.005**2), abs=1e-13)
    assert outer.t_near[0] < inner.t_near[0] < inner.t_far[0] < outer.t_far[0]
    assert np.hypot(*outer.points[0, :2]) == pytest.approx(R, rel=1e-12)
    assert np.hypot(*inner.points[0, :2]) == pytest.approx(r, rel=1e-12)
    # From inside the liquid region the first inner hit is on the way out, outward normal.
    h = tube.intersect_inner([[0.0, 0.0, 0.05]], [[0.0, 1.0, 0.0]])
    assert h.t[0] == pytest.approx(r, abs=1e-15) and h.parts[0] == SIDE
    np.testing.assert_allclose(h.normals[0], [0, 1, 0], atol=1e-15)
    # A downward ray inside meets the inner bottom; from above the opening it enters through TOP.
    h = tube.intersect_inner([[0.0, 0.0, 0.2], [0.0, 0.0, 0.05]], [[0, 0, -1.0], [0, 0, -1.0]])
    assert h.parts.tolist() == [TOP, BOTTOM]
    np.testing.assert_allclose(h.t, [0.1, 0.048], atol=1e-15)


def test_meshes_of_the_container_are_closed(tube, cup, open_box, flask):
    for c in (tube, cup, open_box, flask):
        outer = trimesh.Trimesh(*c.outer_mesh(256))
        cavity = trimesh.Trimesh(*c.cavity_mesh(256))
        wall = trimesh.Trimesh(*c.wall_mesh(256))
        for m in (outer, cavity, wall):
            assert m.is_watertight and m.is_winding_consistent and m.volume > 0
        assert wall.volume == pytest.approx(outer.volume - cavity.volume, rel=1e-9)


def test_wall_mesh_of_a_mesh_container_raises():
    s = trimesh.creation.icosphere(2, radius=0.05)
    ball = from_mesh("ball", s.vertices + [0, 0, 0.05], s.faces, s.vertices * 0.9 + [0, 0, 0.05], s.faces)
    with pytest.raises(GeometryError, match="'ball': a mesh container has no wall mesh"):
        ball.wall_mesh()


def test_model_frame_and_spec_fields(tube):
    T = tube.model_from_container
    np.testing.assert_array_equal(T[:3, :3], np.eye(3))
    np.testing.assert_allclose(T[:3, 3], [0, 0, -0.05], atol=1e-15)  # BOP models are centred
    np.testing.assert_allclose(tube.to_model(np.array([[0.0, 0.0, 0.1]])), [[0, 0, 0.05]], atol=1e-15)
    with pytest.raises(ValueError):
        T[0, 0] = 2.0
    assert tube.material is None and tube.nominal_capacity_ml is None
    with pytest.raises(TypeError):
        tube.spec["kind"] = "box"  # read-only mapping


def test_mesh_segments_must_be_an_integer_of_at_least_3(tube, flask):
    for method in (tube.outer_mesh, tube.cavity_mesh, tube.wall_mesh, flask.outer_mesh):
        with pytest.raises(InputError, match="`segments` must be >= 3, got -1"):
            method(-1)
        with pytest.raises(InputError, match="`segments` must be >= 3, got 0"):
            method(0)
        with pytest.raises(DTypeError, match="`segments` must be an integer, got float 2.5"):
            method(2.5)
    with pytest.raises(InputError, match="`segments` must be >= 3, got 2"):
        tube.liquid_mesh(0.01, segments=2)
    v, f = tube.outer_mesh(3)  # a triangular prism: the fewest that enclose a volume
    assert trimesh.Trimesh(v, f).volume > 0


def test_wall_points_bad_heights_and_n(tube, flask):
    for c in (tube, flask):
        with pytest.raises(DTypeError, match="`heights` must be a number or an array of numbers \\(m\\), got str 'a'"):
            c.wall_points("a")
        with pytest.raises(InputError, match="`heights` must be finite, got 1 non-finite values"):
            c.wall_points([0.01, np.nan])
        with pytest.raises(InputError, match="`n` must be >= 3, got 0"):
            c.wall_points(0.01, n=0)
        with pytest.raises(DTypeError, match="`n` must be an integer"):
            c.wall_points(0.01, n=8.0)
    p, nrm = tube.wall_points(0.01, n=3)
    assert p.shape == nrm.shape == (1, 3, 3)
