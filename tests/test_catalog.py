import json
import math
from pathlib import Path

import pytest

from geolevel import catalog
from geolevel.container import Container
from geolevel.errors import CatalogError, GeometryError, MissingFileError

BUNDLED = sorted((Path(__file__).resolve().parent.parent / "calib").glob("*.json"))
MATERIALS = {"glass", "polystyrene", "polypropylene"}


@pytest.fixture(autouse=True)
def user_catalog(tmp_path, monkeypatch):
    """An empty user catalog, so that the real ~/.config never leaks into these tests."""
    folder = tmp_path / "user-calib"
    folder.mkdir()
    monkeypatch.setenv("GEOLEVEL_CATALOG", str(folder))
    return folder


def cavity_closed_form_m3(spec: dict) -> float:
    """The cavity volume (m^3) from an entry's dimensions (mm), by the formulas of calib/README.md."""
    h, w, b = spec["height"], spec["wall"], spec["bottom"]
    if spec["kind"] == "cylinder":
        v = math.pi * (spec["outer_radius"] - w) ** 2 * (h - b)
    elif spec["kind"] == "frustum":
        r0, r1 = spec["bottom_outer_radius"], spec["top_outer_radius"]
        slope = (r1 - r0) / h
        dr = w * math.sqrt(1 + slope * slope)
        R1, R2 = r0 + slope * b - dr, r1 - dr
        v = math.pi * (h - b) / 3 * (R1 * R1 + R1 * R2 + R2 * R2)
    else:
        top = w if spec.get("closed") else 0.0  # a closed box has a top wall
        v = (spec["width"] - 2 * w) * (spec["depth"] - 2 * w) * (h - b - top)
    return v * 1e-9


def test_there_are_bundled_entries():
    assert catalog.bundled_dir().resolve() == BUNDLED[0].parent
    assert len(BUNDLED) >= 5


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_every_bundled_entry_loads(path):
    entry = catalog.read_entry(path, "bundled")
    assert entry.name == path.stem == entry.spec["name"]
    assert entry.origin == "bundled"
    c = entry.container()
    assert isinstance(c, Container) and c.name == path.stem
    assert c.kind == entry.spec["kind"] in ("cylinder", "frustum", "box")
    assert c.material in MATERIALS
    assert isinstance(entry.spec["capacity_ml"], (int, float)) and entry.spec["capacity_ml"] > 0
    assert c.nominal_capacity_ml == float(entry.spec["capacity_ml"])
    assert entry.spec["source"]["kind"] in ("datasheet", "measured", "estimated")
    assert isinstance(entry.spec["description"], str) and entry.spec["description"]
    # The geometry is what the dimensions say: brimful volume by closed form.
    assert c.capacity() == pytest.approx(cavity_closed_form_m3(entry.spec), rel=1e-9)
    # Loading by name gives the same container.
    assert catalog.load(path.stem).capacity() == c.capacity()


def test_names_and_entries_are_sorted_and_complete():
    names = catalog.names()
    assert names == sorted(names)
    assert names == [p.stem for p in BUNDLED]
    assert all(e.origin == "bundled" for e in catalog.entries())


def test_unknown_name():
    with pytest.raises(CatalogError, match=r"no container 'no-such-flask' in the catalog; known: "):
        catalog.find("no-such-flask")
    with pytest.raises(CatalogError, match="no-such-flask"):
        catalog.load("no-such-flask")


def test_a_name_with_a_path_and_a_catalog_that_is_a_file_are_errors(monkeypatch, tmp_path):
    with pytest.raises(CatalogError, match="a name has no path in it; give an entry file as PATH.json"):
        catalog.load("../calib/beaker-250ml")
    (tmp_path / "afile").write_text("")
    monkeypatch.setenv("GEOLEVEL_CATALOG", str(tmp_path / "afile"))
    with pytest.raises(CatalogError, match=r"\$GEOLEVEL_CATALOG is .*afile, a file"):
        catalog.names()


def test_user_entry_shadows_bundled(user_catalog):
    bundled = catalog.load("beaker-250ml")
    spec = dict(catalog.find("beaker-250ml").spec)
    spec["outer_radius"] = 40.0
    (user_catalog / "beaker-250ml.json").write_text(json.dumps(spec))
    entry = catalog.find("beaker-250ml")
    assert entry.origin == "user" and entry.path.parent == user_catalog
    user = catalog.load("beaker-250ml")
    assert user.outer.r0 == pytest.approx(0.040, abs=1e-15)
    assert user.capacity() > bundled.capacity()
    listed = {e.name: e for e in catalog.entries()}
    assert listed["beaker-250ml"].origin == "user"
    assert catalog.names().count("beaker-250ml") == 1


def test_user_only_entry_is_listed(user_catalog):
    spec = {"name": "my-jar", "kind": "cylinder", "outer_radius": 40, "height": 80, "wall": 2, "bottom": 3}
    path = catalog.save(spec)
    assert path == user_catalog / "my-jar.json"
    assert "my-jar" in catalog.names()
    assert catalog.load("my-jar").capacity() == pytest.approx(cavity_closed_form_m3(spec), rel=1e-12)


def test_user_dir_default_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("GEOLEVEL_CATALOG")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert catalog.user_dir() == tmp_path / "xdg" / "geolevel" / "calib"


def test_save_refuses_an_entry_that_does_not_build(user_catalog):
    with pytest.raises(GeometryError, match="`wall`"):
        catalog.save({"name": "bad", "kind": "cylinder", "outer_radius": 10, "height": 80, "wall": 10, "bottom": 3})
    assert not (user_catalog / "bad.json").exists()


def test_read_entry_errors(tmp_path):
    with pytest.raises(MissingFileError, match="catalog file .*missing.json does not exist"):
        catalog.read_entry(tmp_path / "missing.json")
    p = tmp_path / "jar.json"
    p.write_text("{not json")
    with pytest.raises(CatalogError, match=r"jar.json: not valid JSON"):
        catalog.read_entry(p)
    p.write_text("[1, 2]")
    with pytest.raises(CatalogError, match=r"jar.json: a catalog entry must be a JSON object"):
        catalog.read_entry(p)
    p.write_text(json.dumps({"name": "pot", "kind": "cylinder"}))
    with pytest.raises(CatalogError, match=r"jar.json: `name` must equal the file name 'jar', got 'pot'"):
        catalog.read_entry(p)


def test_malformed_user_entry_is_reported(user_catalog):
    (user_catalog / "broken.json").write_text("{")
    with pytest.raises(CatalogError, match="broken.json: not valid JSON"):
        catalog.names()


def test_load_from_a_path(tmp_path):
    spec = {"name": "anything", "kind": "box", "width": 50, "depth": 20, "height": 60, "wall": 1, "bottom": 1}
    p = tmp_path / "flask.json"
    p.write_text(json.dumps(spec))
    assert catalog.load(p).capacity() == pytest.approx(cavity_closed_form_m3(spec), rel=1e-12)
    assert catalog.load(str(p)).name == "anything"
    with pytest.raises(MissingFileError, match="container file .*nope.json does not exist"):
        catalog.load(tmp_path / "nope.json")
    p.write_text("{")
    with pytest.raises(CatalogError, match="flask.json: not valid JSON"):
        catalog.load(p)
    p.write_text(json.dumps({**spec, "wall": 30}))
    with pytest.raises(GeometryError, match=r"flask.json: 'anything': 2 x `wall`"):
        catalog.load(p)


def test_save_refuses_to_overwrite_when_asked(user_catalog):
    spec = {"name": "my-jar", "kind": "cylinder", "outer_radius": 40, "height": 80, "wall": 2, "bottom": 3}
    path = catalog.save(spec)
    with pytest.raises(CatalogError, match=r"my-jar.json already exists; pass overwrite=True \(--force\)"):
        catalog.save({**spec, "wall": 3}, overwrite=False)
    assert json.loads(path.read_text())["wall"] == 2
    catalog.save({**spec, "wall": 3})  # overwrite is the default
    assert json.loads(path.read_text())["wall"] == 3


def test_save_refuses_a_file_as_its_folder(tmp_path):
    spec = {"name": "my-jar", "kind": "cylinder", "outer_radius": 40, "height": 80, "wall": 2, "bottom": 3}
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(CatalogError, match="afile is a file: give the catalog folder"):
        catalog.save(spec, afile)


def test_bundled_path_is_the_bundled_file_even_when_shadowed(user_catalog):
    assert catalog.bundled_path("beaker-250ml") == catalog.bundled_dir() / "beaker-250ml.json"
    assert catalog.bundled_path("my-jar") is None
    catalog.save({**catalog.find("beaker-250ml").spec, "wall": 2.0})
    assert catalog.find("beaker-250ml").origin == "user"
    assert catalog.bundled_path("beaker-250ml").parent == catalog.bundled_dir()


def test_mesh_entry_with_table_round_trips_through_the_user_catalog(user_catalog):
    import trimesh

    from geolevel.container import cad, volume_table_entry

    outer = trimesh.creation.cylinder(radius=0.025, height=0.06, sections=64)
    v, f = cad.to_container_frame(outer.vertices, outer.faces)
    c = cad.from_mesh("my-cad-jar", v, f, *cad.derive_cavity(v, f, 0.002, 0.003, pitch=0.002), extra={"material": "glass"})
    entry = {**cad.write_mesh_files(c, user_catalog), "volume_table": volume_table_entry(c, 5.0)}
    path = catalog.save(entry)
    assert path == user_catalog / "my-cad-jar.json"
    loaded = catalog.load("my-cad-jar")
    assert loaded.kind == "mesh" and catalog.find("my-cad-jar").origin == "user"
    assert loaded.capacity() == pytest.approx(c.capacity(), rel=1e-14)  # m -> mm -> m in float64
    for h in (0.0, 0.01, 0.03, c.max_height()):
        assert loaded.volume(h) == pytest.approx(c.volume(h), rel=1e-14, abs=1e-20)
    # A stale table is refused when loading, with the file named.
    stale = volume_table_entry(c, 5.0)
    stale["volume_ml"] = [0.9 * v for v in stale["volume_ml"]]
    (user_catalog / "my-cad-jar.json").write_text(json.dumps({**entry, "volume_table": stale}))
    with pytest.raises(GeometryError, match=r"my-cad-jar.json: 'my-cad-jar': `volume_table` row \d+"):
        catalog.load("my-cad-jar")
