import json
import shutil

import cv2
import numpy as np
import pytest
from conftest import H, W, dataset_containers

from geolevel import Camera
from geolevel.dataset import Dataset, DatasetWriter, InstanceRecord, contact_line_from_label, load_containers
from geolevel.errors import DatasetError, GeometryError, InputError, MissingFileError


def scene(root, split="test", sc="000001"):
    return root / split / sc


def edit_json(path, change):
    """Apply ``change`` (in place, its return value ignored) to a JSON file."""
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def read_all(root, **kw):
    ds = Dataset(root)
    return ds, [f for sp in ds.splits() for f in ds.frames(sp, **kw)]


# ---- containers.json ------------------------------------------------------------------------


def test_load_containers(written):
    root, containers, _ = written
    out = load_containers(root / "models")
    assert sorted(out) == [1, 15]
    assert out[15].kind == "box" and out[15].spec["closed"] is True
    assert out[1].nominal_capacity_ml == 250.0 and out[1].spec["description"] == "a beaker"


def test_load_containers_errors(tmp_path):
    models = tmp_path / "models"
    with pytest.raises(MissingFileError, match=r"models/containers.json does not exist: describe each obj_id"):
        load_containers(models)
    models.mkdir()
    path = models / "containers.json"
    path.write_text('{"1": {"kind": "cylinder",')
    with pytest.raises(DatasetError, match=r"models/containers.json: not valid JSON"):
        load_containers(models)
    path.write_text("[]")
    with pytest.raises(DatasetError, match=r"containers.json: must be an object keyed by obj_id"):
        load_containers(models)
    good = {"kind": "cylinder", "name": "c", "outer_radius": 20, "height": 100, "wall": 1, "bottom": 2}
    path.write_text(json.dumps({"one": good}))
    with pytest.raises(DatasetError, match=r"containers.json: key 'one' is not an obj_id"):
        load_containers(models)
    path.write_text(json.dumps({"1": good, "2": {"kind": "sphere", "name": "s"}}))
    with pytest.raises(GeometryError, match=r"containers.json \[2\]: unknown `kind` 'sphere'"):
        load_containers(models)
    path.write_text(json.dumps({"1": {**good, "bottom": 100}}))
    with pytest.raises(GeometryError, match=r"containers.json \[1\]: 'c': `bottom` \(100 mm\) must be less than `height`"):
        load_containers(models)


# ---- structure ------------------------------------------------------------------------------


def test_splits_scenes_and_order(written):
    root, _, truth = written
    ds = Dataset(root)
    assert ds.splits() == ["train", "test"]
    assert ds.scenes("test") == ["000001", "000002"]
    assert len(ds) == len(truth) == 4
    keys = [(f.split, f.scene, f.im_id) for sp in ds.splits() for f in ds.frames(sp)]
    assert keys == [("train", "000005", 1), ("test", "000001", 0), ("test", "000001", 3), ("test", "000002", 7)]
    assert [f.im_id for f in ds.frames("test", scene="000002")] == [7]
    with pytest.raises(MissingFileError, match=r"split folder .*val does not exist; present: \['train', 'test'\]"):
        ds.scenes("val")
    with pytest.raises(MissingFileError, match="dataset folder .*nowhere does not exist"):
        Dataset(root / "nowhere")


def test_image_ids_sort_numerically(tmp_path):
    w = DatasetWriter(tmp_path, dataset_containers(), segments=8)
    cam = Camera.from_intrinsics(50, 50, 31.5, 23.5, W, H)
    for im_id in (10, 2, 100):
        w.add_frame("test", 1, im_id, cam, np.zeros((H, W, 3), np.uint8), [])
    w.close()
    assert [f.im_id for f in Dataset(tmp_path).frames("test")] == [2, 10, 100]


def test_frame_records(written):
    root, containers, truth = written
    ds = Dataset(root)
    frame = next(ds.frames("test"))
    assert frame.root == scene(root) and frame.extra == {}
    t = truth[("test", "000001", 0)]
    np.testing.assert_allclose(frame.up_in_camera, t["camera_from_world"][:3, 2], atol=1e-12)
    for inst in frame.instances:
        # Up is world +z; in the container frame it is the camera's up turned back.
        np.testing.assert_allclose(inst.up_in_camera, frame.up_in_camera, atol=1e-15)
        R = inst.camera_from_container[:3, :3]
        np.testing.assert_allclose(inst.up_in_container, R.T @ frame.up_in_camera, atol=1e-15)
    # Without extrinsics, up is the container's own axis: it stands upright.
    frame = list(ds.frames("test"))[1]
    assert frame.camera_from_world is None
    for inst in frame.instances:
        np.testing.assert_allclose(inst.up_in_container, [0, 0, 1], atol=1e-12)


def test_without_images(written):
    root, _, _ = written
    ds, frames = read_all(root, load_images=False)
    assert all(f.rgb is None and f.depth is None for f in frames)
    assert all(f.camera.size == (W, H) for f in frames)


def test_image_size_from_the_image_when_scene_camera_has_none(written):
    root, _, _ = written
    edit_json(scene(root) / "scene_camera.json", lambda d: [v.pop(k) for v in d.values() for k in ("width", "height")])
    frame = next(Dataset(root).frames("test", load_images=False))
    assert frame.camera.size == (W, H)


def test_masks(written):
    root, _, truth = written
    frame = next(Dataset(root).frames("test"))
    assert frame.mask_path("mask_visib", 1) == scene(root) / "mask_visib" / "000000_000001.png"
    mask = frame.load_mask("mask_liquid_surface", 1)
    assert mask.dtype == bool and mask.shape == (H, W)
    np.testing.assert_array_equal(mask, truth[("test", "000001", 0)]["instances"][1].masks["mask_liquid_surface"])
    (scene(root) / "mask" / "000000_000000.png").unlink()
    assert frame.load_mask("mask", 0) is None
    with pytest.raises(InputError, match=r"`kind` must be one of \['mask', 'mask_liquid_surface', 'mask_visib'\], got 'masks'"):
        frame.mask_path("masks", 0)
    from geolevel.dataset.files import write_mask

    write_mask(scene(root) / "mask_visib" / "000000_000001.png", np.ones((10, 10), bool))
    with pytest.raises(DatasetError, match=rf"000000_000001.png: the mask is 10x10, the image {W}x{H}"):
        frame.load_mask("mask_visib", 1)


# ---- DTLD quirks ----------------------------------------------------------------------------


def test_truncated_scene_gt_info_is_tolerated_and_noted(written):
    root, _, _ = written
    path = scene(root) / "scene_gt_info.json"
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    ds = Dataset(root)
    frames = list(ds.frames("test", scene="000001"))
    assert len(frames) == 2 and all(inst.info == {} for f in frames for inst in f.instances)
    assert len(ds.notes) == 1 and "scene_gt_info.json: ignored, unreadable" in ds.notes[0]
    # Other scenes keep their info.
    assert next(ds.frames("train")).instances[0].info == {"bbox_obj": [1, 2, 30, 40], "visib_fract": 0.9}


def test_liquid_file_under_liquid_label(written):
    root, _, truth = written
    folder = scene(root)
    (folder / "liquid_label").mkdir()
    shutil.move(folder / "scene_gt_liquid.json", folder / "liquid_label" / "scene_gt_liquid.json")
    ds = Dataset(root)
    frame = next(ds.frames("test"))
    expected = truth[("test", "000001", 0)]["instances"][0].liquid["liquid_h"] / 1000
    assert frame.instances[0].truth.height == pytest.approx(expected, rel=1e-15)
    assert any("liquid_label/scene_gt_liquid.json: liquid file read from its DTLD location" in n for n in ds.notes)


def test_no_liquid_file_no_truth(written):
    root, _, _ = written
    (scene(root) / "scene_gt_liquid.json").unlink()
    assert all(inst.truth is None for inst in next(Dataset(root).frames("test")).instances)


def test_depth_scale_metres_or_millimetres_per_unit(written):
    root, _, truth = written
    folder = scene(root)
    depth_png = folder / "depth" / "000000.png"
    expected = truth[("test", "000001", 0)]["depth"]
    raw = cv2.imread(str(depth_png), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16
    ds = Dataset(root)
    mm_per_unit = next(ds.frames("test", load_depth=True)).depth
    assert ds.notes == []
    # The same depth stored as DTLD does: 1 unit = 1e-4 m, scale given in metres per unit.
    edit_json(folder / "scene_camera.json", lambda d: d["0"].update(depth_scale=1e-4))
    ds = Dataset(root)
    m_per_unit = next(ds.frames("test", load_depth=True)).depth
    np.testing.assert_allclose(m_per_unit, mm_per_unit, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m_per_unit, expected, rtol=0, atol=1e-12)
    assert any("depth_scale 0.0001 read as metres per unit" in n for n in ds.notes)
    # DTLD's 0.001 (metres per unit: the PNG in mm) against BOP's 0.1 (mm per unit: in 0.1 mm).
    in_mm = np.round(expected * 1000)
    cv2.imwrite(str(depth_png), in_mm.astype(np.uint16))
    edit_json(folder / "scene_camera.json", lambda d: d["0"].update(depth_scale=0.001))
    dtld = next(Dataset(root).frames("test", load_depth=True)).depth
    cv2.imwrite(str(depth_png), (in_mm * 10).astype(np.uint16))
    edit_json(folder / "scene_camera.json", lambda d: d["0"].update(depth_scale=0.1))
    bop = next(Dataset(root).frames("test", load_depth=True)).depth
    np.testing.assert_allclose(dtld, bop, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dtld, in_mm / 1000.0, rtol=0, atol=1e-12)
    assert dtld[0, 0] == 0.0 and np.all(dtld[1:] > 0.29)  # no reading stays 0


def test_dtld_labels_give_contact_lines_by_the_dtld_rule(written):
    root, _, _ = written
    ang = 0.2 + np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = {str(i): [32 + 20 * np.cos(a), 24 + 6 * np.sin(a)] for i, a in enumerate(ang)}

    def to_dtld(d):
        first = d["0"][0]
        del first["contact_line"]
        first["liquid_label"] = ring

    edit_json(scene(root) / "scene_gt_liquid.json", to_dtld)
    inst_round, inst_box = next(Dataset(root).frames("test")).instances
    line = inst_round.truth.contact_line
    assert line.shape == (8, 2) and np.all(line[:, 1] > 24) and np.all(np.diff(line[:, 0]) > 0)
    np.testing.assert_array_equal(line, contact_line_from_label(ring))
    # The box instance: the longest of A-C, A-D, B-C, B-D, 20 points, left to right.
    box_line = inst_box.truth.contact_line
    assert box_line.shape == (20, 2)
    np.testing.assert_array_equal(box_line[0], [10.0, 30.0])  # A
    np.testing.assert_array_equal(box_line[-1], [50.0, 31.0])  # C
    np.testing.assert_array_equal(box_line, contact_line_from_label(inst_box.truth.label))


def test_empty_contact_line(written):
    root, _, _ = written
    edit_json(scene(root) / "scene_gt_liquid.json", lambda d: d["0"][0].update(contact_line=[]))
    assert next(Dataset(root).frames("test")).instances[0].truth.contact_line.shape == (0, 2)


# ---- malformed datasets ---------------------------------------------------------------------


def test_missing_scene_camera(written):
    root, _, _ = written
    (scene(root) / "scene_camera.json").unlink()
    with pytest.raises(MissingFileError, match=r"test/000001/scene_camera.json does not exist"):
        read_all(root)


def test_malformed_scene_gt(written):
    root, _, _ = written
    path = scene(root) / "scene_gt.json"
    path.write_text('{"0": [{"obj_id": 1,')
    with pytest.raises(DatasetError, match=r"test/000001/scene_gt.json: not valid JSON"):
        read_all(root)
    path.write_text("[1, 2]")
    with pytest.raises(DatasetError, match=r"test/000001/scene_gt.json: must be an object keyed by im_id, got list"):
        read_all(root)
    path.write_text(json.dumps({"first": []}))
    with pytest.raises(DatasetError, match=r"scene_gt.json: key 'first' is not an im_id"):
        read_all(root)


def edit_first_gt(root, change):
    edit_json(scene(root) / "scene_gt.json", lambda d: change(d["0"][0]))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda g: g.update(obj_id=9), r"scene_gt.json \[0\]\[0\]: obj_id 9 is not described in .*models/containers.json"),
        (lambda g: g.pop("cam_t_m2c"), r"scene_gt.json \[0\]\[0\]: field 'cam_t_m2c' is missing"),
        (
            lambda g: g.update(cam_R_m2c=[2 * v for v in g["cam_R_m2c"]]),
            r"scene_gt.json \[0\]\[0\]: `cam_R_m2c/cam_t_m2c` must be rigid",
        ),
        (
            lambda g: g.update(cam_R_m2c=[-v for v in g["cam_R_m2c"]]),
            r"scene_gt.json \[0\]\[0\]: `cam_R_m2c/cam_t_m2c` must be a proper rotation",
        ),
        (lambda g: g.update(cam_R_m2c=[1, 0, 0]), r"scene_gt.json \[0\]\[0\]: cannot reshape"),
    ],
)
def test_bad_instances(written, change, message):
    root, _, _ = written
    edit_first_gt(root, change)
    with pytest.raises(DatasetError, match=message):
        read_all(root)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("3"), r"scene_camera.json: no entry for im_id 3 of scene_gt.json"),
        (lambda d: d["0"].pop("cam_K"), r"scene_camera.json \[0\]: `cam_K` is missing"),
        (
            lambda d: d["0"].update(cam_K=[-70.0, 0, 31.5, 0, 72.5, 23.25, 0, 0, 1]),
            r"scene_camera.json \[0\]: invalid camera: `K` must have fx >= 1",
        ),
        (
            lambda d: d["0"].update(cam_K=[70.0, 0, 31.5, 0, float("nan"), 23.25, 0, 0, 1]),
            r"scene_camera.json \[0\]: invalid camera: `K` must be finite",
        ),
        (lambda d: d["0"].update(width=0), r"scene_camera.json \[0\]: invalid camera: `width` must be >= 1"),
        (lambda d: d["0"].update(dist=[0.1, 0.2]), r"scene_camera.json \[0\]: invalid camera: `dist` must have 4 or 5"),
        (
            lambda d: d["0"].update(cam_R_w2c=[1.5, 0, 0, 0, 1, 0, 0, 0, 1]),
            r"scene_camera.json \[0\]: `cam_R_w2c/cam_t_w2c` must be rigid",
        ),
    ],
)
def test_bad_cameras(written, change, message):
    root, _, _ = written
    edit_json(scene(root) / "scene_camera.json", change)
    with pytest.raises(DatasetError, match=message):
        read_all(root)


def test_image_size_mismatch(written):
    root, _, _ = written
    edit_json(scene(root) / "scene_camera.json", lambda d: d["3"].update(width=80))
    with pytest.raises(DatasetError, match=r"test/000001/rgb/000003.png: image is 64x48, scene_camera says 80x48"):
        read_all(root)


def test_missing_image(written):
    root, _, _ = written
    (scene(root) / "rgb" / "000003.png").unlink()
    with pytest.raises(MissingFileError, match=r"test/000001/rgb/000003.png, .jpg, .jpeg or .tif does not exist"):
        read_all(root)
    (scene(root) / "rgb" / "000003.png").write_text("not an image")
    with pytest.raises(DatasetError, match=r"rgb/000003.png: not a readable image"):
        read_all(root)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d["0"].pop(), r"scene_gt_liquid.json \[0\]: 1 instances, scene_gt.json has 2"),
        (lambda d: d["0"][1].pop("liquid_h"), r"scene_gt_liquid.json \[0\]\[1\]: `liquid_h` is missing"),
        (
            lambda d: d["0"][1].update(liquid_h=-2.0),
            r"scene_gt_liquid.json \[0\]\[1\]: `liquid_h` must be a finite height >= 0 mm, got -2.0",
        ),
        (lambda d: d["0"][1].update(obj_id=1), r"scene_gt_liquid.json \[0\]\[1\]: obj_id 1 differs from scene_gt.json's 15"),
        (
            lambda d: d["0"][0].update(contact_line=[[1, 2, 3]]),
            r"scene_gt_liquid.json \[0\]\[0\]: `contact_line` must be a list of finite \[x, y\] points",
        ),
        (
            lambda d: d["0"][1].update(liquid_label={"A": [1]}),
            r"scene_gt_liquid.json \[0\]\[1\]: `liquid_label\['A'\]` must be a finite \[x, y\] point",
        ),
        (lambda d: d["0"].__setitem__(0, 5), r"scene_gt_liquid.json \[0\]\[0\]: a liquid entry must be an object"),
    ],
)
def test_bad_liquid_entries(written, change, message):
    root, _, _ = written
    edit_json(scene(root) / "scene_gt_liquid.json", change)
    with pytest.raises(DatasetError, match=message):
        read_all(root)


@pytest.mark.parametrize(
    "fname, change, message",
    [
        # Regressions: wrong JSON types used to escape as bare TypeError/ValueError/AttributeError.
        ("scene_gt.json", lambda d: d.update({"0": 5}), r"scene_gt.json \[0\]: must be a list of instances, got int"),
        ("scene_camera.json", lambda d: d.update({"0": 5}), r"scene_camera.json \[0\]: must be an object, got int"),
        (
            "scene_gt_liquid.json",
            lambda d: d.update({"0": 5}),
            r"scene_gt_liquid.json \[0\]: must be a list of instances, got int",
        ),
        (
            "scene_gt_liquid.json",
            lambda d: d["0"][0].update(liquid_h="high"),
            r"scene_gt_liquid.json \[0\]\[0\]: `liquid_h` must be a finite height >= 0 mm, got 'high'",
        ),
        (
            "scene_gt_liquid.json",
            lambda d: d["0"][0].update(liquid_h=None),
            r"scene_gt_liquid.json \[0\]\[0\]: `liquid_h` must be a finite height >= 0 mm, got None",
        ),
        # Regressions: a number in a string, a bool and a list were read as heights (56, 1, error).
        ("scene_gt_liquid.json", lambda d: d["0"][0].update(liquid_h="56"), r"\[0\]\[0\]: `liquid_h` must be a finite height >= 0 mm, got '56'"),
        ("scene_gt_liquid.json", lambda d: d["0"][0].update(liquid_h=True), r"\[0\]\[0\]: `liquid_h` must be a finite height >= 0 mm, got True"),
        ("scene_gt_liquid.json", lambda d: d["0"][0].update(liquid_h=[56]), r"\[0\]\[0\]: `liquid_h` must be a finite height >= 0 mm, got \[56\]"),
        (
            "scene_gt_liquid.json",
            lambda d: d["0"][0].update(volume_ml="x"),
            r"scene_gt_liquid.json \[0\]\[0\]: `volume_ml` must be a finite volume >= 0 mL, got 'x'",
        ),
        ("scene_gt_liquid.json", lambda d: d["0"][0].update(obj_id="one"), r"scene_gt_liquid.json \[0\]\[0\]: `obj_id` must be an integer"),
        ("scene_gt_liquid.json", lambda d: d["0"][0].update(volume_ml=-5), r"`volume_ml` must be a finite volume >= 0 mL, got -5"),
        ("scene_gt.json", lambda d: d["0"][0].update(obj_id=1.5), r"scene_gt.json \[0\]\[0\]: `obj_id` must be an integer, got 1.5"),
        ("scene_gt.json", lambda d: d["0"][0].update(obj_id=True), r"`obj_id` must be an integer, got True"),
        (
            "scene_gt_liquid.json",
            lambda d: d["0"][0].update(contact_line=[[1, "a"]]),
            r"scene_gt_liquid.json \[0\]\[0\]: could not",
        ),
        ("scene_gt_liquid.json", lambda d: d["0"][1].update(liquid_label={"A": ["x", 1]}), r"scene_gt_liquid.json \[0\]\[1\]: "),
        ("scene_gt.json", lambda d: d["0"][0].update(obj_id=None), r"scene_gt.json \[0\]\[0\]: `obj_id` must be an integer, got None"),
    ],
)
def test_wrong_json_types_name_the_file(written, fname, change, message):
    root, _, _ = written
    edit_json(scene(root) / fname, change)
    with pytest.raises(DatasetError, match=message):
        read_all(root)


def test_liquid_above_the_cavity_is_refused(written):
    # Regression: 5000 mm in a 95 mm beaker was read and scored as a 5 m error. The bound is the
    # cavity's extent along the instance's up, not its brim: the written data holds liquid in
    # beakers posed upside down (brim height 0 along up), and reads.
    root, containers, _ = written
    inst = next(Dataset(root).frames("test", load_images=False)).instances[0]
    up_in = inst.camera_from_container[:3, :3].T @ inst.up_in_camera
    assert inst.container.name == "beaker" and inst.container.max_height(up_in) == 0.0  # upside down, with liquid
    lo, hi = containers[1].cavity.support(up_in)
    edit_json(scene(root) / "scene_gt_liquid.json", lambda d: d["0"][0].update(liquid_h=(hi - lo) * 1e3 + 4.0))
    read_all(root)  # within the slack of a brimful glass
    edit_json(scene(root) / "scene_gt_liquid.json", lambda d: d["0"][0].update(liquid_h=5000.0))
    with pytest.raises(DatasetError, match=r"scene_gt_liquid.json \[0\]\[0\]: `liquid_h` 5000 mm is above the top of the cavity "
                                           r"of 'beaker' \(\d+\.\d mm along up from its inner bottom\): `liquid_h` is in mm"):
        read_all(root)


def test_pose_in_metres_names_the_file_and_instance(written):
    # Regression: `cam_t_m2c` in metres put the camera inside the container, and only the
    # estimator said so, naming neither the file nor the instance.
    root, containers, _ = written
    inside = containers[1].model_from_container @ np.array([0.0, 0.0, 0.04, 1.0])  # 40 mm up the beaker's axis
    edit_first_gt(root, lambda g: g.update(cam_R_m2c=[1, 0, 0, 0, 1, 0, 0, 0, 1], cam_t_m2c=(-inside[:3] * 1e3).tolist()))
    with pytest.raises(DatasetError, match=r"scene_gt.json \[0\]\[0\]: `cam_R_m2c/cam_t_m2c` puts the camera inside the container "
                                           r"\(its origin 40 mm away\): `cam_t_m2c` is in mm, not metres"):
        read_all(root)


def test_bad_depth_scale(written):
    root, _, _ = written
    edit_json(scene(root) / "scene_camera.json", lambda d: d["0"].pop("depth_scale"))
    with pytest.raises(DatasetError, match=r"scene_camera.json \[0\]: `depth_scale` is missing but .*depth/000000.png exists"):
        read_all(root, load_depth=True)
    read_all(root)  # without depth the scale is not needed
    edit_json(scene(root) / "scene_camera.json", lambda d: d["0"].update(depth_scale=0))
    with pytest.raises(DatasetError, match=r"`depth_scale` must be > 0, got 0"):
        read_all(root, load_depth=True)
    edit_json(scene(root) / "scene_camera.json", lambda d: d["0"].update(depth_scale="0.1 mm"))
    with pytest.raises(DatasetError, match=r"scene_camera.json \[0\]: `depth_scale` must be a number, got '0.1 mm'"):
        read_all(root, load_depth=True)


def test_bad_depth_image(written):
    root, _, _ = written
    cv2.imwrite(str(scene(root) / "depth" / "000000.png"), np.zeros((H, W + 1), np.uint16))
    with pytest.raises(DatasetError, match=r"depth/000000.png: depth is 65x48, scene_camera says 64x48"):
        read_all(root, load_depth=True)
    cv2.imwrite(str(scene(root) / "depth" / "000000.png"), np.zeros((H, W), np.uint8))
    with pytest.raises(DatasetError, match=r"depth/000000.png: depth must be a single-channel 16-bit PNG"):
        read_all(root, load_depth=True)


def test_writer_round_trip_smoke(tmp_path):
    # The smallest dataset: one frame, one instance, the liquid height only.
    w = DatasetWriter(tmp_path, {1: dataset_containers()[1]}, segments=8)
    T = np.eye(4)
    T[2, 3] = 0.4
    cam = Camera.from_intrinsics(50, 50, 31.5, 23.5, W, H)
    w.add_frame("test", 1, 0, cam, np.zeros((H, W, 3), np.uint8), [InstanceRecord(1, T, liquid={"liquid_h": 20.0})])
    w.close()
    frame = next(Dataset(tmp_path).frames("test"))
    truth = frame.instances[0].truth
    assert truth.height == 0.02 and truth.volume is None and truth.contact_line is None and truth.label == {}
    np.testing.assert_allclose(frame.instances[0].camera_from_container, T, atol=1e-15)
