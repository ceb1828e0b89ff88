"""The five SPILL keypoints and the outline evidence of a glass, by image analysis inside its box.

`detect_keypoints` works in the glass's box (user-given or from a detector, ``[x, y, w, h]``;
the silhouette should touch its sides, top and bottom) on the gradient of the grey image of the
box (a few pixels of margin; the rest of the image is never touched):

1. the rim ellipse, any rotation: among the ellipses tangent to the box's top and sides (two
   free parameters: the semi-height and the tilt), the one with the most gradient across its
   outline (a coarse-to-fine grid search); its outline is then snapped to the edges and a
   general ellipse (`geolevel.fitting.EllipseModel`) is fitted by RANSAC, kept when it still
   touches the box;
2. the side lines: the silhouette's sides are long straight edges tangent to the rim ellipse;
   per side, the tangent line (one angle) along which the gradient across it is strongest
   over its whole length (a low quantile, so a textured background's short edges do not win),
   then a RANSAC line (`geolevel.fitting.LineModel`) on the edges snapped near it; a stemmed
   glass shows side lines that converge far below the rim and is reported as such;
3. the base ellipse: tangent to both side lines (they are the silhouette of the base too)
   with its lowest point on the box's bottom, its shape the rim's narrowed and opened (a 2-D
   search on the gradient across its front arc);
4. the glass's axis: the line through the two ellipses' centres; ``top_left`` and
   ``top_right`` are the rim ellipse's tangent points with the side lines, ``top_front`` and
   ``bottom_front`` the rim's and the base's lower crossings with the axis;
5. the liquid line: the front arc, interpolated between base and rim ellipses, with the most
   vertical gradient between them (``fluid_level``); none when no arc stands out. The
   contact-line estimator replaces it after the lifting (`geolevel.glasses.pipeline`).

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

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..fitting import EllipseModel, LineModel, parabolic_peaks, ransac
from ..validate import as_image, as_int, as_matrix, as_options, as_scalar
from .evidence import GlassEvidence


@dataclass(frozen=True)
class KeypointOptions:
    """Settings of `detect_keypoints`.

    Attributes
    ----------
    side_quantile : float
        Quantile, in (0, 1], of the gradient across a candidate side line that scores it (0.3):
        the silhouette runs the line's whole length, a background's edges do not.
    max_side_asymmetry : float
        Largest difference (rad) of the two side lines' angles to the glass's axis before the pair
        is penalised (3 degrees: the rim ellipse's tilt tells the axis only under weak perspective);
        in (0, pi/2].
    outer_preference : float
        Score (of a best side's 1) given up per 10 degrees of inward lean of the pair (0.25).
    max_side_band_px : float
        Largest gap (px) between a side line and the rim ellipse's tangent that is taken for
        the glass wall's band and closed by moving the side out onto the tangent
        (`_onto_rim`), 3; 0 leaves the sides where their edges are. On the glasses of six
        rendered sets (101, 111, 202, 404, 505, 606) it takes the base radius's median error
        from 4.0 to 2.8 % and the volume's from 4.7 to 4.0 % (58 glasses read both ways).
    min_side_inliers : float
        Share, in (0, 1], of a side line's snapped edge points that must sit on the fitted line (0.3).
    stem_ratio : float
        A glass whose side lines, extended, are closer than this share (in (0, 1)) of the rim
        width at the box's bottom is stemmed (0.25): a tumbler's base is more than half its rim.
    min_liquid_snr : float
        The liquid arc's gradient over the median of the candidates' (2.0); below it: no liquid seen.
    min_outline_edges : float
        Share, in [0, 1), of the rim's points and of the side lines' that must each sit on an
        edge standing out of the box (`OUTLINE_EDGE_CONTRAST` times its median gradient) for
        a glass to be there (0.05): noise, a smooth gradient or bare texture give lines and an
        ellipse somewhere, none of them on an edge that stands out. 0 takes any outline.
    rng : int
        Seed of the RANSACs (0): the same image gives the same keypoints.
    """

    side_quantile: float = 0.3
    max_side_asymmetry: float = math.radians(3.0)
    outer_preference: float = 0.25
    max_side_band_px: float = 3.0
    min_side_inliers: float = 0.3
    stem_ratio: float = 0.25
    min_liquid_snr: float = 2.0
    min_outline_edges: float = 0.05
    rng: int = 0

    def __post_init__(self):
        for name in ("side_quantile", "max_side_asymmetry", "outer_preference", "min_side_inliers", "stem_ratio", "min_liquid_snr"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), positive=True))
        if not 0.0 <= as_scalar("min_outline_edges", self.min_outline_edges) < 1.0:
            raise InputError(f"`min_outline_edges` must be in [0, 1), got {self.min_outline_edges}")
        object.__setattr__(self, "rng", as_int("rng", self.rng, minimum=0))
        object.__setattr__(self, "max_side_band_px", as_scalar("max_side_band_px", self.max_side_band_px, nonnegative=True))
        for name in ("side_quantile", "min_side_inliers"):
            if getattr(self, name) > 1.0:
                raise InputError(f"`{name}` must be in (0, 1], got {getattr(self, name)}")
        if self.stem_ratio >= 1.0:
            raise InputError(f"`stem_ratio` must be in (0, 1) (a share of the rim width), got {self.stem_ratio}")
        if self.max_side_asymmetry > math.pi / 2:
            raise InputError(f"`max_side_asymmetry` must be in (0, pi/2] (radians), got {self.max_side_asymmetry}")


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
    return pts + parabolic_peaks(vals, offs)[:, None] * normals


_RIM_T = np.linspace(0, 2 * np.pi, 48, endpoint=False)

#: Largest distance (px) from a base-ellipse candidate's lowest point (tangent to both side
#: lines) to the box's bottom: the side lines' own error of a pixel or two over the glass.
BASE_BOTTOM_TOL_PX = 4.0
#: An outline point is on an edge that stands out when its gradient across the outline is this
#: many times the box's median gradient magnitude (3): a glass's rim and silhouette are.
OUTLINE_EDGE_CONTRAST = 3.0


def _rim_candidates(cx, yt, ax, bys, rhos):
    """Points ``(K, T, 2)``, unit normals and ``(K, 2, 2)`` shape matrices of the ellipses tangent to
    ``x = cx -+ ax`` and ``y = yt``: centre ``(cx, yt + by)``, ``S = [[ax^2, rho ax by], [rho ax by, by^2]]``."""
    B, P = np.meshgrid(bys, rhos, indexing="ij")
    B, P = B.ravel(), P.ravel()
    ct, st = np.cos(_RIM_T)[None], np.sin(_RIM_T)[None]
    q = np.sqrt(1 - P**2)[:, None]
    # L = chol(S) = [[ax, 0], [rho by, by q]]; points c + L u, normals L^-T u.
    px = cx + ax * ct + 0 * B[:, None]
    py = (yt + B)[:, None] + P[:, None] * B[:, None] * ct + B[:, None] * q * st
    nx = ct / ax - (P[:, None] / (ax * q)) * st
    ny = st / (B[:, None] * q)
    nn = np.hypot(nx, ny) + 1e-12
    S = np.zeros((len(B), 2, 2))
    S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1] = ax**2, P * ax * B, P * ax * B, B**2
    return np.stack([px, py], axis=2), np.stack([nx / nn, ny / nn], axis=2), S, np.stack([np.full_like(B, cx), yt + B], axis=1)


def _tangent_point(centre, S, n):
    """The point of the ellipse ``(centre, S)`` whose outward normal is the unit ``n``."""
    Sn = S @ n
    return centre + Sn / np.sqrt(max(float(n @ Sn), 1e-12))


class _Crop:
    """The gradient of the box's neighbourhood; samples take full-image pixels."""

    def __init__(self, img, b, margin=6):
        H, W = img.shape[:2]
        self.x0 = max(0, int(np.floor(b[0])) - margin)
        self.y0 = max(0, int(np.floor(b[1])) - margin)
        x1 = min(W, int(np.ceil(b[0] + b[2])) + margin)
        y1 = min(H, int(np.ceil(b[1] + b[3])) + margin)
        self.gx, self.gy = _grad(img[self.y0:y1, self.x0:x1])
        self.mag = np.hypot(self.gx, self.gy)
        self.off = np.array([self.x0, self.y0], dtype=np.float64)

    def across(self, pts, normals):
        """``|gradient . normal|`` at points ``(..., 2)`` with normals ``(..., 2)``."""
        sh = pts.shape[:-1]
        p = pts.reshape(-1, 2) - self.off
        n = normals.reshape(-1, 2)
        return np.abs(_sample(self.gx, p) * n[:, 0] + _sample(self.gy, p) * n[:, 1]).reshape(sh)

    def snap(self, pts, normals, reach):
        return _snap(self.mag, pts - self.off, normals, reach) + self.off

    def sample(self, img, pts):
        return _sample(img, pts - self.off)


def _fit_rim(crop, xl, xr, yt, h, rng):
    """The rim ellipse: ``(centre, S, points, normals)`` or None."""
    ax, cx = 0.5 * (xr - xl), 0.5 * (xl + xr)
    hi = max(2.0, min(0.9 * ax, 0.45 * h))
    bys = np.linspace(max(0.6, 0.02 * ax), hi, 48)
    rhos = np.linspace(-0.45, 0.45, 19)
    pts, nrm, S, C = _rim_candidates(cx, yt, ax, bys, rhos)
    k = int(np.argmax(crop.across(pts, nrm).mean(axis=1)))
    by0, rho0 = bys[k // len(rhos)], rhos[k % len(rhos)]
    db, dr = bys[1] - bys[0], rhos[1] - rhos[0]
    bys = np.linspace(max(0.5, by0 - db), by0 + db, 9)
    rhos = np.clip(np.linspace(rho0 - dr, rho0 + dr, 9), -0.9, 0.9)
    pts, nrm, S, C = _rim_candidates(cx, yt, ax, bys, rhos)
    k = int(np.argmax(crop.across(pts, nrm).mean(axis=1)))
    centre, Sk, p, n = C[k], S[k], pts[k], nrm[k]
    by = float(np.sqrt(Sk[1, 1]))
    # A general ellipse through the snapped outline, kept when it still touches the box (within 2 px).
    snapped = crop.snap(p, n, max(1.5, min(5.0, 0.15 * by)))
    model, inl = ransac(snapped, EllipseModel, min_samples=5, residual_threshold=1.0, max_trials=30, stop_inlier_fraction=0.9, rng=rng)
    if model and inl.sum() >= 0.6 * len(snapped):
        c2, S2 = model.center, model.shape_matrix
        ex, ey = np.sqrt(max(S2[0, 0], 0.0)), np.sqrt(max(S2[1, 1], 0.0))
        if abs(c2[0] - ex - xl) < 2 and abs(c2[0] + ex - xr) < 2 and abs(c2[1] - ey - yt) < 2:
            centre, Sk = c2, S2
            p = model.points(_RIM_T)
            n = np.linalg.solve(S2, (p - c2).T).T
            n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    return centre, Sk, p, n


def _side_scores(crop, centre, S, sign, y_end, h, phis, opt):
    """Scores of the lines tangent to the rim ellipse on one side (``sign`` -1 left, +1 right).

    Returns the sample points ``(A, 40, 2)``, outward normals ``(A, 2)`` and scores ``(A,)``:
    a low quantile of the gradient across the line (long and straight: a textured background's
    short edges do not keep it up over the whole length) plus a quarter of its mean.
    """
    # Direction down the line and the outward normal; positive angles lean inward going down.
    d = np.stack([-sign * np.sin(phis), np.cos(phis)], axis=1)
    n = np.stack([sign * np.cos(phis), np.sin(phis)], axis=1)
    Sn = n @ S
    tp = centre + Sn / np.sqrt(np.maximum((Sn * n).sum(axis=1), 1e-12))[:, None]
    start = tp + (0.04 * h / np.maximum(d[:, 1], 1e-6))[:, None] * d
    length = (y_end - start[:, 1]) / np.maximum(d[:, 1], 1e-6)
    s = np.linspace(0, 1, 40)
    P = start[:, None, :] + (np.maximum(length, 1.0)[:, None] * s[None])[..., None] * d[:, None, :]
    vals = crop.across(P, np.broadcast_to(n[:, None, :], P.shape))
    score = np.quantile(vals, opt.side_quantile, axis=1) + 0.25 * vals.mean(axis=1)
    score[length < 0.15 * h] = 0.0
    return P, n, score


def _axis_lean(centre, S, axis_point):
    """Angle (rad) of the glass axis's image to the image's downward vertical, at the rim centre.

    With the axis's vanishing point ``axis_point`` (homogeneous, ``K @ up``) the axis's image is
    the line from it through the rim centre; without, the rim ellipse's minor axis (the axis's
    image under weak perspective); a flat rim tells no lean.
    """
    if axis_point is not None:
        v = np.asarray(axis_point, dtype=np.float64)
        # A finite vanishing point (in front of or behind the camera) or one at infinity.
        a = v[:2] / v[2] - centre if abs(v[2]) > 1e-9 * np.linalg.norm(v[:2]) else v[:2]
        if np.hypot(*a) > 1e-9:
            a = a if a[1] >= 0 else -a
            return math.atan2(a[0], a[1])
    w_, V_ = np.linalg.eigh(S)
    v = V_[:, 0] if V_[1, 0] >= 0 else -V_[:, 0]
    return math.atan2(v[0], v[1]) if w_[0] > 0.01 * w_[1] else 0.0


def _fit_sides(crop, centre, S, xl, xr, yb, y_end, h, opt, axis_point=None):
    """Both side lines, chosen jointly: ``[(LineModel, points), (LineModel, points)]`` or None.

    The silhouette's sides are nearly symmetric about the glass's axis: their angles to the
    image's vertical differ by twice the axis's lean (`_axis_lean`: from the axis's vanishing
    point when the support plane is known, else from the rim ellipse's tilt), so pairs are
    scored together, with a penalty for asymmetry beyond
    `KeypointOptions.max_side_asymmetry` and a small preference for the outermost pair
    (refraction draws more straight edges inside the glass, none outside it).
    """
    phis = np.radians(np.linspace(-8.0, 32.0, 81))
    got = []
    for sign in (-1, 1):
        P, n, score = _side_scores(crop, centre, S, sign, y_end, h, phis, opt)
        # Lines that leave the box before its bottom are not the silhouette.
        xb = P[:, -1, 0] + (yb - P[:, -1, 1]) * (P[:, -1, 0] - P[:, 0, 0]) / np.maximum(P[:, -1, 1] - P[:, 0, 1], 1e-6)
        score = np.where((xb > xl - 1.5) & (xb < xr + 1.5), score, 0.0)
        got.append((P, n, score / (score.max() + 1e-12)))
    if got[0][2].max() <= 0 or got[1][2].max() <= 0:
        return None
    # Symmetric about the axis: phi_l - lean = phi_r + lean.
    lean = _axis_lean(centre, S, axis_point)
    asym = np.abs(phis[:, None] - phis[None, :] - 2 * lean)
    lim = opt.max_side_asymmetry
    J = got[0][2][:, None] + got[1][2][None, :] - 2.0 * np.maximum(asym - lim, 0.0) / lim \
        - opt.outer_preference * 0.5 * (phis[:, None] + phis[None, :]) / math.radians(10.0)
    i, j = np.unravel_index(int(np.argmax(J)), J.shape)
    out = []
    for (P, n, _), k in zip(got, (i, j)):
        pts = crop.snap(P[k], np.tile(n[k], (P.shape[1], 1)), 1.5)
        model, inl = ransac(pts, LineModel, min_samples=2, residual_threshold=1.0, max_trials=20, stop_inlier_fraction=0.9, rng=opt.rng)
        if not model or inl.sum() < opt.min_side_inliers * len(pts):
            return None
        out.append((LineModel.from_estimate(pts[inl]), pts[inl]))
    return out


def _base_candidates(S_rim, X, Kk, Op, yb, t):
    """Front arcs ``(K, T, 2)``, unit normals, centres ``(K, 2)`` and shape matrices of base-ellipse candidates."""
    sxx = (Kk**2) * S_rim[0, 0]
    syy = (Kk * Op) ** 2 * S_rim[1, 1]
    sxy = (Kk**2) * Op * S_rim[0, 1]
    ax, by = np.sqrt(sxx), np.sqrt(syy)
    rho = np.clip(sxy / (ax * by + 1e-12), -0.95, 0.95)
    # Lowest point of centre c: c + (sxy, syy) / by; put it at (x, yb).
    cx, cy = X - sxy / by, yb - by
    q = np.sqrt(1 - rho**2)
    ct, st = np.cos(t)[None], np.sin(t)[None]
    px = cx[:, None] + ax[:, None] * ct
    py = cy[:, None] + (rho * by)[:, None] * ct + (by * q)[:, None] * st
    nx = ct / ax[:, None] - (rho / (ax * q))[:, None] * st
    ny = st / (by * q)[:, None]
    nn = np.hypot(nx, ny) + 1e-12
    S = np.stack([np.stack([sxx, sxy], axis=1), np.stack([sxy, syy], axis=1)], axis=1)
    return np.stack([px, py], axis=2), np.stack([nx / nn, ny / nn], axis=2), np.stack([cx, cy], axis=1), S


def _fit_base(crop, S_rim, lines, xl, xr, yb, opt):
    """The base ellipse: ``(centre, S, front-arc edge points)`` or None.

    The silhouette's side lines are tangent to the base ellipse as to the rim's, and its lowest
    point is on the box's bottom. Its shape is the rim's scaled by ``k`` (the base is narrower:
    down to the stem ratio for a steep taper) and opened by ``o`` (seen from higher up, it is
    rounder), tilted like the rim. Per shape, the two tangencies fix the centre; the shapes
    whose lowest point lands on the box's bottom (within `BASE_BOTTOM_TOL_PX`) compete on the
    gradient across their front arc; the winner's x is then refined by half pixels.
    """
    (nl, cl), (nr, cr) = lines
    t = np.linspace(0.1 * np.pi, 0.9 * np.pi, 32)
    Kk, Op = (a.ravel() for a in np.meshgrid(np.linspace(max(opt.stem_ratio, 0.2), 1.0, 41), np.linspace(1.0, 1.5, 11), indexing="ij"))
    Ss = np.einsum("k,ij->kij", Kk**2, S_rim) * np.stack([np.stack([np.ones_like(Op), Op], 1), np.stack([Op, Op**2], 1)], 1)
    # Tangent inside both lines: nl . c - cl = +sqrt(nl' S nl), nr . c - cr = -sqrt(nr' S nr).
    A = np.array([nl, nr])
    rhs = np.stack([cl + np.sqrt(np.einsum("i,kij,j->k", nl, Ss, nl)), cr - np.sqrt(np.einsum("i,kij,j->k", nr, Ss, nr))], axis=1)
    C = np.linalg.solve(A, rhs.T).T
    low = C[:, 1] + np.sqrt(Ss[:, 1, 1])
    ok = np.abs(low - yb) < BASE_BOTTOM_TOL_PX
    if not ok.any():
        return None
    C, Ss = C[ok], Ss[ok]

    def arcs(C, Ss):
        # Put each lowest point exactly on the bottom; points c + L u, normals L^-T u (L = chol(S)).
        C = C.copy()
        C[:, 1] = yb - np.sqrt(Ss[:, 1, 1])
        L = np.linalg.cholesky(Ss)
        u = np.stack([np.cos(t), np.sin(t)], axis=0)
        P = C[:, None, :] + np.einsum("kij,jt->kti", L, u)
        N = np.einsum("kji,jt->kti", np.linalg.inv(L), u)
        N /= np.linalg.norm(N, axis=2, keepdims=True) + 1e-12
        inside = (P[..., 0].min(axis=1) > xl - 1.5) & (P[..., 0].max(axis=1) < xr + 1.5)
        return C, P, N, np.where(inside, crop.across(P, N).mean(axis=1), -1.0)

    C, P, N, score = arcs(C, Ss)
    k = int(np.argmax(score))
    if score[k] <= 0:
        return None
    dx = np.arange(-1.5, 1.6, 0.5)
    C2, P2, N2, score2 = arcs(C[k] + np.stack([dx, np.zeros_like(dx)], axis=1), np.repeat(Ss[k][None], len(dx), axis=0))
    j = int(np.argmax(score2))
    return C2[j], Ss[k], crop.snap(P2[j], N2[j], 1.5)


def _fit_base_free(crop, S_rim, guess, xl, xr, yb):
    """`_fit_base` without the tangencies (when no tangent shape reaches the box's bottom: a side line is off).

    Its shape is the rim's scaled by ``k`` (the base is narrower) and opened by ``o`` (seen from
    higher up, it is rounder), tilted like the rim; its lowest point's x is searched within a
    fifth of the box's width of the side lines' bisector (``guess``), every pixel, then every
    half pixel around the best.
    """
    w = xr - xl
    t = np.linspace(0.1 * np.pi, 0.9 * np.pi, 32)

    def best(xs, ks, os_):
        X, Kk, Op = (a.ravel() for a in np.meshgrid(xs, ks, os_, indexing="ij"))
        P, N, C, S = _base_candidates(S_rim, X, Kk, Op, yb, t)
        inside = (P[..., 0].min(axis=1) > xl - 1.5) & (P[..., 0].max(axis=1) < xr + 1.5)
        score = np.where(inside, crop.across(P, N).mean(axis=1), -1.0)
        k = int(np.argmax(score))
        return score[k], X[k], Kk[k], Op[k], P[k], N[k], C[k], S[k]

    sc, x, k, o, *_ = best(guess[0] + np.arange(-0.2 * w, 0.2 * w + 0.5, 1.0), np.linspace(0.3, 1.0, 15), np.array([1.0, 1.12, 1.25, 1.4]))
    if sc <= 0:
        return None
    sc, x, k, o, P, N, C, S = best(x + np.arange(-1.5, 1.6, 0.5), np.array([k]), np.array([o]))
    return C, S, crop.snap(P, N, 1.5)


def _onto_rim(centre, S, lines, side_pts, max_band):
    """Side lines and their points moved out, parallel, onto the rim ellipse's tangents when found inside them.

    The silhouette's sides are tangent to the rim. A glass wall seen edge-on shows a band just
    inside its outline whose inner edge is often the stronger one, so the side edge found lies
    inside the outline by the band's width along the glass's whole length (on renders, 0.5-0.7
    px at the rim, the middle and the base alike). Its gap to the rim's tangent at the top
    measures that width: each side moves out by its own gap when it is within ``(0, max_band]``
    px, and is left otherwise (a side line outside the rim is another edge's).
    """
    out_l, out_p = [], []
    for k, (line, pts) in enumerate(zip(lines, side_pts)):
        nrm, c = _oriented(line)
        # Outward normal and offset: the left side's points towards -x.
        n_out, c_out = (-nrm, -c) if k == 0 else (nrm, c)
        gap = float(n_out @ centre + np.sqrt(n_out @ S @ n_out) - c_out)
        if 0.0 < gap <= max_band:
            pts = pts + gap * n_out
            line = LineModel.from_estimate(pts)
        out_l.append(line)
        out_p.append(pts)
    return out_l, out_p


def _lower_crossing(centre, S, p0, d):
    """The lower of the two points where the line ``p0 + s d`` crosses the ellipse ``(centre, S)``; the lowest point if none."""
    Si = np.linalg.inv(S)
    u = p0 - centre
    A2, B2, C2 = d @ Si @ d, 2 * d @ Si @ u, u @ Si @ u - 1
    disc = B2 * B2 - 4 * A2 * C2
    if disc <= 0:
        return centre + np.array([S[0, 1], S[1, 1]]) / np.sqrt(S[1, 1])
    cand = p0 + ((-B2 + np.array([-1.0, 1.0]) * np.sqrt(disc)) / (2 * A2))[:, None] * d
    return cand[np.argmax(cand[:, 1])]


def _oriented(line):
    """Line normal pointing to +x, and its offset."""
    nrm, c = line.normal, line.offset
    return (nrm, c) if nrm[0] >= 0 else (-nrm, -c)


def check_box(bbox, image) -> np.ndarray:
    """``bbox`` (``[x, y, w, h]``, pixels) as a float array if a glass can be sought in it, else an `InputError`.

    At least 5x5 px, and overlapping ``image`` (an ``(H, W, ...)`` array) by as much: the
    keypoint detectors, classical or learned, all need that much of the glass.

    Examples
    --------
    >>> check_box([5000, 5000, 100, 100], np.zeros((480, 640)))
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `bbox` [x, y, w, h] must overlap the 640x480 image by 5x5 px at least, got [5000.0, 5000.0, 100.0, 100.0]
    """
    b = as_matrix("bbox", bbox, (4,))
    if not (b[2] > 4 and b[3] > 4):
        raise InputError(f"`bbox` must be at least 5x5 px, got {b.tolist()}")
    H, W = np.shape(image)[:2]
    if not (b[0] < W - 4 and b[1] < H - 4 and b[0] + b[2] > 4 and b[1] + b[3] > 4):
        raise InputError(f"`bbox` [x, y, w, h] must overlap the {W}x{H} image by 5x5 px at least, got {b.tolist()}")
    return b


def detect_keypoints(image, bbox, options: KeypointOptions | None = None, axis_point=None) -> GlassEvidence:
    """Keypoints and outline evidence of the glass in ``bbox`` (``[x, y, w, h]``, pixels).

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
    bbox : (4,) array
        The glass's box; the silhouette should touch its sides, top and bottom.
    options : KeypointOptions, optional
    axis_point : (3,) array, optional
        Vanishing point of the glass's axis, homogeneous image coordinates: ``camera.K @ n``
        for a glass standing on a support plane of normal ``n`` (camera frame; lens distortion
        neglected). The side lines are then paired symmetric about the axis's image; without
        it, about the rim ellipse's minor axis, which tells the axis only under weak
        perspective and swings with a rim fitted a little off.

    Returns
    -------
    GlassEvidence
        ``score`` 0 and no keypoints when no glass-like outline is in the box; a stemmed glass
        has ``score`` 0 and NaN keypoints too, with its side points (see `is_stemmed`).

    Examples
    --------
    >>> import numpy as np
    >>> img = np.full((200, 200), 40, np.uint8)
    >>> img[40:170, 60:141] = 200                                 # a bright cylinder-ish block
    >>> ev = detect_keypoints(img, [60, 40, 81, 130])
    >>> bool(np.isfinite(ev.keypoints[:4]).all()), bool(abs(ev.keypoints[2, 0] - 60) < 2)
    (True, True)
    """
    opt = as_options("options", options, KeypointOptions)
    img = as_image("image", image)
    b = check_box(bbox, img)
    x0, y0, w, h = b
    nothing = GlassEvidence(np.full((5, 2), np.nan), bbox=b, score=0.0)
    crop = _Crop(img, b)
    if crop.mag.max() <= 1e-3:
        return nothing
    # The box's edges are pixel boundaries: the silhouette spans x0 - 0.5 to x0 + w - 0.5.
    xl, xr, yt, yb = x0 - 0.5, x0 + w - 0.5, y0 - 0.5, y0 + h - 0.5
    centre, S, rim, rim_n = _fit_rim(crop, xl, xr, yt, h, opt.rng)
    by = float(np.sqrt(S[1, 1]))
    y_end = yb - min(0.3 * h, 1.3 * by + 0.05 * h)
    if axis_point is not None:
        axis_point = as_matrix("axis_point", axis_point, (3,))
        if not np.all(np.isfinite(axis_point)) or not np.any(axis_point):
            raise InputError(f"`axis_point` must be a finite, non-zero homogeneous point, got {axis_point.tolist()}")
    sides = _fit_sides(crop, centre, S, xl, xr, yb, y_end, h, opt, axis_point)
    if sides is None:
        return nothing
    lines, side_pts = [m for m, _ in sides], [p for _, p in sides]
    if opt.max_side_band_px > 0:
        lines, side_pts = _onto_rim(centre, S, lines, side_pts, opt.max_side_band_px)
    (nl, cl), (nr, cr) = _oriented(lines[0]), _oriented(lines[1])

    def x_at(nrm, c, y):
        return (c - nrm[1] * y) / nrm[0] if abs(nrm[0]) > 1e-9 else np.nan

    xl_b, xr_b = x_at(nl, cl, yb), x_at(nr, cr, yb)
    xl_t, xr_t = x_at(nl, cl, centre[1]), x_at(nr, cr, centre[1])
    if not (np.isfinite([xl_t, xr_t, xl_b, xr_b]).all() and xr_t - xl_t > 4):
        return nothing
    if (xr_b - xl_b) < opt.stem_ratio * (xr_t - xl_t):
        return GlassEvidence(np.full((5, 2), np.nan), bbox=b, score=0.0, side_points=np.concatenate(side_pts))
    # Side keypoints: the rim's tangent points with the side lines (outward normals -nl, +nr).
    tl = _tangent_point(centre, S, -nl)
    tr = _tangent_point(centre, S, nr)
    # The axis: the bisector of the side lines, (nl + nr) . p = cl + cr.
    na, ca_ = nl + nr, cl + cr
    # Tied to the side lines; untied (sliding along the box's bottom) only when no tied shape reaches it.
    got = _fit_base(crop, S, ((nl, cl), (nr, cr)), xl, xr, yb, opt)
    if got is None:
        got = _fit_base_free(crop, S, np.array([x_at(na, ca_, yb), yb]), xl, xr, yb)
    if got is None:
        c_base, S_base, base = np.array([x_at(na, ca_, yb), yb - 1.15 * by]), S * 1.15**2, np.zeros((0, 2))
    else:
        c_base, S_base, base = got
    # The axis joins the two ellipses' centres (the circles' centres' images to first order);
    # the front keypoints are its lower crossings with them.
    da = c_base - centre
    da = da / (np.linalg.norm(da) + 1e-12) if np.linalg.norm(da) > 1 else np.array([-na[1], na[0]]) / (np.linalg.norm(na) + 1e-12)
    tf = _lower_crossing(centre, S, centre, da)
    bf = _lower_crossing(c_base, S_base, c_base, da)
    # Liquid line: arcs interpolated between the base (seen a little more open than the rim) and the rim.
    ax = 0.5 * (xr - xl)
    a_b = 0.5 * (xr_b - xl_b)
    b_b = by * a_b / ax * 1.15
    fl = np.full(2, np.nan)
    liquid = np.zeros((0, 2))
    ss = np.linspace(0.12, 0.9, 80)
    tt = np.linspace(0.25 * np.pi, 0.75 * np.pi, 24)
    cas = a_b + ss * (ax - a_b)
    cbs = b_b + ss * (by - b_b)
    fronts = bf[None] + ss[:, None] * (tf - bf)[None]
    arc = np.stack([fronts[:, 0:1] + cas[:, None] * np.cos(tt), fronts[:, 1:2] - cbs[:, None] + cbs[:, None] * np.sin(tt)], axis=2)
    an = np.stack([cbs[:, None] * np.cos(tt), cas[:, None] * np.sin(tt)], axis=2)
    an /= np.linalg.norm(an, axis=2, keepdims=True)
    cands = crop.across(arc, an).mean(axis=1)
    k = int(np.argmax(cands))
    if cands[k] > opt.min_liquid_snr * (np.median(cands) + 1e-6):
        fl = fronts[k]
        liquid = crop.snap(arc[k], an[k], 2.0)
        fl = crop.snap(fl[None], np.array([[0.0, 1.0]]), 2.0)[0]
    kp = np.stack([bf, tf, tl, tr, fl])
    sides_all = np.concatenate(side_pts)
    # Lines and an ellipse are found in any box; a glass's outline is an edge that stands out.
    strong = OUTLINE_EDGE_CONTRAST * (float(np.median(crop.mag)) + 1e-6)
    rim_edges = float(np.mean(crop.across(rim, rim_n) > strong)) if len(rim) else 0.0
    side_edges = float(np.mean(crop.sample(crop.mag, sides_all) > strong)) if len(sides_all) else 0.0
    if opt.min_outline_edges > 0 and rim_edges < opt.min_outline_edges and side_edges < opt.min_outline_edges:
        return nothing
    return GlassEvidence(kp, rim_points=rim, base_points=base, side_points=sides_all, liquid_points=liquid, bbox=b, score=1.0)


def is_stemmed(evidence: GlassEvidence) -> bool:
    """True when the keypoint stage found side lines but rejected the glass as stemmed.

    Examples
    --------
    >>> is_stemmed(GlassEvidence(np.full((5, 2), np.nan), score=0.0))
    False
    """
    return evidence.score == 0.0 and len(evidence.side_points) > 0 and not evidence.has_keypoint.any()
