"""The ONNX YOLO detector on tiny graphs whose outputs are known exactly: both layouts,
the letterbox and its inverse, NMS, RGB order and scale of the input, models that break the
contract, and a missing onnxruntime."""

import sys

import numpy as np
import pytest
from onnx import TensorProto
from tiny_onnx import build_model

from geolevel.detect import Letterbox, OnnxYoloDetector, YoloOptions, decode_yolo, letterbox, yolo_layout
from geolevel.detect.base import DetectorOptions
from geolevel.errors import DTypeError, InputError, MissingFileError, OptionalDependencyError, ShapeError

NAMES = ("beaker", "flask")


@pytest.fixture
def make_model(tmp_path):
    """``make_model(output, **kw)`` writes a tiny model in ``tmp_path`` and returns its path."""
    count = iter(range(1000))

    def make(output, **kw):
        return build_model(tmp_path / f"model{next(count)}.onnx", output, **kw)

    return make

# v5 rows [cx, cy, w, h, objectness, p(beaker), p(flask)] in the 64x64 input. All values are
# exact in float32 except the probabilities, whose products are compared at float32 precision.
V5_ROWS = np.array(
    [
        [32, 32, 32, 16, 0.9, 0.9, 0.1],  # A: beaker, 0.81
        [33, 32, 32, 16, 0.8, 0.9, 0.2],  # A': beaker, 0.72, IoU(A) = 31/33 -> suppressed
        [32, 33, 32, 16, 0.9, 0.1, 0.8],  # A'': flask, 0.72 -> kept (another class)
        [10, 40, 8, 8, 0.1, 0.5, 0.5],  # weak: 0.05 < 0.25
        [32, 4, 64, 8, 1.0, 1.0, 0.0],  # inside the top padding (y < 16): empty once clipped
        [4, 40, 16, 8, 1.0, 0.0, 0.5],  # runs off the image's left edge: clipped
        [50, 30, 4, 4, 0.2, 0.5, 0.5],  # weak: 0.1 (8 rows: (1, 8, 7) cannot be read as v8)
        [12, 20, 4, 4, 0.5, 0.4, 0.1],  # weak: 0.2
    ],
    np.float32,
)
# A 200x100 image in the 64x64 input: scale 0.32, 64x32 pixels, 16 rows of padding above.
IMAGE = np.full((100, 200, 3), [255, 0, 0], np.uint8)  # red: the gated scores pass


def _v8_from_v5(rows):
    """The same candidates in the v8 layout: (1, 4 + C, N), scores = objectness * class."""
    return np.concatenate([rows[:, :4], rows[:, 5:] * rows[:, 4:5]], axis=1).T[None].astype(np.float32)


def _image_box(cx, cy, w, h):
    """Expected image box of an input box, by hand: x = (cx - w/2) / 0.32 - 0.5, y with -16."""
    return [(cx - w / 2) / 0.32 - 0.5, (cy - h / 2 - 16) / 0.32 - 0.5, w / 0.32, h / 0.32]


def _check_abc(dets):
    assert [(d.class_name, d.class_id) for d in dets] == [("beaker", 0), ("flask", 1), ("flask", 1)]
    np.testing.assert_allclose(dets[0].box, [49.5, 24.5, 100, 50], atol=1e-9)
    np.testing.assert_allclose(dets[0].box, _image_box(32, 32, 32, 16), atol=1e-9)
    np.testing.assert_allclose(dets[1].box, _image_box(32, 33, 32, 16), atol=1e-9)
    np.testing.assert_allclose(dets[2].box, [-0.5, 62.0, 37.5, 25.0], atol=1e-9)  # clipped at x = -0.5
    np.testing.assert_allclose([d.score for d in dets], [np.float32(0.9) * np.float32(0.9), np.float32(0.9) * np.float32(0.8), 0.5], rtol=1e-6)


def test_v5_layout_decoded_exactly(make_model):
    det = OnnxYoloDetector(make_model(V5_ROWS[None]), NAMES)
    assert det.layout == "v5" and det.input_size == (64, 64)
    _check_abc(det.detect(IMAGE))


def test_v8_layout_decoded_exactly(make_model):
    det = OnnxYoloDetector(make_model(_v8_from_v5(V5_ROWS)), NAMES)
    assert det.layout == "v8"
    _check_abc(det.detect(IMAGE))


def test_clipped_box_by_hand():
    # Row 5: input x in [-4, 12], y in [36, 44] -> image x in [-13, 37], y in [62, 87].
    lb = Letterbox.fit((200, 100), (64, 64))
    x, y, w, h = lb.to_image([[-4.0, 36.0, 16.0, 8.0]])[0]
    assert np.isclose(x, -13.0) and np.isclose(x + w, 37.0) and np.isclose(y, 62.0) and np.isclose(h, 25.0)


def test_class_agnostic_nms_and_thresholds(make_model):
    path = make_model(V5_ROWS[None])
    agnostic = OnnxYoloDetector(path, NAMES, YoloOptions(class_agnostic=True))
    assert [d.class_name for d in agnostic.detect(IMAGE)] == ["beaker", "flask"]  # A'' suppressed by A
    strict = OnnxYoloDetector(path, NAMES, DetectorOptions(score_threshold=0.75))
    assert [d.class_name for d in strict.detect(IMAGE)] == ["beaker"]
    loose = OnnxYoloDetector(path, NAMES, YoloOptions(score_threshold=0.01, iou_threshold=1.0))
    assert len(loose.detect(IMAGE)) == 7  # all but the one in the padding
    capped = OnnxYoloDetector(path, NAMES, YoloOptions(max_detections=1))
    assert len(capped.detect(IMAGE)) == 1


def test_input_is_rgb_in_0_to_1(make_model):
    # Objectness gated by the red channel's maximum; square images: no grey padding.
    gate = np.zeros((1, 8, 7), np.float32)
    gate[..., 4] = 1.0
    det = OnnxYoloDetector(make_model(V5_ROWS[None], gate=gate), NAMES)
    red = np.zeros((128, 128, 3), np.uint8)
    red[..., 0] = 255
    blue = np.zeros((128, 128, 3), np.uint8)
    blue[..., 2] = 255
    full = [(d.class_name, round(d.score, 6)) for d in det.detect(red)]
    assert full == [("beaker", 1.0), ("beaker", 0.81), ("flask", 0.72), ("flask", 0.5)]  # row 4 is in view
    assert det.detect(blue) == []
    assert len(det.detect(red.astype(np.float64) / 255)) == 4  # float images are 0..1
    assert len(det.detect(red.astype(np.uint16) * 257)) == 4  # uint16 0..65535
    # Red 100/255: the gate is 0.392; rows 4 (0.392), A (0.318) and A'' (0.282) stay >= 0.25.
    dim = (red / 255 * 100).astype(np.uint8)
    scores = [d.score for d in det.detect(dim)]
    np.testing.assert_allclose(scores, np.float32(100 / 255) * np.array([1.0, 0.81, 0.72]), rtol=1e-6)


def test_grey_image_and_dtypes(make_model):
    det = OnnxYoloDetector(make_model(V5_ROWS[None]), NAMES)
    assert [d.class_name for d in det.detect(np.zeros((100, 200), np.uint8))] == ["beaker", "flask", "flask"]
    with pytest.raises(ShapeError, match="`image`"):
        det.detect(np.zeros((100, 200, 4), np.uint8))


def test_letterbox_tensor_content_round_trip():
    # A white rectangle of pixels x 50..149, y 25..74 lands exactly on input pixels 16..47, 24..39.
    img = np.zeros((100, 200, 3), np.uint8)
    img[25:75, 50:150] = 255
    x, lb = letterbox(img, (64, 64))
    assert x.shape == (1, 3, 64, 64) and x.dtype == np.float32 and x.flags.c_contiguous
    assert lb.scale == (0.32, 0.32) and lb.pad == (0, 16)
    np.testing.assert_allclose(x[0, :, :16], 114 / 255, rtol=1e-6)
    np.testing.assert_allclose(x[0, :, 48:], 114 / 255, rtol=1e-6)
    ys, xs = np.nonzero(x[0, 0] > 0.5)
    found = [xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()]  # corner frame
    assert found == [16, 24, 32, 16]
    box_in_image = [[49.5, 24.5, 100.0, 50.0]]  # the rectangle in the conventions' frame
    np.testing.assert_allclose(lb.to_input(box_in_image), [found], atol=1e-9)
    np.testing.assert_allclose(lb.to_image(lb.to_input(box_in_image)), box_in_image, atol=1e-9)


@pytest.mark.parametrize("image_size, input_size", [((640, 480), (320, 320)), ((33, 77), (64, 48)), ((64, 64), (64, 64)), ((1, 500), (32, 32))])
def test_letterbox_round_trip_any_size(image_size, input_size):
    rng = np.random.default_rng(1)
    lb = Letterbox.fit(image_size, input_size)
    new_w, new_h = lb.resized
    assert 1 <= new_w <= input_size[0] and 1 <= new_h <= input_size[1]
    assert new_w == input_size[0] or new_h == input_size[1]  # it fills one side
    boxes = np.c_[rng.uniform(-0.5, 20, (5, 2)), rng.uniform(0, 30, (5, 2))]
    np.testing.assert_allclose(lb.to_image(lb.to_input(boxes)), boxes, atol=1e-9)
    full = lb.to_input([[-0.5, -0.5, *image_size]])[0]
    np.testing.assert_allclose(full, [*lb.pad, new_w, new_h], atol=1e-9)
    x, _ = letterbox(np.zeros((image_size[1], image_size[0]), np.uint8), input_size)
    assert x.shape == (1, 3, input_size[1], input_size[0])


@pytest.mark.parametrize(
    "image_size, input_size, error, match",
    [
        ((10, 10, 3), (64, 64), ShapeError, "`image_size` must be \\(width, height\\), got \\(10, 10, 3\\): an image's shape is \\(H, W, 3\\)"),
        ((10,), (64, 64), ShapeError, "`image_size` must be \\(width, height\\), got \\(10,\\)"),
        ((10, 10), None, DTypeError, "`input_size` must be \\(width, height\\), got NoneType"),
        ((10, 10), "64", DTypeError, "`input_size` must be \\(width, height\\), got str"),
        ((10, 10), (64.0, 64), DTypeError, "`input_size` must be an integer"),
        ((0, 10), (64, 64), InputError, "`image_size` must be >= 1"),
        ((10, 10), (10**6, 10**6), InputError, "`input_size` must be at most 8192 px a side"),
    ],
)
def test_letterbox_bad_sizes(image_size, input_size, error, match):
    with pytest.raises(error, match=match):
        Letterbox.fit(image_size, input_size)


def test_letterbox_size_bounds():
    assert Letterbox.fit((10**5, 10), (8192, 8192)).resized == (8192, 1)  # a huge image fits; a huge input does not
    with pytest.raises(InputError, match="`input_size` must be at most 8192 px a side"):
        letterbox(np.zeros((10, 10, 3), np.uint8), (10**6, 10**6))
    with pytest.raises(InputError, match="`input_size` must be at most 8192 px a side"):
        YoloOptions(input_size=(8193, 64))
    assert Letterbox.fit((10, 10), np.array([64, 32])).input_size == (64, 32)


def test_decode_yolo_directly():
    boxes, scores, ids = decode_yolo(V5_ROWS[None], 2, score_threshold=0.25)
    assert len(boxes) == 5 and ids.tolist() == [0, 0, 1, 0, 1]  # scores 0.81, 0.72, 0.72, 1.0, 0.5
    np.testing.assert_allclose(boxes[0], [16, 24, 32, 16])
    empty = decode_yolo(np.zeros((1, 0, 7), np.float32), 2)
    assert empty[0].shape == (0, 4) and empty[1].shape == (0,)
    with pytest.raises(InputError, match="probabilities"):
        decode_yolo(V5_ROWS[None] * 3, 2)  # logits, not probabilities
    with pytest.raises(InputError, match="non-finite"):
        decode_yolo(np.full((1, 2, 7), np.nan, np.float32), 2)
    with pytest.raises(InputError, match="must be float"):
        decode_yolo(np.zeros((1, 2, 7), np.int32), 2)


def test_decode_yolo_refuses_negative_box_sizes():
    for column in (2, 3):  # w, then h; the row is weak, but the output still breaks the contract
        rows = V5_ROWS.copy()
        rows[3, column] = -8
        with pytest.raises(InputError, match=r"the model output must have box sizes w, h >= 0 .*negative size in 1 of 8 candidates"):
            decode_yolo(rows[None], 2)
    v8 = _v8_from_v5(V5_ROWS)
    v8[0, 2, 0] = -32
    with pytest.raises(InputError, match="the model output must have box sizes w, h >= 0"):
        decode_yolo(v8, 2, layout="v8")
    zero = V5_ROWS.copy()
    zero[0, 2:4] = 0  # a zero size is allowed (an empty box, dropped after clipping)
    assert decode_yolo(zero[None], 2)[0][0].tolist() == [32, 32, 0, 0]


def test_detect_names_the_model_output_for_negative_sizes(make_model):
    rows = V5_ROWS.copy()
    rows[0, 2] = -32
    det = OnnxYoloDetector(make_model(rows[None]), NAMES)
    with pytest.raises(InputError, match="the model output must have box sizes w, h >= 0"):
        det.detect(IMAGE)


@pytest.mark.parametrize(
    "threshold, error, match",
    [
        (-1.0, InputError, "`score_threshold` must be >= 0, got -1.0"),
        (2.0, InputError, "`score_threshold` must be in \\[0, 1\\], got 2.0"),
        (float("nan"), InputError, "`score_threshold` must be finite"),
        ("0.5", DTypeError, "`score_threshold` must be a real number, got str"),
        (None, DTypeError, "`score_threshold` must be a real number, got NoneType"),
    ],
)
def test_decode_yolo_bad_score_threshold(threshold, error, match):
    with pytest.raises(error, match=match):
        decode_yolo(V5_ROWS[None], 2, score_threshold=threshold)


def test_decode_yolo_thresholds_at_the_ends():
    assert len(decode_yolo(V5_ROWS[None], 2, score_threshold=0)[0]) == 8
    assert decode_yolo(V5_ROWS[None], 2, score_threshold=1)[1].tolist() == [1.0]  # row 4 scores exactly 1


def test_layout_inference_and_ambiguity():
    assert yolo_layout((1, 100, 85), 80) == "v5" and yolo_layout((1, 84, 8400), 80) == "v8"
    with pytest.raises(ShapeError, match="fits both .* set `layout`"):
        yolo_layout((1, 6, 7), 2)  # 7 candidates of v8, or 6 of v5
    assert yolo_layout((1, 6, 7), 2, "v8") == "v8"
    with pytest.raises(ShapeError, match="`layout` 'v5' needs a \\(1, N, 7\\)"):
        yolo_layout((1, 6, 100), 2, "v5")
    with pytest.raises(ShapeError, match="\\(1, N, 7\\) \\(YOLOv5\\) or \\(1, 6, N\\) \\(YOLOv8\\)"):
        yolo_layout((2, 100, 7), 2)
    with pytest.raises(InputError, match="`layout` must be one of"):
        yolo_layout((1, 100, 7), 2, "v11")
    assert yolo_layout([1, 0, 7], 2) == "v5" and yolo_layout((1, np.int64(6), 0), 2) == "v8"  # no candidates


@pytest.mark.parametrize(
    "shape, error, match",
    [
        ((1, None, 7), DTypeError, "`output_shape\\[1\\]` must be an integer, got NoneType"),
        ((1, 8400.5, 7), DTypeError, "`output_shape\\[1\\]` must be an integer, got float 8400.5"),
        ((1, -1, 7), InputError, "`output_shape\\[1\\]` must be >= 0, got -1"),
        ("abc", DTypeError, "`output_shape` must be a sequence .* got str"),
        (None, DTypeError, "`output_shape` must be a sequence .* got NoneType"),
    ],
)
def test_yolo_layout_bad_output_shape(shape, error, match):
    with pytest.raises(error, match=match):
        yolo_layout(shape, 2)


def test_dynamic_shapes(make_model):
    out = V5_ROWS[None]
    # Dynamic N: the layout is read from the first run's output.
    det = OnnxYoloDetector(make_model(out, output_shape=[1, "N", 7]), NAMES)
    assert det.layout == "v5"
    det = OnnxYoloDetector(make_model(_v8_from_v5(V5_ROWS), output_shape=[1, 6, "N"]), NAMES)
    assert det.layout == "v8"
    det = OnnxYoloDetector(make_model(out, output_shape=["b", "N", "K"], hide_output_shape=True), NAMES)
    assert det.layout is None
    _check_abc(det.detect(IMAGE))
    det = OnnxYoloDetector(make_model(_v8_from_v5(V5_ROWS), output_shape=["b", "N", "K"], hide_output_shape=True), NAMES)
    _check_abc(det.detect(IMAGE))
    # A shape that breaks the contract shows at the first run.
    det = OnnxYoloDetector(make_model(out[:, :, :6], output_shape=["b", "N", "K"], hide_output_shape=True), NAMES)
    with pytest.raises(ShapeError, match="got \\(1, 8, 6\\)"):
        det.detect(IMAGE)
    # Dynamic input size: needs input_size, then works.
    path = make_model(out, input_shape=["batch", 3, "h", "w"])
    with pytest.raises(ShapeError, match="dynamic size .* `input_size`"):
        OnnxYoloDetector(path, NAMES)
    det = OnnxYoloDetector(path, NAMES, YoloOptions(input_size=(64, 64)))
    _check_abc(det.detect(IMAGE))
    with pytest.raises(ShapeError, match="`input_size` must be the graph's"):
        OnnxYoloDetector(make_model(out), NAMES, YoloOptions(input_size=(32, 32)))
    with pytest.raises(ShapeError, match="input 'images' is 9000x64, more than `MAX_INPUT_PX` 8192 a side"):
        OnnxYoloDetector(make_model(out, input_shape=(1, 3, 64, 9000)), NAMES)


@pytest.mark.parametrize(
    "kw, names, match",
    [
        ({"input_shape": (1, 1, 64, 64)}, NAMES, "input 'images' must be \\(1, 3, h, w\\).*got \\(1, 1, 64, 64\\)"),
        ({"input_shape": (1, 3, 64)}, NAMES, "must be \\(1, 3, h, w\\)"),
        ({"input_shape": (2, 3, 64, 64)}, NAMES, "must be \\(1, 3, h, w\\)"),
        ({"input_type": TensorProto.DOUBLE}, NAMES, "input 'images' must be float32"),
        ({}, ("a", "b", "c"), "\\(1, N, 8\\) \\(YOLOv5\\) or \\(1, 7, N\\) \\(YOLOv8\\) for `class_names` of 3 classes, got \\(1, 8, 7\\)"),
    ],
)
def test_models_breaking_the_contract(make_model, kw, names, match):
    path = make_model(V5_ROWS[None], **kw)
    with pytest.raises((ShapeError, InputError), match=match):
        OnnxYoloDetector(path, names)


def test_two_inputs_and_unloadable_files(tmp_path):
    import onnx
    from onnx import helper

    x1 = helper.make_tensor_value_info("a", TensorProto.FLOAT, [1, 3, 8, 8])
    x2 = helper.make_tensor_value_info("b", TensorProto.FLOAT, [1, 3, 8, 8])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 3, 8, 8])
    graph = helper.make_graph([helper.make_node("Add", ["a", "b"], ["y"])], "two", [x1, x2], [y])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8), str(tmp_path / "two.onnx"))
    with pytest.raises(ShapeError, match="`path` .* must have one input, got 2 \\(a, b\\)"):
        OnnxYoloDetector(tmp_path / "two.onnx", NAMES)
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(InputError, match="`path` .*junk.onnx is not a model onnxruntime can load"):
        OnnxYoloDetector(tmp_path / "junk.onnx", NAMES)
    with pytest.raises(MissingFileError, match="`path` must be an ONNX file"):
        OnnxYoloDetector(tmp_path / "absent.onnx", NAMES)


def test_bad_class_names_and_options(make_model):
    path = make_model(V5_ROWS[None])
    with pytest.raises(TypeError, match="`class_names` must be a sequence of str"):
        OnnxYoloDetector(path, "beaker")
    with pytest.raises(ShapeError, match="`layout` 'v8' needs"):
        OnnxYoloDetector(path, NAMES, YoloOptions(layout="v8"))
    with pytest.raises(InputError, match="`pad_value` must be in 0..255"):
        YoloOptions(pad_value=300)
    with pytest.raises(ShapeError, match="`input_size` must be \\(width, height\\)"):
        YoloOptions(input_size=(64,))
    with pytest.raises(ShapeError, match="`input_size` must be \\(width, height\\)"):
        YoloOptions(input_size=640)
    with pytest.raises(DTypeError, match="`options` must be DetectorOptions or None, got dict"):
        OnnxYoloDetector(path, NAMES, options={"score_threshold": 0.5})
    assert OnnxYoloDetector(path, NAMES, DetectorOptions(score_threshold=0.75)).options.layout == "auto"


def test_missing_onnxruntime_names_the_extra(monkeypatch, make_model):
    path = make_model(V5_ROWS[None])
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    with pytest.raises(OptionalDependencyError, match=r"pip install 'geolevel\[onnx\]'"):
        OnnxYoloDetector(path, NAMES)


def test_detect_package_import_does_not_load_onnxruntime():
    import os
    import subprocess
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(repo) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = "import sys, geolevel.detect; print('onnxruntime' in sys.modules, 'onnx' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env, cwd=repo)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


def test_build_model_is_what_the_tests_think(make_model):
    # The helper's graph really computes output * (gate * max(red) + 1 - gate).
    import onnxruntime as ort

    gate = np.zeros((1, 8, 7), np.float32)
    gate[0, 0, 4] = 1.0
    path = make_model(V5_ROWS[None], gate=gate)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x = np.zeros((1, 3, 64, 64), np.float32)
    x[0, 0, 3, 3] = 0.5
    (y,) = sess.run(None, {"images": x})
    expected = V5_ROWS[None].copy()
    expected[0, 0, 4] *= 0.5
    np.testing.assert_array_equal(y, expected)
