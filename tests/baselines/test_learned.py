"""The learned (ONNX liquid-segmentation) baseline's runner: crops, targets, lines, the shipped file."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

import onnx  # noqa: E402
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from geolevel import Camera  # noqa: E402
from geolevel.baselines.learned import (  # noqa: E402
    CROP_MARGIN,
    MAX_BOX_SCALE,
    OnnxLiquidSegmenter,
    crop_box,
    crop_image,
    liquid_target,
    paste_probability,
    predict_lines,
)
from geolevel.container import cylinder  # noqa: E402
from geolevel.dataset import Dataset  # noqa: E402
from geolevel.errors import DTypeError, InputError, MissingFileError, OptionalDependencyError, ShapeError  # noqa: E402
from geolevel.evaluation import score_lines  # noqa: E402
from geolevel.projection import silhouette_polygon  # noqa: E402
from geolevel.transforms import invert, look_at  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "data" / "fixtures"
SHIPPED = ROOT / "baselines" / "learned" / "liquid_seg.onnx"


def red_model(path, size=32, batch="n", in_channels=3):
    """A graph whose 'liquid probability' is the crop's red channel: ``(N, 3, S, S) -> (N, 1, S, S)``."""
    x = helper.make_tensor_value_info("crops", TensorProto.FLOAT, [batch, in_channels, size, size])
    y = helper.make_tensor_value_info("liquid_prob", TensorProto.FLOAT, [batch, 1, size, size])
    nodes = [helper.make_node("Slice", ["crops", "start", "stop", "axis"], ["liquid_prob"])]
    inits = [numpy_helper.from_array(np.array([v], np.int64), n) for n, v in (("start", 0), ("stop", 1), ("axis", 1))]
    graph = helper.make_graph(nodes, "red", [x], [y], inits)
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8), str(path))
    return path


@pytest.fixture
def red(tmp_path):
    return red_model(tmp_path / "red.onnx")


def scene(level_y=None):
    """A beaker in a 640x480 image, painted red on and below row ``level_y`` inside its outline."""
    import cv2

    cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    T = invert(look_at([0, -0.4, 0.25], [0, 0, 0.04]))
    outline = silhouette_polygon(cam, T, beaker)
    image = np.full((480, 640, 3), 40, np.uint8)
    inside = np.zeros((480, 640), np.uint8)
    cv2.fillPoly(inside, [np.round(outline).astype(np.int32)], 1)
    if level_y is not None:
        inside[:level_y] = 0
        image[inside.astype(bool)] = (255, 0, 0)
    return cam, beaker, T, outline, image, inside.astype(bool)


def test_crop_box_grows_and_clips_nothing():
    outline = np.array([[10.0, 20.0], [30.0, 20.0], [30.0, 60.0]])
    assert crop_box(outline, (100, 100), margin=0.0) == (10, 20, 31, 61)
    assert crop_box(outline, (100, 100), margin=0.5) == (0, 0, 41, 81)
    assert crop_box(outline, (5, 5)) is None  # the box misses the image
    assert crop_box(np.zeros((0, 2)), (100, 100)) is None
    assert crop_box(outline[:2], (100, 100)) is None
    with pytest.raises(ShapeError, match="outline"):
        crop_box(np.zeros((3, 3)), (100, 100))
    with pytest.raises(InputError, match="margin"):
        crop_box(outline, (100, 100), margin=-0.1)
    with pytest.raises(ShapeError, match="image_size"):
        crop_box(outline, (100,))


def test_crop_image_scales_dtypes_and_pads_outside():
    img16 = np.full((10, 10, 3), 65535, np.uint16)
    crop = crop_image(img16, (-10, 0, 10, 10), 8)
    assert crop.shape == (8, 8, 3) and crop.dtype == np.float32
    assert np.allclose(crop[:, :4], 0.0) and np.allclose(crop[:, 4:], 1.0)
    grey = crop_image(np.full((10, 10), 0.5), (0, 0, 10, 10), 4)
    assert grey.shape == (4, 4, 3) and np.allclose(grey, 0.5)
    assert np.allclose(crop_image(img16, (20, 20, 30, 30), 4), 0.0)  # wholly outside
    with pytest.raises(InputError, match="x1 > x0"):
        crop_image(img16, (5, 0, 5, 10), 4)
    with pytest.raises(ShapeError, match="box"):
        crop_image(img16, (0, 0, 5), 4)
    with pytest.raises(ShapeError, match="image"):
        crop_image(np.zeros((4, 4, 2), np.uint8), (0, 0, 4, 4), 4)


def test_crop_then_paste_round_trip():
    mask = np.zeros((120, 160), np.float32)
    mask[50:100, 40:90] = 1
    for box, size in [((30, 35, 110, 110), 64), ((35, 45, 95, 105), 128), ((-20, 20, 100, 115), 48)]:
        back = paste_probability(crop_image(mask, box, size)[..., 0], box, (160, 120)) > 0.5
        assert back.shape == mask.shape
        iou = (back & (mask > 0)).sum() / (back | (mask > 0)).sum()
        assert iou > 0.93, (box, size, iou)
        assert not back[:, :30].any() and not back[:20].any()  # nothing outside the box
    with pytest.raises(ShapeError, match="prob"):
        paste_probability(np.zeros((4, 4, 1)), (0, 0, 4, 4), (8, 8))


def test_liquid_target_is_the_visible_part_below_the_line():
    vis = np.zeros((40, 30), bool)
    vis[5:35, 5:25] = True
    vis[:, 12:14] = False  # an occluder's stripe
    line = np.array([[20.0, 22.0], [6.0, 18.0], [13.0, 20.0]])  # unsorted on purpose
    tgt = liquid_target(vis, line)
    assert not tgt[:, :6].any() and not tgt[:, 21:].any()  # only over the line's x range
    assert not tgt[:, 12:14].any() and not (tgt & ~vis).any()
    assert np.flatnonzero(tgt[:, 6])[0] == 18 and np.flatnonzero(tgt[:, 20])[0] == 22
    assert np.flatnonzero(tgt[:, 16])[0] == 21  # linear between (13, 20) and (20, 22): 20.86
    assert tgt[34, 6] and not tgt[35, 6]
    assert not liquid_target(vis, np.zeros((0, 2))).any() and not liquid_target(vis, line[:1]).any()
    with pytest.raises(ShapeError, match="visible_mask"):
        liquid_target(vis[None], line)
    with pytest.raises(ShapeError, match="contact_line"):
        liquid_target(vis, np.zeros((3, 3)))


def test_segmenter_reads_the_contract(red, tmp_path):
    seg = OnnxLiquidSegmenter(red)
    assert seg.size == 32 and "size=32" in repr(seg)
    probs = seg.probabilities(np.random.default_rng(0).random((3, 32, 32, 3), dtype=np.float32))
    assert probs.shape == (3, 32, 32)
    assert seg.probabilities(np.zeros((0, 32, 32, 3), np.float32)).shape == (0, 32, 32)
    with pytest.raises(ShapeError, match=r"\(N, 32, 32, 3\)"):
        seg.probabilities(np.zeros((1, 16, 16, 3), np.float32))
    with pytest.raises(ShapeError, match=r"\(N, 3, S, S\)"):
        OnnxLiquidSegmenter(red_model(tmp_path / "one.onnx", in_channels=1))
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a model onnxruntime can load"):
        OnnxLiquidSegmenter(junk)
    with pytest.raises(MissingFileError, match="no such file"):
        OnnxLiquidSegmenter(tmp_path / "none.onnx")
    with pytest.raises(InputError, match="threshold"):
        OnnxLiquidSegmenter(red, threshold=1.0)


def test_missing_onnxruntime_names_the_extra(monkeypatch, red):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    with pytest.raises(OptionalDependencyError, match=r"pip install 'geolevel\[onnx\]'"):
        OnnxLiquidSegmenter(red)


def test_importing_the_module_does_not_import_onnxruntime():
    code = "import sys, geolevel.baselines.learned; print('onnxruntime' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"


@pytest.mark.parametrize("batch", ["n", 1])
def test_lines_find_the_painted_level(tmp_path, batch):
    seg = OnnxLiquidSegmenter(red_model(tmp_path / "red.onnx", size=64, batch=batch))
    cam, beaker, T, outline, image, liquid = scene(level_y=300)
    (line,) = seg.lines(image, cam, [(beaker, T)])
    assert len(line) >= 0.9 * liquid[300].sum() and liquid[300].sum() > 40
    assert np.all(np.diff(line[:, 0]) == 1)  # one point per column, left to right
    assert np.median(np.abs(line[:, 1] - 300)) <= 1.0
    # two containers at once: the same one twice gives the same line twice (batched runs)
    a, b = seg.lines(image, cam, [(beaker, T), (beaker, T @ np.eye(4))])
    assert len(a) == len(b)
    # nothing red: no line; no containers: no lines
    (empty,) = seg.lines(scene()[4], cam, [(beaker, T)])
    assert empty.shape == (0, 2)
    assert seg.lines(image, cam, []) == []


def test_lines_keep_the_largest_region_and_skip_offscreen(red):
    seg = OnnxLiquidSegmenter(red)
    cam, beaker, T, outline, image, _ = scene(level_y=300)
    beaker_px = scene(level_y=0)[5]
    cx = int(outline[:, 0].mean())
    assert beaker_px[201, cx:cx + 4].all()  # inside the beaker, above the liquid
    image[200:203, cx:cx + 4] = (255, 0, 0)  # a speck above the liquid
    (line,) = seg.lines(image, cam, [(beaker, T)])
    assert line[:, 1].min() >= 295
    far = T.copy()
    far[0, 3] += 5.0  # far to the right, out of the image
    assert seg.lines(image, cam, [(beaker, far)])[0].shape == (0, 2)
    with pytest.raises(ShapeError, match="camera's"):
        seg.lines(image[:100], cam, [(beaker, T)])


def test_predict_lines_feed_score_lines(red):
    ds = Dataset(FIXTURES)
    lines = predict_lines(OnnxLiquidSegmenter(red, threshold=0.9), ds, "val")
    n = sum(1 for f in ds.frames("val", load_images=False) for i in f.instances if i.truth is not None)
    assert len(lines) == n
    assert all(v is None or (v.ndim == 2 and v.shape[1] == 2 and len(v) >= 4) for v in lines.values())
    run = score_lines(ds, "val", lines)
    assert run.metrics["instances"] == n


@pytest.mark.skipif(not SHIPPED.is_file(), reason="the trained baselines/learned/liquid_seg.onnx is not there")
def test_shipped_model_runs_on_a_fixture_image():
    import json

    card = json.loads(SHIPPED.with_suffix(".json").read_text())
    assert card["crop_margin"] == CROP_MARGIN
    seg = OnnxLiquidSegmenter(SHIPPED)
    assert seg.size == card["input"]["shape"][2]
    frame = next(Dataset(FIXTURES).frames("val"))
    placements = [(i.container, i.camera_from_container) for i in frame.instances]
    got = seg.lines(frame.rgb, frame.camera, placements)
    assert len(got) == len(placements)
    assert all(g.ndim == 2 and g.shape[1] == 2 for g in got)
    crops = np.stack([crop_image(frame.rgb, (0, 0, 64, 64), seg.size)] * 2)
    probs = seg.probabilities(crops)
    assert probs.shape == (2, seg.size, seg.size) and probs.min() >= 0 and probs.max() <= 1


def affine_model(path, scale, bias, size=16):
    """A graph whose output is ``scale * red + bias``: logits or NaN when it should be probabilities."""
    x = helper.make_tensor_value_info("crops", TensorProto.FLOAT, ["n", 3, size, size])
    y = helper.make_tensor_value_info("out", TensorProto.FLOAT, ["n", 1, size, size])
    inits = [numpy_helper.from_array(np.array([v], np.int64), n) for n, v in (("start", 0), ("stop", 1), ("axis", 1))]
    inits += [numpy_helper.from_array(np.float32(scale), "scale"), numpy_helper.from_array(np.float32(bias), "bias")]
    nodes = [helper.make_node("Slice", ["crops", "start", "stop", "axis"], ["red"]),
             helper.make_node("Mul", ["red", "scale"], ["scaled"]), helper.make_node("Add", ["scaled", "bias"], ["out"])]
    graph = helper.make_graph(nodes, "affine", [x], [y], inits)
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8), str(path))
    return path


@pytest.mark.parametrize("scale, bias, match", [
    (10.0, -5.0, r"the output 'out' must be probabilities in \[0, 1\].*got -5..5"),
    (1.0, np.nan, "the output 'out' has 256 non-finite values"),
])
def test_outputs_that_are_no_probabilities_are_refused(tmp_path, scale, bias, match):
    path = affine_model(tmp_path / "m.onnx", scale, bias)
    crops = np.zeros((1, 16, 16, 3), np.float32)
    crops[0, 8:, :, 0] = 1.0
    with pytest.raises(InputError, match=rf"`path` {tmp_path / 'm.onnx'}: " + match):
        OnnxLiquidSegmenter(path).probabilities(crops)
    assert OnnxLiquidSegmenter(affine_model(tmp_path / "ok.onnx", 1.0, 0.0)).probabilities(crops).sum() == 128.0


def test_bad_crops_are_named(tmp_path):
    seg = OnnxLiquidSegmenter(red_model(tmp_path / "red.onnx", size=16))
    with pytest.raises(InputError, match="`crops` must be finite"):
        seg.probabilities(np.full((1, 16, 16, 3), np.nan, np.float32))
    with pytest.raises(DTypeError, match="`crops` must be"):
        seg.probabilities("abc")


def test_lines_check_camera_and_placements(red):
    cam, beaker, T, _, image, _ = scene(300)
    seg = OnnxLiquidSegmenter(red)
    with pytest.raises(DTypeError, match="`camera` must be a geolevel Camera, got NoneType"):
        seg.lines(image, None, [(beaker, T)])
    with pytest.raises(DTypeError, match=r"`placements\[0\]` must be a \(Container, camera_from_container\) pair"):
        seg.lines(image, cam, [beaker])
    with pytest.raises(DTypeError, match="`placements` must be a sequence"):
        seg.lines(image, cam, None)


@pytest.mark.parametrize("box, err, match", [
    ((np.nan, 0, 10, 10), DTypeError, r"`box\[0\]` must be an integer, got float nan"),
    ((0.5, 0, 10.7, 10), DTypeError, r"`box\[0\]` must be an integer, got float 0.5"),
    ((0, 0, 10 ** 6, 10 ** 6), InputError, "`box` must be at most 4 times the 64x48 image on each side, got 1000000x1000000"),
    (5, ShapeError, r"`box` must be \(x0, y0, x1, y1\)"),
])
def test_crop_image_refuses_bad_boxes(box, err, match):
    img = np.zeros((48, 64, 3), np.uint8)
    with pytest.raises(err, match=match):
        crop_image(img, box, 16)
    with pytest.raises(err, match=match):
        paste_probability(np.ones((8, 8)), box, (64, 48))
    assert crop_image(img, (-64 * (MAX_BOX_SCALE - 1), 0, 64, 48), 16).shape == (16, 16, 3)  # the largest box


def test_image_size_must_be_a_pair():
    outline = np.array([[10.0, 20.0], [30.0, 20.0], [30.0, 60.0]])
    with pytest.raises(DTypeError, match="`image_size` must be \\(width, height\\), got int 64"):
        crop_box(outline, 64)
    with pytest.raises(ShapeError, match="`image_size` must be \\(width, height\\), got \\(6,\\)"):
        paste_probability(np.ones((8, 8)), (0, 0, 4, 4), (6,))


def test_crop_box_of_a_container_too_near_is_none():
    outline = np.array([[-900.0, -900.0], [900.0, -900.0], [900.0, 900.0]])
    assert crop_box(outline, (640, 480), margin=0.0) == (-900, -900, 901, 901)
    assert crop_box(outline * 2, (640, 480), margin=0.0) is None
