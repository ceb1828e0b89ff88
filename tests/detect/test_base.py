"""Detection records, box IoU and clipping, class-aware NMS, options."""

import numpy as np
import pytest

from geolevel.detect import Detection, Detector, DetectorOptions, RegionDetector, box_iou, clip_boxes, nms
from geolevel.detect.base import as_class_names, detections_from_arrays
from geolevel.errors import DTypeError, InputError, ShapeError


def test_detection_fields_and_derived_boxes():
    d = Detection(np.array([1, 2, 3, 4]), np.int64(2), "flask", np.float32(0.5))
    assert d.box.dtype == np.float64 and d.box.tolist() == [1, 2, 3, 4] and not d.box.flags.writeable
    assert isinstance(d.class_id, int) and isinstance(d.score, float)
    assert d.xyxy.tolist() == [1, 2, 4, 6] and d.center.tolist() == [2.5, 4.0] and d.area == 12.0
    with pytest.raises(AttributeError):
        d.score = 1.0


@pytest.mark.parametrize(
    "kw, err, match",
    [
        ({"box": [0, 0, 1]}, ShapeError, "`box` must be a \\(4,\\) array"),
        ({"box": [0, 0, -1, 1]}, InputError, "`box` must have sizes w, h >= 0"),
        ({"box": [0, np.nan, 1, 1]}, InputError, "`box` must be finite"),
        ({"class_id": -1}, InputError, "`class_id` must be >= 0"),
        ({"class_id": 1.0}, DTypeError, "`class_id` must be an integer"),
        ({"class_name": 3}, DTypeError, "`class_name` must be a str"),
        ({"score": 1.5}, InputError, "`score` must be in \\[0, 1\\]"),
    ],
)
def test_detection_rejects_bad_fields(kw, err, match):
    args = {"box": [0, 0, 1, 1], "class_id": 0, "class_name": "a", "score": 0.5} | kw
    with pytest.raises(err, match=match):
        Detection(**args)


def test_box_iou_known_values_and_shapes():
    a = np.array([[0, 0, 2, 2], [0, 0, 0, 0]], float)
    b = np.array([[1, 1, 2, 2], [0, 0, 2, 2], [2, 0, 2, 2], [10, 10, 1, 1]], float)
    iou = box_iou(a, b)
    assert iou.shape == (2, 4)
    np.testing.assert_allclose(iou[0], [1 / 7, 1.0, 0.0, 0.0])  # touching edges: no overlap
    assert np.all(iou[1] == 0.0)  # a box without area overlaps nothing
    assert box_iou(np.zeros((0, 4)), b).shape == (0, 4)
    with pytest.raises(ShapeError, match="boxes_b"):
        box_iou(a, np.zeros((3, 2)))


def test_clip_boxes_to_the_pixel_frame():
    boxes = [[-10, -10, 1000, 1000], [3, 3, 2, 2], [20, 0, 5, 5], [-5, 1, 4, 1]]
    out = clip_boxes(boxes, 8, 6)
    assert out[0].tolist() == [-0.5, -0.5, 8, 6]  # the whole image
    assert out[1].tolist() == [3, 3, 2, 2]  # inside: unchanged
    assert out[2, 2] == 0 and out[3, 2] == 0  # outside: empty
    with pytest.raises(InputError, match="`width` must be >= 1"):
        clip_boxes(boxes, 0, 6)


def test_nms_suppresses_within_a_class_only():
    rng = np.random.default_rng(0)
    base = np.array([[10, 10, 40, 20], [100, 50, 30, 30]], float)
    # Three jittered copies of each object (IoU > 0.7 with it), plus one of another class.
    boxes = np.concatenate([base, base + rng.uniform(-1, 1, (2, 4)), base + rng.uniform(-1, 1, (2, 4)), base[:1]])
    scores = np.array([0.9, 0.8, 0.85, 0.7, 0.6, 0.75, 0.95])
    ids = np.array([0, 0, 0, 0, 0, 0, 1])
    kept = nms(boxes, scores, ids, iou_threshold=0.5)
    assert kept.tolist() == [6, 0, 1]  # by score; class 1 does not suppress class 0
    assert nms(boxes, scores, None, iou_threshold=0.5).tolist() == [6, 1]  # agnostic
    assert nms(boxes, scores, ids, iou_threshold=0.5, max_detections=2).tolist() == [6, 0]
    assert nms(boxes, scores, ids, iou_threshold=1.0).tolist() == list(np.argsort(-scores, kind="stable"))


def test_nms_threshold_is_strict_and_ties_keep_order():
    boxes = np.array([[0, 0, 2, 1], [1, 0, 2, 1]], float)  # IoU exactly 1/3
    assert nms(boxes, [0.5, 0.5], iou_threshold=1 / 3).tolist() == [0, 1]
    assert nms(boxes, [0.5, 0.5], iou_threshold=0.3).tolist() == [0]
    assert nms(boxes[:1], [0.1]).tolist() == [0]


def test_nms_bad_input_names_the_parameter():
    boxes = np.zeros((2, 4))
    with pytest.raises(ShapeError, match="`scores` must be a \\(2,\\) array"):
        nms(boxes, [1.0])
    with pytest.raises(ShapeError, match="`class_ids`"):
        nms(boxes, [1.0, 0.5], class_ids=[0])
    with pytest.raises(DTypeError, match="`class_ids` must be integers"):
        nms(boxes, [1.0, 0.5], class_ids=[0.0, 1.0])
    with pytest.raises(InputError, match="`iou_threshold` must be in \\[0, 1\\]"):
        nms(boxes, [1.0, 0.5], iou_threshold=2)
    with pytest.raises(InputError, match="`scores` must be finite"):
        nms(boxes, [np.nan, 0.5])
    with pytest.raises(DTypeError, match="`scores` must be a real \\(N,\\) array, got dtype <U1"):
        nms(boxes, ["a", "b"])
    with pytest.raises(DTypeError, match="`scores` must be a real \\(N,\\) array, got dtype complex128"):
        nms(boxes, [1j, 0.5])
    with pytest.raises(DTypeError, match="`scores` must be a real \\(N,\\) array, got NoneType"):
        nms(boxes, None)
    assert nms(np.ones((2, 4)), np.array([1, 2])).tolist() == [1]  # integer scores are numbers too


def test_options_are_validated():
    opt = DetectorOptions(score_threshold=0.5, max_detections=3)
    assert opt.score_threshold == 0.5 and opt.class_agnostic is False
    with pytest.raises(InputError, match="`score_threshold` must be in \\[0, 1\\]"):
        DetectorOptions(score_threshold=2.0)
    with pytest.raises(InputError, match="`max_detections` must be >= 1"):
        DetectorOptions(max_detections=0)
    with pytest.raises(DTypeError, match="`class_agnostic` must be a bool"):
        DetectorOptions(class_agnostic="yes")
    with pytest.raises(TypeError):
        DetectorOptions(score=0.3)  # unknown keys are not accepted


def test_class_names_and_arrays_to_detections():
    assert as_class_names("class_names", ("a",)) == ("a",)
    with pytest.raises(DTypeError, match="`class_names` must be a sequence of str"):
        as_class_names("class_names", "beaker")
    with pytest.raises(InputError, match="at least one class"):
        as_class_names("class_names", [])
    dets = detections_from_arrays(np.zeros((0, 4)), [], np.zeros(0, np.int64), ["a"])
    assert dets == []
    with pytest.raises(InputError, match="`class_ids` must index `class_names`"):
        detections_from_arrays([[0, 0, 1, 1]], [0.5], [3], ["a"])
    with pytest.raises(DTypeError, match="`scores` must be a real \\(N,\\) array, got dtype <U1"):
        detections_from_arrays([[0, 0, 1, 1]], ["x"], [0], ["a"])
    with pytest.raises(DTypeError, match="`scores` must be a real \\(N,\\) array, got NoneType"):
        detections_from_arrays([[0, 0, 1, 1]], None, [0], ["a"])


def test_detectors_follow_the_protocol():
    assert isinstance(RegionDetector([[0, 0, 1, 1]]), Detector)
    assert not isinstance(object(), Detector)
