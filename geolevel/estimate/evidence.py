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

from dataclasses import dataclass

import numpy as np

from ..validate import unit_float

#: Lightness z-score above which a pixel is a specular highlight and is clipped.
HIGHLIGHT_Z = 2.5
#: Exponent p of the orientation agreement: a gradient at angle theta to the curve normal
#: counts as |g| |cos theta|^p.
ORIENTATION_POWER = 2

#: Pixel stride of the robust statistics of the rectification.
STATS_STRIDE = 3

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
    jxx, jxy, jyy : (h, w) float32 arrays
        Structure tensor of the channel gradients.
    lab : (h, w, 3) float32 array or None
        The crop in CIELAB, unnormalised (L 0-100): absolute colour differences (Delta E).
        Always set by `evidence`; None only in an `Evidence` made by hand.
    """

    origin: np.ndarray
    channels: np.ndarray
    jxx: np.ndarray
    jxy: np.ndarray
    jyy: np.ndarray
    lab: np.ndarray | None = None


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
    # Robust statistics on every STATS_STRIDE-th pixel: the same to well under 1 % of the MAD.
    sub = lab[::STATS_STRIDE, ::STATS_STRIDE]
    msub = mask[::STATS_STRIDE, ::STATS_STRIDE]
    sel = sub[msub] if np.count_nonzero(msub) >= 16 else lab.reshape(-1, 3)
    med = np.median(sel, axis=0)
    mad = np.median(np.abs(sel - med), axis=0) * 1.4826
    # Floors: a flat channel (no tint: a and b of clear water) must not be blown up to noise.
    floor = np.array([2.0, 1.5, 1.5], dtype=np.float32)
    z = (lab - med) / np.maximum(mad, floor)
    z[..., 0] = np.minimum(z[..., 0], HIGHLIGHT_Z)
    return z.astype(np.float32)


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
    # Channel by channel on contiguous planes: a sum over a trailing axis of 3 is slow.
    gxs, gys = (cv2.split(gx), cv2.split(gy)) if gx.ndim == 3 else ([gx], [gy])
    tensor = [sum(u * v for u, v in zip(a, b)) for a, b in ((gxs, gxs), (gxs, gys), (gys, gys))]
    return Evidence(np.array([x0, y0]), ch, *tensor, lab=lab)


def sample(img: np.ndarray, xy_crop: np.ndarray) -> np.ndarray:
    """Bilinear samples of an ``(h, w)`` or ``(h, w, C)`` image at ``(..., 2)`` crop pixels (0 outside)."""
    import cv2

    shape = xy_crop.shape[:-1]
    m = np.ascontiguousarray(xy_crop.reshape(1, -1, 2).astype(np.float32))
    out = cv2.remap(img, m[..., 0], m[..., 1], interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out.reshape(shape + img.shape[2:])


def oriented_response(ev: Evidence, xy_crop: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Gradient strength across unit image ``normals`` ``(..., 2)`` at crop points."""
    jxx, jxy, jyy = sample(ev.jxx, xy_crop), sample(ev.jxy, xy_crop), sample(ev.jyy, xy_crop)
    nx, ny = normals[..., 0], normals[..., 1]
    along = np.maximum(nx * nx * jxx + 2 * nx * ny * jxy + ny * ny * jyy, 0.0)
    if ORIENTATION_POWER == 1:
        return np.sqrt(along)
    # |g| cos^p: gradients across the curve count fully, texture at other angles much less.
    total = np.maximum(jxx + jyy, 1e-12)
    return np.sqrt(total) * (along / total) ** (ORIENTATION_POWER / 2.0)
