"""A SPILL-style keypoint network run by onnxruntime (the ``onnx`` extra), behind `estimate_glass`'s interface.

The contract (SPILL's, `docs/formats.md`):

- the glass's box ``[x, y, w, h]`` is padded by 25 % of its width and height on each side and
  that region is resized to 256 x 256, aspect not kept; parts outside the image are black;
- the network takes ``(1, 3, 256, 256)`` float32, RGB in [0, 1], normalized by
  `OnnxKeypointOptions.mean` and ``std`` (ImageNet's by default), and returns ``(1, 5, Hm, Wm)``
  heatmaps, one per keypoint in the channel order `KEYPOINT_NAMES` (``bottom_front``,
  ``top_front``, ``top_left``, ``top_right``, ``fluid_level``); a heatmap smaller than the input
  (``Hm = 64``: stride 4) covers the same crop;
- each keypoint is the heatmap's argmax, refined to sub-pixel by a parabola through it and its
  two neighbours along each axis, then mapped back: heatmap cell to crop pixel, crop pixel to
  image pixel. The resize aligns pixel centres (OpenCV's ``resize``): image
  ``x = x0 + (u + 0.5) * (1.5 w / 256) - 0.5`` for crop column ``u``, ``x0 = x - 0.25 w``;
- a keypoint whose peak is below `OnnxKeypointOptions.min_peak` is missing (NaN). SPILL's
  fluid channel may hold two peaks (the front and the back of the liquid line); the front one,
  the lower in the image of the two highest separated peaks, is kept.

onnxruntime is imported when a model is made; without it that raises an ImportError naming
the ``onnx`` extra.

Examples
--------
>>> crop_affine([100.0, 50.0, 40.0, 80.0]).round(4).tolist()     # 60 x 120 px padded region to 256 x 256
[[4.2667, 0.0, -382.3667], [0.0, 2.1333, -63.4333]]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DTypeError, InputError, ShapeError
from ..onnx_session import cpu_session
from ..validate import as_array, as_image, as_int, as_matrix, as_options, as_scalar, unit_float
from .evidence import GlassEvidence

#: SPILL's crop: the network's input side (px) and the padding on each side (share of the box).
CROP_SIZE = 256
PAD = 0.25


@dataclass(frozen=True)
class OnnxKeypointOptions:
    """Settings of `OnnxKeypointModel`.

    Attributes
    ----------
    mean, std : (float, float, float)
        Per-channel normalization of RGB in [0, 1]: ImageNet's, which the usual backbones expect.
    min_peak : float
        Smallest heatmap peak for a keypoint to count as present (0.1; >= 0).
    threads : int
        onnxruntime's intra-op threads (1: one core; 0: its choice).
    """

    mean: tuple = (0.485, 0.456, 0.406)
    std: tuple = (0.229, 0.224, 0.225)
    min_peak: float = 0.1
    threads: int = 1

    def __post_init__(self):
        for name in ("mean", "std"):
            raw = getattr(self, name)
            if isinstance(raw, (str, bytes)) or not (isinstance(raw, Sequence) or (isinstance(raw, np.ndarray) and raw.ndim == 1)):
                raise DTypeError(f"`{name}` must be 3 finite numbers (R, G, B), got {raw!r}")
            if len(raw) != 3:
                raise ShapeError(f"`{name}` must be 3 finite numbers (R, G, B), got {len(raw)}: {raw!r}")
            v = tuple(as_scalar(f"{name}[{i}]", x) for i, x in enumerate(raw))
            object.__setattr__(self, name, v)
        if min(self.std) <= 0:
            raise InputError(f"`std` must be positive, got {self.std}")
        object.__setattr__(self, "min_peak", as_scalar("min_peak", self.min_peak, nonnegative=True))
        object.__setattr__(self, "threads", as_int("threads", self.threads, minimum=0))


def crop_affine(bbox) -> np.ndarray:
    """``(2, 3)`` affine from image pixels to SPILL's 256 x 256 crop pixels of the padded box.

    Examples
    --------
    >>> box = [10.0, 20.0, 64.0, 128.0]
    >>> (crop_affine(box) @ [10 + 32 - 0.5, 20 + 64 - 0.5, 1]).round(9).tolist()      # the box's centre: the crop's
    [127.5, 127.5]
    >>> uncrop([127.5, 127.5], box).round(9).tolist()
    [41.5, 83.5]
    """
    x, y, w, h = as_matrix("bbox", bbox, (4,))
    if not (w > 0 and h > 0):
        raise InputError(f"`bbox` must have positive width and height, got {[x, y, w, h]}")
    sx, sy = CROP_SIZE / ((1 + 2 * PAD) * w), CROP_SIZE / ((1 + 2 * PAD) * h)
    x0, y0 = x - PAD * w, y - PAD * h
    # Pixel centres aligned: u + 0.5 = sx (x - x0 + 0.5).
    return np.array([[sx, 0.0, sx * (0.5 - x0) - 0.5], [0.0, sy, sy * (0.5 - y0) - 0.5]])


def uncrop(xy_in_crop, bbox) -> np.ndarray:
    """Crop pixels ``(..., 2)`` back to image pixels (the inverse of `crop_affine`)."""
    A = crop_affine(bbox)
    p = np.asarray(xy_in_crop, dtype=np.float64)
    return (p - A[:, 2]) / np.array([A[0, 0], A[1, 1]])


def _refine(hm, i, j):
    """Sub-pixel offsets ``(dy, dx)`` of a peak by a parabola through it and its neighbours, within half a cell."""

    def par(a, b, c):
        den = a - 2 * b + c
        return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den < 0 else 0.0

    H, W = hm.shape
    dy = par(hm[i - 1, j], hm[i, j], hm[i + 1, j]) if 0 < i < H - 1 else 0.0
    dx = par(hm[i, j - 1], hm[i, j], hm[i, j + 1]) if 0 < j < W - 1 else 0.0
    return dy, dx


def decode_heatmaps(heatmaps, bbox, min_peak: float = OnnxKeypointOptions.min_peak):
    """Keypoints ``(5, 2)`` (image pixels, NaN missing) and peaks ``(5,)`` from ``(5, Hm, Wm)`` heatmaps.

    Raises
    ------
    ShapeError
        ``heatmaps`` is not ``(5, Hm, Wm)`` with ``Hm, Wm >= 1``.
    InputError
        ``heatmaps`` holds a NaN or an infinity, or ``min_peak`` is negative.

    Examples
    --------
    >>> hm = np.zeros((5, 64, 64)); hm[:, 32, 16] = 1.0
    >>> kp, peak = decode_heatmaps(hm, [0.0, 0.0, 256.0 / 1.5, 256.0 / 1.5])
    >>> kp[0].round(3).tolist(), float(peak[0])
    ([22.833, 86.833], 1.0)
    >>> decode_heatmaps(np.zeros((5, 0, 0)), [0.0, 0.0, 10.0, 10.0])
    Traceback (most recent call last):
    ...
    geolevel.errors.ShapeError: `heatmaps` must be (5, Hm, Wm) with Hm, Wm >= 1, got (5, 0, 0)
    """
    hm = as_array("heatmaps", heatmaps, "a (5, Hm, Wm) float array").astype(np.float64)
    if hm.ndim != 3 or hm.shape[0] != 5 or 0 in hm.shape:
        raise ShapeError(f"`heatmaps` must be (5, Hm, Wm) with Hm, Wm >= 1, got {hm.shape}")
    if not np.all(np.isfinite(hm)):
        raise InputError(f"`heatmaps` must be finite, got {int(np.sum(~np.isfinite(hm)))} NaN or infinite values")
    min_peak = as_scalar("min_peak", min_peak, nonnegative=True)
    _, H, W = hm.shape
    kp = np.full((5, 2), np.nan)
    peaks = np.zeros(5)
    for c in range(5):
        m = hm[c]
        k = int(np.argmax(m))
        i, j = divmod(k, W)
        if c == 4:
            # The liquid line's front and back: of the two highest separated peaks, the lower one in the image.
            far = np.ones_like(m, dtype=bool)
            r = max(2, H // 16)
            far[max(0, i - r):i + r + 1, max(0, j - r):j + r + 1] = False
            if far.any():
                k2 = int(np.argmax(np.where(far, m, -np.inf)))
                i2, j2 = divmod(k2, W)
                if m[i2, j2] >= 0.5 * m[i, j] and m[i2, j2] >= min_peak and i2 > i:
                    i, j = i2, j2
        peaks[c] = m[i, j]
        if m[i, j] < min_peak:
            continue
        dy, dx = _refine(m, i, j)
        # Heatmap cell centre to crop pixel: cells are (CROP_SIZE / W) crop pixels wide.
        u = (j + dx + 0.5) * (CROP_SIZE / W) - 0.5
        v = (i + dy + 0.5) * (CROP_SIZE / H) - 0.5
        kp[c] = uncrop([u, v], bbox)
    return kp, peaks


class OnnxKeypointModel:
    """SPILL's five keypoints by an ONNX heatmap network (module docstring's contract).

    Parameters
    ----------
    path : str or Path
        The ``.onnx`` file: input ``(1, 3, 256, 256)`` float32, first output ``(1, 5, Hm, Wm)``.
    options : OnnxKeypointOptions, optional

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
    >>> OnnxKeypointModel("no/such/keypoints.onnx")   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.MissingFileError: `path` must be an ONNX file, got no/such/keypoints.onnx (no such file)
    """

    def __init__(self, path, options: OnnxKeypointOptions | None = None):
        self.options = as_options("options", options, OnnxKeypointOptions)
        self.path = Path(path)
        self._session, inp = cpu_session(self.path, self.options.threads)
        shape = tuple(inp.shape)
        if len(shape) != 4 or tuple(shape[1:]) != (3, CROP_SIZE, CROP_SIZE):
            raise ShapeError(f"`path` {self.path}: the input must be (1, 3, {CROP_SIZE}, {CROP_SIZE}), got {shape}")
        self._input_name = inp.name
        self._output_name = self._session.get_outputs()[0].name

    def crop(self, image, bbox) -> np.ndarray:
        """The network's input ``(1, 3, 256, 256)`` float32 for the glass in ``bbox``."""
        import cv2

        img = as_image("image", image)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        c = cv2.warpAffine(unit_float(img), crop_affine(bbox), (CROP_SIZE, CROP_SIZE), flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        c = (c - np.array(self.options.mean, np.float32)) / np.array(self.options.std, np.float32)
        return np.ascontiguousarray(c.transpose(2, 0, 1)[None], dtype=np.float32)

    def heatmaps(self, image, bbox) -> np.ndarray:
        """The network's five heatmaps ``(5, Hm, Wm)`` for the glass in ``bbox``."""
        out = self._session.run(None, {self._input_name: self.crop(image, bbox)})[0]
        out = np.asarray(out)
        where = f"`path` {self.path}: the output `{self._output_name}`"
        if out.ndim != 4 or out.shape[:2] != (1, 5) or 0 in out.shape:
            raise ShapeError(f"{where} must be (1, 5, Hm, Wm) heatmaps with Hm, Wm >= 1, got {out.shape}")
        if not np.all(np.isfinite(out)):
            raise InputError(f"{where} must be finite heatmaps, got {int(np.sum(~np.isfinite(out)))} NaN or infinite values")
        return out[0]

    def predict(self, image, bbox) -> GlassEvidence:
        """The five keypoints of the glass in ``bbox`` (``[x, y, w, h]``), as `GlassEvidence`.

        ``score`` is the mean of the four glass keypoints' peaks, clipped to [0, 1]; no outline
        points (the network gives keypoints only). The box must be 5x5 px at least and overlap
        the image by as much, as `detect_keypoints` requires.
        """
        from .keypoints import check_box

        img = as_image("image", image)
        b = check_box(bbox, img)
        kp, peaks = decode_heatmaps(self.heatmaps(img, b), b, self.options.min_peak)
        return GlassEvidence(kp, bbox=b, score=float(np.clip(peaks[:4].mean(), 0.0, 1.0)))
