import numpy as np
import pytest
import trimesh
from conftest import tilted_up

from geolevel.container import meshes
from geolevel.container.meshes import BOTTOM, SIDE, TOP


def polygon_factor(n: int) -> float:
    """Area of the regular n-gon inscribed in the unit circle."""
    return n / 2 * np.sin(2 * np.pi / n)


def on_box_boundary(points, lo, hi, atol=1e-15):
    """Each point inside the box and on one of its faces."""
    inside = np.all((points >= lo - atol) & (points <= hi + atol), axis=1)
    gap = np.minimum(np.abs(points - lo), np.abs(points - hi)).min(axis=1)
    return inside & (gap <= atol)


@pytest.mark.parametrize("segments", [3, 8, 100])
def test_lathe_cylinder_is_closed_outward_with_exact_volume(segments):
    v, f = meshes.lathe([(0.0, 0.0), (0.5, 0.0), (0.5, 2.0), (0.0, 2.0)], segments)
    assert v.shape == (2 + 2 * segments, 3) and f.shape == (4 * segments, 3)
    assert f.dtype == np.int64
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.is_winding_consistent
    expected = polygon_factor(segments) * 0.25 * 2.0
    assert m.volume == pytest.approx(expected, rel=1e-12)  # positive: faces point outward
    assert meshes.volume_below(v, f, np.array([0, 0, 1.0]), 10.0) == pytest.approx(expected, rel=1e-12)


def test_lathe_frustum_volume():
    n = 64
    v, f = meshes.lathe([(0.0, 0.0), (1.0, 0.0), (2.0, 3.0), (0.0, 3.0)], n)
    # A prism-like solid over similar polygons: the frustum formula with the polygon's area factor.
    expected = polygon_factor(n) * 3.0 * (1.0 + 2.0 + 4.0) / 3.0
    assert trimesh.Trimesh(v, f).volume == pytest.approx(expected, rel=1e-12)


def test_box_mesh():
    v, f = meshes.box(0.5, 0.25, 0.1, 0.4)
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.volume == pytest.approx(1.0 * 0.5 * 0.3, rel=1e-14)
    np.testing.assert_array_equal(v.min(axis=0), [-0.5, -0.25, 0.1])
    np.testing.assert_array_equal(v.max(axis=0), [0.5, 0.25, 0.4])


def test_open_box_shell_is_closed_with_the_wall_volume():
    v, f = meshes.open_box_shell((0.5, 0.3), (0.45, 0.25), 0.1, 1.0)
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume == pytest.approx(1.0 * 0.6 * 1.0 - 0.9 * 0.5 * 0.9, rel=1e-13)


def test_face_labels_on_a_lathe():
    v, f = meshes.lathe([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], 12)
    lab = meshes.face_labels(v, f)
    assert lab.shape == (len(f),)
    z = v[f][:, :, 2]
    assert np.all(lab[np.all(z == 0.0, axis=1)] == BOTTOM)
    assert np.all(lab[np.all(z == 1.0, axis=1)] == TOP)
    assert np.sum(lab == SIDE) == 24 and np.sum(lab == BOTTOM) == 12 and np.sum(lab == TOP) == 12


def test_volume_below_box_closed_forms(rng):
    hx, hy, z0, z1 = 0.3, 0.2, 0.1, 0.9
    v, f = meshes.box(hx, hy, z0, z1)
    area = 4 * hx * hy
    assert meshes.volume_below(v, f, np.array([0, 0, 1.0]), z0 - 1e-3) == 0.0
    assert meshes.volume_below(v, f, np.array([0, 0, 1.0]), 0.35) == pytest.approx(area * 0.25, rel=1e-14)
    for _ in range(20):
        # A plane that meets only the side faces: volume = area x its height at the centre.
        n = tilted_up(rng.uniform(0, 0.3), rng.uniform(0, 2 * np.pi))
        zc = rng.uniform(0.3, 0.7)
        V = meshes.volume_below(v, f, n, n[2] * zc)
        assert V == pytest.approx(area * (zc - z0), rel=1e-12)
        # Any plane through the centre halves the box (point symmetry).
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        centre = np.array([0, 0, (z0 + z1) / 2])
        assert meshes.volume_below(v, f, u, float(u @ centre)) == pytest.approx(area * (z1 - z0) / 2, rel=1e-12)


def test_volume_below_is_complementary(rng):
    v, f = meshes.lathe([(0.0, 0.0), (0.03, 0.0), (0.04, 0.1), (0.0, 0.1)], 48)
    total = trimesh.Trimesh(v, f).volume
    for _ in range(10):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        c = float(rng.uniform(*np.sort(v @ u)[[0, -1]]))
        below = meshes.volume_below(v, f, u, c)
        above = meshes.volume_below(v, f, -u, -c)
        assert 0 < below < total
        assert below + above == pytest.approx(total, rel=1e-12)


def test_plane_section_of_a_box(rng):
    lo, hi = np.array([-0.3, -0.2, 0.1]), np.array([0.3, 0.2, 0.9])
    v, f = meshes.box(0.3, 0.2, 0.1, 0.9)
    labels = meshes.face_labels(v, f)
    for _ in range(10):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        c = float(u @ rng.uniform(lo * 0.5, hi * 0.5))
        loops = meshes.plane_section(v, f, u, c, labels)
        assert len(loops) == 1
        pts, lab = loops[0]
        assert pts.shape[1] == 3 and lab.shape == (len(pts),)
        assert np.abs(pts @ u - c).max() < 1e-15
        assert np.all(on_box_boundary(pts, lo, hi))
        # Oriented counter-clockwise about the plane normal.
        closed = np.vstack([pts, pts[:1]])
        assert np.dot(np.cross(closed[:-1], closed[1:]).sum(axis=0), u) > 0
    assert meshes.plane_section(v, f, np.array([0, 0, 1.0]), 5.0) == []


def test_plane_section_of_a_shell_has_two_loops_longest_first():
    v, f = meshes.open_box_shell((0.5, 0.5), (0.4, 0.4), 0.1, 1.0)
    loops = meshes.plane_section(v, f, np.array([0, 0, 1.0]), 0.5)
    assert len(loops) == 2
    outer, inner = loops[0][0], loops[1][0]
    assert np.abs(outer[:, :2]).max() == pytest.approx(0.5) and np.abs(inner[:, :2]).max() == pytest.approx(0.4)


def test_plane_section_labels_bottom_segments():
    v, f = meshes.box(0.5, 0.5, 0.0, 1.0)
    labels = meshes.face_labels(v, f)
    pts, lab = meshes.plane_section(v, f, np.array([0, 1.0, 0]), 0.1, labels)[0]
    assert set(lab.tolist()) == {SIDE, BOTTOM, TOP}
    # A segment labelled BOTTOM starts at a point of the bottom face and ends at another.
    nxt = np.roll(pts, -1, axis=0)
    assert np.all(pts[lab == BOTTOM, 2] == 0.0) and np.all(nxt[lab == BOTTOM, 2] == 0.0)
    assert np.all(pts[lab == TOP, 2] == 1.0) and np.all(nxt[lab == TOP, 2] == 1.0)


@pytest.mark.parametrize("n", [1, 4, 8, 13])
def test_resample_loop_evenly_spaced(n):
    sq = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    p, lab = meshes.resample_loop(sq, np.array([0, 1, 2, 3]), n)
    assert p.shape == (n, 3) and lab.shape == (n,)
    closed = np.vstack([p, p[:1]])
    if n >= 4:
        # Corners cut at most one step short; with 4 | n the steps are exact.
        steps = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        if n % 4 == 0:
            np.testing.assert_allclose(steps, 4.0 / n, rtol=1e-14)
    # Every point on the square's boundary, carrying the label of the edge it starts on.
    assert on_box_boundary(p, np.zeros(3), np.array([1, 1, 0])).all()
    arc = np.arange(n) * 4.0 / n
    np.testing.assert_array_equal(lab, np.floor(arc + 1e-12).astype(int))
    walk = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], float)
    k, t = np.floor(arc + 1e-12).astype(int), (arc - np.floor(arc + 1e-12))[:, None]
    np.testing.assert_allclose(p, walk[k] + np.clip(t, 0, None) * (walk[k + 1] - walk[k]), atol=1e-15)


def test_clip_below_is_closed_and_exact(rng):
    v, f = meshes.lathe([(0.0, 0.0), (0.03, 0.0), (0.04, 0.1), (0.0, 0.1)], 64)
    for _ in range(5):
        u = tilted_up(rng.uniform(0, 1.2), rng.uniform(0, 2 * np.pi))
        lo, hi = np.sort(v @ u)[[0, -1]]
        c = float(lo + rng.uniform(0.2, 0.8) * (hi - lo))
        v2, f2 = meshes.clip_below(v, f, u, c)
        m = trimesh.Trimesh(v2, f2)
        assert m.is_watertight and m.is_winding_consistent
        assert (v2 @ u).max() <= c + 1e-12
        assert m.volume == pytest.approx(meshes.volume_below(v, f, u, c), rel=1e-12)


def test_lathe_segments_must_be_an_integer_of_at_least_3():
    from geolevel.errors import DTypeError, InputError

    prof = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    with pytest.raises(InputError, match="`segments` must be >= 3, got -1"):
        meshes.lathe(prof, -1)
    with pytest.raises(InputError, match="`segments` must be >= 3, got 2"):
        meshes.lathe(prof, 2)
    with pytest.raises(DTypeError, match="`segments` must be an integer"):
        meshes.lathe(prof, "8")
