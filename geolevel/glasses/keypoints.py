"""The five SPILL keypoints and the outline evidence of a glass, by image analysis inside its box.

`detect_keypoints` works in the glass's box (user-given or from a detector, ``[x, y, w, h]``)
on the gradient of the grey image:

1. the side edges: per row, the strongest horizontal gradient near each side of the box, then
   a RANSAC line (`geolevel.fitting.LineModel`) per side; a stemmed glass shows side lines that
   converge far below the rim (its bowl narrows into the stem) and is reported as such;
2. the rim ellipse: centred between the side lines at the box's top, semi-major axis half the
   width there, its back point on the box's top; its semi-minor axis is the one whose front
   arc has the most gradient across it (a 1-D search), then its points are snapped to the
   strongest edge along their normals;
3. the base: the centre of the vertical gradient along the box's bottom rows, the base
   ellipse's lowest arc (``bottom_front``);
4. the liquid line: the front arc, interpolated between base and rim, with the most vertical
   gradient between them (``fluid_level``); none when no arc stands out.

`OnnxKeypointModel` (`geolevel.glasses.onnx_keypoints`) returns the same `GlassEvidence` from
a network with SPILL's contract.

Examples
--------
>>> import numpy as np
>>> img = np.full((120, 100, 3), 200, np.uint8)
>>> ev = detect_keypoints(img, [10, 10, 60, 90])
>>> ev.score, bool(np.isnan(ev.keypoints).all())
(0.0, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..fitting import LineModel, ransac
from ..validate import as_image, as_int, as_matrix, as_scalar
from .evidence import GlassEvidence


@dataclass(frozen=True)
class KeypointOptions:
    """Settings of `detect_keypoints`.

    Attributes
    ----------
    side_band : float
        Share of the box width searched for each side edge from the box's side (0.35: a tapered
        glass's base is inset by up to a quarter of its rim width).
    min_side_inliers : float
        Share of the rows whose side point must sit on the side line (0.3).
    stem_ratio : float
        A glass whose side lines, extended, are closer than this share of the rim width at the
        box's bottom is stemmed (0.25): a tumbler's base is more than half its rim.
    min_liquid_snr : float
        The liquid arc's gradient over the median of the candidates' (2.0); below it: no liquid seen.
    rng : int
        Seed of the RANSACs (0): the same image gives the same keypoints.
    """

    side_band: float = 0.35
    min_side_inliers: float = 0.3
    stem_ratio: float = 0.25
    min_liquid_snr: float = 2.0
    rng: int = 0

    def __post_init__(self):
        for name in ("side_band", "min_side_inliers", "stem_ratio", "min_liquid_snr"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), positive=True))
        object.__setattr__(self, "rng", as_int("rng", self.rng, minimum=0))


def _grad(image):
    import cv2

    g = image.astype(np.float32)
    if g.ndim == 3:
        g = g @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    g = cv2.GaussianBlur(g, (0, 0), 1.2)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return gx, gy


def _sample(img, pts):
    """Bilinear samples of ``img`` at ``(N, 2)`` points; 0 outside."""
    import cv2

    n = len(pts)
    if n == 0:
        return np.zeros(0, np.float32)
    # remap takes maps of fewer than 32767 rows: lay the points out 1024 to a row.
    cols = min(n, 1024)
    rows = -(-n // cols)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:n], my[:n] = pts[:, 0], pts[:, 1]
    m = cv2.remap(img, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return m.reshape(-1)[:n]


def _ellipse(cx, cy, a, b, t):
    return np.stack([cx + a * np.cos(t), cy + b * np.sin(t)], axis=1)


def _arc_score(gy, gx, cx, cy, a, b, t):
    p = _ellipse(cx, cy, a, b, t)
    n = np.stack([b * np.cos(t), a * np.sin(t)], axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    return float(np.mean(np.abs(_sample(gx, p) * n[:, 0] + _sample(gy, p) * n[:, 1])))


def _snap(mag, pts, normals, reach=3.0):
    """Move each point along its normal to the strongest gradient within ``reach`` px (sub-pixel)."""
    offs = np.linspace(-reach, reach, int(4 * reach) + 1)
    cand = pts[:, None, :] + offs[None, :, None] * normals[:, None, :]
    vals = _sample(mag, cand.reshape(-1, 2)).reshape(len(pts), len(offs))
    k = np.clip(np.argmax(vals, axis=1), 1, len(offs) - 2)
    i = np.arange(len(pts))
    v0, v1, v2 = vals[i, k - 1], vals[i, k], vals[i, k + 1]
    den = v0 - 2 * v1 + v2
    frac = np.where(den < 0, 0.5 * (v0 - v2) / np.where(den < 0, den, -1), 0.0)
    off = offs[k] + np.clip(frac, -0.5, 0.5) * (offs[1] - offs[0])
    return pts + off[:, None] * normals


def detect_keypoints(image, bbox, options: KeypointOptions | None = None) -> GlassEvidence:
    """Keypoints and outline evidence of the glass in ``bbox`` (``[x, y, w, h]``, pixels).

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
    bbox : (4,) array
        The glass's box; the silhouette should touch its sides, top and bottom.
    options : KeypointOptions, optional

    Returns
    -------
    GlassEvidence
        ``score`` 0 and no keypoints when no glass-like outline is in the box; a stemmed glass
        has ``score`` 0 and ``diagnostics``-free NaN keypoints too (see `is_stemmed`).

    Examples
    --------
    >>> import numpy as np
    >>> img = np.full((200, 200), 40, np.uint8)
    >>> img[40:170, 60:141] = 200                                 # a bright cylinder-ish block
    >>> ev = detect_keypoints(img, [60, 40, 81, 130])
    >>> bool(np.isfinite(ev.keypoints[:4]).all()), bool(abs(ev.keypoints[2, 0] - 60) < 2)
    (True, True)
    """
    opt = options or KeypointOptions()
    img = as_image("image", image)
    b = as_matrix("bbox", bbox, (4,))
    if not (b[2] > 4 and b[3] > 4):
        raise InputError(f"`bbox` must be at least 5x5 px, got {b.tolist()}")
    gx, gy = _grad(img)
    mag = np.hypot(gx, gy)
    x0, y0, w, h = b
    nothing = GlassEvidence(np.full((5, 2), np.nan), bbox=b, score=0.0)
    rows = np.arange(np.ceil(y0 + 0.15 * h), np.floor(y0 + 0.95 * h))
    band = max(2.0, opt.side_band * w)
    lines = []
    side_pts = []
    for sign, edge in ((1, x0), (-1, x0 + w - 1)):
        xs = edge + sign * np.arange(0, band)
        X, Y = np.meshgrid(xs, rows)
        vals = _sample(np.abs(gx), np.stack([X.ravel(), Y.ravel()], 1)).reshape(X.shape)
        if vals.max() <= 1e-3:
            return nothing
        # The silhouette is the outermost strong edge of each row (refraction draws more inside).
        peak = vals.max(axis=1, keepdims=True)
        first = np.argmax(vals >= 0.5 * peak, axis=1)
        pts = np.stack([xs[first], rows], axis=1).astype(float)
        strong = peak[:, 0] > 0.25 * np.median(peak) + 1e-6
        model, inl = ransac(pts[strong], LineModel, min_samples=2, residual_threshold=2.5, max_trials=80, rng=opt.rng)
        if not model or inl.sum() < opt.min_side_inliers * len(rows):
            return nothing
        good = pts[strong][inl]
        good = _snap(mag, good, np.tile([[1.0, 0.0]], (len(good), 1)), 1.5)
        model = LineModel.from_estimate(good)
        lines.append(model)
        side_pts.append(good)

    def x_at(line, y):
        n, c = line.normal, line.offset
        return (c - n[1] * y) / n[0] if abs(n[0]) > 1e-9 else np.nan

    top, bot = y0, y0 + h - 1
    xl_t, xr_t = x_at(lines[0], top), x_at(lines[1], top)
    xl_b, xr_b = x_at(lines[0], bot), x_at(lines[1], bot)
    if not (np.isfinite([xl_t, xr_t, xl_b, xr_b]).all() and xr_t - xl_t > 4):
        return nothing
    if (xr_b - xl_b) < opt.stem_ratio * (xr_t - xl_t):
        return GlassEvidence(np.full((5, 2), np.nan), bbox=b, score=0.0, side_points=np.concatenate(side_pts))
    # Rim ellipse: back point on the box's top, semi-major = half the width between the side lines there.
    a = 0.5 * (x0 + w - 1 - x0)
    cx = 0.5 * (x0 + x0 + w - 1)
    t_front = np.linspace(0.15 * np.pi, 0.85 * np.pi, 40)
    bs = np.linspace(0.04 * a, min(0.9 * a, 0.45 * h), 120)
    scores = [_arc_score(gy, gx, cx, top + bb, a, bb, t_front) for bb in bs]
    bb = float(bs[int(np.argmax(scores))])
    cy = top + bb
    t_all = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    rim = _ellipse(cx, cy, a, bb, t_all)
    nr = np.stack([bb * np.cos(t_all), a * np.sin(t_all)], 1)
    nr /= np.linalg.norm(nr, axis=1, keepdims=True)
    rim = _snap(mag, rim, nr, 2.0)
    tl = np.array([xl_t if abs(xl_t - x0) < 3 else x0, cy])
    tr = np.array([xr_t if abs(xr_t - (x0 + w - 1)) < 3 else x0 + w - 1, cy])
    tf = np.array([cx, cy + bb])
    # The base ellipse's lowest arc: the vertical gradient of the bottom rows, centred on its lowest point.
    xs_b = np.arange(np.ceil(x0), np.floor(x0 + w))
    Xb, Yb = np.meshgrid(xs_b, bot - np.arange(0, 4))
    wb = _sample(np.abs(gy), np.stack([Xb.ravel(), Yb.ravel()], 1)).reshape(Xb.shape).sum(axis=0)
    wb = np.where(wb >= 0.5 * wb.max(), wb, 0.0) if wb.max() > 0 else wb
    bf = np.array([float((xs_b * wb).sum() / wb.sum()) if wb.sum() > 0 else 0.5 * (xl_b + xr_b), bot])
    # Liquid line: arcs interpolated between the base (flat ellipse of the base width) and the rim.
    a_b = 0.5 * (xr_b - xl_b)
    b_b = bb * a_b / a * 1.15  # the base is seen a little more open than the rim (lower, nearer the eye level... below)
    fl = np.full(2, np.nan)
    liquid = np.zeros((0, 2))
    # Above the thick glass bottom, below the rim's own edges.
    ss = np.linspace(0.12, 0.9, 80)
    cands = []
    for s in ss:
        ca = a_b + s * (a - a_b)
        cb = b_b + s * (bb - b_b)
        front_y = bf[1] + s * (tf[1] - bf[1])
        cxs = bf[0] + s * (tf[0] - bf[0])
        cands.append(_arc_score(gy, gx, cxs, front_y - cb, ca, cb, np.linspace(0.25 * np.pi, 0.75 * np.pi, 24)))
    cands = np.array(cands)
    k = int(np.argmax(cands))
    if cands[k] > opt.min_liquid_snr * (np.median(cands) + 1e-6):
        s = ss[k]
        ca, cb = a_b + s * (a - a_b), b_b + s * (bb - b_b)
        cxs, front_y = bf[0] + s * (tf[0] - bf[0]), bf[1] + s * (tf[1] - bf[1])
        fl = np.array([cxs, front_y])
        tt = np.linspace(0.2 * np.pi, 0.8 * np.pi, 24)
        liquid = _ellipse(cxs, front_y - cb, ca, cb, tt)
        nl = np.stack([cb * np.cos(tt), ca * np.sin(tt)], 1)
        nl /= np.linalg.norm(nl, axis=1, keepdims=True)
        liquid = _snap(mag, liquid, nl, 2.0)
        fl = _snap(mag, fl[None], np.array([[0.0, 1.0]]), 2.0)[0]
    kp = np.stack([bf, tf, tl, tr, fl])
    return GlassEvidence(kp, rim_points=rim, side_points=np.concatenate(side_pts), liquid_points=liquid, bbox=b, score=1.0)


def is_stemmed(evidence: GlassEvidence) -> bool:
    """True when the keypoint stage found side lines but rejected the glass as stemmed.

    Examples
    --------
    >>> is_stemmed(GlassEvidence(np.full((5, 2), np.nan), score=0.0))
    False
    """
    return evidence.score == 0.0 and len(evidence.side_points) > 0 and not evidence.has_keypoint.any()
