import math

import numpy as np
import pytest
import trimesh

from geolevel.container import cad, frustum
from geolevel.errors import DTypeError, GeometryError, InputError, MissingFileError


def revolved(r_bottom, r_top, height, sections=192):
    """A closed outer solid of revolution (m), outward faces, made by trimesh."""
    m = trimesh.creation.revolve([[0, 0], [r_bottom, 0], [r_top, height], [0, height]], sections=sections)
    if m.volume < 0:
        m.invert()
    assert m.is_watertight
    return m


def exact_cavity_m3(r_bottom, r_top, height, wall, bottom):
    return frustum("ref", bottom_outer_radius=r_bottom, top_outer_radius=r_top, height=height, wall=wall, bottom=bottom).capacity()


def polygon_factor(sections):
    """Area of a regular polygon over its circumscribed circle's: the mesh is this much short."""
    return sections / (2 * math.pi) * math.sin(2 * math.pi / sections)


# ---- units and files -----------------------------------------------------------------------


@pytest.mark.parametrize("unit, scale", [("mm", 1e-3), ("cm", 1e-2), ("m", 1.0), ("in", 0.0254)])
def test_load_mesh_units(tmp_path, unit, scale):
    path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(2, 3, 4)).export(path)
    v, f = cad.load_mesh(path, unit)
    np.testing.assert_allclose(np.ptp(v, axis=0), np.array([2, 3, 4]) * scale, rtol=1e-6)
    assert f.shape == (12, 3) and v.dtype == np.float64


@pytest.mark.parametrize("unit", ["mmm", "MM", "inch", "", None, 1])
def test_bad_unit_is_named(tmp_path, unit):
    with pytest.raises(InputError, match=r"`unit` must be one of \['cm', 'in', 'm', 'mm'\], got"):
        cad.load_mesh(tmp_path / "whatever.stl", unit)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(MissingFileError, match=r"mesh file .*nope.stl does not exist"):
        cad.load_mesh(tmp_path / "nope.stl", "mm")
    junk = tmp_path / "junk.ply"
    junk.write_text("not a mesh at all")
    with pytest.raises(GeometryError, match=r"junk.ply: cannot read the mesh"):
        cad.load_mesh(junk, "mm")


def test_open_mesh_names_the_file(tmp_path):
    m = trimesh.creation.cylinder(radius=20, height=50, sections=32)
    holed = trimesh.Trimesh(m.vertices, m.faces[:-3], process=False)
    path = tmp_path / "holed.stl"
    holed.export(path)
    with pytest.raises(GeometryError, match=r"holed.stl: the mesh is not watertight \(closed\): \d+ open edges"):
        cad.load_mesh(path, "mm")


def test_inside_out_and_inconsistent_winding():
    m = trimesh.creation.icosphere(subdivisions=1)
    with pytest.raises(GeometryError, match=r"ball.obj: the mesh is inside out"):
        cad.check_solid(m.vertices, m.faces[:, ::-1], "ball.obj")
    faces = m.faces.copy()
    faces[0] = faces[0, ::-1]
    with pytest.raises(GeometryError, match=r"ball.obj: the mesh's faces are not consistently wound"):
        cad.check_solid(m.vertices, faces, "ball.obj")
    with pytest.raises(GeometryError, match=r"at least one \(F, 3\) face"):
        cad.check_solid(m.vertices, np.zeros((0, 3), int), "ball.obj")
    v = m.vertices.copy()
    v[0, 0] = np.nan
    with pytest.raises(GeometryError, match="non-finite"):
        cad.check_solid(v, m.faces, "ball.obj")


# ---- placement ------------------------------------------------------------------------------


@pytest.mark.parametrize("axis", cad.AXES)
def test_placement_puts_the_axis_up_and_the_bottom_at_the_origin(axis):
    # A cup whose opening points along `axis`: a frustum widening toward it, centred off the origin.
    m = revolved(0.02, 0.03, 0.08)
    R = np.linalg.inv(cad._ROTATIONS[axis])  # from the container frame to the file's
    v_file = m.vertices @ R.T + [0.1, -0.2, 0.3]
    v, f = cad.to_container_frame(v_file, m.faces, axis=axis)
    np.testing.assert_allclose(v.min(axis=0), [-0.03, -0.03, 0.0], atol=1e-12)
    np.testing.assert_allclose(v.max(axis=0), [0.03, 0.03, 0.08], atol=1e-12)
    top = np.abs(v[:, 2] - 0.08) < 1e-12
    assert np.max(np.hypot(v[top, 0], v[top, 1])) == pytest.approx(0.03, abs=1e-12)  # wide end up
    assert trimesh.Trimesh(v, f).volume == pytest.approx(m.volume, rel=1e-12)  # a rotation: no mirror
    with pytest.raises(InputError, match=r"`axis` must be one of"):
        cad.container_from_mesh_frame(v_file, "w")


# ---- the derived cavity ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "r_bottom, r_top, height, wall, bottom",
    [(0.035, 0.035, 0.1, 0.002, 0.004), (0.03, 0.045, 0.12, 0.002, 0.005), (0.025, 0.015, 0.05, 0.0015, 0.003)],
    ids=["cylinder", "frustum-widening", "frustum-narrowing"],
)
def test_derived_cavity_volume_against_the_analytic_one(r_bottom, r_top, height, wall, bottom):
    sections = 192
    v, f = cad.to_container_frame(*(lambda m: (m.vertices, m.faces))(revolved(r_bottom, r_top, height, sections)))
    vi, fi = cad.derive_cavity(v, f, wall, bottom)
    cavity = trimesh.Trimesh(vi, fi)
    assert cavity.is_watertight and cavity.volume > 0
    exact = exact_cavity_m3(r_bottom, r_top, height, wall, bottom)
    # The issue asks for 1 %; measured: within 0.02 % of the circle's, 0.03 % of the polygon's.
    assert cavity.volume == pytest.approx(exact, rel=0.01)
    assert cavity.volume == pytest.approx(exact * polygon_factor(sections), rel=1e-3)
    # Open at the top: the cavity reaches the rim, and starts `bottom` above the outer bottom.
    assert vi[:, 2].max() == pytest.approx(height, abs=1e-12)
    assert vi[:, 2].min() == pytest.approx(bottom, abs=1e-12)


def test_derived_cavity_without_bottom_is_the_offset_everywhere():
    m = revolved(0.025, 0.025, 0.06, 128)
    vi, fi = cad.derive_cavity(m.vertices, m.faces, 0.003, pitch=0.001)
    exact = exact_cavity_m3(0.025, 0.025, 0.06, 0.003, 0.003) * polygon_factor(128)
    assert trimesh.Trimesh(vi, fi).volume == pytest.approx(exact, rel=2e-3)
    assert vi[:, 2].min() == pytest.approx(0.003, abs=2e-4)  # the level set: within a fraction of a voxel


def test_derived_cavity_of_a_box_and_a_finer_pitch():
    box = trimesh.creation.box(extents=(0.04, 0.02, 0.05))
    v, f = cad.to_container_frame(box.vertices, box.faces)
    coarse = trimesh.Trimesh(*cad.derive_cavity(v, f, 0.002, 0.003, pitch=0.002)).volume
    fine = trimesh.Trimesh(*cad.derive_cavity(v, f, 0.002, 0.003, pitch=0.001)).volume
    exact = 0.036 * 0.016 * 0.047
    # Marching cubes rounds the cavity's four vertical edges by about a voxel.
    assert abs(fine / exact - 1) < abs(coarse / exact - 1) < 1e-2


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"wall": -0.001}, r"outer.stl: `wall` must be > 0, got -1 mm"),
        ({"wall": 0.0}, r"`wall` must be > 0, got 0 mm"),
        ({"wall": "2"}, r"outer.stl: `wall` must be a real number"),
        ({"wall": 0.002, "bottom": -0.001}, r"`bottom` must be > 0"),
        ({"wall": 0.002, "bottom": 0.05}, r"`bottom` \(50 mm\) must be less than the mesh's height \(50 mm\)"),
        ({"wall": 0.021}, r"outer.stl: `wall` \(21 mm\) leaves no cavity: no point of the outer solid is farther than about (19|2[0-2]) mm"),
        ({"wall": 0.002, "pitch": 1e-5}, r"`pitch` 0.01 mm makes \d+ voxels, more than"),
    ],
)
def test_derive_cavity_bad_input(kwargs, message):
    m = revolved(0.02, 0.02, 0.05, 64)
    with pytest.raises((GeometryError, InputError), match=message):
        cad.derive_cavity(m.vertices, m.faces, source="outer.stl", **{"pitch": 0.002, **kwargs})


def test_derive_cavity_needs_a_flat_top():
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    v, f = cad.to_container_frame(ball.vertices, ball.faces)
    with pytest.raises(GeometryError, match=r"ball.stl: the mesh has no flat top at its highest z \(60 mm\)"):
        cad.derive_cavity(v, f, 0.002, source="ball.stl")


# ---- containers and their files -------------------------------------------------------------


def test_container_from_cad_with_a_wall(tmp_path):
    path = tmp_path / "jar.obj"
    trimesh.creation.cylinder(radius=3.0, height=6.0, sections=96).export(path)  # cm, centred
    jar = cad.container_from_cad("jar", path, "cm", wall=0.002, bottom=0.003, pitch=0.0015, extra={"material": "glass"})
    assert jar.kind == "mesh" and jar.material == "glass"
    assert jar.height == pytest.approx(0.06, abs=1e-12) and jar.max_height() == pytest.approx(0.057, abs=1e-12)
    assert jar.capacity() == pytest.approx(math.pi * 0.028**2 * 0.057 * polygon_factor(96), rel=1e-3)
    assert jar.wall_thickness == pytest.approx(0.002)  # kept: the estimator models the line seen through it


def test_container_from_cad_with_an_inner_mesh(tmp_path):
    ref = frustum("ref", bottom_outer_radius=0.03, top_outer_radius=0.04, height=0.1, wall=0.002, bottom=0.005)
    outer, inner = tmp_path / "cup.ply", tmp_path / "cup-inner.stl"
    lift = np.array([0.0, 0.0, -0.05])  # the files are centred, as BOP models are, in inches
    trimesh.Trimesh((ref.outer_mesh(256)[0] + lift) / 0.0254, ref.outer_mesh(256)[1]).export(outer)
    trimesh.Trimesh((ref.cavity_mesh(256)[0] + lift) / 0.0254, ref.cavity_mesh(256)[1]).export(inner)
    cup = cad.container_from_cad("cup", outer, "in", inner_path=inner)
    assert cup.capacity() == pytest.approx(ref.capacity() * polygon_factor(256), rel=1e-6)  # STL is float32
    assert cup.max_height() == pytest.approx(ref.max_height(), abs=1e-6)
    # Measured between the two meshes, normal to the wall as a parametric entry's is.
    assert cup.wall_thickness == pytest.approx(0.002, rel=0.01)


def test_container_from_cad_argument_errors(tmp_path):
    path = tmp_path / "c.stl"
    trimesh.creation.cylinder(radius=20, height=50).export(path)
    with pytest.raises(InputError, match="give exactly one of `inner_path`"):
        cad.container_from_cad("c", path, "mm")
    with pytest.raises(InputError, match="give exactly one of `inner_path`"):
        cad.container_from_cad("c", path, "mm", inner_path=path, wall=0.001)
    with pytest.raises(InputError, match="`bottom` derives the cavity with `wall`"):
        cad.container_from_cad("c", path, "mm", inner_path=path, bottom=0.001)
    with pytest.raises(GeometryError, match=r"the inner mesh .* extends outside the outer mesh"):
        big = tmp_path / "big.stl"
        trimesh.creation.cylinder(radius=30, height=50).export(big)
        cad.container_from_cad("c", path, "mm", inner_path=big)


@pytest.fixture
def no_cavity_derivation(monkeypatch):
    """Make `derive_cavity` (seconds of voxel work) fail: the checks under test must come first."""
    def derive_cavity(*args, **kwargs):
        raise AssertionError("derive_cavity called before the input was checked")
    monkeypatch.setattr(cad, "derive_cavity", derive_cavity)


def test_container_from_cad_refuses_a_file_in_the_wrong_unit(tmp_path, no_cavity_derivation):
    outer, inner = tmp_path / "outer.stl", tmp_path / "inner.stl"
    trimesh.creation.cylinder(radius=15, height=60).export(outer)  # a 30 x 60 mm jar, in mm
    trimesh.creation.cylinder(radius=13, height=58).export(inner)
    message = r"'bigjar': the outer mesh \(.*outer.stl\) is 60 m along z, more than 3 m: the file was read in `unit` 'm'"
    with pytest.raises(GeometryError, match=message):
        cad.container_from_cad("bigjar", outer, "m", inner_path=inner)
    with pytest.raises(GeometryError, match=message):
        cad.container_from_cad("bigjar", outer, "m", wall=0.002)
    # In cm it is a 0.6 m jar: a container.
    assert cad.container_from_cad("jar", outer, "cm", inner_path=inner).height == pytest.approx(0.6, rel=1e-6)


def test_container_from_cad_checks_name_and_extra_first(tmp_path, no_cavity_derivation):
    path = tmp_path / "c.stl"
    trimesh.creation.cylinder(radius=20, height=50).export(path)
    with pytest.raises(DTypeError, match=r"`extra` must be a dict of the entry's other fields, or None, got list \[1\]"):
        cad.container_from_cad("c", path, "mm", wall=0.002, extra=[1])
    with pytest.raises(GeometryError, match=r"'c': `capacity_ml` must be a real number, got str 'abc'"):
        cad.container_from_cad("c", path, "mm", wall=0.002, extra={"capacity_ml": "abc"})
    with pytest.raises(InputError, match="`name` must be a non-empty string, got ''"):
        cad.container_from_cad("", path, "mm", wall=0.002)


def test_derived_cavity_errors_speak_of_the_wall(tmp_path):
    # A 0.1 mm wall on 3 mm voxels: the level set bulges out of the outer mesh.
    path = tmp_path / "jar.stl"
    trimesh.creation.cylinder(radius=15, height=60, sections=32).export(path)
    with pytest.raises(GeometryError, match=r"'jar': the cavity derived with `wall` 0.1 mm \(.*jar.stl\) extends outside the "
                                            r"outer mesh's bounds \(a `wall` thin for the voxels of `pitch`\? give a finer `pitch`\)"):
        cad.container_from_cad("jar", path, "mm", wall=0.0001, pitch=0.003)


def test_write_mesh_files_round_trip(tmp_path):
    from geolevel.container import from_mesh, from_spec

    m = revolved(0.02, 0.03, 0.07, 64)
    vi, fi = cad.derive_cavity(m.vertices, m.faces, 0.0015, 0.004, pitch=0.002)
    c = from_mesh("cup", m.vertices, m.faces, vi, fi, extra={"capacity_ml": 100})
    entry = cad.write_mesh_files(c, tmp_path / "cat")
    assert entry == {"capacity_ml": 100, "kind": "mesh", "name": "cup", "outer": "cup.outer.ply", "inner": "cup.inner.ply"}
    again = from_spec(entry, base_dir=tmp_path / "cat")
    assert again.capacity() == pytest.approx(c.capacity(), rel=1e-14)  # float64 PLY: nothing lost
    np.testing.assert_array_equal(again.cavity.faces, c.cavity.faces)
    with pytest.raises(GeometryError, match="only a mesh container has mesh files, got kind 'frustum'"):
        cad.write_mesh_files(frustum("f", bottom_outer_radius=0.03, top_outer_radius=0.04, height=0.1, wall=0.002, bottom=0.005), tmp_path)


def test_write_ply_checks_faces(tmp_path):
    with pytest.raises(InputError, match=r"`faces` must index the 3 vertices, got indices in \[0, 3\]"):
        cad.write_ply(tmp_path / "x.ply", np.zeros((3, 3)), [[0, 1, 3]])
