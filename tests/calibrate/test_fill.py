"""Fill calibration: the fit on synthetic levels, its bad input, and the whole chain on rendered images."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from geolevel import Camera, catalog
from geolevel.calibrate.fill import (
    FillCalibrationOptions,
    FillImage,
    FillSample,
    calibrate_fill,
    check_consistent,
    check_volumes,
    expected_level,
    fit_fill,
    level_on_axis,
    observe,
)
from geolevel.calibrate.fill_inputs import images_from_dataset, images_from_samples_file
from geolevel.container import box, cylinder, frustum
from geolevel.container.spec import from_spec
from geolevel.dataset import Dataset
from geolevel.errors import DatasetError, DTypeError, InputError, MissingFileError, ShapeError

DATA = Path(__file__).resolve().parents[2] / "data" / "calibration" / "beaker-250ml"


def samples_of(true, heights, rng=None, level_sigma=0.0, volume_sigma=0.0):
    rng = np.random.default_rng(rng)
    out = []
    for k, h in enumerate(heights):
        z = true.inner_bottom() + h + rng.normal() * level_sigma
        v = true.volume(h) * (1 + rng.normal() * volume_sigma)
        out.append(FillSample(f"img{k}", v, z))
    return out


def test_cylinder_bottom_and_wall_recovered_from_exact_levels():
    true = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0028, bottom=0.0045)
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
    cal = fit_fill(entry, samples_of(true, (0.015, 0.045, 0.075)), FillCalibrationOptions(parameters=("bottom", "wall")))
    assert cal.ok and cal.solver_status == "Solve_Succeeded"
    assert cal.identifiable == {"bottom": True, "wall": True}
    assert cal.container.spec["bottom"] == pytest.approx(4.5, abs=0.05)
    assert cal.container.spec["wall"] == pytest.approx(2.8, abs=0.05)
    assert np.abs(cal.volume_error_after).max() < 0.05 * np.abs(cal.volume_error_before).max()


def test_frustum_with_noise_gets_volumes_within_one_percent():
    true = frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.043, height=0.146, wall=0.004, bottom=0.017)
    entry = frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.043, height=0.146, wall=0.003, bottom=0.014)
    cal = fit_fill(entry, samples_of(true, (0.02, 0.05, 0.08, 0.11), rng=1, level_sigma=3e-4, volume_sigma=0.005))
    assert cal.ok
    check = [0.03, 0.07, 0.1, 0.12]
    err = [cal.container.volume(h + true.inner_bottom() - cal.container.inner_bottom()) / true.volume(h) - 1 for h in check]
    assert np.abs(err).max() < 0.01


def test_box_bottom_offset_and_closed_top():
    true = box("f", width=0.0774, depth=0.0354, height=0.1012, wall=0.0012, bottom=0.004, closed=True)
    entry = box("f", width=0.0774, depth=0.0354, height=0.1012, wall=0.0012, bottom=0.0012, closed=True)
    cal = fit_fill(entry, samples_of(true, (0.01, 0.05, 0.09)), FillCalibrationOptions(parameters=("bottom",)))
    assert cal.container.spec["bottom"] == pytest.approx(4.0, abs=0.03)
    assert cal.container.spec["closed"] is True


def test_straight_cylinder_cannot_tell_scale_from_wall():
    true = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    cal = fit_fill(true, samples_of(true, (0.02, 0.05, 0.08)))
    assert cal.identifiable["bottom"] is True
    assert cal.identifiable["scale"] is False
    assert "not identifiable" in cal.reason and "scale" in cal.reason
    assert cal.parameters["scale"] == pytest.approx(1.0, abs=1e-3)  # held at the entry, not drifting


def test_a_single_level_leaves_the_cross_section_open():
    true = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    cal = fit_fill(true, samples_of(true, (0.05, 0.05)), FillCalibrationOptions(parameters=("bottom", "wall")))
    assert not all(cal.identifiable.values())


def test_contradicting_volumes_name_both_images():
    s = [FillSample("a.png", 100e-6, 0.05), FillSample("b.png", 150e-6, 0.03)]
    with pytest.raises(InputError, match=r"'b.png' holds more liquid .* than 'a.png'"):
        check_consistent(s)
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    with pytest.raises(InputError, match="contradict"):
        fit_fill(entry, s)
    check_consistent([FillSample("a", 100e-6, 0.05), FillSample("b", 100.5e-6, 0.0499)])  # within the noise


@pytest.mark.parametrize("samples, match", [
    ([FillSample("a", 1e-5, 0.01)], "at least 2"),
    ([FillSample("a", 0.0, 0.0), FillSample("b", 0.0, 0.0)], "all empty"),
])
def test_bad_samples(samples, match):
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    with pytest.raises(InputError, match=match):
        fit_fill(entry, samples)


TWO = [FillSample("a", 1e-5, 0.01), FillSample("b", 2e-5, 0.02)]


@pytest.mark.parametrize("container, samples, options, message", [
    ("b", TWO, None, r"`container` must be a geolevel Container, got str"),
    (None, TWO, None, r"`container` must be a geolevel Container, got NoneType"),
    (..., TWO, {"rounds": 1}, r"`options` must be FillCalibrationOptions or None, got dict"),
    (..., None, None, r"`samples` must be a sequence \(list or tuple\) of FillSample, got NoneType"),
    (..., TWO[0], None, r"`samples` must be a sequence \(list or tuple\) of FillSample, got FillSample"),
    (..., [TWO[0], ("b", 2e-5, 0.02)], None, r"`samples\[1\]` must be a FillSample, got tuple"),
])
def test_fit_fill_argument_types(container, samples, options, message):
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    with pytest.raises(DTypeError, match=message):
        fit_fill(entry if container is ... else container, samples, options)


def test_other_entry_points_check_container_and_options():
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    with pytest.raises(DTypeError, match="`container` must be a geolevel Container, got str"):
        expected_level("b", 1e-5)
    with pytest.raises(DTypeError, match="`options` must be FillCalibrationOptions or None, got dict"):
        expected_level(entry, 1e-5, {"rounds": 1})
    with pytest.raises(DTypeError, match="`options` must be FillCalibrationOptions or None, got dict"):
        check_consistent(TWO, {})
    with pytest.raises(DTypeError, match="`container` must be a geolevel Container, got str"):
        level_on_axis("b", 0.03, [0, 0, 1])


def test_negative_volume_names_the_field():
    with pytest.raises(InputError, match="volume"):
        FillSample("a", -1e-6, 0.01)


def test_mesh_entries_are_refused_by_kind():
    c = catalog.load("beaker-250ml")
    v, f = c.outer_mesh(32)
    vi, fi = c.cavity_mesh(32)
    from geolevel.container.spec import from_mesh

    mesh = from_mesh("m", v, f, vi, fi)
    with pytest.raises(InputError, match="'mesh' entry"):
        fit_fill(mesh, [FillSample("a", 1e-5, 0.01), FillSample("b", 2e-5, 0.02)])


@pytest.mark.parametrize("kw, match", [
    ({"parameters": ("bottom", "radius")}, "parameters"),
    ({"parameters": ()}, "parameters"),
    ({"prior_wall_sigma": 0.0}, "prior_wall_sigma"),
    ({"min_confidence": 2.0}, "min_confidence"),
    ({"rounds": 0}, "rounds"),
])
def test_bad_options(kw, match):
    with pytest.raises(InputError, match=match):
        FillCalibrationOptions(**kw)


@pytest.mark.parametrize("kw, message", [
    ({"parameters": None}, r"`parameters` must be a tuple of names among \['bottom', 'wall', 'scale'\], got NoneType"),
    ({"parameters": "bottom"}, r"`parameters` must be a tuple of names .*, got str 'bottom'"),
    ({"parameters": {"bottom", "wall"}}, r"`parameters` must be a tuple of names .*, got set"),  # no order
    ({"rounds": True}, r"`rounds` must be an integer, got bool True"),
    ({"rounds": 2.0}, r"`rounds` must be an integer, got float 2.0"),
])
def test_bad_option_types(kw, message):
    with pytest.raises(DTypeError, match=message):
        FillCalibrationOptions(**kw)
    assert FillCalibrationOptions(parameters=["wall", "bottom"], rounds=np.int64(2)).parameters == ("wall", "bottom")


def test_level_on_axis_refuses_a_tilted_container():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    assert level_on_axis(c, 0.03, [0, 0, 1]) == pytest.approx(0.034)
    with pytest.raises(InputError, match="upright"):
        level_on_axis(c, 0.03, [np.sin(0.2), 0, np.cos(0.2)])


def test_volumes_and_heights_no_entry_could_hold_are_refused():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    # Over the cavity but inside the outside: a too-thick wall's evidence, at the brim.
    assert expected_level(c, 1.01 * c.capacity())[0] == pytest.approx(c.max_height())
    with pytest.raises(InputError, match="`volume` 100000000.0 mL is more than the entry 'b' encloses"):
        expected_level(c, 100.0)  # mL passed as m^3
    with pytest.raises(InputError, match="`height` 5000.00 mm is above the brim of 'b'"):
        level_on_axis(c, 5.0, [0, 0, 1])


def test_level_on_axis_tells_a_tilt_before_the_brim():
    # Lying or upside down, the brim height along up means nothing: the tilt is what is wrong.
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    for up in ([1, 0, 0], [0, 0, -1]):
        with pytest.raises(InputError, match="deg from the container's axis"):
            level_on_axis(c, 0.03, up)


def test_fit_fill_refuses_a_level_outside_the_container():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    with pytest.raises(InputError, match=r"^b2: `level_z` 500.00 mm is outside 'b' \(its outer bottom is at 0, its brim at 95.00 mm\)"):
        fit_fill(c, [FillSample("b1", 50e-6, 0.02), FillSample("b2", 100e-6, 0.5)])
    with pytest.raises(InputError, match=r"^b1: `level_z` -20.00 mm is outside 'b'"):
        fit_fill(c, [FillSample("b1", 50e-6, -0.02), FillSample("b2", 100e-6, 0.03)])


def test_a_volume_under_a_microlitre_is_a_unit_mistake():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    with pytest.raises(InputError, match=r"a.png: `volume` 5e-05 mL is under a microlitre: volumes are m\^3 in the library"):
        check_volumes(c, [FillImage("a.png", None, None, None, 50e-12)], 0.01)   # 50 uL given in m^3 twice over
    check_volumes(c, [FillImage("a.png", None, None, None, 0.0)], 0.01)          # empty is a volume


def test_calibrate_fill_needs_two_images():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    for images in ([], [ITEM]):
        with pytest.raises(InputError, match=f"`images` must hold at least 2 images with known volumes, got {len(images)}$"):
            calibrate_fill(c, images)


def test_fit_fill_leaves_its_inputs_alone():
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
    spec = dict(entry.spec)
    fit_fill(entry, samples_of(entry, (0.02, 0.06)))
    assert dict(entry.spec) == spec


# -- the chain on rendered images (data/calibration: a 250 mL beaker at six volumes, two camera set-ups)

@pytest.fixture(scope="module")
def rendered():
    return images_from_dataset(Dataset(DATA), "val", "beaker-250ml")


def wrong_entry():
    spec = dict(catalog.load("beaker-250ml").spec)
    spec["bottom"] += 3.0
    spec["wall"] += 1.5
    return from_spec(spec)


def test_rendered_calibration_on_three_images_fixes_the_other_volumes(rendered):
    from geolevel.estimate.api import estimate_levels

    series = sorted((i for i in rendered if "/000001/" in i.name), key=lambda i: i.volume)
    calib = [series[0], series[len(series) // 2], series[-1]]
    rest = [i for i in rendered if i not in calib]
    cal = calibrate_fill(wrong_entry(), calib)
    assert cal.ok and cal.identifiable["bottom"]
    assert cal.container.spec["bottom"] == pytest.approx(1.5, abs=1.0)

    def errors(c):
        out = []
        for it in rest:
            est = estimate_levels(it.image, it.camera, [(c, it.camera_from_container)], it.up_in_camera)[0]
            assert est.ok, (it.name, est.reason)
            out.append(abs(est.volume / it.volume - 1))
        return np.array(out)

    before, after = errors(wrong_entry()), errors(cal.container)
    assert np.median(before) > 0.08          # what a 3 mm bottom and 1.5 mm wall imply
    assert np.median(after) < 0.02           # the target
    assert after.max() < 0.05


def test_rendered_images_without_a_level_are_listed_not_dropped(rendered):
    blank = FillImage("blank.png", np.zeros_like(rendered[0].image), rendered[0].camera,
                      rendered[0].camera_from_container, rendered[0].volume)
    cal = calibrate_fill(wrong_entry(), [*rendered[:3], blank], FillCalibrationOptions(rounds=1))
    assert [n for n, _ in cal.rejected] == ["blank.png"]
    with pytest.raises(InputError, match=r"only 1 of 2 images give a level \(blank.png: ") as err:
        calibrate_fill(wrong_entry(), [rendered[0], blank], FillCalibrationOptions(rounds=1))
    # A blank image shows no line: the error says what shows one better.
    assert "a tinted liquid (a drop of food colouring) and a camera 20 degrees or more above" in str(err.value)


def test_images_without_a_level_for_another_reason_get_no_line_hint(rendered):
    # The container's outline misses the image: no line to see better, so no tinted-liquid hint.
    aside = []
    for k, it in enumerate(rendered[:2]):
        T = np.array(it.camera_from_container, dtype=np.float64)
        T[0, 3] += 5.0
        aside.append(FillImage(f"aside{k}.png", it.image, it.camera, T, it.volume))
    with pytest.raises(InputError, match=r"only 0 of 2 images give a level \(aside0.png: no estimate \(out_of_view") as err:
        calibrate_fill(wrong_entry(), aside, FillCalibrationOptions(rounds=1))
    assert "tinted liquid" not in str(err.value)


def test_rendered_volume_above_the_entry_is_refused(rendered):
    it = rendered[0]
    big = FillImage("big.png", it.image, it.camera, it.camera_from_container, 400e-6)
    with pytest.raises(InputError, match="big.png: `volume` 400.0 mL is more than"):
        calibrate_fill(wrong_entry(), [it, big])


@pytest.mark.parametrize("kw, err, message", [
    ({"split": None}, DTypeError, "`split` must be a split name such as 'val', got NoneType"),
    ({"container_name": 3}, DTypeError, "`container_name` must be a catalog name, got int"),
    ({"scenes": 1}, DTypeError, "`scenes` must be a sequence"),
    ({"scenes": [1]}, DTypeError, "`scenes` must be scene folder names such as '000001', got 1"),
])
def test_images_from_dataset_checks_its_arguments(kw, err, message):
    args = {"split": "val", "container_name": "beaker-250ml", **kw}
    with pytest.raises(err, match=message):
        images_from_dataset(Dataset(DATA), **args)
    with pytest.raises(DTypeError, match="`dataset` must be a geolevel Dataset"):
        images_from_dataset(str(DATA), "val", "beaker-250ml")


def test_images_from_dataset_takes_one_scene_by_its_name():
    # A scene name is one scene, not a string to find scene names in.
    one = images_from_dataset(Dataset(DATA), "val", "beaker-250ml", scenes="000001")
    assert len(one) == 6 and all("/000001/" in it.name for it in one)
    with pytest.raises(DatasetError, match="has no instance of 'beaker-250ml'"):
        images_from_dataset(Dataset(DATA), "val", "beaker-250ml", scenes="0000010")   # it held 000001 as a substring
    # Any collection of names, an array of them too.
    assert len(images_from_dataset(Dataset(DATA), "val", "beaker-250ml", scenes=np.array(["000002"]))) == 6
    assert len(images_from_dataset(Dataset(DATA), "val", "beaker-250ml", scenes={"000001", "000002"})) == 12


def test_images_from_dataset_names_a_missing_container():
    with pytest.raises(DatasetError, match="no instance of 'tumbler'"):
        images_from_dataset(Dataset(DATA), "val", "tumbler")


def test_samples_file_round_trip(tmp_path, rendered):
    import json

    from geolevel.camera import save_camera
    from geolevel.dataset.files import write_rgb
    from geolevel.pose_file import save_pose

    save_camera(tmp_path / "cam.json", rendered[0].camera)
    items = []
    for k, it in enumerate(rendered[:2]):
        write_rgb(tmp_path / f"{k}.png", it.image)
        save_pose(tmp_path / f"{k}.json", it.camera_from_container, it.up_in_camera)
        items.append({"image": f"{k}.png", "pose": f"{k}.json", "volume_ml": it.volume * 1e6})
    (tmp_path / "s.json").write_text(json.dumps({"camera": "cam.json", "images": items}))
    back = images_from_samples_file(tmp_path / "s.json")
    assert [b.name for b in back] == ["0.png", "1.png"]
    assert back[1].volume == pytest.approx(rendered[1].volume)
    assert np.array_equal(back[0].image, rendered[0].image)
    items[1]["image"] = "missing.png"
    (tmp_path / "s.json").write_text(json.dumps({"camera": "cam.json", "images": items}))
    with pytest.raises(MissingFileError, match=r"images\[1\].image"):
        images_from_samples_file(tmp_path / "s.json")
    items[1] = {"image": "1.png", "pose": "1.json", "volume_ml": "ten"}
    (tmp_path / "s.json").write_text(json.dumps({"camera": "cam.json", "images": items}))
    with pytest.raises(DatasetError, match=r"images\[1\].volume_ml must be a number"):
        images_from_samples_file(tmp_path / "s.json")
    items[1] = {"image": 5, "pose": "1.json", "volume_ml": 10}
    (tmp_path / "s.json").write_text(json.dumps({"camera": "cam.json", "images": items}))
    with pytest.raises(DatasetError, match=r"images\[1\].image must be a file path \(a string\), got 5"):
        images_from_samples_file(tmp_path / "s.json")
    (tmp_path / "s.json").write_text(json.dumps({"camera": 5, "images": items}))
    with pytest.raises(DatasetError, match=r"`camera` must be a file path"):
        images_from_samples_file(tmp_path / "s.json")
    # One image listed twice would count as two observations.
    twice = [{"image": "0.png", "pose": "0.json", "volume_ml": 10}, {"image": "./0.png", "pose": "1.json", "volume_ml": 10}]
    (tmp_path / "s.json").write_text(json.dumps({"camera": "cam.json", "images": twice}))
    with pytest.raises(DatasetError, match=r"images\[1\].image ./0.png is listed already \(images\[0\]\)"):
        images_from_samples_file(tmp_path / "s.json")


def test_an_entry_with_a_volume_table_gets_it_redrawn():
    from geolevel.container.spec import volume_table_entry

    true = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.004)
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
    spec = dict(entry.spec)
    spec["volume_table"] = volume_table_entry(entry, 5.0)
    cal = fit_fill(from_spec(spec), samples_of(true, (0.02, 0.05, 0.08)), FillCalibrationOptions(parameters=("bottom",)))
    table = cal.container.spec["volume_table"]
    assert table["height_mm"][1] - table["height_mm"][0] == pytest.approx(5.0)
    assert table["volume_ml"][-1] == pytest.approx(cal.container.capacity() * 1e6, rel=1e-6)


def test_a_cavity_the_entry_cannot_hold_keeps_a_physical_wall():
    # The outside is 3.4 % small and only bottom and wall may move: the wall would have to be 0.1 mm.
    true = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
    entry = cylinder("b", outer_radius=0.0338, height=0.0931, wall=0.0013, bottom=0.0015)
    cal = fit_fill(entry, samples_of(true, (0.02, 0.05, 0.08)), FillCalibrationOptions(parameters=("bottom", "wall")))
    assert cal.ok and cal.container.spec["wall"] >= 0.2 - 1e-9
    assert "physical minimum" in cal.reason


def test_a_volume_above_a_wrong_entrys_cavity_is_evidence_not_an_error():
    # The entry's wall and bottom are too thick: its cavity holds less than the image shows.
    from geolevel.calibrate.fill import check_volumes

    thick = wrong_entry()
    over = FillImage("over.png", None, None, None, thick.capacity() * 1.1)
    check_volumes(thick, [over], 0.01)
    outside = FillImage("typo.png", None, None, None, thick.outer.volume * 1.2)
    with pytest.raises(InputError, match="typo.png: `volume` .* encloses even with no wall"):
        check_volumes(thick, [over, outside], 0.01)


def test_readings_that_no_entry_of_the_shape_explains_are_refused():
    # Monotone, so not a contradiction, but no wall or bottom makes a cylinder's volume jump
    # like this: most readings stay beyond 3 sigma after the fit, so the levels are suspect.
    entry = cylinder("b", outer_radius=0.035, height=0.095, wall=0.0013, bottom=0.0015)
    z0 = entry.inner_bottom()
    samples = [FillSample("a.png", 20e-6, z0 + 0.020), FillSample("b.png", 200e-6, z0 + 0.030), FillSample("c.png", 210e-6, z0 + 0.080)]
    cal = fit_fill(entry, samples)
    assert not cal.ok
    assert "do not fit one entry of this shape" in cal.reason and "a.png" in cal.reason and "check the images" in cal.reason
    assert cal.container is entry


# -- FillImage fields, checked where they are used (check_volumes reads names and volumes only)

CAM = Camera.from_intrinsics(300, 300, 79.5, 59.5, 160, 120)
LOOK = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0.03], [0, 1, 0, 0.3], [0, 0, 0, 1]])  # container 0.3 m ahead, upright
ITEM = FillImage("x.png", np.zeros((120, 160, 3), np.uint8), CAM, LOOK, 50e-6)


@pytest.mark.parametrize("change, err, message", [
    ({"image": None}, DTypeError, r"`item` \(x.png\): `image` must be a numpy array, got NoneType"),
    ({"image": np.zeros((120, 160, 4), np.uint8)}, ShapeError, r"`item` \(x.png\): `image` must be an \(H, W\) or \(H, W, 3\) array"),
    ({"image": np.zeros((60, 80, 3), np.uint8)}, ShapeError, r"`item` \(x.png\): `image` must be 160x120 as its camera, got 80x60"),
    ({"camera": None}, DTypeError, r"`item` \(x.png\): `camera` must be a geolevel Camera, got NoneType"),
    ({"camera_from_container": "x"}, DTypeError, r"`item` \(x.png\): `camera_from_container` must be a numeric array, got str"),
    ({"camera_from_container": np.eye(3)}, ShapeError, r"`camera_from_container` must be a \(4, 4\) array, got \(3, 3\)"),
    ({"camera_from_container": np.diag([2.0, 1, 1, 1])}, InputError, r"`camera_from_container` must be rigid"),
    ({"volume": -1e-6}, InputError, r"`item` \(x.png\): `volume` must be >= 0, got -1e-06"),
    ({"volume": np.nan}, InputError, r"`item` \(x.png\): `volume` must be finite, got nan"),
    ({"volume": "50"}, DTypeError, r"`item` \(x.png\): `volume` must be a real number, got str"),
    ({"up_in_camera": [0, 0, 0]}, InputError, r"`item` \(x.png\): `up_in_camera` must be a non-zero direction"),
    ({"up_in_camera": [0, 1]}, ShapeError, r"`item` \(x.png\): `up_in_camera` must be a \(3,\) vector"),
    ({"placements": None}, DTypeError, r"`item` \(x.png\): `placements` must be a sequence of \(Container, camera_from_container\) pairs"),
    ({"placements": [("cup", LOOK)]}, DTypeError, r"`item` \(x.png\): `placements\[0\]\[0\]` must be a geolevel Container, got str"),
])
def test_observe_checks_the_image(change, err, message):
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    with pytest.raises(err, match=message):
        observe(c, replace(ITEM, **change))


def test_observe_checks_its_arguments():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    with pytest.raises(DTypeError, match="`item` must be a FillImage, got str"):
        observe(c, "it")
    with pytest.raises(DTypeError, match="`container` must be a geolevel Container, got str"):
        observe("b", ITEM)
    with pytest.raises(DTypeError, match="`options` must be FillCalibrationOptions or None, got dict"):
        observe(c, ITEM, {"rounds": 1})
    with pytest.raises(DTypeError, match="`estimator_options` must be EstimatorOptions or None, got dict"):
        observe(c, ITEM, estimator_options={})
    assert observe(c, ITEM)[0] is None  # a black image: valid, and no level


def test_calibrate_fill_names_the_bad_image():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    with pytest.raises(DTypeError, match=r"`images` must be a sequence \(list or tuple\) of FillImage, got NoneType"):
        calibrate_fill(c, None)
    with pytest.raises(DTypeError, match=r"`images\[1\]` must be a FillImage, got str"):
        calibrate_fill(c, [ITEM, "y.png"])
    with pytest.raises(DTypeError, match=r"`images\[1\]` \(y.png\): `camera` must be a geolevel Camera, got NoneType"):
        calibrate_fill(c, [ITEM, replace(ITEM, name="y.png", camera=None)])
    with pytest.raises(ShapeError, match=r"`images\[0\]` \(x.png\): `image` must be 160x120 as its camera"):
        calibrate_fill(c, [replace(ITEM, image=np.zeros((10, 10), np.uint8)), ITEM])
    with pytest.raises(DTypeError, match="`container` must be a geolevel Container, got str"):
        calibrate_fill("b", [ITEM, ITEM])
    with pytest.raises(DTypeError, match="`options` must be FillCalibrationOptions or None, got dict"):
        calibrate_fill(c, [ITEM, ITEM], {"rounds": 1})
    with pytest.raises(DTypeError, match="`estimator_options` must be EstimatorOptions or None, got dict"):
        calibrate_fill(c, [ITEM, ITEM], estimator_options={})
    with pytest.raises(DTypeError, match=r"`images\[0\]` must be a FillImage, got str"):
        check_volumes(c, ["a.png"], 0.01)


def test_check_volumes_takes_images_without_pixels():
    c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.004)
    check_volumes(c, [FillImage("a.png", None, None, None, 100e-6)], 0.01)
    with pytest.raises(DTypeError, match="`volume_sigma` must be a real number, got str"):
        check_volumes(c, [], "0.01")
