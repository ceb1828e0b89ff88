"""The ONNX keypoint interface on tiny graphs built with onnx.helper: known peaks come back at known pixels."""

from __future__ import annotations

import numpy as np
import pytest

from geolevel import Camera
from geolevel.errors import DTypeError, InputError, MissingFileError, ShapeError
from geolevel.glasses import estimate_glass
from geolevel.glasses.evidence import GlassEvidence
from geolevel.glasses.onnx_keypoints import OnnxKeypointModel, OnnxKeypointOptions, crop_affine, decode_heatmaps, uncrop
from geolevel.pose import Plane

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402


def _save(tmp_path, nodes, inits, out_shape, name="kp.onnx"):
    graph = helper.make_graph(nodes, "kp", [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, 256, 256])],
                              [helper.make_tensor_value_info("heatmaps", TensorProto.FLOAT, out_shape)], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    path = tmp_path / name
    onnx.save(model, str(path))
    return path


def _constant_model(tmp_path, heatmaps):
    """Heatmaps that ignore the image: out = heatmaps + 0 * mean(image)."""
    hm = numpy_helper.from_array(heatmaps[None].astype(np.float32), "hm")
    zero = numpy_helper.from_array(np.zeros(1, np.float32), "zero")
    nodes = [helper.make_node("ReduceMean", ["image"], ["m"], keepdims=1),
             helper.make_node("Mul", ["m", "zero"], ["z"]),
             helper.make_node("Add", ["hm", "z"], ["heatmaps"])]
    return _save(tmp_path, nodes, [hm, zero], [1, 5, *heatmaps.shape[1:]])


def _gaussian(shape, centre, sigma=1.5):
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    return np.exp(-((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) / (2 * sigma**2))


@pytest.mark.parametrize("size", [64, 256])
def test_peaks_at_known_subpixel_places_map_back_to_the_image(tmp_path, size):
    bbox = np.array([200.0, 100.0, 120.0, 240.0])
    truth = np.array([[260.0, 330.0], [258.5, 140.2], [201.3, 120.0], [318.0, 121.7], [259.0, 250.4]])
    A = crop_affine(bbox)
    hm = []
    for p in truth:
        u, v = A @ np.append(p, 1.0)
        # Crop pixel to heatmap cell: cells are 256 / size crop pixels.
        c = ((u + 0.5) * size / 256 - 0.5, (v + 0.5) * size / 256 - 0.5)
        hm.append(_gaussian((size, size), c))
    model = OnnxKeypointModel(_constant_model(tmp_path, np.stack(hm)))
    ev = model.predict(np.zeros((480, 640, 3), np.uint8), bbox)
    assert isinstance(ev, GlassEvidence)
    # A parabola on a Gaussian's log would be exact; on the Gaussian itself it is within a few hundredths of a cell.
    tol = 0.08 * 256 / size * bbox[3] * 1.5 / 256
    assert np.abs(ev.keypoints - truth).max() < max(tol, 0.05)
    assert ev.score == pytest.approx(1.0, abs=0.05)
    assert np.allclose(ev.bbox, bbox)


def test_the_crop_follows_the_image_round_trip(tmp_path):
    """Heatmaps = the red channel of the crop (a 1x1 convolution): a bright dot comes back where it is."""
    W = np.zeros((5, 3, 1, 1), np.float32)
    W[:, 0] = 1.0
    nodes = [helper.make_node("Conv", ["image", "w"], ["heatmaps"])]
    path = _save(tmp_path, nodes, [numpy_helper.from_array(W, "w")], [1, 5, 256, 256], "conv.onnx")
    img = np.zeros((300, 400, 3))
    img[..., 0] = _gaussian((300, 400), (221.3, 151.6), sigma=3.0)  # a smooth dot, one peak
    model = OnnxKeypointModel(path, OnnxKeypointOptions(mean=(0, 0, 0), std=(1, 1, 1), min_peak=0.5))
    ev = model.predict(img, [200.0, 120.0, 50.0, 80.0])
    assert np.abs(ev.keypoints - [221.3, 151.6]).max() < 0.2


def test_missing_keypoints_and_the_front_fluid_peak(tmp_path):
    hm = np.zeros((5, 64, 64))
    hm[0] = _gaussian((64, 64), (32, 50))
    hm[4] = _gaussian((64, 64), (32, 20)) + 0.9 * _gaussian((64, 64), (32, 40))  # back peak higher, front lower in the image
    kp, peaks = decode_heatmaps(hm, [0.0, 0.0, 100.0, 100.0], min_peak=0.1)
    assert np.isfinite(kp[0]).all() and np.isnan(kp[1:4]).all()
    assert kp[4, 1] > uncrop([0.0, (20 + 0.5) * 4 - 0.5], [0.0, 0.0, 100.0, 100.0])[1] + 10
    assert peaks[1] == 0.0


def test_estimate_glass_takes_the_model(tmp_path):
    cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    model = OnnxKeypointModel(_constant_model(tmp_path, np.zeros((5, 64, 64))))
    est = estimate_glass(np.zeros((480, 640, 3), np.uint8), cam, Plane([0, -1, 0], 0.2), [200, 100, 120, 240], keypoint_model=model)
    assert est.status == "no_glass"


def test_contract_violations_raise(tmp_path):
    with pytest.raises(MissingFileError, match="no such file"):
        OnnxKeypointModel(tmp_path / "none.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a model onnxruntime can load"):
        OnnxKeypointModel(bad)
    with pytest.raises(ShapeError, match=r"\(5, Hm, Wm\)"):
        decode_heatmaps(np.zeros((4, 8, 8)), [0, 0, 10, 10])
    with pytest.raises(InputError, match="positive"):
        crop_affine([0, 0, 0, 10])
    with pytest.raises(InputError, match="std"):
        OnnxKeypointOptions(std=(0.2, 0.0, 0.2))
    with pytest.raises(DTypeError, match="`options` must be OnnxKeypointOptions or None, got dict"):
        OnnxKeypointModel(_constant_model(tmp_path, np.zeros((5, 8, 8))), options={"min_peak": 0.2})


def test_a_missing_onnxruntime_names_the_extra(monkeypatch, tmp_path):
    import sys

    from geolevel.errors import OptionalDependencyError

    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime now raises ImportError
    with pytest.raises(OptionalDependencyError, match=r"geolevel\[onnx\]"):
        OnnxKeypointModel(tmp_path / "x.onnx")


def test_empty_or_non_finite_heatmaps_are_refused_naming_the_output(tmp_path):
    img = np.zeros((480, 640, 3), np.uint8)
    bbox = [200.0, 100.0, 120.0, 240.0]
    (tmp_path / "empty").mkdir()
    empty = OnnxKeypointModel(_constant_model(tmp_path / "empty", np.zeros((5, 0, 0))))
    with pytest.raises(ShapeError, match=r"kp\.onnx: the output `heatmaps` must be \(1, 5, Hm, Wm\) heatmaps with Hm, Wm >= 1, got \(1, 5, 0, 0\)"):
        empty.predict(img, bbox)
    hm = np.zeros((5, 8, 8))
    hm[:, 4, 4] = 1.0
    hm[2, 0, 0] = np.nan
    (tmp_path / "nan").mkdir()
    nan = OnnxKeypointModel(_constant_model(tmp_path / "nan", hm))
    with pytest.raises(InputError, match=r"kp\.onnx: the output `heatmaps` must be finite heatmaps, got 1 NaN or infinite values"):
        nan.predict(img, bbox)
    with pytest.raises(ShapeError, match=r"`heatmaps` must be \(5, Hm, Wm\) with Hm, Wm >= 1, got \(5, 0, 0\)"):
        decode_heatmaps(np.zeros((5, 0, 0)), bbox)
    with pytest.raises(ShapeError, match=r"got \(5, 3, 0\)"):
        decode_heatmaps(np.zeros((5, 3, 0)), bbox)
    with pytest.raises(InputError, match=r"`heatmaps` must be finite, got 320 NaN or infinite values"):
        decode_heatmaps(np.full((5, 8, 8), np.nan), bbox)
    hm[2, 0, 0] = np.inf
    with pytest.raises(InputError, match=r"`heatmaps` must be finite, got 1 NaN"):
        decode_heatmaps(hm, bbox)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"mean": ("a", "b", "c")}, DTypeError, r"`mean\[0\]` must be a real number, got str 'a'"),
    ({"mean": 5}, DTypeError, r"`mean` must be 3 finite numbers \(R, G, B\), got 5"),
    ({"std": "abc"}, DTypeError, r"`std` must be 3 finite numbers \(R, G, B\), got 'abc'"),
    ({"mean": (0.5, 0.5)}, ShapeError, r"`mean` must be 3 finite numbers \(R, G, B\), got 2"),
    ({"std": (0.2, np.nan, 0.2)}, InputError, r"`std\[1\]` must be finite, got nan"),
    ({"min_peak": -1}, InputError, r"`min_peak` must be >= 0, got -1\.0"),
    ({"min_peak": "0.1"}, DTypeError, r"`min_peak` must be a real number"),
])
def test_options_refuse_bad_values_naming_the_option(kwargs, error, match):
    with pytest.raises(error, match=match):
        OnnxKeypointOptions(**kwargs)


def test_options_take_arrays_and_a_zero_min_peak():
    opt = OnnxKeypointOptions(mean=np.array([0.5, 0.5, 0.5]), std=[1, 1, 1], min_peak=0)
    assert opt.mean == (0.5, 0.5, 0.5) and opt.std == (1.0, 1.0, 1.0) and opt.min_peak == 0.0
    with pytest.raises(InputError, match=r"`min_peak` must be >= 0, got -1\.0"):
        decode_heatmaps(np.zeros((5, 8, 8)), [0, 0, 10, 10], min_peak=-1)


def test_predict_refuses_a_box_off_the_image(tmp_path):
    hm = np.zeros((5, 8, 8))
    hm[:, 4, 4] = 1.0
    model = OnnxKeypointModel(_constant_model(tmp_path, hm))
    img = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(InputError, match=r"`bbox` \[x, y, w, h\] must overlap the 640x480 image by 5x5 px at least, got \[5000\.0, 5000\.0, 100\.0, 100\.0\]"):
        model.predict(img, [5000, 5000, 100, 100])
    with pytest.raises(InputError, match=r"`bbox` must be at least 5x5 px, got \[10\.0, 10\.0, 2\.0, 2\.0\]"):
        model.predict(img, [10, 10, 2, 2])
    # A box partly outside the image is the contract's (the outside is black): it is decoded.
    ev = model.predict(img, [-50.0, -50.0, 100.0, 100.0])
    assert np.isfinite(ev.keypoints).all() and ev.score == pytest.approx(1.0)
