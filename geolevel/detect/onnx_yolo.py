"""A YOLO-style container detector run by onnxruntime (the ``onnx`` extra).

The model contract
    Input: exactly one tensor, float32, shape ``(1, 3, h, w)`` (NCHW; the batch may be
    dynamic), RGB in 0..1. ``h, w`` are read from the graph; a graph with dynamic ``h, w``
    needs `YoloOptions.input_size`. The image is letterboxed into it (`letterbox`): scaled by
    the largest factor that fits, keeping its aspect, centred, the rest filled with grey
    ``pad_value / 255`` (114, YOLO's).
    Output: the graph's first output, float, in one of the two common layouts, with ``C =
    len(class_names)``:

    - YOLOv5 ``(1, N, 5 + C)``: rows ``[cx, cy, w, h, objectness, C class scores]``; a box's
      score is ``objectness * class score`` of its best class;
    - YOLOv8 ``(1, 4 + C, N)``: columns ``[cx, cy, w, h, C class scores]``; the score is the
      best class score.

    Scores are probabilities (after the sigmoid, as exported models give them). Boxes are in
    input pixels in YOLO's frame: ``(0, 0)`` is the top-left *corner* of the input (a
    normalized label times the input size). ``layout="auto"`` tells the two apart by ``C``.

Decoding
    Candidates with score >= ``score_threshold`` are kept, mapped back through the letterbox
    into the conventions' pixel frame of the original image (see `geolevel.detect.base`),
    clipped to the image (empty ones dropped), then class-aware NMS (`nms`) keeps the best
    ``max_detections``.

onnxruntime is imported when a detector is made, never by ``import geolevel.detect``; without
it that raises an ImportError naming the ``onnx`` extra.

Examples
--------
>>> lb = Letterbox.fit((200, 100), (64, 64))     # a 200x100 image into a 64x64 input
>>> lb.scale, lb.pad
((0.32, 0.32), (0, 16))
>>> lb.to_image(lb.to_input([[49.5, 24.5, 100.0, 50.0]])).round(9).tolist()
[[49.5, 24.5, 100.0, 50.0]]
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, ShapeError
from ..onnx_session import cpu_session
from ..validate import as_image, as_int, as_items, as_options, as_scalar, as_size, choice
from .base import Detection, DetectorOptions, as_boxes, as_class_names, clip_boxes, detections_from_arrays, nms

#: Output layouts `decode_yolo` reads; "auto" picks one from the shape and the class count.
LAYOUTS = ("auto", "v5", "v8")
#: Largest side (px) of a model input: exported YOLO models take 320 to 1536; an 8192 x 8192
#: input is already a 0.8 GB float32 tensor, so a larger one is a mistake (a product, mm for px).
MAX_INPUT_PX = 8192


@dataclass(frozen=True)
class YoloOptions(DetectorOptions):
    """`DetectorOptions` plus how to run a YOLO graph.

    Attributes
    ----------
    layout : {"auto", "v5", "v8"}
        Output layout ("auto": from the output shape and ``len(class_names)``).
    input_size : (int, int) or None
        ``(width, height)`` of the input for a graph whose ``h, w`` are dynamic (None: read
        from the graph; given for a static graph, it must match).
    pad_value : int
        Letterbox fill, 0..255 (114, YOLO's grey).
    threads : int
        onnxruntime's intra-op threads (1: one core, as on an embedded device; 0: its choice).

    Examples
    --------
    >>> YoloOptions(layout="v8").score_threshold
    0.25
    """

    layout: str = "auto"
    input_size: tuple[int, int] | None = None
    pad_value: int = 114
    threads: int = 1

    def __post_init__(self):
        super().__post_init__()
        choice("layout", self.layout, LAYOUTS)
        if self.input_size is not None:
            if not (isinstance(self.input_size, (str, bytes)) or hasattr(self.input_size, "__len__")):
                raise ShapeError(f"`input_size` must be (width, height), got {self.input_size!r}")
            object.__setattr__(self, "input_size", as_size("input_size", self.input_size, MAX_INPUT_PX))
        pad = as_int("pad_value", self.pad_value, minimum=0)
        if pad > 255:
            raise InputError(f"`pad_value` must be in 0..255, got {pad}")
        object.__setattr__(self, "threads", as_int("threads", self.threads, minimum=0))


@dataclass(frozen=True)
class Letterbox:
    """Where an image sits in a model input: scaled by ``scale``, shifted by ``pad``.

    An image point at ``u`` pixels from the image's left edge lands at ``u * sx + pad_x``
    pixels from the input's left edge (and likewise in y). ``sx = new_w / W`` exactly, with
    ``new_w = round(W * r)``, ``r = min(w / W, h / H)``; ``pad = ((w - new_w) // 2, (h - new_h) // 2)``.

    Attributes
    ----------
    image_size, input_size : (int, int)
        ``(width, height)`` of the image and of the model input.
    scale : (float, float)
        ``(sx, sy)``.
    pad : (int, int)
        ``(pad_x, pad_y)`` input pixels left of and above the image.

    Examples
    --------
    >>> Letterbox.fit((640, 480), (320, 320)).pad
    (0, 40)
    """

    image_size: tuple[int, int]
    input_size: tuple[int, int]
    scale: tuple[float, float]
    pad: tuple[int, int]

    @classmethod
    def fit(cls, image_size, input_size) -> Letterbox:
        """The letterbox of an image of ``image_size`` into ``input_size`` (both ``(width, height)``).

        ``input_size`` is at most `MAX_INPUT_PX` a side.

        Examples
        --------
        >>> Letterbox.fit((100, 100), (64, 32)).scale
        (0.32, 0.32)
        >>> Letterbox.fit((100, 100, 3), (64, 32))
        Traceback (most recent call last):
        ...
        geolevel.errors.ShapeError: `image_size` must be (width, height), got (100, 100, 3): an image's shape is (H, W, 3)
        """
        W, H = as_size("image_size", image_size)
        w, h = as_size("input_size", input_size, MAX_INPUT_PX)
        r = min(w / W, h / H)
        new_w, new_h = min(w, max(1, round(W * r))), min(h, max(1, round(H * r)))
        return cls((W, H), (w, h), (new_w / W, new_h / H), ((w - new_w) // 2, (h - new_h) // 2))

    @property
    def resized(self) -> tuple[int, int]:
        """``(new_w, new_h)``: the image's size inside the input."""
        return (round(self.image_size[0] * self.scale[0]), round(self.image_size[1] * self.scale[1]))

    def to_input(self, boxes_in_image) -> np.ndarray:
        """``(N, 4)`` image boxes (conventions' frame) as input boxes (YOLO's corner frame).

        Examples
        --------
        >>> Letterbox.fit((200, 100), (64, 64)).to_input([[-0.5, -0.5, 200, 100]]).tolist()
        [[0.0, 16.0, 64.0, 32.0]]
        """
        b = as_boxes("boxes_in_image", boxes_in_image)
        (sx, sy), (px, py) = self.scale, self.pad
        return np.stack([(b[:, 0] + 0.5) * sx + px, (b[:, 1] + 0.5) * sy + py, b[:, 2] * sx, b[:, 3] * sy], axis=1)

    def to_image(self, boxes_in_input) -> np.ndarray:
        """``(N, 4)`` input boxes (YOLO's corner frame) as image boxes (conventions' frame).

        Examples
        --------
        >>> Letterbox.fit((200, 100), (64, 64)).to_image([[0, 16, 64, 32]]).tolist()
        [[-0.5, -0.5, 200.0, 100.0]]
        """
        b = as_boxes("boxes_in_input", boxes_in_input)
        (sx, sy), (px, py) = self.scale, self.pad
        return np.stack([(b[:, 0] - px) / sx - 0.5, (b[:, 1] - py) / sy - 0.5, b[:, 2] / sx, b[:, 3] / sy], axis=1)


def _as_unit_rgb(image) -> np.ndarray:
    img = as_image("image", image)
    if img.dtype == np.uint8:
        out = img.astype(np.float32) / np.float32(255.0)
    elif img.dtype == np.uint16:
        out = img.astype(np.float32) / np.float32(65535.0)
    else:
        out = img.astype(np.float32)
    if out.ndim == 2:
        out = np.repeat(out[:, :, None], 3, axis=2)
    return out


def letterbox(image, input_size, pad_value: int = 114) -> tuple[np.ndarray, Letterbox]:
    """An image as a model input: ``(1, 3, h, w)`` float32 RGB in 0..1, and its `Letterbox`.

    uint8 images are divided by 255, uint16 by 65535, float ones taken as 0..1; a grey image is
    repeated into three channels. The image is resized (bilinear) to the letterbox's size.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        RGB (see `geolevel.conventions`).
    input_size : (int, int)
        ``(width, height)`` of the model input, at most `MAX_INPUT_PX` a side.
    pad_value : int
        Fill of the border, 0..255.

    Returns
    -------
    tensor : (1, 3, h, w) float32 array
    box : Letterbox

    Examples
    --------
    >>> x, lb = letterbox(np.full((10, 20, 3), 255, np.uint8), (8, 8))
    >>> x.shape, lb.pad, float(x[0, 0, 0, 0]), float(x[0, 0, 4, 4])
    ((1, 3, 8, 8), (0, 2), 0.4470588266849518, 1.0)
    """
    import cv2

    rgb = _as_unit_rgb(image)
    H, W = rgb.shape[:2]
    lb = Letterbox.fit((W, H), input_size)
    pad = as_int("pad_value", pad_value, minimum=0)
    if pad > 255:
        raise InputError(f"`pad_value` must be in 0..255, got {pad}")
    new_w, new_h = lb.resized
    if (new_w, new_h) != (W, H):
        rgb = cv2.resize(rgb, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    w, h = lb.input_size
    canvas = np.full((h, w, 3), np.float32(pad / 255.0), dtype=np.float32)
    px, py = lb.pad
    canvas[py:py + new_h, px:px + new_w] = rgb
    return np.ascontiguousarray(canvas.transpose(2, 0, 1)[None]), lb


def _fits(shape, C) -> dict[str, bool]:
    """Which layouts a shape can be; a None dimension (dynamic in the graph) matches anything."""
    ok = len(shape) == 3 and shape[0] in (1, None)
    return {"v5": ok and shape[2] in (5 + C, None), "v8": ok and shape[1] in (4 + C, None)}


def _shape_error(shape, C, layout="auto") -> ShapeError:
    shown = tuple("?" if d is None else d for d in shape)
    if layout == "v5":
        return ShapeError(f"`layout` 'v5' needs a (1, N, {5 + C}) output for {C} classes, got {shown}")
    if layout == "v8":
        return ShapeError(f"`layout` 'v8' needs a (1, {4 + C}, N) output for {C} classes, got {shown}")
    return ShapeError(f"the model output must be (1, N, {5 + C}) (YOLOv5) or (1, {4 + C}, N) (YOLOv8) for `class_names` of {C} classes, got {shown}")


def yolo_layout(output_shape, num_classes: int, layout: str = "auto") -> str:
    """Which YOLO layout an output of ``output_shape`` has: "v5" ``(1, N, 5+C)`` or "v8" ``(1, 4+C, N)``.

    Parameters
    ----------
    output_shape : sequence of int
        The output's shape, each dimension an int >= 0 (N may be 0: no candidates).
    num_classes : int
        ``C``, the length of the detector's ``class_names``.
    layout : {"auto", "v5", "v8"}
        The layout asked for; "auto" infers it.

    Raises
    ------
    ShapeError
        The shape fits neither layout (or not the one asked for), or, with "auto", both.
    DTypeError, InputError
        ``output_shape`` is not a sequence of ints >= 0 (a dynamic None has no place here).

    Examples
    --------
    >>> yolo_layout((1, 8400, 7), 2), yolo_layout((1, 6, 8400), 2)
    ('v5', 'v8')
    >>> yolo_layout((1, 84, 8400), 2)
    Traceback (most recent call last):
    ...
    geolevel.errors.ShapeError: the model output must be (1, N, 7) (YOLOv5) or (1, 6, N) (YOLOv8) for `class_names` of 2 classes, got (1, 84, 8400)
    """
    C = as_int("num_classes", num_classes, minimum=1)
    choice("layout", layout, LAYOUTS)
    shape = tuple(as_int(f"output_shape[{i}]", d, minimum=0)
                  for i, d in enumerate(as_items("output_shape", output_shape, "ints", array_ndim=(1,))))
    fits = _fits(shape, C)
    if layout != "auto":
        if not fits[layout]:
            raise _shape_error(shape, C, layout)
        return layout
    if fits["v5"] and fits["v8"]:
        raise ShapeError(f"the model output {shape} fits both YOLOv5 and YOLOv8 layouts for {C} classes: set `layout`")
    if not (fits["v5"] or fits["v8"]):
        raise _shape_error(shape, C)
    return "v5" if fits["v5"] else "v8"


def decode_yolo(output, num_classes: int, layout: str = "auto", score_threshold: float = 0.25):
    """Candidate boxes of a YOLO output: ``[x, y, w, h]`` input pixels, scores and classes.

    No NMS and no letterbox undo here (see `OnnxYoloDetector.detect`).

    Parameters
    ----------
    output : (1, N, 5 + C) or (1, 4 + C, N) float array
        The raw output (see the module docstring).
    num_classes : int
        ``C``.
    layout : {"auto", "v5", "v8"}
    score_threshold : float
        Keep candidates scoring >= this, in ``[0, 1]``.

    Returns
    -------
    boxes_in_input : (K, 4) float64 array
        Top-left corner and size ``w, h >= 0``, in input pixels, YOLO's corner frame.

    Raises
    ------
    InputError
        The output breaks the contract: not float, non-finite, scores outside ``[0, 1]``, or a
        negative box size (not a YOLO head's ``[cx, cy, w, h]``).
    scores : (K,) float64 array
    class_ids : (K,) int64 array

    Examples
    --------
    >>> out = np.array([[[32, 32, 16, 8, 0.5, 0.2, 0.8]]], np.float32)   # one v5 row, 2 classes
    >>> boxes, scores, ids = decode_yolo(out, 2)
    >>> boxes.tolist(), scores.round(6).tolist(), ids.tolist()
    ([[24.0, 28.0, 16.0, 8.0]], [0.4], [1])
    >>> decode_yolo(out * [1, 1, -1, 1, 1, 1, 1], 2)
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: the model output must have box sizes w, h >= 0 (columns 2, 3 of [cx, cy, w, h]), got a negative size in 1 of 1 candidates
    """
    thr = as_scalar("score_threshold", score_threshold, nonnegative=True)
    if thr > 1:
        raise InputError(f"`score_threshold` must be in [0, 1], got {thr}")
    a = np.asarray(output)
    kind = yolo_layout(a.shape, num_classes, layout)
    if not np.issubdtype(a.dtype, np.floating):
        raise InputError(f"the model output must be float, got {a.dtype}")
    a = a[0].astype(np.float64)
    rows = a if kind == "v5" else a.T
    if not np.all(np.isfinite(rows)):
        raise InputError(f"the model output has {int(np.sum(~np.isfinite(rows)))} non-finite values")
    probs = rows[:, 4:]
    if probs.size and not (probs.min() >= 0.0 and probs.max() <= 1.0):
        raise InputError(f"the model's scores must be probabilities in [0, 1] (a sigmoid in the graph), got {probs.min():g}..{probs.max():g}")
    negative = int(np.sum(np.any(rows[:, 2:4] < 0, axis=1)))
    if negative:
        raise InputError(f"the model output must have box sizes w, h >= 0 (columns 2, 3 of [cx, cy, w, h]), got a negative size in {negative} of {len(rows)} candidates")
    cls = rows[:, 5:] * rows[:, 4:5] if kind == "v5" else rows[:, 4:]
    ids = np.argmax(cls, axis=1) if len(rows) else np.zeros(0, dtype=np.int64)
    scores = cls[np.arange(len(rows)), ids] if len(rows) else np.zeros(0)
    keep = scores >= thr
    cx, cy, w, h = rows[keep, :4].T
    boxes = np.stack([cx - w / 2, cy - h / 2, w, h], axis=1)
    return boxes, scores[keep], ids[keep].astype(np.int64)



def _static(dim):
    return int(dim) if isinstance(dim, (int, np.integer)) else None


class OnnxYoloDetector:
    """Containers by a YOLO-style ONNX model, under the contract of the module docstring.

    Parameters
    ----------
    path : str or Path
        The ``.onnx`` file.
    class_names : sequence of str
        Names of the model's classes, in its order (``C = len(class_names)``).
    options : YoloOptions or DetectorOptions, optional
        Thresholds, layout, input size; a plain `DetectorOptions` takes the other defaults.
        Anything else (a dict) is a `DTypeError`.

    Attributes
    ----------
    class_names : tuple of str
    input_size : (int, int)
        ``(width, height)`` of the model input.
    layout : str or None
        "v5" or "v8" when the graph's output shape tells; None until the first run otherwise.

    Raises
    ------
    OptionalDependencyError
        onnxruntime is not installed (``pip install 'geolevel[onnx]'``).
    MissingFileError
        No file at ``path``.
    InputError, ShapeError
        A file onnxruntime cannot load, or a graph whose input or output breaks the contract.

    Examples
    --------
    >>> OnnxYoloDetector("no/such/model.onnx", ["beaker"])   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.MissingFileError: `path` must be an ONNX file, got no/such/model.onnx...
    """

    def __init__(self, path, class_names, options: DetectorOptions | None = None):
        self.class_names = as_class_names("class_names", class_names)
        options = as_options("options", options, DetectorOptions, YoloOptions())
        if not isinstance(options, YoloOptions):
            options = YoloOptions(**{f.name: getattr(options, f.name) for f in dataclasses.fields(DetectorOptions)})
        self.options = options
        self.path = Path(path)
        self._session, inp = cpu_session(self.path, options.threads)
        outputs = self._session.get_outputs()
        shape = tuple(inp.shape)
        shown = tuple(d if _static(d) is not None else "?" for d in shape)
        if inp.type != "tensor(float)":
            raise InputError(f"`path` {self.path}: the input '{inp.name}' must be float32 (tensor(float)), got {inp.type}")
        if len(shape) != 4 or _static(shape[0]) not in (1, None) or _static(shape[1]) != 3:
            raise ShapeError(f"`path` {self.path}: the input '{inp.name}' must be (1, 3, h, w) (NCHW RGB), got {shown}")
        h, w = _static(shape[2]), _static(shape[3])
        if h is None or w is None:
            if options.input_size is None:
                raise ShapeError(f"`path` {self.path}: the input '{inp.name}' has dynamic size {shown}: set `input_size` in the options")
            w, h = options.input_size
        elif options.input_size is not None and tuple(options.input_size) != (w, h):
            raise ShapeError(f"`input_size` must be the graph's (width, height) {(w, h)}, got {options.input_size}")
        elif max(w, h) > MAX_INPUT_PX:
            raise ShapeError(f"`path` {self.path}: the input '{inp.name}' is {w}x{h}, more than `MAX_INPUT_PX` {MAX_INPUT_PX} a side")
        self.input_size = (w, h)
        self._input_name = inp.name
        self._output_name = outputs[0].name
        # The output's layout, when its static dimensions tell; else from the first run's shape.
        self.layout = None
        if outputs[0].shape is not None:
            known = tuple(_static(d) for d in outputs[0].shape)
            C = len(self.class_names)
            fits = _fits(known, C)
            if options.layout != "auto":
                if not fits[options.layout]:
                    raise _shape_error(known, C, options.layout)
                self.layout = options.layout
            elif not (fits["v5"] or fits["v8"]):
                raise _shape_error(known, C)
            elif fits["v5"] != fits["v8"]:
                self.layout = "v5" if fits["v5"] else "v8"

    def __repr__(self) -> str:
        return f"OnnxYoloDetector({str(self.path)!r}, {list(self.class_names)!r}, input_size={self.input_size}, layout={self.layout!r})"

    def detect(self, image) -> list[Detection]:
        """Containers in ``image`` (see the module docstring), by descending score.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) array
            RGB, uint8, uint16 or float in 0..1.

        Returns
        -------
        list of Detection
            Boxes in the image's pixel frame, clipped to it, after class-aware NMS.

        Examples
        --------
        >>> import onnx, tempfile, os
        >>> from onnx import TensorProto, helper, numpy_helper
        >>> row = np.array([[[32, 32, 32, 16, 1.0, 1.0]]], np.float32)   # v5, one class
        >>> x = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])
        >>> y = helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 1, 6])
        >>> nodes = [helper.make_node("ReduceMax", ["images"], ["m"], keepdims=0),
        ...          helper.make_node("Mul", ["m", "row"], ["out"])]
        >>> graph = helper.make_graph(nodes, "g", [x], [y], [numpy_helper.from_array(row, "row")])
        >>> model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)
        >>> path = os.path.join(tempfile.mkdtemp(), "m.onnx"); onnx.save(model, path)
        >>> det = OnnxYoloDetector(path, ["beaker"])
        >>> [(d.class_name, d.box.tolist(), d.score) for d in det.detect(np.full((100, 200, 3), 255, np.uint8))]
        [('beaker', [49.5, 24.5, 100.0, 50.0], 1.0)]
        """
        opt = self.options
        tensor, lb = letterbox(image, self.input_size, opt.pad_value)
        (out,) = self._session.run([self._output_name], {self._input_name: tensor})
        boxes, scores, ids = decode_yolo(out, len(self.class_names), self.layout or opt.layout, opt.score_threshold)
        W, H = lb.image_size
        boxes = clip_boxes(lb.to_image(boxes), W, H)
        nonempty = (boxes[:, 2] > 0) & (boxes[:, 3] > 0)
        boxes, scores, ids = boxes[nonempty], scores[nonempty], ids[nonempty]
        keep = nms(boxes, scores, None if opt.class_agnostic else ids, opt.iou_threshold, opt.max_detections)
        return detections_from_arrays(boxes[keep], scores[keep], ids[keep], self.class_names)
