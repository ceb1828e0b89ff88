"""Image evidence inside a container's region: colour rectification and oriented gradients.

Colour rectification is the classical counterpart of DTLD's colour rectification module: the
region is taken to CIELAB, each channel is normalised by its robust statistics inside the
container (median and MAD), and specular highlights (lightness far above the region's) are
clipped, so that the edge evidence does not depend on the liquid's tint, the exposure or glare.

Gradients are combined over channels into the 2x2 structure tensor, so that the response along
any direction ``n`` is ``sqrt(n^T J n)``: an edge counts in proportion to how well its normal
agrees with the normal of the projected contact curve.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ShapeError
from ..validate import unit_float

#: Lightness z-score above which a pixel is a specular highlight and is clipped.
HIGHLIGHT_Z = 2.5
#: Exponent p of the orientation agreement: a gradient at angle theta to the curve normal
#: counts as |g| |cos theta|^p.
ORIENTATION_POWER = 2

#: Pixel stride of the robust statistics of the rectification.
STATS_STRIDE = 3

#: Points per row of the sample maps given to OpenCV's remap (which needs fewer than 32767).
SAMPLE_ROW = 8192

#: Gaussian pre-smoothing (px) of the region before differentiation: suppresses sensor noise.
SMOOTH_SIGMA_PX = 1.0


@dataclass(frozen=True)
class Evidence:
    """Evidence images of a crop; sample them at crop coordinates ``xy - origin``.

    Attributes
    ----------
    origin : (2,) int array
        Pixel ``(x, y)`` of the crop's top-left pixel in the full image.
    channels : (h, w, C) float32 array
        Rectified (or plain) colour channels.
    tensor : (h, w, 3) float32 array
        Structure tensor ``(Jxx, Jxy, Jyy)`` of the channel gradients, one image so that a
        point set is sampled in one pass (`jxx`, `jxy`, `jyy` are its planes).
    lab : (h, w, 3) float32 array or None
        The crop in CIELAB, unnormalised (L 0-100): absolute colour differences (Delta E).
        Always set by `evidence`; None only in an `Evidence` made by hand.
    """

    origin: np.ndarray
    channels: np.ndarray
    tensor: np.ndarray
    lab: np.ndarray | None = None

    @property
    def jxx(self) -> np.ndarray:
        return self.tensor[..., 0]

    @property
    def jxy(self) -> np.ndarray:
        return self.tensor[..., 1]

    @property
    def jyy(self) -> np.ndarray:
        return self.tensor[..., 2]

    def masked(self, keep: np.ndarray) -> Evidence:
        """The same evidence with the tensor weighted by ``keep`` ``(h, w)`` (0 drops a pixel's edges)."""
        if keep.dtype == self.tensor.dtype == np.float32 and keep.shape == self.tensor.shape[:2]:
            import cv2

            # By OpenCV on a 3-channel keep: numpy broadcasts a trailing axis of 3 slowly.
            return replace(self, tensor=cv2.multiply(self.tensor, cv2.merge([keep, keep, keep])))
        return replace(self, tensor=self.tensor * keep[..., None])


def rectify(crop_rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Robustly normalised CIELAB channels ``(h, w, 3)`` float32 of a crop, highlights clipped.

    Examples
    --------
    >>> rgb = np.full((8, 8, 3), 120, np.uint8); rgb[4:] = 30
    >>> z = rectify(rgb, np.ones((8, 8), bool))
    >>> z.shape, bool(abs(z[:4, :, 0].mean() - z[4:, :, 0].mean()) > 1)
    ((8, 8, 3), True)
    """
    return _normalise(to_lab(crop_rgb), mask)


def to_lab(crop_rgb: np.ndarray) -> np.ndarray:
    """``(h, w, 3)`` float32 CIELAB (L in 0-100) of an RGB crop, uint8, uint16 or float in [0, 1].

    Examples
    --------
    >>> to_lab(np.full((1, 2, 3), 255, np.uint8))[0, 0].round(1).tolist()
    [100.0, 0.0, 0.0]
    """
    import cv2

    f = unit_float(crop_rgb)
    return cv2.cvtColor(f, cv2.COLOR_RGB2Lab)


def _normalise(lab: np.ndarray, mask: np.ndarray) -> np.ndarray:
    import cv2

    h, w = lab.shape[:2]
    if mask.shape != (h, w):
        raise ShapeError(f"`mask` must be the crop's ({h}, {w}), got {mask.shape}")
    # Robust statistics on every STATS_STRIDE-th pixel: the same to well under 1 % of the MAD.
    iy, ix = np.nonzero(mask[::STATS_STRIDE, ::STATS_STRIDE])
    if len(iy) >= 16:
        # Gathered by flat index as channel rows (3, K), for medians along contiguous memory:
        # a boolean index into a strided 3-channel view is several times slower.
        pix = (iy * w + ix) * STATS_STRIDE
        sel = np.take(lab.reshape(-1), pix * 3 + np.arange(3)[:, None])
    else:
        sel = np.ascontiguousarray(lab.reshape(-1, 3).T)
    med = median(sel)
    mad = median(np.abs(sel - med[:, None])) * 1.4826
    # Floors: a flat channel (no tint: a and b of clear water) must not be blown up to noise.
    scale = np.maximum(mad, np.array([2.0, 1.5, 1.5]))
    # z = (lab - med) / scale per channel, as one affine colour transform.
    z = cv2.transform(lab, np.hstack([np.diag(1.0 / scale), (-med / scale)[:, None]]))
    np.minimum(z[..., 0], HIGHLIGHT_Z, out=z[..., 0])
    return z


def median(a: np.ndarray):
    """``np.median(a, axis=-1)`` of a 1-D or 2-D array, the same to the bit, about twice as fast.

    `np.median` partitions at a third place, the end, to find NaN; this partitions at the middle
    only and looks for NaN apart. The middle values are the same, and np.mean of them, as
    `np.median` takes it, rounds alike.

    Examples
    --------
    >>> x = np.array([[3.0, 1.0, 2.0, 10.0], [5.0, np.nan, 1.0, 0.0]], np.float32)
    >>> median(x).tolist(), median(x[0, :3]).item()
    ([2.5, nan], 2.0)
    """
    n = a.shape[-1]
    if n == 0:
        return np.median(a, axis=-1)  # its warning and NaN
    h = n // 2
    part = np.partition(a, [h - 1, h] if n % 2 == 0 else [h], axis=-1)
    out = np.mean(part[..., h - 1:h + 1] if n % 2 == 0 else part[..., h:h + 1], axis=-1)
    if np.issubdtype(a.dtype, np.inexact):
        nan = np.isnan(a).any(axis=-1)
        if np.ndim(out) == 0:
            return out.dtype.type(np.nan) if nan else out
        out[nan] = np.nan
    return out


def plain(crop_rgb: np.ndarray) -> np.ndarray:
    """The crop's RGB as float32 channels, 10 x [0, 1] (rectification switched off)."""
    return unit_float(crop_rgb) * 10.0


def evidence(image: np.ndarray, box, mask: np.ndarray | None, rectified: bool = True) -> Evidence:
    """Evidence of ``image`` in ``box`` = (x0, y0, x1, y1); ``mask`` is the region in the crop."""
    import cv2

    x0, y0, x1, y1 = box
    crop = image[y0:y1, x0:x1]
    if crop.ndim == 2:
        crop = np.repeat(crop[..., None], 3, axis=2)
    if mask is None:
        mask = np.ones(crop.shape[:2], bool)
    lab = to_lab(crop)
    ch = _normalise(lab, mask) if rectified else plain(crop)
    ch = cv2.GaussianBlur(ch, (0, 0), SMOOTH_SIGMA_PX)
    gx = cv2.Sobel(ch, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(ch, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    tensor = cv2.merge([channel_sum(u * v) for u, v in ((gx, gx), (gx, gy), (gy, gy))])
    return Evidence(np.array([x0, y0]), ch, tensor, lab=lab)


def channel_sum(img: np.ndarray) -> np.ndarray:
    """``(h, w)`` float32 sum over the channels of an ``(h, w, C)`` float32 image, by OpenCV.

    numpy reduces a trailing axis of 3 an order of magnitude more slowly.

    Examples
    --------
    >>> channel_sum(np.ones((2, 3, 3), np.float32)).tolist()
    [[3.0, 3.0, 3.0], [3.0, 3.0, 3.0]]
    """
    import cv2

    return cv2.transform(img, np.ones((1, img.shape[2]), np.float32))


def sample(img: np.ndarray, xy_crop: np.ndarray) -> np.ndarray:
    """Bilinear samples of an ``(h, w)`` or ``(h, w, C)`` image at ``(..., 2)`` crop pixels (0 outside)."""
    import cv2

    shape = xy_crop.shape[:-1]
    flat = xy_crop.reshape(-1, 2)
    n = len(flat)
    if n == 0:
        return np.zeros(shape + img.shape[2:], dtype=img.dtype)
    # OpenCV's remap takes maps narrower than 32767: the points go in rows of SAMPLE_ROW (the
    # last one padded far outside), as one 2-channel map (x and y planes would be copied).
    rows = -(-n // SAMPLE_ROW)
    if rows == 1:
        m = flat.astype(np.float32, copy=False).reshape(1, n, 2)
    else:
        m = np.full((rows * SAMPLE_ROW, 2), -10.0, dtype=np.float32)
        m[:n] = flat
        m = m.reshape(rows, SAMPLE_ROW, 2)
    out = cv2.remap(img, m, None, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out.reshape((-1,) + img.shape[2:])[:n].reshape(shape + img.shape[2:])


def oriented_response(ev: Evidence, xy_crop: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Gradient strength across unit image ``normals`` ``(..., 2)`` at crop points."""
    j = sample(ev.tensor, xy_crop)
    jxx, jxy, jyy = j[..., 0], j[..., 1], j[..., 2]
    nx, ny = normals[..., 0], normals[..., 1]
    along = np.maximum(nx * nx * jxx + 2 * nx * ny * jxy + ny * ny * jyy, 0.0)
    if ORIENTATION_POWER == 1:
        return np.sqrt(along)
    # |g| cos^p: gradients across the curve count fully, texture at other angles much less.
    total = np.maximum(jxx + jyy, 1e-12)
    return np.sqrt(total) * (along / total) ** (ORIENTATION_POWER / 2.0)
