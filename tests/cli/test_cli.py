"""The command line: each subcommand on real inputs, and its errors for bad ones."""

import json
from pathlib import Path

import numpy as np
import pytest

from geolevel.camera import save_camera
from geolevel.cli import main
from geolevel.dataset import Dataset
from geolevel.pose_file import load_pose, save_pose

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"


def test_containers_lists_the_catalog(capsys):
    assert main(["containers"]) == 0
    out = capsys.readouterr().out
    assert "t75-flask" in out and "g-rex-100m" in out and "brim_ml" in out


def test_containers_json(capsys):
    assert main(["containers", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {d["name"] for d in data} >= {"t25-flask", "t75-flask", "t175-flask", "g-rex-100m"}


def test_volume_table(capsys):
    assert main(["volume", "beaker-250ml", "--steps", "4"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 + 5 and lines[-1].split()[-1] == "100.0"


def test_volume_refuses_bad_steps_and_an_up_that_holds_nothing(capsys):
    assert main(["volume", "beaker-250ml", "--steps", "-3"]) == 2
    assert "--steps must be 1 to 10000, got -3" in capsys.readouterr().err
    assert main(["volume", "beaker-250ml", "--up", "0", "0", "-1"]) == 2
    assert "holds no liquid" in capsys.readouterr().err


def test_json_outputs_create_their_folder_and_images_need_a_known_extension(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "cam.json"
    assert main(["board", "--out", str(tmp_path / "b.xyz"), "--squares", "7x5", "--square-mm", "30", "--marker-mm", "22"]) == 2
    assert "no image format for the extension '.xyz'" in capsys.readouterr().err
    from geolevel import Camera

    save_camera(out, Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480))
    assert out.is_file()


def test_unknown_container_is_a_clear_error(capsys):
    assert main(["volume", "no-such-thing"]) == 2
    assert "no container 'no-such-thing'" in capsys.readouterr().err


@pytest.fixture()
def fixture_frame(tmp_path):
    frame = next(Dataset(FIXTURES).frames("val"))
    cam = tmp_path / "cam.json"
    save_camera(cam, frame.camera)
    poses = []
    for inst in frame.instances:
        p = tmp_path / f"pose{inst.gt_idx}.json"
        save_pose(p, inst.camera_from_container, frame.up_in_camera)
        poses.append(p)
    image = sorted((FIXTURES / "val" / frame.scene / "rgb").glob(f"{frame.im_id:06d}.*"))[0]
    return frame, image, cam, poses


def test_estimate_writes_json_and_overlay(fixture_frame, tmp_path):
    frame, image, cam, poses = fixture_frame
    args = ["estimate", str(image), "--camera", str(cam)]
    for inst, p in zip(frame.instances, poses):
        args += ["--container", inst.container.name, "--pose", str(p)]
    out, ov = tmp_path / "out.json", tmp_path / "ov.png"
    assert main(args + ["--json", str(out), "--overlay", str(ov)]) == 0
    res = json.loads(out.read_text())["results"]
    assert len(res) == len(frame.instances) and ov.is_file()
    for r in res:
        assert r["status"] in ("ok", "occluded", "no_edge", "too_small")
        if r["status"] == "ok":
            assert r["liquid_h_mm"] > 0 and r["volume_ml"] > 0 and len(r["contact_line"]) > 5
            assert {"peak_ratio", "region_support", "snr"} <= set(r["diagnostics"])


def test_estimate_needs_a_pose_per_container(fixture_frame, capsys):
    _, image, cam, poses = fixture_frame
    assert main(["estimate", str(image), "--camera", str(cam), "--container", "t25-flask", "--container", "t75-flask",
                 "--pose", str(poses[0])]) == 2
    assert "one --pose per --container" in capsys.readouterr().err


def test_estimate_up_is_each_containers_plane_first(fixture_frame, tmp_path):
    # Regressions: with `--pose FILE --plane P` the plane's normal was never used (a pose file's
    # up won, else the container axis), and the first container's up was lent to all of them.
    from geolevel.pose import Plane
    from geolevel.pose.plane_file import save_plane
    from geolevel.transforms import rotation_about

    frame, image, cam, poses = fixture_frame
    tilted = rotation_about([0.0, 0.0, 1.0], np.radians(20.0)) @ frame.up_in_camera
    save_plane(tmp_path / "tilted.json", Plane(tilted, 0.01))
    files = {}
    for name, inst, up in (("a_noup", 0, None), ("a_up", 0, frame.up_in_camera), ("a_tilted", 0, tilted), ("b_noup", 1, None)):
        files[name] = tmp_path / f"{name}.json"
        save_pose(files[name], frame.instances[inst].camera_from_container, up)
    names = [i.container.name for i in frame.instances[:2]]

    def run(*poses, extra=()):
        args = ["estimate", str(image), "--camera", str(cam), "--json", str(tmp_path / "out.json"), *extra]
        for c, p in zip(names, poses):
            args += ["--container", c, "--pose", str(files[p])]
        assert main(args) == 0
        return [(r["status"], r["liquid_h_mm"], r["reason"]) for r in json.loads((tmp_path / "out.json").read_text())["results"]]

    by_up = run("a_noup", extra=["--up", *map(str, tilted)])
    assert by_up != run("a_noup")  # the tilt matters
    assert run("a_noup", extra=["--plane", str(tmp_path / "tilted.json")]) == by_up
    assert run("a_up", extra=["--plane", str(tmp_path / "tilted.json")]) == by_up  # the plane before the pose file's up
    # Container b has no up of its own: it takes its own axis, not container a's tilted up.
    assert run("a_tilted", "b_noup")[1] == run("a_noup", "b_noup")[1]


def test_estimate_checks_its_inputs_and_outputs_first(fixture_frame, tmp_path, capsys):
    # Regressions: a folder as a pose file was "does not exist", and a bad --overlay was found
    # only after the JSON was written.
    frame, image, cam, poses = fixture_frame
    args = ["estimate", str(image), "--camera", str(cam), "--container", frame.instances[0].container.name]
    assert main(args + ["--pose", str(tmp_path)]) == 2
    assert f"pose file {tmp_path} is a folder, not a file" in capsys.readouterr().err
    out = tmp_path / "out.json"
    assert main(args + ["--pose", str(poses[0]), "--json", str(out), "--overlay", str(tmp_path / "ov.xyz")]) == 2
    assert "ov.xyz: no image format for the extension '.xyz'" in capsys.readouterr().err and not out.exists()
    assert main(args + ["--pose", str(poses[0]), "--json", str(tmp_path)]) == 2
    assert "is a folder: give a file path to write" in capsys.readouterr().err


def test_pose_file_round_trip_and_errors(tmp_path):
    T = np.eye(4)
    T[:3, 3] = [0.01, -0.02, 0.5]
    p = tmp_path / "p.json"
    save_pose(p, T)
    T2, up = load_pose(p)
    assert np.allclose(T2, T, atol=1e-12) and up is None
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"camera_from_container": [1] * 16}))
    with pytest.raises(ValueError, match="bad.json"):
        load_pose(bad)
    extra = tmp_path / "extra.json"
    extra.write_text(json.dumps({"camera_from_container": np.eye(4).ravel().tolist(), "scale": 2}))
    with pytest.raises(ValueError, match="unknown fields"):
        load_pose(extra)


def test_demo_and_eval_on_fixtures(tmp_path, capsys):
    assert main(["demo", str(FIXTURES), "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert "level error on filled containers" in out
    summary = json.loads((tmp_path / "demo" / "results.json").read_text())["summary"]
    assert summary["instances"] >= 60
    assert main(["eval", str(FIXTURES), "--split", "val", "--json", str(tmp_path / "r.json"), "--report", str(tmp_path / "r.md")]) == 0
    report = (tmp_path / "r.md").read_text()
    assert "F1@0.5" in report and "By container" in report
    for name in ("error_vs_elevation", "error_vs_fill"):
        assert f"](r_{name}.png)" in report
        from geolevel.dataset.files import read_rgb

        assert read_rgb(tmp_path / f"r_{name}.png").shape == (420, 640, 3)
    results = json.loads((tmp_path / "r.json").read_text())
    assert results["split"] == "val" and len(results["instances"]) == summary["instances"]


def test_eval_rejects_unknown_pose_source(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", str(FIXTURES), "--split", "val", "--pose", "fit"])
    assert exc.value.code == 2
    assert "--pose: invalid choice: 'fit'" in capsys.readouterr().err


def test_an_empty_split_and_an_output_path_that_is_a_folder_are_errors(tmp_path, capsys):
    import shutil

    ds = tmp_path / "ds"
    shutil.copytree(FIXTURES / "models", ds / "models")
    (ds / "val").mkdir()
    assert main(["demo", str(ds), "--out", str(tmp_path / "o")]) == 2
    assert "no containers in split" in capsys.readouterr().err
    assert main(["eval", str(ds), "--split", "val"]) == 2
    assert "no annotated containers in split 'val'" in capsys.readouterr().err
    assert main(["show", str(ds), "--out", str(tmp_path / "o")]) == 2
    assert "nothing to show" in capsys.readouterr().err
    assert main(["eval", str(FIXTURES), "--split", "val", "--json", str(tmp_path)]) == 2
    assert "is a folder: give a file path to write" in capsys.readouterr().err


def test_show_names_a_malformed_pinhole_line(tmp_path, capsys):
    import shutil

    ds = tmp_path / "ds"
    shutil.copytree(FIXTURES / "models", ds / "models")
    shutil.copytree(FIXTURES / "val" / "000003", ds / "val" / "000003")
    path = ds / "val" / "000003" / "scene_gt_liquid.json"
    data = json.loads(path.read_text())
    first = sorted(data, key=int)[0]
    data[first][0]["contact_line_pinhole"] = "abc"
    path.write_text(json.dumps(data))
    assert main(["show", str(ds), "--out", str(tmp_path / "o")]) == 2
    assert f"scene_gt_liquid.json [{int(first)}][0]: `contact_line_pinhole` must be a numeric array" in capsys.readouterr().err
