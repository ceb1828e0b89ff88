import math

import numpy as np
import pytest
import trimesh

from geolevel.container import box, cylinder, from_mesh, from_spec, frustum, meshes, to_spec
from geolevel.errors import DTypeError, GeometryError, InputError, MissingFileError, ShapeError


def lathe_cup(r_out=0.03, r_top=0.04, height=0.1, wall=0.002, bottom=0.005, segments=64):
    vo, fo = meshes.lathe([(0, 0), (r_out, 0), (r_top, height), (0, height)], segments)
    vi, fi = meshes.lathe([(0, bottom), (r_out - wall, bottom), (r_top - wall, height), (0, height)], segments)
    return vo, fo, vi, fi


# ---- parametric builders --------------------------------------------------------------------


def test_cylinder_dimensions():
    c = cylinder("tube", outer_radius=0.015, height=0.115, wall=0.001, bottom=0.015)
    assert (c.outer.r0, c.outer.r1, c.outer.z0, c.outer.z1) == (0.015, 0.015, 0.0, 0.115)
    assert c.cavity.r0 == pytest.approx(0.014, abs=1e-15) and c.cavity.z0 == 0.015 and c.cavity.z1 == 0.115
    assert c.capacity() == pytest.approx(math.pi * 0.014**2 * 0.1, rel=1e-12)
    assert to_spec(c) == {"kind": "cylinder", "name": "tube", "outer_radius": 15.0, "height": 115.0, "wall": 1.0, "bottom": 15.0}


def test_frustum_wall_is_measured_normal_to_itself():
    c = frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.04, height=0.1, wall=0.002, bottom=0.005)
    taper = math.atan((0.04 - 0.03) / 0.1)
    dr = 0.002 / math.cos(taper)
    assert c.cavity.r1 == pytest.approx(0.04 - dr, abs=1e-15)
    assert c.cavity.r0 == pytest.approx(0.03 + 0.1 * 0.005 - dr, abs=1e-15)  # outer radius at z = bottom
    # The inner wall is parallel to the outer one, at distance `wall`.
    assert c.cavity.slope == pytest.approx(c.outer.slope, rel=1e-12)
    assert (c.outer.radius_at(0.05) - c.cavity.radius_at(0.05)) * math.cos(taper) == pytest.approx(0.002, rel=1e-12)


def test_box_dimensions_open_and_closed():
    b = box("t", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015)
    assert (b.cavity.half_x, b.cavity.half_y, b.cavity.z0, b.cavity.z1) == pytest.approx(
        (0.0288, 0.0113, 0.0015, 0.09), abs=1e-15
    )
    assert b.capacity() == pytest.approx(0.0576 * 0.0226 * 0.0885, rel=1e-12)
    assert "closed" not in to_spec(b)
    c = box("t", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015, closed=True)
    assert c.cavity.z1 == pytest.approx(0.09 - 0.0012, abs=1e-15)
    assert to_spec(c)["closed"] is True


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"wall": 0.02}, r"'x': `wall` \(20 mm\) must be less than `outer_radius` \(20 mm\)"),
        ({"wall": 0.03}, r"`wall` \(30 mm\) must be less than `outer_radius`"),
        ({"bottom": 0.1}, r"'x': `bottom` \(100 mm\) must be less than `height` \(100 mm\)"),
        ({"height": -0.1}, r"'x': `height` must be > 0, got -0.1"),
        ({"outer_radius": 0.0}, r"'x': `outer_radius` must be > 0, got 0"),
        ({"wall": -0.001}, r"`wall` must be > 0"),
        ({"bottom": float("nan")}, r"'x': `bottom` must be finite"),
        ({"wall": "1"}, r"'x': `wall` must be a real number"),
        ({"outer_radius": 35.0, "height": 95.0}, r"'x': `outer_radius` must be at most 3 m, got 35 m: dimensions are metres"),
    ],
)
def test_cylinder_bad_dimensions(kwargs, message):
    dims = {"outer_radius": 0.02, "height": 0.1, "wall": 0.001, "bottom": 0.002, **kwargs}
    with pytest.raises(GeometryError, match=message):
        cylinder("x", **dims)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"wall": 0.031}, r"`wall` \(31 mm\) must be less than `bottom_outer_radius`"),
        ({"top_outer_radius": 0.001}, r"`wall` \(2 mm\) must be less than `top_outer_radius` \(1 mm\)"),
        ({"top_outer_radius": -0.04}, r"`top_outer_radius` must be > 0"),
        ({"bottom": 0.2}, r"`bottom` \(200 mm\) must be less than `height`"),
    ],
)
def test_frustum_bad_dimensions(kwargs, message):
    dims = {"bottom_outer_radius": 0.03, "top_outer_radius": 0.04, "height": 0.1, "wall": 0.002, "bottom": 0.005, **kwargs}
    with pytest.raises(GeometryError, match=message):
        frustum("x", **dims)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"wall": 0.0125}, r"2 x `wall` \(25 mm\) must be less than `depth` \(25 mm\)"),
        ({"width": 0.002}, r"2 x `wall` \(2.4 mm\) must be less than `width` \(2 mm\)"),
        ({"bottom": 0.09}, r"`bottom` \(90 mm\) must be less than `height` \(90 mm\)"),
        ({"depth": 0}, r"`depth` must be > 0"),
        ({"closed": True, "bottom": 0.089}, r"`bottom` \+ `wall` \(90.2 mm\) must be less than `height`"),
    ],
)
def test_box_bad_dimensions(kwargs, message):
    dims = {"width": 0.06, "depth": 0.025, "height": 0.09, "wall": 0.0012, "bottom": 0.0015, **kwargs}
    with pytest.raises(GeometryError, match=message):
        box("x", **dims)


@pytest.mark.parametrize("name", ["", "   ", None, 3])
def test_bad_name(name):
    with pytest.raises(InputError, match="`name` must be a non-empty string"):
        cylinder(name, outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)


# ---- entries --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "entry",
    [
        {
            "kind": "cylinder",
            "name": "c",
            "outer_radius": 35,
            "height": 95,
            "wall": 1.3,
            "bottom": 1.5,
            "material": "glass",
            "capacity_ml": 250,
        },
        {
            "kind": "frustum",
            "name": "f",
            "bottom_outer_radius": 30,
            "top_outer_radius": 43,
            "height": 146,
            "wall": 3,
            "bottom": 14,
        },
        {
            "kind": "box",
            "name": "b",
            "width": 45,
            "depth": 22,
            "height": 59,
            "wall": 1,
            "bottom": 1,
            "closed": True,
            "source": {"kind": "estimated"},
        },
    ],
    ids=["cylinder", "frustum", "box"],
)
def test_from_spec_round_trip(entry):
    c = from_spec(entry)
    assert c.kind == entry["kind"] and c.name == entry["name"]
    spec = to_spec(c)
    for key, value in entry.items():
        assert spec[key] == value  # dimensions back in mm, other fields kept unchanged
    again = from_spec(spec)
    assert again.capacity() == c.capacity()
    np.testing.assert_array_equal(again.model_from_container, c.model_from_container)


def test_from_spec_units_are_mm():
    c = from_spec({"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2})
    assert c.outer.r0 == 0.02 and c.height == 0.1
    assert c.capacity() == pytest.approx(math.pi * 0.019**2 * 0.098, rel=1e-12)
    np.testing.assert_allclose(c.model_from_container[:3, 3], [0, 0, -0.05], atol=1e-15)


def test_from_spec_model_from_container_in_mm():
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, -40.0]
    entry = {
        "kind": "cylinder",
        "name": "c",
        "outer_radius": 20,
        "height": 100,
        "wall": 1,
        "bottom": 2,
        "model_from_container": T.reshape(16).tolist(),
    }
    c = from_spec(entry)
    np.testing.assert_allclose(c.model_from_container[:3, 3], [0.001, 0.002, -0.04], atol=1e-16)
    bad = T.copy()
    bad[3, 3] = 2.0
    with pytest.raises(GeometryError, match=r"`model_from_container` must end with row \[0, 0, 0, 1\]"):
        from_spec({**entry, "model_from_container": bad.reshape(16).tolist()})
    rot = T.copy()
    rot[:3, :3] *= 1.1
    with pytest.raises(InputError, match="`model_from_container` must be rigid"):
        from_spec({**entry, "model_from_container": rot.reshape(16).tolist()})


@pytest.mark.parametrize(
    "entry, message",
    [
        (
            {"kind": "sphere", "name": "s"},
            r"boxes.json: unknown `kind` 'sphere'; expected one of \['box', 'cylinder', 'frustum', 'mesh'\]",
        ),
        ({"name": "s"}, r"boxes.json: unknown `kind` None"),
        (
            {"kind": "cylinder", "name": "c", "outer_radius": 20},
            r"boxes.json: cylinder entry is missing \['height', 'wall', 'bottom'\]",
        ),
        (
            {"kind": "box", "width": 1, "depth": 1, "height": 1, "wall": 0.1, "bottom": 0.1},
            r"boxes.json: box entry is missing \['name'\]",
        ),
        (
            {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 20, "bottom": 2},
            r"boxes.json: 'c': `wall` \(20 mm\) must be less than `outer_radius`",
        ),
        (
            {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": -2},
            r"boxes.json: 'c': `bottom` must be > 0, got -2",
        ),
        (
            {"kind": "cylinder", "name": "c", "outer_radius": "wide", "height": 100, "wall": 1, "bottom": 2},
            r"boxes.json: 'c': `outer_radius` must be a real number",
        ),
        (
            {"kind": "box", "name": "b", "width": 45, "depth": 22, "height": 59, "wall": 1, "bottom": 1, "closed": "yes"},
            r"boxes.json: 'b': `closed` must be true or false, got 'yes'",
        ),
    ],
)
def test_from_spec_malformed(entry, message):
    with pytest.raises(GeometryError, match=message):
        from_spec(entry, source="boxes.json")


def test_from_spec_not_an_object():
    with pytest.raises(GeometryError, match="c.json: a container entry must be a JSON object, got list"):
        from_spec([1, 2], source="c.json")


@pytest.mark.parametrize("kind", [["cylinder"], {"cylinder": 1}, 3, None])
def test_from_spec_kind_must_be_a_string(kind):
    with pytest.raises(GeometryError, match=r"c.json: unknown `kind` .*; expected one of \['box', 'cylinder', 'frustum', 'mesh'\]"):
        from_spec({"kind": kind, "name": "x"}, source="c.json")


@pytest.mark.parametrize(
    "value, message",
    [
        ("abc", r"must be a real number, got str 'abc'"),
        ([250], r"must be a real number, got list"),
        (True, r"must be a real number, got bool"),
        (float("nan"), r"must be finite, got nan"),
        (float("inf"), r"must be finite, got inf"),
        (0, r"must be > 0, got 0"),
        (-250, r"must be > 0, got -250"),
    ],
)
def test_capacity_ml_must_be_a_positive_number(value, message):
    entry = {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2, "capacity_ml": value}
    with pytest.raises(GeometryError, match=rf"c.json: 'c': `capacity_ml` {message}"):
        from_spec(entry, source="c.json")
    with pytest.raises(GeometryError, match=rf"'m': `capacity_ml` {message}"):
        from_mesh("m", *lathe_cup(), extra={"capacity_ml": value})
    with pytest.raises(GeometryError, match=rf"'b': `capacity_ml` {message}"):
        box("b", width=0.06, depth=0.025, height=0.09, wall=0.001, bottom=0.001, extra={"capacity_ml": value})


def test_capacity_ml_may_be_absent_or_null():
    entry = {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2}
    assert from_spec(entry).nominal_capacity_ml is None
    assert from_spec({**entry, "capacity_ml": None}).nominal_capacity_ml is None
    assert from_spec({**entry, "capacity_ml": 250}).nominal_capacity_ml == 250.0


@pytest.mark.parametrize("closed", ["no", "yes", 0, 1, None])
def test_box_closed_must_be_a_bool(closed):
    with pytest.raises(DTypeError, match=rf"`closed` must be a bool, got {closed!r}"):
        box("b", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015, closed=closed)
    assert to_spec(box("b", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015, closed=np.True_))["closed"] is True


def test_box_closed_and_extra_must_agree():
    dims = {"width": 0.06, "depth": 0.025, "height": 0.09, "wall": 0.0012, "bottom": 0.0015}
    with pytest.raises(GeometryError, match=r"'b': `extra` says `closed` True but `closed` is False"):
        box("b", **dims, extra={"closed": True})
    assert box("b", **dims, closed=True, extra={"closed": True}).spec["closed"] is True


@pytest.mark.parametrize(
    "entry, what",
    [
        ({"kind": "cylinder", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2}, "a cylinder is open at the top"),
        (
            {"kind": "frustum", "bottom_outer_radius": 20, "top_outer_radius": 30, "height": 100, "wall": 1, "bottom": 2},
            "a frustum is open at the top",
        ),
    ],
)
@pytest.mark.parametrize("closed", [True, "yes", 1])
def test_closed_is_for_a_box_only(entry, what, closed):
    entry = {**entry, "name": "c"}
    with pytest.raises(GeometryError, match=rf"c.json: 'c': `closed` is for a box \(a T-flask body\); {what}, got `closed` {closed!r}"):
        from_spec({**entry, "closed": closed}, source="c.json")
    assert from_spec({**entry, "closed": False}).capacity() == from_spec(entry).capacity()  # false says what it is
    with pytest.raises(GeometryError, match="'m': `closed` is for a box .*; a mesh's cavity says whether it is closed"):
        from_mesh("m", *lathe_cup(), extra={"closed": closed})


# ---- meshes ---------------------------------------------------------------------------------


def test_from_mesh_icosphere_volume_agrees_with_trimesh():
    outer = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    inner = trimesh.creation.icosphere(subdivisions=3, radius=0.046)
    lift = [0, 0, 0.05]
    c = from_mesh("ball", outer.vertices + lift, outer.faces, inner.vertices + lift, inner.faces, extra={"material": "glass"})
    assert c.kind == "mesh" and c.material == "glass"
    assert to_spec(c) == {"material": "glass", "kind": "mesh", "name": "ball"}
    # No opening: a closed vessel holds its whole cavity, which trimesh measures the same.
    assert c.max_height() == pytest.approx(0.092, abs=1e-12)
    assert c.capacity() == pytest.approx(inner.volume, rel=1e-3)  # the 0.1 %
    assert c.capacity() == pytest.approx(inner.volume, rel=1e-12)  # in fact exact for the mesh
    assert c.capacity() == pytest.approx(4 / 3 * math.pi * 0.046**3, rel=2e-2)  # an inscribed sphere
    half = c.height_for_volume(inner.volume / 2)
    assert half == pytest.approx(0.046, abs=1e-9)  # point symmetry: half full at the centre


def test_from_mesh_capsule_tilted():
    outer = trimesh.creation.capsule(height=0.08, radius=0.02, count=[32, 32])
    inner = trimesh.creation.capsule(height=0.08, radius=0.018, count=[32, 32])
    lift = [0, 0, 0.06]  # trimesh centres capsules on the origin
    c = from_mesh("capsule", outer.vertices + lift, outer.faces, inner.vertices + lift, inner.faces)
    assert c.capacity() == pytest.approx(inner.volume, rel=1e-12)
    u = np.array([np.sin(0.6), 0.0, np.cos(0.6)])
    # Tilted, a closed vessel still holds all of it, and the inverse holds.
    assert c.capacity(u) == pytest.approx(inner.volume, rel=1e-12)
    h = 0.4 * c.max_height(u)
    assert c.height_for_volume(c.volume(h, up=u), up=u) == pytest.approx(h, abs=1e-9)


def test_from_mesh_lathe_cup_agrees_with_the_parametric_frustum():
    ref = frustum("ref", bottom_outer_radius=0.03, top_outer_radius=0.04, height=0.1, wall=0.002, bottom=0.005)
    vo, fo = ref.outer_mesh(2048)
    vi, fi = ref.cavity_mesh(2048)
    c = from_mesh("cup", vo, fo, vi, fi)
    assert c.capacity() == pytest.approx(trimesh.Trimesh(vi, fi).volume, rel=1e-12)
    assert c.max_height() == pytest.approx(0.095, abs=1e-12)  # open at its flat top faces
    assert c.capacity() == pytest.approx(ref.capacity(), rel=2e-6)  # the 2048-gon is 1.6e-6 short
    u = np.array([0.0, np.sin(0.4), np.cos(0.4)])
    assert c.max_height(u) == pytest.approx(ref.max_height(u), abs=1e-6)
    assert c.volume(0.03, up=u) == pytest.approx(ref.volume(0.03, up=u), rel=1e-5)


def test_from_mesh_not_watertight_names_the_mesh():
    vo, fo, vi, fi = lathe_cup()
    with pytest.raises(GeometryError, match=r"'cup': the outer mesh \(cup.ply\) is not watertight"):
        from_mesh("cup", vo, fo[:-2], vi, fi, source="cup.ply")
    with pytest.raises(GeometryError, match=r"'cup': the inner mesh \(mesh\) is not watertight"):
        from_mesh("cup", vo, fo, vi, fi[3:])


def test_from_mesh_inside_out_and_outside_bounds():
    vo, fo, vi, fi = lathe_cup()
    with pytest.raises(GeometryError, match="the inner mesh .* is inside out"):
        from_mesh("cup", vo, fo, vi, fi[:, ::-1])
    with pytest.raises(GeometryError, match="the inner mesh .* extends outside the outer mesh's bounds"):
        from_mesh("cup", vo, fo, vi * 1.2, fi)


@pytest.mark.parametrize("which", ["outer", "inner"])
def test_from_mesh_refuses_a_mesh_larger_than_max_dimension(which):
    # A 100 mm tall cup whose vertices are x100 (cm read as m): 10 m tall, as a parametric cylinder refuses.
    vo, fo, vi, fi = lathe_cup()
    big = (vo * 100, fo, vi * 100, fi) if which == "outer" else (vo, fo, vi * 100, fi)
    with pytest.raises(GeometryError, match=rf"'cup': the {which} mesh \(cup.ply\) is (10|9.5) m along z, more than 3 m: "
                                            r"vertices are metres in the library"):
        from_mesh("cup", *big, source="cup.ply")
    # Up to the limit a mesh is a (large) container: 2.5 m tall.
    assert from_mesh("cup", vo * 25, fo, vi * 25, fi).height == pytest.approx(2.5)


def test_mesh_entry_files_larger_than_max_dimension_say_they_are_read_as_mm(tmp_path):
    vo, fo, vi, fi = lathe_cup()
    trimesh.Trimesh(vo * 1e5, fo).export(tmp_path / "cup.ply")  # um, read as mm: 10 m
    trimesh.Trimesh(vi * 1e5, fi).export(tmp_path / "cup_inner.ply")
    entry = {"kind": "mesh", "name": "cup", "outer": "cup.ply", "inner": "cup_inner.ply"}
    with pytest.raises(GeometryError, match=r"containers.json: 'cup': the outer mesh \(cup.ply\) is 10 m along z, more than 3 m: "
                                            r"the mesh files of an entry are read as mm"):
        from_spec(entry, base_dir=tmp_path, source="containers.json")


def test_from_mesh_needs_a_wall():
    vo, fo, vi, fi = lathe_cup()
    with pytest.raises(GeometryError, match=r"'cup': the inner mesh \(mesh\) leaves no glass: the outer minus the cavity volume is "
                                            r"0 mL of the outer's .* mL, less than 0.1% of it; is it the outer mesh\?"):
        from_mesh("cup", vo, fo, vo, fo)
    # A cavity a hair inside the outer mesh (0.01 mm walls) leaves no glass either.
    thin = meshes.lathe([(0, 0.00001), (0.02999, 0.00001), (0.03999, 0.1), (0, 0.1)], 64)
    with pytest.raises(GeometryError, match="leaves no glass"):
        from_mesh("cup", vo, fo, *thin)
    assert from_mesh("cup", vo, fo, vi, fi).capacity() < trimesh.Trimesh(vo, fo).volume


def test_an_entry_or_mesh_holding_under_a_microlitre_is_a_unit_mistake():
    # An entry written in metres (0.04 for 40 mm) built a 0.35 nL container.
    with pytest.raises(GeometryError, match=r"c.json: 'm' holds 3.49e-07 mL, under the 1 uL .*: the dimensions here are mm"):
        from_spec({"name": "m", "kind": "cylinder", "outer_radius": 0.04, "height": 0.08, "wall": 0.002, "bottom": 0.003},
                  source="c.json")
    vo, fo, vi, fi = lathe_cup()
    with pytest.raises(GeometryError, match=r"'cup': the cavity \(mesh\) holds .* mL, under the 1 uL"):
        from_mesh("cup", vo * 1e-3, fo, vi * 1e-3, fi)   # a cup's mesh in m read as mm


def test_from_mesh_cavity_through_the_wall_inside_the_bounds():
    # A cylindrical cavity as wide as the cup's mouth fits its bounds but not its narrow foot.
    vo, fo, _, _ = lathe_cup()
    vi, fi = meshes.lathe([(0, 0.005), (0.037, 0.005), (0.037, 0.1), (0, 0.1)], 64)
    with pytest.raises(GeometryError, match=r"pokes through the outer mesh near \(37.0, 0.0, 5.0\) mm"):
        from_mesh("cup", vo, fo, vi, fi)
    # The same cavity 1 mm inside the foot is a thick-walled cup, and the opening it shares with
    # the outer mesh is no hole.
    vi, fi = meshes.lathe([(0, 0.005), (0.029, 0.005), (0.029, 0.1), (0, 0.1)], 64)
    assert from_mesh("cup", vo, fo, vi, fi).capacity() == pytest.approx(np.pi * 0.029**2 * 0.095, rel=0.01)


def test_from_spec_mesh_files(tmp_path):
    vo, fo, vi, fi = lathe_cup()
    trimesh.Trimesh(vo * 1000, fo).export(tmp_path / "cup.ply")  # files are in mm
    trimesh.Trimesh(vi * 1000, fi).export(tmp_path / "cup_inner.stl")
    entry = {"kind": "mesh", "name": "cup", "outer": "cup.ply", "inner": "cup_inner.stl", "capacity_ml": 300}
    c = from_spec(entry, base_dir=tmp_path, source="containers.json")
    assert c.capacity() == pytest.approx(trimesh.Trimesh(vi, fi).volume, rel=1e-6)  # STL is float32
    assert to_spec(c)["outer"] == "cup.ply" and c.nominal_capacity_ml == 300.0
    with pytest.raises(MissingFileError, match=r"containers.json: 'cup': `inner` mesh file .*nope.stl does not exist"):
        from_spec({**entry, "inner": "nope.stl"}, base_dir=tmp_path, source="containers.json")
    (tmp_path / "junk.ply").write_text("not a mesh")
    with pytest.raises(GeometryError, match=r"containers.json: 'cup': cannot read `outer` mesh .*junk.ply"):
        from_spec({**entry, "outer": "junk.ply"}, base_dir=tmp_path, source="containers.json")


# ---- height-to-volume tables ----------------------------------------------------------------


def test_height_volume_table_rows():
    from geolevel.container import height_volume_table

    c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    rows = height_volume_table(c, 1.0)
    assert rows.shape == (99, 2)  # 0, 1, ..., 97 mm and the brim at 98 mm
    np.testing.assert_allclose(rows[:-1, 0], np.arange(98.0))
    assert rows[-1, 0] == pytest.approx(98.0, abs=1e-9)
    np.testing.assert_allclose(rows[:, 1], math.pi * 19.0**2 * rows[:, 0] / 1000, rtol=1e-12)  # mm^3 -> mL
    assert height_volume_table(c, 98.0).shape == (2, 2)  # a step that divides the height: no repeat
    assert height_volume_table(c, 500.0).tolist() == [[0.0, 0.0], [pytest.approx(98.0), pytest.approx(c.capacity() * 1e6)]]


@pytest.mark.parametrize("step, message", [(0.0, r"`step_mm` must be > 0"), (-1.0, r"`step_mm` must be > 0"), (1e-4, r"makes 980001 rows")])
def test_height_volume_table_bad_step(step, message):
    from geolevel.container import height_volume_table

    with pytest.raises(InputError, match=message):
        height_volume_table(cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002), step)


@pytest.mark.parametrize("make", [
    lambda: frustum("f", bottom_outer_radius=0.03, top_outer_radius=0.045, height=0.12, wall=0.002, bottom=0.005),
    lambda: box("b", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015, closed=True),
], ids=["frustum", "closed-box"])
def test_volume_table_round_trips_through_the_entry(make):
    from geolevel.container import height_volume_table, volume_table_entry

    c = make()
    table = volume_table_entry(c, 2.5)
    entry = {**to_spec(c), "volume_table": table}
    again = from_spec(entry)
    assert to_spec(again)["volume_table"] == table
    rows = height_volume_table(again, 2.5)
    np.testing.assert_allclose(rows, np.array([table["height_mm"], table["volume_ml"]]).T, atol=1e-6)


def test_mesh_entry_with_its_table(tmp_path):
    from geolevel.container import volume_table_entry

    vo, fo, vi, fi = lathe_cup()
    trimesh.Trimesh(vo * 1000, fo).export(tmp_path / "cup.ply")
    trimesh.Trimesh(vi * 1000, fi).export(tmp_path / "cup_inner.ply")
    entry = {"kind": "mesh", "name": "cup", "outer": "cup.ply", "inner": "cup_inner.ply"}
    c = from_spec(entry, base_dir=tmp_path)
    entry["volume_table"] = volume_table_entry(c, 5.0)
    assert from_spec(entry, base_dir=tmp_path).capacity() == c.capacity()


def _table_entry():
    return {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2,
            "volume_table": {"height_mm": [0.0, 50.0, 98.0], "volume_ml": [0.0, 56.705747, 111.143265]}}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"outer_radius": 20.5}, r"t.json: 'c': `volume_table` row 1 \(50 mm\) says 56.7057 mL but the geometry holds 59.7\d* mL; regenerate"),
        ({"volume_table": [1, 2]}, r"`volume_table` must be an object with exactly `height_mm` and `volume_ml`, got list"),
        ({"volume_table": {"height_mm": [0, 1], "volume_ml": [0, 1], "note": 1}}, r"with exactly `height_mm` and `volume_ml`, got \['height_mm', 'note', 'volume_ml'\]"),
        ({"volume_table": {"height_mm": [0, "1"], "volume_ml": [0, 1]}}, r"`volume_table` `height_mm` must be a list of numbers"),
        ({"volume_table": {"height_mm": [0, 1], "volume_ml": [0, float("nan")]}}, r"`volume_table` `volume_ml` must be finite"),
        ({"volume_table": {"height_mm": [0, 1, 2], "volume_ml": [0, 1]}}, r"must have the same length >= 2, got 3 and 2"),
        ({"volume_table": {"height_mm": [0], "volume_ml": [0]}}, r"must have the same length >= 2, got 1 and 1"),
        ({"volume_table": {"height_mm": [1, 2], "volume_ml": [0, 1]}}, r"`height_mm` must start at 0 and increase"),
        ({"volume_table": {"height_mm": [0, 2, 2], "volume_ml": [0, 1, 1]}}, r"`height_mm` must start at 0 and increase"),
        ({"volume_table": {"height_mm": [0, 1, 2], "volume_ml": [0, 2, 1]}}, r"`volume_ml` must not decrease, got 2 then 1 at row 2"),
        ({"volume_table": {"height_mm": [0, 99], "volume_ml": [0, 112]}}, r"`volume_table` goes up to 99 mm, above the brim of 'c' \(98 mm\)"),
    ],
)
def test_volume_table_is_checked(change, message):
    entry = {**_table_entry(), **change}
    with pytest.raises(GeometryError, match=message):
        from_spec(entry, source="t.json")


def test_volume_table_tolerates_its_rounding_only():
    entry = _table_entry()
    assert from_spec(entry).capacity() * 1e6 == pytest.approx(111.143265, abs=1e-6)
    entry["volume_table"]["volume_ml"][1] += 1e-4  # 1e-6 of the capacity is 1.1e-4 mL
    from_spec(entry)
    entry["volume_table"]["volume_ml"][1] += 2e-4
    with pytest.raises(GeometryError, match="row 1"):
        from_spec(entry)


# ---- bad input ------------------------------------------------------------------------------

CYL = {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2}


@pytest.mark.parametrize(
    "value, got",
    [([0.0] * 15, r"shape \(15,\)"), ([1, 2, 3], r"shape \(3,\)"), ("eye", "str 'eye'"), ([None] * 16, "16 values of dtype object"),
     ([True] * 16, "16 values of dtype bool"), ([float("nan")] * 16, "non-finite")],
)
def test_model_from_container_must_be_16_numbers(value, got):
    with pytest.raises(GeometryError, match=rf"c.json: 'c': `model_from_container` must be 16 numbers \(a row-major 4x4 rigid transform, mm\), got {got}"):
        from_spec({**CYL, "model_from_container": value}, source="c.json")
    with pytest.raises(GeometryError, match=rf"^'c': `model_from_container` must be 16 numbers .*, got {got}"):
        cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002, extra={"model_from_container": value})


def test_model_from_container_as_4x4_is_accepted_and_must_be_rigid():
    c = from_spec({**CYL, "model_from_container": np.eye(4).tolist()})
    np.testing.assert_array_equal(c.model_from_container, np.eye(4))
    reflect = np.diag([1.0, 1.0, -1.0, 1.0]).reshape(16).tolist()
    with pytest.raises(GeometryError, match=r"c.json: 'c': `model_from_container` must be a proper rotation"):
        from_spec({**CYL, "model_from_container": reflect}, source="c.json")


@pytest.mark.parametrize("build", [
    lambda extra: cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002, extra=extra),
    lambda extra: frustum("c", bottom_outer_radius=0.02, top_outer_radius=0.03, height=0.1, wall=0.001, bottom=0.002, extra=extra),
    lambda extra: box("b", width=0.06, depth=0.025, height=0.09, wall=0.001, bottom=0.001, extra=extra),
    lambda extra: from_mesh("m", *lathe_cup(), extra=extra),
], ids=["cylinder", "frustum", "box", "mesh"])
def test_extra_must_be_a_dict(build):
    with pytest.raises(DTypeError, match=r"`extra` must be a dict of the entry's other fields, or None, got list \[1, 2\]"):
        build([1, 2])
    assert build({"material": "glass"}).material == "glass"


@pytest.mark.parametrize("value", [5, "", "  ", None, ["cup.ply"]])
def test_mesh_entry_file_fields_must_be_non_empty_strings(tmp_path, value):
    entry = {"kind": "mesh", "name": "cup", "outer": value, "inner": "cup_inner.stl"}
    with pytest.raises(GeometryError, match=r"containers.json: 'cup': `outer` must be a non-empty string \(a mesh file path\), got"):
        from_spec(entry, base_dir=tmp_path, source="containers.json")


def test_from_mesh_faces_must_index_the_vertices():
    vo, fo, vi, fi = lathe_cup()
    with pytest.raises(GeometryError, match=rf"'cup': `outer_faces` \(mesh\) must index the {len(vo)} outer vertices \(0 to {len(vo) - 1}\), got face 0"):
        from_mesh("cup", vo, np.where(fo == fo[0, 0], len(vo), fo), vi, fi)
    with pytest.raises(GeometryError, match="`inner_faces` .* must index the .* inner vertices"):
        from_mesh("cup", vo, fo, vi, np.where(fi == fi[0, 0], -1, fi))  # -1 would wrap to the last vertex
    with pytest.raises(DTypeError, match="`outer_faces` must be an \\(F, 3\\) integer array, got dtype float64 with non-integral"):
        from_mesh("cup", vo, fo + 0.5, vi, fi)
    with pytest.raises(ShapeError, match=r"`outer_faces` must be an \(F, 3\) integer array, got shape \(\d+, 2\)"):
        from_mesh("cup", vo, fo[:, :2], vi, fi)
    with pytest.raises(ShapeError, match=r"`inner_vertices` must be an \(N, 3\) array"):
        from_mesh("cup", vo, fo, vi[:, :2], fi)
    # Whole-number float faces (a text file read as floats) index as integers did.
    assert from_mesh("cup", vo, fo.astype(float), vi, fi).capacity() == from_mesh("cup", vo, fo, vi, fi).capacity()
