"""A learned CMU-Liquid-style baseline: a liquid-segmentation network run by onnxruntime (``onnx`` extra).

The network is trained outside the package (``baselines/learned/train_liquid_seg.py``); this
module only runs it, under a fixed contract, and turns its masks into contact lines that
`geolevel.evaluation.score_lines` scores like any other system's.

The model contract
    Input: exactly one tensor, float32, shape ``(N, 3, S, S)`` (NCHW, N dynamic or 1), RGB in
    0..1: one crop per container. ``S`` is read from the graph.
    Output: the graph's first output, float, ``(N, 1, S, S)``: the probability that a crop
    pixel shows liquid (after the sigmoid, in the graph).

The crop (`crop_box`, `crop_image`)
    The bounding box of the container's outline projected from its pose
    (`geolevel.projection.silhouette_polygon`: no ground-truth mask or box at run time), grown
    by ``margin`` of its width and height on each side, in whole pixels, resized to ``S x S``
    without keeping the aspect (CMU-Liquid's crop is a fixed 150x300 likewise): area
    averaging when shrinking, bilinear when enlarging; pixels outside the image read 0.

The line (`OnnxLiquidSegmenter.lines`)
    The probability map resized back onto the box (`paste_probability`), thresholded, kept
    inside the container's visible outline (its silhouette less those of nearer containers),
    reduced to its largest connected region, and its top boundary taken per column
    (`geolevel.baselines.masks.line_from_liquid_mask`).

The training target (`liquid_target`)
    The renderer writes no liquid-body mask (only ``mask_liquid_surface``, the interface), so
    the target is derived: the pixels of the container's visible mask on or below the
    ground-truth contact line, column by column over the line's x range.

Examples
--------
>>> crop_box(np.array([[10.0, 20.0], [30.0, 20.0], [30.0, 60.0]]), (100, 100), margin=0.1)
(8, 16, 33, 65)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, ShapeError
from ..onnx_session import cpu_session
from ..validate import as_array, as_image, as_instance, as_int, as_points, as_scalar, as_size

#: Growth of the crop box on each side, as a fraction of the silhouette's width and height:
#: room for the outline's polygonization and a pose error of a few pixels.
CROP_MARGIN = 0.08

#: Probability above which a pixel is liquid (the network's loss is balanced at 0.5).
THRESHOLD = 0.5

#: Largest crop box side, as a multiple of the image's side: the box is resized to ``S``, so the
#: image would fill under a quarter of the network's input; it also bounds `crop_image`'s buffer.
MAX_BOX_SCALE = 4


def crop_box(outline, image_size, margin: float = CROP_MARGIN):
    """The crop of one container: its outline's bounding box grown by ``margin``, in whole pixels.

    Parameters
    ----------
    outline : (M, 2) float64 array
        The container's outline in image pixels (`geolevel.projection.silhouette_polygon`).
    image_size : (int, int)
        ``(width, height)`` of the image.
    margin : float
        Growth on each side as a fraction of the outline's width and height.

    Returns
    -------
    (x0, y0, x1, y1) tuple of int or None
        Pixels ``x0 <= x < x1``, ``y0 <= y < y1``; may reach outside the image. None when the
        outline has fewer than 3 points, its box misses the image, or a side of the box is over
        `MAX_BOX_SCALE` times the image's (a container too near to crop).

    Examples
    --------
    >>> crop_box(np.zeros((0, 2)), (64, 48)) is None
    True
    >>> crop_box(np.array([[-5.0, -5.0], [10.0, 3.0], [2.0, 12.0]]), (64, 48), margin=0.0)
    (-5, -5, 11, 13)
    """
    xy = as_points("outline", outline, 2)
    margin = as_scalar("margin", margin, nonnegative=True)
    W, H = as_size("image_size", image_size)
    if len(xy) < 3:
        return None
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    grow = margin * (hi - lo)
    x0, y0 = np.floor(lo - grow).astype(int)
    x1, y1 = np.ceil(hi + grow).astype(int) + 1
    if x1 <= 0 or y1 <= 0 or x0 >= W or y0 >= H:
        return None
    if x1 - x0 > MAX_BOX_SCALE * W or y1 - y0 > MAX_BOX_SCALE * H:
        return None
    return int(x0), int(y0), int(x1), int(y1)


def crop_image(image, box, size: int) -> np.ndarray:
    """The ``box`` of ``image`` resized to ``(size, size, 3)`` float32 RGB in 0..1 (outside reads 0).

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        uint8, uint16 or float in 0..1; a grey image is repeated over the three channels.
    box : (x0, y0, x1, y1) ints
        From `crop_box`: integers (a float box is refused, not rounded), ``x1 > x0``,
        ``y1 > y0``, each side at most `MAX_BOX_SCALE` times the image's.
    size : int
        The network's input side ``S``.

    Raises
    ------
    DTypeError, ShapeError, InputError
        ``image`` is no image (`geolevel.validate.as_image`), or ``box`` breaks the above.

    Examples
    --------
    >>> img = np.full((4, 6, 3), 255, np.uint8)
    >>> crop = crop_image(img, (4, 0, 8, 4), 4)
    >>> crop.shape, float(crop[:, :2].max()), float(crop[:, 2:].max())
    ((4, 4, 3), 1.0, 0.0)
    """
    import cv2

    img = as_image("image", image)
    size = as_int("size", size, minimum=1)
    H, W = img.shape[:2]
    x0, y0, x1, y1 = _box(box, (W, H))
    scale = {np.dtype(np.uint8): 1 / 255, np.dtype(np.uint16): 1 / 65535}.get(img.dtype, 1.0)
    roi = np.zeros((y1 - y0, x1 - x0, 3), np.float32)
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
    if cx1 > cx0 and cy1 > cy0:
        part = img[cy0:cy1, cx0:cx1].astype(np.float32) * np.float32(scale)
        roi[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0] = part[..., None] if part.ndim == 2 else part
    shrink = roi.shape[0] > size or roi.shape[1] > size
    return cv2.resize(roi, (size, size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def paste_probability(prob, box, image_size) -> np.ndarray:
    """An ``(S, S)`` map of a crop resized back onto its ``box``: ``(H, W)`` float32, 0 outside it.

    ``image_size`` is ``(width, height)``; ``box`` is checked as by `crop_image`.

    Examples
    --------
    >>> out = paste_probability(np.ones((8, 8), np.float32), (-2, 1, 3, 4), (6, 5))
    >>> out.shape, int(out.sum())
    ((5, 6), 9)
    """
    p = as_array("prob", prob, "an (S, S) float array").astype(np.float32)
    if p.ndim != 2:
        raise ShapeError(f"`prob` must be an (S, S) array, got shape {p.shape}")
    W, H = as_size("image_size", image_size)
    out = np.zeros((H, W), np.float32)
    x0, y0, x1, y1 = _box(box, (W, H))
    part, (cx0, cy0, cx1, cy1) = _box_map(p, (x0, y0, x1, y1), (W, H))
    if part is not None:
        out[cy0:cy1, cx0:cx1] = part
    return out


def _box(box, image_size):
    """``box`` as four ints with x1 > x0, y1 > y0, no side over `MAX_BOX_SCALE` times the image's."""
    if isinstance(box, (str, bytes)) or not hasattr(box, "__len__") or len(box) != 4:
        raise ShapeError(f"`box` must be (x0, y0, x1, y1), got {box!r}")
    x0, y0, x1, y1 = (as_int(f"box[{i}]", v) for i, v in enumerate(box))
    if x1 <= x0 or y1 <= y0:
        raise InputError(f"`box` must have x1 > x0 and y1 > y0, got {(x0, y0, x1, y1)}")
    W, H = image_size
    if x1 - x0 > MAX_BOX_SCALE * W or y1 - y0 > MAX_BOX_SCALE * H:
        raise InputError(f"`box` must be at most {MAX_BOX_SCALE} times the {W}x{H} image on each side, "
                         f"got {x1 - x0}x{y1 - y0}")
    return x0, y0, x1, y1


def _box_map(p, box, image_size):
    """The map resized onto the box and clipped to the image, with the clipped box."""
    import cv2

    x0, y0, x1, y1 = box
    W, H = image_size
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
    if cx1 <= cx0 or cy1 <= cy0:
        return None, (cx0, cy0, cx1, cy1)
    full = cv2.resize(p, (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR)
    return full[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0], (cx0, cy0, cx1, cy1)


def liquid_target(visible_mask, contact_line) -> np.ndarray:
    """The training target: pixels of the visible container on or below its contact line.

    Parameters
    ----------
    visible_mask : (H, W) bool array
        The container's visible silhouette (``mask_visib``).
    contact_line : (N, 2) float64 array
        The ground-truth contact line in image pixels; fewer than 2 points give no liquid.

    Returns
    -------
    (H, W) bool array
        Per column ``x`` over the line's x range, the visible pixels with ``y >= line(x)``
        (linear between the line's points, sorted by x).

    Examples
    --------
    >>> vis = np.zeros((6, 5), bool); vis[1:, 1:4] = True
    >>> liquid_target(vis, np.array([[1.0, 3.0], [3.0, 3.0]])).sum(axis=0).tolist()
    [0, 3, 3, 3, 0]
    """
    vis = np.asarray(visible_mask, dtype=bool)
    if vis.ndim != 2:
        raise ShapeError(f"`visible_mask` must be an (H, W) array, got shape {vis.shape}")
    line = as_points("contact_line", contact_line, 2)
    out = np.zeros_like(vis)
    if len(line) < 2:
        return out
    line = line[np.argsort(line[:, 0], kind="stable")]
    H, W = vis.shape
    xs = np.arange(max(0, int(np.ceil(line[0, 0]))), min(W, int(np.floor(line[-1, 0])) + 1))
    if len(xs) == 0:
        return out
    y_line = np.interp(xs, line[:, 0], line[:, 1])
    below = np.arange(H)[:, None] >= np.ceil(y_line - 0.5)[None, :]
    out[:, xs] = below & vis[:, xs]
    return out


def _largest_region(mask):
    import cv2

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 2:
        return mask
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == best


class OnnxLiquidSegmenter:
    """Liquid masks and contact lines of posed containers by an ONNX network (module docstring).

    Parameters
    ----------
    path : str or Path
        The ``.onnx`` file.
    threshold : float
        Probability above which a pixel is liquid.
    margin : float
        Crop growth (`crop_box`); must be the one the network was trained with.
    threads : int
        onnxruntime's intra-op threads (1: one core; 0: its choice).

    Attributes
    ----------
    size : int
        The network's input side ``S``.

    Raises
    ------
    OptionalDependencyError
        onnxruntime is not installed (``pip install 'geolevel[onnx]'``).
    MissingFileError
        No file at ``path``.
    InputError, ShapeError
        A file onnxruntime cannot load, or a graph whose input breaks the contract.

    Examples
    --------
    >>> OnnxLiquidSegmenter("no/such/liquid.onnx")   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.MissingFileError: `path` must be an ONNX file, got no/such/liquid.onnx (no such file)
    """

    def __init__(self, path, *, threshold: float = THRESHOLD, margin: float = CROP_MARGIN, threads: int = 1):
        self.threshold = as_scalar("threshold", threshold)
        if not 0.0 < self.threshold < 1.0:
            raise InputError(f"`threshold` must be in (0, 1), got {threshold!r}")
        self.margin = as_scalar("margin", margin, nonnegative=True)
        self.path = Path(path)
        self._session, inp = cpu_session(self.path, threads)
        shape = tuple(inp.shape)
        shown = tuple(d if isinstance(d, int) else "?" for d in shape)
        if inp.type != "tensor(float)":
            raise InputError(f"`path` {self.path}: the input '{inp.name}' must be float32 (tensor(float)), got {inp.type}")
        if len(shape) != 4 or shape[1] != 3 or not isinstance(shape[2], int) or shape[2] != shape[3]:
            raise ShapeError(f"`path` {self.path}: the input '{inp.name}' must be (N, 3, S, S) with a fixed S, got {shown}")
        self._batch = shape[0] if isinstance(shape[0], int) else None
        self.size = int(shape[2])
        self._input_name = inp.name
        self._output_name = self._session.get_outputs()[0].name

    def __repr__(self) -> str:
        return f"OnnxLiquidSegmenter({str(self.path)!r}, size={self.size}, threshold={self.threshold}, margin={self.margin})"

    def probabilities(self, crops) -> np.ndarray:
        """The network on ``(N, S, S, 3)`` float32 crops (`crop_image`): ``(N, S, S)`` probabilities.

        Raises
        ------
        ShapeError, InputError
            Crops of another shape or non-finite; an output of the wrong shape, non-finite or
            outside [0, 1] (logits: the graph lacks its sigmoid), naming the file and output.

        Examples
        --------
        A graph whose "probability" is the crop's red channel:

        >>> import onnx, tempfile, os
        >>> from onnx import TensorProto, helper, numpy_helper
        >>> x = helper.make_tensor_value_info("crops", TensorProto.FLOAT, ["n", 3, 16, 16])
        >>> y = helper.make_tensor_value_info("prob", TensorProto.FLOAT, ["n", 1, 16, 16])
        >>> ends = [numpy_helper.from_array(np.array([v], np.int64), k) for k, v in (("a", 0), ("b", 1), ("c", 1))]
        >>> graph = helper.make_graph([helper.make_node("Slice", ["crops", "a", "b", "c"], ["prob"])], "red", [x], [y], ends)
        >>> path = os.path.join(tempfile.mkdtemp(), "red.onnx")
        >>> onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8), path)
        >>> seg = OnnxLiquidSegmenter(path)
        >>> crops = np.zeros((2, 16, 16, 3), np.float32); crops[1, 8:, :, 0] = 1.0
        >>> seg.probabilities(crops).sum(axis=(1, 2)).tolist()
        [0.0, 128.0]
        """
        x = as_array("crops", crops, f"an (N, {self.size}, {self.size}, 3) float array").astype(np.float32)
        if x.ndim != 4 or x.shape[1:] != (self.size, self.size, 3):
            raise ShapeError(f"`crops` must be an (N, {self.size}, {self.size}, 3) array, got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise InputError(f"`crops` must be finite, got {int(np.sum(~np.isfinite(x)))} non-finite values")
        if len(x) == 0:
            return np.zeros((0, self.size, self.size), np.float32)
        x = np.ascontiguousarray(x.transpose(0, 3, 1, 2))
        if self._batch is None:
            outs = [self._session.run([self._output_name], {self._input_name: x})[0]]
        else:
            outs = [self._session.run([self._output_name], {self._input_name: x[k:k + 1]})[0] for k in range(len(x))]
        y = np.concatenate(outs, axis=0)
        if y.shape != (len(x), 1, self.size, self.size):
            raise ShapeError(f"`path` {self.path}: the output must be (N, 1, {self.size}, {self.size}), got {y.shape}")
        out = f"`path` {self.path}: the output '{self._output_name}'"
        if not np.issubdtype(y.dtype, np.floating):
            raise InputError(f"{out} must be float, got {y.dtype}")
        if not np.all(np.isfinite(y)):
            raise InputError(f"{out} has {int(np.sum(~np.isfinite(y)))} non-finite values")
        if not (y.min() >= 0.0 and y.max() <= 1.0):
            raise InputError(f"{out} must be probabilities in [0, 1] (a sigmoid in the graph), got {y.min():g}..{y.max():g}")
        return y[:, 0].astype(np.float32)

    def lines(self, image, camera, placements) -> list[np.ndarray]:
        """Contact lines of the posed containers of one image, in placement order.

        Parameters
        ----------
        image : (H, W, 3) array
            RGB, uint8, uint16 or float in 0..1, of ``camera``'s size.
        camera : Camera
        placements : sequence of (Container, camera_from_container)

        Returns
        -------
        list of (N, 2) float64 arrays
            Per container, one point per image column, left to right; ``(0, 2)`` when the
            network sees no liquid in it (or it is outside the image, or too near to crop:
            `crop_box`).

        Raises
        ------
        DTypeError, ShapeError, InputError
            ``camera`` is not a Camera, ``image`` is no image of its size, a placement is not a
            ``(Container, rigid (4, 4) pose)`` pair (`geolevel.container.check_placements`).

        Examples
        --------
        A graph that calls red liquid, and a beaker painted red below row 300:

        >>> import cv2, onnx, tempfile, os
        >>> from onnx import TensorProto, helper, numpy_helper
        >>> from geolevel import Camera
        >>> from geolevel.container import cylinder
        >>> from geolevel.projection import silhouette_polygon
        >>> from geolevel.transforms import invert, look_at
        >>> x = helper.make_tensor_value_info("crops", TensorProto.FLOAT, ["n", 3, 64, 64])
        >>> y = helper.make_tensor_value_info("prob", TensorProto.FLOAT, ["n", 1, 64, 64])
        >>> ends = [numpy_helper.from_array(np.array([v], np.int64), k) for k, v in (("a", 0), ("b", 1), ("c", 1))]
        >>> graph = helper.make_graph([helper.make_node("Slice", ["crops", "a", "b", "c"], ["prob"])], "red", [x], [y], ends)
        >>> path = os.path.join(tempfile.mkdtemp(), "red.onnx")
        >>> onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8), path)
        >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
        >>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
        >>> T = invert(look_at([0, -0.4, 0.25], [0, 0, 0.04]))
        >>> image = np.zeros((480, 640, 3), np.uint8)
        >>> _ = cv2.fillPoly(image, [np.round(silhouette_polygon(cam, T, beaker)).astype(np.int32)], (255, 0, 0))
        >>> image[:300] = 0
        >>> (line,) = OnnxLiquidSegmenter(path).lines(image, cam, [(beaker, T)])
        >>> float(np.median(line[:, 1]))
        300.0
        """
        import cv2

        from ..camera import Camera
        from ..container import check_placements
        from ..estimate.api import outlines_by_depth
        from ..projection import silhouette_polygon
        from .masks import line_from_liquid_mask

        as_instance("camera", camera, Camera, "geolevel Camera")
        img = as_image("image", image)
        if img.shape[:2] != (camera.height, camera.width):
            raise ShapeError(f"`image` must be {camera.height}x{camera.width} (the camera's), got {img.shape[:2]}")
        placements = check_placements(placements)
        size = (camera.width, camera.height)
        outlines = [silhouette_polygon(camera, T, c) for c, T in placements]
        occluders = [occ for occ, _ in outlines_by_depth(camera, placements)]
        boxes = [crop_box(o, size, self.margin) for o in outlines]
        todo = [k for k, b in enumerate(boxes) if b is not None]
        probs = self.probabilities(np.stack([crop_image(img, boxes[k], self.size) for k in todo]) if todo
                                   else np.zeros((0, self.size, self.size, 3), np.float32))
        out = [np.zeros((0, 2)) for _ in placements]
        for k, prob in zip(todo, probs):
            part, (cx0, cy0, cx1, cy1) = _box_map(prob, boxes[k], size)
            if part is None:
                continue
            shape = (cy1 - cy0, cx1 - cx0)

            def fill(poly, shape=shape, origin=(cx0, cy0)):
                m = np.zeros(shape, np.uint8)
                pts = np.round((np.asarray(poly) - origin) * 16).astype(np.int32).reshape(-1, 1, 2)
                cv2.fillPoly(m, [pts], 1, lineType=cv2.LINE_8, shift=4)
                return m.astype(bool)

            inside = fill(outlines[k])
            for occ in occluders[k]:
                if len(occ) >= 3:
                    inside &= ~fill(occ)
            liquid = (part > self.threshold) & inside
            if not liquid.any():
                continue
            line = line_from_liquid_mask(_largest_region(liquid))
            out[k] = line + [cx0, cy0]
        return out


def predict_lines(segmenter: OnnxLiquidSegmenter, dataset, split: str) -> dict:
    """The segmenter's lines for every instance of a split, as `score_lines` takes them.

    Ground-truth poses place the containers (as `score_lines` levels them); no mask or box of
    the ground truth is read.

    Returns
    -------
    dict of (scene, im_id, gt_idx) to (N, 2) array or None
        None where the network saw no liquid (fewer than 4 columns).

    Examples
    --------
    >>> import geolevel
    >>> from geolevel.dataset import Dataset
    >>> fixtures = Path(geolevel.__file__).resolve().parents[1] / "data" / "fixtures"
    >>> class Nothing:                      # a segmenter that never sees liquid
    ...     def lines(self, image, camera, placements):
    ...         return [np.zeros((0, 2)) for _ in placements]
    >>> lines = predict_lines(Nothing(), Dataset(fixtures), "val")
    >>> len(lines) > 0, set(lines.values())
    (True, {None})
    """
    out = {}
    for frame in dataset.frames(split):
        insts = list(frame.instances)
        got = segmenter.lines(frame.rgb, frame.camera, [(i.container, i.camera_from_container) for i in insts])
        for inst, line in zip(insts, got):
            if inst.truth is not None:
                out[(frame.scene, frame.im_id, inst.gt_idx)] = line if len(line) >= 4 else None
    return out


