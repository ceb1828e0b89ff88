"""`geolevel container new`: entries from dimensions or CAD meshes, written to a catalog folder."""

import json

import numpy as np
import pytest
import trimesh

from geolevel import catalog
from geolevel.cli import main
from geolevel.container import height_volume_table


@pytest.fixture(autouse=True)
def user_catalog(tmp_path, monkeypatch):
    """An empty user catalog, so that the real ~/.config is never written."""
    folder = tmp_path / "user-calib"
    monkeypatch.setenv("GEOLEVEL_CATALOG", str(folder))
    return folder


@pytest.fixture
def outer_stl(tmp_path):
    """A closed 60 x 50 mm cylinder (mm), centred on the origin as trimesh makes it."""
    path = tmp_path / "outer.stl"
    trimesh.creation.cylinder(radius=25, height=50, sections=64).export(path)
    return path


JAR = ["container", "new", "my-jar", "--kind", "cylinder", "--outer-radius", "40", "--height", "80", "--wall", "2", "--bottom", "3"]


def test_new_cylinder_round_trips_through_the_catalog(user_catalog, tmp_path, capsys):
    png = tmp_path / "jar.png"
    args = JAR + ["--material", "glass", "--capacity-ml", "300", "--description", "a jam jar", "--preview", str(png), "--step-mm", "5"]
    assert main(args) == 0
    out = capsys.readouterr().out
    path = user_catalog / "my-jar.json"
    assert f"wrote {path}" in out and "brimful 349.3 mL at 77.0 mm" in out and f"preview: {png}" in out
    assert "warning" not in out
    entry = json.loads(path.read_text())
    assert entry["outer_radius"] == 40 and entry["material"] == "glass" and entry["capacity_ml"] == 300
    assert entry["description"] == "a jam jar"
    c = catalog.load("my-jar")
    assert catalog.find("my-jar").origin == "user"
    np.testing.assert_allclose(height_volume_table(c, 5.0), np.array([entry["volume_table"]["height_mm"], entry["volume_table"]["volume_ml"]]).T, atol=1e-6)
    assert entry["volume_table"]["height_mm"][:3] == [0.0, 5.0, 10.0] and entry["volume_table"]["height_mm"][-1] == 77.0
    import cv2

    assert cv2.imread(str(png)).shape[0] == 480


@pytest.mark.parametrize("kind, dims", [
    ("frustum", ["--bottom-outer-radius", "30", "--top-outer-radius", "43", "--height", "146", "--wall", "3", "--bottom", "14"]),
    ("box", ["--width", "45", "--depth", "22", "--height", "59", "--wall", "1", "--bottom", "1", "--closed"]),
])
def test_new_other_kinds_into_a_folder(tmp_path, capsys, kind, dims):
    out_dir = tmp_path / "elsewhere"
    assert main(["container", "new", "thing", "--kind", kind, *dims, "--out", str(out_dir)]) == 0
    c = catalog.load(out_dir / "thing.json")
    assert c.kind == kind
    assert f"brimful {c.capacity() * 1e6:.1f} mL" in capsys.readouterr().out


def test_refuses_to_overwrite_without_force(user_catalog, capsys):
    assert main(JAR) == 0
    capsys.readouterr()
    assert main(JAR[:-1] + ["4"]) == 2
    assert "my-jar.json already exists; pass --force to replace it" in capsys.readouterr().err
    assert json.loads((user_catalog / "my-jar.json").read_text())["bottom"] == 3
    assert main(JAR[:-1] + ["4", "--force"]) == 0
    assert json.loads((user_catalog / "my-jar.json").read_text())["bottom"] == 4


def test_warns_when_shadowing_a_bundled_entry(user_catalog, capsys):
    args = ["container", "new", "beaker-250ml", "--kind", "cylinder", "--outer-radius", "35", "--height", "95", "--wall", "2", "--bottom", "2"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "warning: 'beaker-250ml' shadows the bundled entry" in out
    assert catalog.find("beaker-250ml").origin == "user"


def test_new_from_a_mesh_and_a_wall(user_catalog, outer_stl, capsys):
    args = ["container", "new", "cad-jar", "--mesh", str(outer_stl), "--unit", "mm", "--wall", "2", "--bottom", "3", "--pitch-mm", "1.5", "--step-mm", "10"]
    assert main(args) == 0
    out = capsys.readouterr().out
    entry = json.loads((user_catalog / "cad-jar.json").read_text())
    assert entry["kind"] == "mesh" and entry["outer"] == "cad-jar.outer.ply" and entry["inner"] == "cad-jar.inner.ply"
    assert f"meshes: {user_catalog / 'cad-jar.outer.ply'}" in out
    c = catalog.load("cad-jar")
    assert c.max_height() == pytest.approx(0.047, abs=1e-9)  # 50 mm minus the 3 mm bottom
    exact = np.pi * 0.023**2 * 0.047 * 64 / (2 * np.pi) * np.sin(2 * np.pi / 64)  # the 64-gon's cavity
    assert c.capacity() == pytest.approx(exact, rel=5e-3)
    assert entry["volume_table"]["volume_ml"][-1] == pytest.approx(c.capacity() * 1e6, abs=1e-6)


def test_new_from_outer_and_inner_meshes(user_catalog, tmp_path, outer_stl):
    inner = tmp_path / "inner.stl"
    cavity = trimesh.creation.cylinder(radius=23, height=47, sections=64)
    cavity.apply_translation([0, 0, 1.5])  # same frame as the outer: its top flush with the rim
    cavity.export(inner)
    assert main(["container", "new", "cad-jar", "--mesh", str(outer_stl), "--inner-mesh", str(inner), "--unit", "mm"]) == 0
    c = catalog.load("cad-jar")
    assert c.capacity() == pytest.approx(cavity.volume * 1e-9, rel=1e-6)
    assert c.max_height() == pytest.approx(0.047, abs=1e-6)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--kind", "cylinder", "--outer-radius", "-10", "--height", "50", "--wall", "1", "--bottom", "1"], r"'x': `outer_radius` must be > 0, got -10"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "12", "--bottom", "1"], r"`wall` \(12 mm\) must be less than `outer_radius`"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1"], r"a cylinder needs --bottom \(mm\)"),
        (["--kind", "cylinder", "--outer-radius", "10", "--width", "5", "--height", "50", "--wall", "1", "--bottom", "1"], r"a cylinder has no --width"),
        (["--kind", "frustum", "--outer-radius", "10"], r"a frustum needs --bottom-outer-radius, --top-outer-radius, --height, --wall, --bottom"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1", "--bottom", "1", "--closed"], r"`--closed` is for a box"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1", "--bottom", "1", "--capacity-ml", "-5"],
         r"`--capacity-ml` must be a finite volume > 0"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1", "--bottom", "1", "--capacity-ml", "inf"],
         r"`--capacity-ml` must be a finite volume > 0, got inf"),
        (["--kind", "cylinder", "--outer-radius", "0.04", "--height", "0.08", "--wall", "0.002", "--bottom", "0.003"],
         r"'x' holds 3.49e-07 mL, under the 1 uL .*: the dimensions here are mm"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1", "--bottom", "1", "--unit", "mm"], r"`--unit` goes with `--mesh`"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1", "--bottom", "1", "--preview", "x.jpg"], r"`--preview` must be a .png file"),
        ([], r"give exactly one of `--kind` \(dimensions in mm\) and `--mesh`"),
        (["--mesh", "{mesh}", "--unit", "furlong", "--wall", "1"], r"`unit` must be one of \['cm', 'in', 'm', 'mm'\], got 'furlong'"),
        (["--mesh", "{mesh}", "--wall", "1"], r"`--mesh` needs `--unit`"),
        (["--mesh", "{mesh}", "--unit", "mm"], r"give exactly one of `inner_path`"),
        (["--mesh", "{mesh}", "--unit", "mm", "--height", "5", "--wall", "1"], r"`--height` goes with `--kind`"),
        (["--mesh", "{mesh}", "--unit", "mm", "--wall", "1", "--closed"], r"`--closed` is for a box \(`--kind box`\)"),
        (["--kind", "cylinder", "--outer-radius", "10", "--height", "50", "--wall", "1", "--bottom", "1", "--preview", "{tmp}"],
         r"is a folder: give a file path to write"),
        (["--mesh", "{mesh}", "--unit", "mm", "--wall", "-1"], r"outer.stl: `wall` must be > 0, got -1 mm"),
        (["--mesh", "{mesh}", "--unit", "mm", "--wall", "30", "--pitch-mm", "2"], r"outer.stl: `wall` \(30 mm\) leaves no cavity"),
        (["--mesh", "{mesh}", "--unit", "mm", "--wall", "2", "--bottom", "60"], r"outer.stl: `bottom` \(60 mm\) must be less than the mesh's height \(50 mm\)"),
        (["--mesh", "{missing}", "--unit", "mm", "--wall", "2"], r"mesh file .*missing.stl does not exist"),
        (["--mesh", "{holed}", "--unit", "mm", "--wall", "2"], r"holed.stl: the mesh is not watertight \(closed\): \d+ open edges"),
    ],
)
def test_bad_input_is_a_clear_error(user_catalog, tmp_path, outer_stl, capsys, args, message):
    m = trimesh.creation.cylinder(radius=25, height=50, sections=32)
    trimesh.Trimesh(m.vertices, m.faces[:-4], process=False).export(tmp_path / "holed.stl")
    paths = {"mesh": outer_stl, "missing": tmp_path / "missing.stl", "holed": tmp_path / "holed.stl", "tmp": tmp_path / "p.png"}
    (tmp_path / "p.png").mkdir()
    args = [a.format(**paths) for a in args]
    assert main(["container", "new", "x", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("geolevel container: error: ")
    import re

    assert re.search(message, err), err
    assert not user_catalog.exists() or not any(user_catalog.iterdir())  # nothing written


def test_a_name_that_cannot_name_files_and_an_out_that_is_a_file(tmp_path, capsys):
    dims = ["--kind", "cylinder", "--outer-radius", "40", "--height", "80", "--wall", "2", "--bottom", "3"]
    for name, message in (("jar.json", "without '.json'"), ("x" * 300, "at most 200 bytes"), ("../jar", "a plain file name")):
        assert main(["container", "new", name, *dims, "--out", str(tmp_path / "cat")]) == 2
        assert message in capsys.readouterr().err
    (tmp_path / "afile").write_text("")
    assert main(["container", "new", "jar", *dims, "--out", str(tmp_path / "afile")]) == 2
    assert "is a file: give the catalog folder" in capsys.readouterr().err
    assert not (tmp_path / "cat").exists()
