"""Where the containers are in an image: detectors behind one contract, learned or classical.

Every detector has ``detect(image) -> list[Detection]`` (the `Detector` protocol); the contract
(image in, boxes ``[x, y, w, h]`` in the conventions' pixel frame out) is written once, in
`geolevel.detect.base`. `OnnxYoloDetector` (`geolevel.detect.onnx_yolo`, the ``onnx`` extra)
runs a YOLOv5- or YOLOv8-style ONNX model; `RegionDetector` and `SilhouetteDetector`
(`geolevel.detect.regions`) need no model, so the pipeline runs where onnxruntime does not.
Importing this package does not import onnxruntime.

Examples
--------
>>> import numpy as np
>>> from geolevel.detect import RegionDetector
>>> [d.class_name for d in RegionDetector([[0, 0, 4, 4]]).detect(np.zeros((8, 8), np.uint8))]
['container']
"""

from .base import Detection, Detector, DetectorOptions, box_iou, clip_boxes, nms
from .onnx_yolo import Letterbox, OnnxYoloDetector, YoloOptions, decode_yolo, letterbox, yolo_layout
from .regions import RegionDetector, SilhouetteDetector, box_around

__all__ = [
    "Detection",
    "Detector",
    "DetectorOptions",
    "Letterbox",
    "OnnxYoloDetector",
    "RegionDetector",
    "SilhouetteDetector",
    "YoloOptions",
    "box_around",
    "box_iou",
    "clip_boxes",
    "decode_yolo",
    "letterbox",
    "nms",
    "yolo_layout",
]
