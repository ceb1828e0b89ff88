"""Lift a glass's image evidence to a tapered cylinder on the support plane, with CasADi.

Unknowns: the base centre ``(x, y)`` on the plane (plane frame of `geolevel.pose.plane_frame`),
the outer rim radius ``r1``, the outer height ``h`` and the taper (the wall's angle to the
axis). They are found by minimising, with a pseudo-Huber loss, the reprojection error of all
the evidence jointly:

- the four glass keypoints (`geolevel.glasses.model`), in pixels;
- rim edge points: Sampson distance to the rim circle's image conic;
- base edge points: the same for the base circle (radius ``r1 - h tan(taper)``);
- side edge points: Sampson distance to the pair of silhouette lines, the tangents from the
  image of the cone's apex to the rim conic (``D = (a'Ca) C - (Ca)(Ca)'``; for a cylinder the
  apex is the axis's vanishing point and the same formula holds).

CasADi builds the residuals and their exact Jacobian once (an SX function, cached); a
Levenberg-Marquardt loop with iteratively reweighted least squares minimises the robust cost
(``solver="gauss-newton"``, the default, ~1 ms), or IPOPT does (``solver="ipopt"``, slower).
Keypoints are undistorted first, so the model is a pinhole.

Identifiability is read off the Jacobian at the solution: the one-sigma uncertainties
``sigma^2 (J'WJ)^-1``. The taper trades against the base's position along the viewing
direction (seen from low elevations the base keypoint's depth is ill-conditioned); when its
uncertainty exceeds `LiftOptions.max_taper_std`, the fit is repeated with a Gaussian prior
on the taper (SPILL's 3 degrees by default) and the taper's status says `PRIOR`, with why.

The liquid's contact height then solves a one-dimensional problem on the fitted glass: the
fluid keypoint and the liquid-line points against the front point and conic of the inner
wall's circle at that height (perspective-correct, not a pixel ratio). The wall thickness,
the bottom thickness and the meniscus cannot be seen in the outline: they are options with
documented defaults and their status is `ASSUMED` (the bottom's edge can be found in the image
afterwards, `geolevel.glasses.thickness`, as `estimate_glass` does).

Examples
--------
>>> import numpy as np
>>> from geolevel import Camera
>>> from geolevel.pose import Plane
>>> from geolevel.glasses.evidence import GlassEvidence
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> table = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.3)
>>> T = glass_pose(table, 0.02, 0.45)
>>> xy = glass_keypoints(cam, T, 0.03, 0.04, 0.11, 0.06)
>>> est = lift_glass(GlassEvidence(xy), cam, table)                # four keypoints: taper unidentified
>>> est.status, est.quantity_status["taper"], round(float(np.degrees(est.taper)), 1)
('ok', 'prior', 3.0)
>>> from geolevel.glasses.model import outline_points
>>> rim, base, sides = outline_points(cam, T, 0.03, 0.04, 0.11)
>>> est = lift_glass(GlassEvidence(xy, rim_points=rim, base_points=base, side_points=sides), cam, table)
>>> est.quantity_status["taper"], round(est.radius * 1e3, 2), round(est.height * 1e3, 2), round(float(np.degrees(est.taper)), 2)
('fitted', 40.0, 110.0, 5.19)
>>> round(est.liquid_height * 1e3, 2), round(est.volume * 1e6, 1)          # 60 - 7 (bottom) - 2.125 (meniscus seen)
(50.87, 153.3)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..camera import Camera, project_points, unproject_normalized
from ..container import frustum
from ..errors import DTypeError, GeometryError, InputError
from ..fitting import solve
from ..physics import meniscus_seen
from ..pose.initial import plane_frame
from ..pose.plane import Plane
from ..validate import as_instance, as_int, as_options, as_range, as_scalar, choice
from . import result as R
from .evidence import GlassEvidence
from .model import KEYPOINT_NAMES, casadi_ops, keypoints_3d, spill_keypoints
from .result import GlassEstimate, failure

SOLVERS = ("gauss-newton", "ipopt")

#: Factor of a glass estimate's confidence when its liquid level is only `WEAK`ly supported.
WEAK_LIQUID_CONFIDENCE = 0.7

#: Levenberg-Marquardt stops on a step below this (m for the position, relative for radius and
#: height, rad for the taper: 1e-5 is 10 micrometres, 1e-5 of the size, 0.0006 degrees) ...
LM_STEP_TOL = 1e-5
#: ... or on a relative cost decrease below this. Against 1e-7 and 1e-10, these moved no fitted
#: quantity of 33 rendered glasses by more than 7 micrometres (or 7 microradians) and took the
#: lift from 3.0 to 2.5 ms.
LM_GAIN_TOL = 1e-8

#: Most sampled points per curve in one fit; more are thinned evenly (the cost is linear).
MAX_RIM, MAX_BASE, MAX_SIDE, MAX_LIQUID = 48, 24, 48, 48

#: Highest `LiftOptions.meniscus` (m): a meniscus climbs a wall at most sqrt(2) capillary lengths
#: (3.8 mm for water, whose capillary length is among the longest); 10 mm leaves room for doubt.
MAX_MENISCUS = 10e-3


@dataclass(frozen=True)
class LiftOptions:
    """Settings and assumptions of `lift_glass`.

    Attributes
    ----------
    wall : float
        Wall thickness (m) assumed, 2 mm: a drinking glass is 1.2-3.5 mm; the outline does not
        show it (`geolevel.glasses.thickness.measure_wall` reads it off the rim). It sets the
        inner radius (the volume) and the liquid line's radius.
    bottom : float
        Bottom thickness (m) assumed, 7 mm: the middle of pressed tumblers' 4-11 mm. Its error
        moves the liquid height one for one (`geolevel.glasses.thickness.measure_bottom` reads it
        off the image where the base's edge shows).
    bottom_std : float
        Spread (m) of real bottoms about ``bottom``, for the volume's uncertainty
        (``std["volume"]``, `geolevel.glasses.result.liquid_volume_std`): 2 mm, that of a
        uniform 4-11 mm.
    meniscus : float
        Height (m) of the visible liquid line above the flat level (2.125 mm: where the meniscus
        of water on glass is seen, `geolevel.physics.meniscus_seen`); set 0 for liquids that do
        not wet glass. At most `MAX_MENISCUS`.
    robust_scale_px : float
        Pseudo-Huber scale (px), 2: residuals beyond it count linearly.
    pixel_sigma : float
        Keypoint noise (px) for the uncertainties, 1.5 (at least the fit's RMS is used).
    sample_weight : float
        Weight of one sampled edge point relative to one keypoint coordinate, 0.25.
    max_taper_std : float
        Largest taper uncertainty (rad) for it to count as identified, 2 degrees.
    taper_prior : float
        The taper (rad) the fit is held near when it is not identified: SPILL's 3 degrees;
        within ``taper_range``.
    taper_prior_std : float
        Width (rad) of that prior, 1 degree.
    max_rms_px : float
        RMS reprojection error (px) above which the tapered cylinder does not explain the
        evidence (a stemmed glass, a glass lying down): 6.
    radius_range, height_range : (float, float)
        Plausible outer rim radius and height (m) of a drinking glass: 15-90 mm, 30-300 mm;
        ``0 < low < high``.
    taper_range : (float, float)
        Plausible taper (rad): -6 to 25 degrees; ``-pi/2 < low < high < pi/2`` (at pi/2 the
        wall would lie flat).
    max_axis_angle : float
        Largest angle (rad) between the image of the plane's normal and the base-to-rim
        direction for the glass to count as upright, 20 degrees; in (0, pi] (pi: any).
    iterations : int
        Levenberg-Marquardt iterations at most, 40.
    solver : {"gauss-newton", "ipopt"}
    """

    wall: float = 2.0e-3
    bottom: float = 7.0e-3
    bottom_std: float = 2.0e-3
    meniscus: float = meniscus_seen("glass")
    robust_scale_px: float = 2.0
    pixel_sigma: float = 1.5
    sample_weight: float = 0.25
    max_taper_std: float = math.radians(2.0)
    taper_prior: float = math.radians(3.0)
    taper_prior_std: float = math.radians(1.0)
    max_rms_px: float = 6.0
    radius_range: tuple = (0.015, 0.09)
    height_range: tuple = (0.03, 0.30)
    taper_range: tuple = (math.radians(-6.0), math.radians(25.0))
    max_axis_angle: float = math.radians(20.0)
    iterations: int = 40
    solver: str = "gauss-newton"

    def __post_init__(self):
        for name in ("wall", "bottom", "robust_scale_px", "pixel_sigma", "sample_weight", "max_taper_std",
                     "taper_prior_std", "max_rms_px", "max_axis_angle"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), positive=True))
        object.__setattr__(self, "meniscus", as_scalar("meniscus", self.meniscus, nonnegative=True))
        object.__setattr__(self, "bottom_std", as_scalar("bottom_std", self.bottom_std, nonnegative=True))
        object.__setattr__(self, "taper_prior", as_scalar("taper_prior", self.taper_prior))
        object.__setattr__(self, "iterations", as_int("iterations", self.iterations, minimum=1))
        if self.meniscus > MAX_MENISCUS:
            raise InputError(f"`meniscus` must be at most {MAX_MENISCUS:g} m (a meniscus climbs a few mm), got {self.meniscus}")
        if self.max_axis_angle > math.pi:
            raise InputError(f"`max_axis_angle` must be in (0, pi] (radians), got {self.max_axis_angle}")
        for name, lowest, highest in (("radius_range", 0.0, math.inf), ("height_range", 0.0, math.inf),
                                      ("taper_range", -math.pi / 2, math.pi / 2)):
            bounds = "0 < low < high" if lowest == 0 else "-pi/2 < low < high < pi/2 (radians)"
            lo, hi = as_range(name, getattr(self, name), lowest, highest, bounds)
            object.__setattr__(self, name, (lo, hi))
        if not self.taper_range[0] <= self.taper_prior <= self.taper_range[1]:
            raise InputError(f"`taper_prior` must be within `taper_range` {self.taper_range}, got {self.taper_prior}")
        choice("solver", self.solver, SOLVERS)


#: `LiftOptions()`, validated once (it is frozen).
_DEFAULT_OPTIONS = LiftOptions()


def glass_pose(plane: Plane, x: float, y: float) -> np.ndarray:
    """``camera_from_container`` of a glass standing at ``(x, y)`` of the plane frame (m).

    The container's axes are the plane frame's (`geolevel.pose.plane_frame`): a round glass
    has no yaw to find.

    Examples
    --------
    >>> glass_pose(Plane([0.0, -1.0, 0.0], 0.2), 0.0, 0.5)[:3, 3].round(6).tolist()
    [0.0, 0.2, 0.5]
    """
    if not isinstance(plane, Plane):
        raise DTypeError(f"`plane` must be a geolevel.pose.Plane, got {type(plane).__name__}")
    return _standing(plane_frame(plane), as_scalar("x", x), as_scalar("y", y))


def _standing(camera_from_plane, x, y):
    """`glass_pose` from the plane's frame (`plane_frame`) and a validated position."""
    T = np.eye(4)
    T[0, 3], T[1, 3] = x, y
    return camera_from_plane @ T


def _model_keypoints(camera, camera_from_container, c, r0, r1, h, z_contact, wall):
    """`spill_keypoints` of a pose built here (rigid by construction), with the camera centre ``c`` in its frame (m)."""
    P = keypoints_3d(c, r0, r1, h, z_contact, wall)
    R, t = camera_from_container[:3, :3], camera_from_container[:3, 3]
    return project_points(camera.K, camera.dist, P @ R.T + t)


def _normalized_samples(camera, evidence):
    """The evidence's sampled points, undistorted in one call: ``((x, spans), liquid)``.

    ``x`` ``(n, 3)`` (normalized, homogeneous) holds the rim, base and side points, thinned to
    `MAX_RIM`, `MAX_BASE` and `MAX_SIDE` (by index, so before undistorting), with each non-empty
    block's ``(index, slice)`` in ``spans``; ``liquid`` ``(m, 3)`` the liquid-line points. This is
    `Camera.normalized` without validating the points again: a `GlassEvidence` has.
    """
    blocks = (_thin(evidence.rim_points, MAX_RIM), _thin(evidence.base_points, MAX_BASE), _thin(evidence.side_points, MAX_SIDE))
    x = unproject_normalized(camera.K, camera.dist, np.concatenate([*blocks, evidence.liquid_points]))
    spans, start = [], 0
    for k, b in enumerate(blocks):
        if len(b):
            spans.append((k, slice(start, start + len(b))))
        start += len(b)
    return (x[:start], tuple(spans)), x[start:]


def glass_keypoints(camera: Camera, camera_from_container, r0: float, r1: float, h: float, z_contact: float,
                    wall: float = LiftOptions.wall) -> np.ndarray:
    """The five keypoints ``(5, 2)`` (px) of a glass; `geolevel.glasses.model.spill_keypoints`.

    Examples
    --------
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> T = glass_pose(Plane([0.0, -1.0, 0.0], 0.2), 0.0, 0.5)
    >>> glass_keypoints(cam, T, 0.03, 0.03, 0.1, 0.05)[0].round(2).tolist()
    [319.5, 494.82]
    """
    return spill_keypoints(camera, camera_from_container, r0, r1, h, z_contact, wall)


def _adj3(M):
    """Adjugate of a symmetric 3x3 CasADi matrix (the point conic of a dual conic, up to scale)."""
    import casadi as ca

    a, b, c = M[0, 0], M[0, 1], M[0, 2]
    d, e, f = M[1, 1], M[1, 2], M[2, 2]
    return ca.vertcat(ca.horzcat(d * f - e * e, c * e - b * f, b * e - c * d),
                      ca.horzcat(c * e - b * f, a * f - c * c, b * c - a * e),
                      ca.horzcat(b * e - c * d, b * c - a * e, a * d - b * b))


def _sampson(M, pts, n):
    """Sampson distances of ``n`` normalized points (CasADi ``(n, 2)``) to a conic M."""
    import casadi as ca

    out = []
    for i in range(n):
        x = ca.vertcat(pts[i, 0], pts[i, 1], 1)
        g = M @ x
        out.append((x.T @ g) / (2 * ca.sqrt(g[0] ** 2 + g[1] ** 2) + 1e-300))
    return ca.vertcat(*out)


def _glass_terms(v, hc, f, Rp, tp, kp, kw):
    """The symbolic core both CasADi functions share: keypoint residuals (px) and the rim, base and side conics.

    ``v`` = (bx, by, log r1, log h, taper); the rest are the camera-from-plane rotation and
    translation, the focal length, the observed keypoints and their weights.
    """
    import casadi as ca

    ops = casadi_ops()
    bx, by, r1, h, th = v[0], v[1], ca.exp(v[2]), ca.exp(v[3]), v[4]
    r0 = r1 - h * ca.tan(th)
    c = ca.vertcat(-bx, -by, hc)
    P = keypoints_3d(c, r0, r1, h, h / 2, 0.0, ops)[:4, :]
    B = ca.vertcat(bx, by, 0)
    res = []
    for i in range(4):
        q = Rp @ (P[i, :].T + B) + tp
        res += [kw[i] * f * (q[0] / q[2] - kp[i, 0]), kw[i] * f * (q[1] / q[2] - kp[i, 1])]
    Tc = Rp @ ca.vertcat(bx, by, h) + tp
    Bc = Rp @ B + tp

    def conic(centre, radius):
        H = ca.horzcat(Rp[:, 0], Rp[:, 1], centre)
        return _adj3(H @ ca.diag(ca.vertcat(radius**2, radius**2, -1)) @ H.T)

    Cr, Cb = conic(Tc, r1), conic(Bc, r0)
    a = r1 * Bc - r0 * Tc
    g = Cr @ a
    D = (a.T @ g) * Cr - g @ g.T
    return res, Cr, Cb, D, th


_FUNCTION = {}


def _residual_function():
    """CasADi ``F(v, p) -> (r, J)``: weighted residuals (px) and their Jacobian, built once."""
    if "F" in _FUNCTION:
        return _FUNCTION["F"]
    import casadi as ca

    v = ca.SX.sym("v", 5)  # bx, by, log r1, log h, taper
    hc, f = ca.SX.sym("hc"), ca.SX.sym("f")
    Rp = ca.SX.sym("Rp", 3, 3)
    tp = ca.SX.sym("tp", 3)
    kp = ca.SX.sym("kp", 4, 2)
    kw = ca.SX.sym("kw", 4)
    rim, base, side = ca.SX.sym("rim", MAX_RIM, 2), ca.SX.sym("base", MAX_BASE, 2), ca.SX.sym("side", MAX_SIDE, 2)
    rw, bw, sw = ca.SX.sym("rw", MAX_RIM), ca.SX.sym("bw", MAX_BASE), ca.SX.sym("sw", MAX_SIDE)
    prior = ca.SX.sym("prior", 2)  # taper prior mean, weight (px per rad)
    res, Cr, Cb, D, th = _glass_terms(v, hc, f, Rp, tp, kp, kw)
    r = ca.vertcat(*res, rw * f * _sampson(Cr, rim, MAX_RIM), bw * f * _sampson(Cb, base, MAX_BASE),
                   sw * f * _sampson(D, side, MAX_SIDE), prior[1] * (th - prior[0]))
    p = ca.vertcat(hc, f, ca.reshape(Rp, 9, 1), tp, ca.reshape(kp, 8, 1), kw, ca.reshape(rim, -1, 1), rw,
                   ca.reshape(base, -1, 1), bw, ca.reshape(side, -1, 1), sw, prior)
    F = ca.Function("glass_residuals", [v, p], [r, ca.jacobian(r, v)])
    _FUNCTION["F"] = F
    _FUNCTION["np"] = int(p.numel())
    _FUNCTION["nr"] = int(r.numel())
    return F


def _model_function():
    """CasADi ``G(v, q) -> (m, dm/dv)``: keypoint residuals (px), rim, base and side conics, prior; built once.

    The Sampson distances of the sampled points to the three conics are evaluated in numpy
    (`_sampson_np`) from ``m`` and chained with ``dm/dv``: the expression graph stays small.
    The Jacobian is dense, so that both outputs are plain column-major buffers (`_residual_evaluator`).
    """
    if "G" in _FUNCTION:
        return _FUNCTION["G"]
    import casadi as ca

    v = ca.SX.sym("v", 5)
    q = ca.SX.sym("q", 2 + 9 + 3 + 8 + 4 + 2)
    hc, f = q[0], q[1]
    Rp = ca.reshape(q[2:11], 3, 3)
    tp = q[11:14]
    kp = ca.reshape(q[14:22], 4, 2)
    kw = q[22:26]
    prior = q[26:28]
    res, Cr, Cb, D, th = _glass_terms(v, hc, f, Rp, tp, kp, kw)
    # Conics are defined up to scale: normalise them so that float64 keeps their precision.
    Cr, Cb, D = Cr / ca.norm_fro(Cr), Cb / ca.norm_fro(Cb), D / ca.norm_fro(D)
    m = ca.vertcat(*res, ca.reshape(Cr, 9, 1), ca.reshape(Cb, 9, 1), ca.reshape(D, 9, 1), prior[1] * (th - prior[0]))
    G = ca.Function("glass_model", [v, q], [m, ca.densify(ca.jacobian(m, v))], {"cse": True})
    _FUNCTION["G"] = G
    return G


#: `_model_function`'s outputs are read from one buffer ``[m (36), dm/dv column-major (36 x 5), 0]``:
#: ``m`` has 8 keypoint rows, 3 conics of 9 and the prior; `_ZERO` indexes the final 0.
_M_SIZE, _ZERO = 36, 36 * 6


def _model_entry(k, row):
    """Buffer index of ``m[row]`` (``k = 0``) or of ``dm[row] / dv_{k-1}``."""
    return _M_SIZE * k + row


def _model_rows():
    """``(9, 6)`` buffer indices of the keypoint and prior rows of ``[J | r]``."""
    return np.array([[_model_entry(k, row) for k in (1, 2, 3, 4, 5, 0)] for row in (*range(8), 35)])


def _conic_index():
    """``(36, 18)`` buffer indices of the matrix ``B`` that turns `_sample_features` into Sampson terms.

    The conics are ``m[8 + 9 b + i + 3 j] = M_b[i, j]`` (column-major, block ``b``: rim, base,
    side). Rows ``12 b ...`` of ``B`` take block ``b``'s entries; its columns give, for ``M`` and
    for each ``dM/dv_k``: ``x'Mx`` (columns 0-5), ``(Mx)_0`` (6-11) and ``(Mx)_1`` (12-17).
    """
    idx = np.full((36, 18), _ZERO)
    for b in range(3):
        for k in range(6):
            for p in range(9):  # x'Mx = sum over i, j of M_ij x_i x_j
                idx[12 * b + p, k] = _model_entry(k, 8 + 9 * b + p)
            for j in range(3):  # (Mx)_i = sum over j of M_ij x_j, for i = 0, 1
                idx[12 * b + 9 + j, 6 + k] = _model_entry(k, 8 + 9 * b + 3 * j)
                idx[12 * b + 9 + j, 12 + k] = _model_entry(k, 8 + 9 * b + 1 + 3 * j)
    return idx


_MODEL_ROWS, _CONIC_INDEX = _model_rows(), _conic_index()


def _sample_features(samples):
    """``(n, 36)``: for a point ``x`` of block ``b``, columns ``12 b ...`` hold ``x_i x_j`` (index ``i + 3 j``) then ``x``."""
    x, spans = samples
    features = np.concatenate([(x[:, None, :] * x[:, :, None]).reshape(-1, 9), x], axis=1)
    F = np.zeros((len(x), 36))
    for b, sl in spans:
        F[sl, 12 * b : 12 * b + 12] = features[sl]
    return F


def _sampson_np(P, scale):
    """Sampson distances of points to their conics and their gradients in ``v``, times ``scale``: ``(n,)``, ``(n, 5)``.

    ``P`` ``(n, 18)`` holds each point's ``x'Mx``, ``(Mx)_0``, ``(Mx)_1`` for the conic ``M`` and
    each ``dM/dv_k`` (`_conic_index`). With ``g = Mx`` the distance is ``x'g / (2 |g_xy|)``,
    its derivative ``(x'dM x - x'g (g_xy . (dM x)_xy) / |g_xy|^2) / (2 |g_xy|)``.
    """
    N, g0, g1 = P[:, :6], P[:, 6:12], P[:, 12:]
    T = g0 * g0[:, :1] + g1 * g1[:, :1]  # |g_xy|^2, then g_xy . (dM_k x)_xy
    nrm = np.sqrt(T[:, 0]) + 1e-300
    c = (0.5 * scale) / nrm
    return c * N[:, 0], c[:, None] * (N[:, 1:] - (N[:, 0] / (nrm * nrm))[:, None] * T[:, 1:])


def _residual_evaluator(q, samples, f, sample_w):
    """``v -> [J | r]`` ``(n_r, 6)``: the Jacobian and the residuals (px) of one fit, rows keypoints, samples, prior.

    `_model_function` is evaluated through a CasADi buffer bound once to numpy arrays (no
    conversions per call); the samples' Sampson distances are chained with its Jacobian in a
    few vectorized numpy operations. One evaluator per fit: concurrent fits share no memory.
    """
    G = _model_function()
    buf, evaluate = G.buffer()
    v_in, q_in, out = np.zeros(5), np.array(q, dtype=np.float64), np.zeros(_ZERO + 1)
    buf.set_arg(0, memoryview(v_in))
    buf.set_arg(1, memoryview(q_in))
    buf.set_res(0, memoryview(out[:_M_SIZE]))
    buf.set_res(1, memoryview(out[_M_SIZE:_ZERO]))
    F = _sample_features(samples)
    n = len(F)
    model_rows = np.array([*range(8), n + 8])  # the keypoints' rows and the prior's

    def fun(v):
        v_in[:] = v
        evaluate()  # an SX function has no failure mode: no return code to check
        RJ = np.empty((n + 9, 6))
        RJ[model_rows] = out.take(_MODEL_ROWS)
        if n:
            RJ[8:-1, 5], RJ[8:-1, :5] = _sampson_np(F @ out.take(_CONIC_INDEX), f * sample_w)
        return RJ

    fun.keep_alive = (buf, v_in, q_in, out)  # `evaluate` holds neither the buffer object nor the arrays
    return fun


def _thin(pts, n):
    if len(pts) <= n:
        return pts
    return pts[np.linspace(0, len(pts) - 1, n).round().astype(int)]


def _pack(block, weight, n):
    pts = np.zeros((n, 2))
    w = np.zeros(n)
    block = _thin(block, n)
    pts[: len(block)] = block
    w[: len(block)] = weight
    return pts, w


@dataclass
class _Problem:
    base_p: np.ndarray
    n_kp: int
    n_samples: int


def _parameters(hc, f, Rp, tp, kp_n, kw, rim, base, side, prior, sample_w):
    rim_p, rim_w = _pack(rim, sample_w, MAX_RIM)
    base_p, base_w = _pack(base, sample_w, MAX_BASE)
    side_p, side_w = _pack(side, sample_w, MAX_SIDE)
    return np.concatenate([[hc, f], Rp.reshape(-1, order="F"), tp, kp_n.reshape(-1, order="F"), kw,
                           rim_p.reshape(-1, order="F"), rim_w, base_p.reshape(-1, order="F"), base_w,
                           side_p.reshape(-1, order="F"), side_w, prior])


def _solve_lm(fun, v0, opt, lower, upper):
    """IRLS Levenberg-Marquardt on the pseudo-Huber cost of ``fun(v) = [J | r]``; returns v, r, J, weights, iterations, status."""
    delta = opt.robust_scale_px
    v = v0.copy()
    lam = 1e-3
    eye, tiny = np.eye(5), 1e-12 * np.eye(5)

    def robust(RJ):
        """The cost and ``sqrt(1 + (r / delta)^2)``, the inverse of the IRLS weight; inf if a residual is not finite."""
        S = np.sqrt(1 + (RJ[:, 5] / delta) ** 2)
        c = float(np.sum(2 * delta**2 * (S - 1)))
        return (c if math.isfinite(c) else math.inf), S

    RJ = fun(v)
    cost, S = robust(RJ)
    it = 0
    status = "max_iterations"
    for _ in range(opt.iterations):
        it += 1
        N = RJ.T @ (RJ / S[:, None])  # [J'WJ, J'Wr] with the IRLS weights W = diag(1 / S)
        A, g = N[:5, :5], N[:5, 5]
        D = A * eye + tiny  # diag(A) + 1e-12 I
        improved = False
        for _ in range(10):
            step = solve(A + lam * D, g)
            vn = np.minimum(np.maximum(v - step, lower), upper)
            RJn = fun(vn)
            cn, Sn = robust(RJn)
            if cn < cost:
                improved = True
                dv = np.abs(vn - v).max()
                gain = (cost - cn) / max(cost, 1e-300)
                v, RJ, cost, S = vn, RJn, cn, Sn
                lam = max(lam / 5, 1e-9)
                break
            lam *= 8
        # Converged: no better step, a step below LM_STEP_TOL, or a relative gain below LM_GAIN_TOL.
        if not improved or dv < LM_STEP_TOL or gain < LM_GAIN_TOL:
            status = "converged"
            break
    return v, RJ[:, 5], RJ[:, :5], 1.0 / S, it, status


def _solve_ipopt(v0, p, opt, lower, upper):
    import casadi as ca

    key = "ipopt"
    if key not in _FUNCTION:
        F = _residual_function()
        v = ca.SX.sym("v", 5)
        pp = ca.SX.sym("p", _FUNCTION["np"])
        r = F(v, pp)[0]
        d = opt.robust_scale_px
        obj = ca.sum1(2 * d**2 * (ca.sqrt(1 + (r / d) ** 2) - 1))
        _FUNCTION[key] = ca.nlpsol("glass_fit", "ipopt", {"x": v, "p": pp, "f": obj},
                                   {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": 100})
    sol = _FUNCTION[key](x0=v0, p=p, lbx=lower, ubx=upper)
    stats = _FUNCTION[key].stats()
    return np.asarray(sol["x"]).ravel(), int(stats.get("iter_count", 0)), str(stats.get("return_status", ""))


def _check(camera, plane, evidence, options):
    as_instance("camera", camera, Camera, "geolevel Camera")
    if not isinstance(plane, Plane):
        raise DTypeError(f"`plane` must be a geolevel.pose.Plane, got {type(plane).__name__}")
    if not isinstance(evidence, GlassEvidence):
        raise DTypeError(f"`evidence` must be a GlassEvidence, got {type(evidence).__name__}")
    opt = as_options("options", options, LiftOptions, _DEFAULT_OPTIONS)
    return opt


def _ray_plane(ray, plane):
    den = float(ray @ plane.normal)
    if abs(den) < 1e-12:
        return None
    t = -plane.offset / den
    return None if t <= 0 else t * ray


def _initial(kp_n, has, hc, C, Cinv, plane, opt):
    """Base position, radius and height by a search over heights: the rim keypoints lifted to each.

    For each height the two rim-side keypoints are lifted onto the plane raised by it: their
    midpoint and half distance are the rim's centre and radius, the base keypoint's offset from
    the axis gives the base radius; the height whose model best reprojects the top-front and
    base keypoints wins. The error is often flat to rounding over many heights (the base radius
    clipped to the taper range), so the winner, hence the fit's start, depends on the last bits
    of this arithmetic: keep it as it is for reproducible results.
    """
    rays = np.concatenate([kp_n, np.ones((len(kp_n), 1))], axis=1)
    den = rays @ plane.normal
    # The rim below the camera: a plane raised to the camera's height would shrink the glass to nothing.
    hs = np.linspace(opt.height_range[0], min(opt.height_range[1], 0.95 * hc), 160)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(plane.offset - hs[:, None]) / den[None, :]  # (H, 4): ray parameter on each raised plane
        t[:, 0] = -plane.offset / den[0]
        P = t[:, :, None] * rays[None]  # camera frame
        Pp = P @ Cinv[:3, :3].T + Cinv[:3, 3]  # plane frame
        centre = 0.5 * (Pp[:, 2, :2] + Pp[:, 3, :2])
        r1 = 0.5 * np.linalg.norm(Pp[:, 2, :2] - Pp[:, 3, :2], axis=1)
        dist = np.linalg.norm(centre, axis=1)
        X = -centre / dist[:, None]
        d = Pp[:, 0, :2] - centre
        # The rim keypoints alone scale freely about the camera centre; the base keypoint fixes the
        # scale only once the base radius is held to a plausible taper.
        r0 = np.clip((d * X).sum(axis=1), r1 - hs * math.tan(opt.taper_range[1]), r1 - hs * math.tan(opt.taper_range[0]))
        tf = np.concatenate([centre + r1[:, None] * X, hs[:, None]], axis=1) @ C[:3, :3].T + C[:3, 3]
        bfp = np.concatenate([centre + r0[:, None] * X, np.zeros((len(hs), 1))], axis=1) @ C[:3, :3].T + C[:3, 3]
        err = ((bfp[:, :2] / bfp[:, 2:] - kp_n[0]) ** 2).sum(axis=1)
        if has[1]:
            err = err + ((tf[:, :2] / tf[:, 2:] - kp_n[1]) ** 2).sum(axis=1)
    # Only the keypoints present have rays (top_front is optional).
    ok = (t[:, has[:4]] > 0).all(axis=1) & (dist > 1.05 * r1) & (r1 > 0) & np.isfinite(err) & (tf[:, 2] > 0) & (bfp[:, 2] > 0)
    if not ok.any():
        return None
    k = int(np.flatnonzero(ok)[np.argmin(err[ok])])
    R1 = _clamp(float(r1[k]), *opt.radius_range)
    taper = _clamp(math.atan2(R1 - r0[k], hs[k]), *opt.taper_range)
    return np.array([centre[k, 0], centre[k, 1], math.log(R1), math.log(hs[k]), taper])


def liquid_from_contact(z_contact: float, bottom: float, meniscus: float, max_height: float) -> float:
    """Flat liquid height (m above the inner bottom) under a liquid line seen ``z_contact`` above the outer bottom.

    The line is the meniscus's top: the flat level lies ``meniscus`` below it, within
    ``[0, max_height]``; a line closer than that to the inner bottom is an empty glass's
    (there is no meniscus to subtract from nothing).

    Examples
    --------
    >>> round(liquid_from_contact(0.060, 0.007, 0.002, 0.1) * 1e3, 3), liquid_from_contact(0.008, 0.007, 0.002, 0.1)
    (51.0, 0.0)
    """
    if z_contact - bottom < meniscus:
        return 0.0
    return _clamp(z_contact - bottom - meniscus, 0.0, max_height)


def _clamp(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float, without numpy's per-call cost (NaN stays NaN)."""
    return min(max(x, lo), hi)


def _covariance(J, w, sigma):
    Jw = J * np.sqrt(w)[:, None]
    A = Jw.T @ Jw
    try:
        return sigma**2 * np.linalg.inv(A + 1e-18 * np.eye(5))
    except np.linalg.LinAlgError:
        return np.full((5, 5), np.inf)


def _liquid(kp_fluid_n, liquid_x, fit, Rp, tp, f, opt):
    """Contact height (m above the outer bottom) from the fluid keypoint and liquid-line points, and its std.

    ``kp_fluid_n`` ``(2,)`` (or None) and ``liquid_x`` ``(m, 3)`` are normalized, the latter
    homogeneous. A search over 241 heights ``z``, refined by a parabola through the best one and
    its neighbours. At each height the liquid-line points are scored by their Sampson distances
    to the image of the inner circle there, whose point conic is in closed form: the circle's
    plane maps to the image by ``H = Rp M``, ``M = [e_x, e_y, o]`` with ``o = (bx, by, z) + Rp' tp``
    the centre in the plane frame, so ``C = L' diag(1/r^2, 1/r^2, -1) L`` with ``L = M^-1 Rp'``.
    """
    bx, by, r1, h, th = fit
    t = math.tan(th)
    r0 = r1 - h * t
    X = np.array([-bx, -by]) / math.hypot(bx, by)  # from the axis toward the camera (its foot is the origin)
    z_lo, z_hi = opt.bottom, h
    zs = np.linspace(z_lo, z_hi, 241)
    cost = np.zeros_like(zs)
    r_in = r0 + zs * t - opt.wall * math.sqrt(1 + t * t)
    if kp_fluid_n is not None:
        # The inner wall's front point at each height, (bx, by, 0) + r_in X + z e_z in the plane frame, in the camera's.
        Q = (Rp[:, :2] @ [bx, by] + tp) + r_in[:, None] * (Rp[:, :2] @ X) + zs[:, None] * Rp[:, 2]
        e = f * (Q[:, :2] / Q[:, 2:] - kp_fluid_n)
        cost += (e**2).sum(axis=1)
    if len(liquid_x):
        d = opt.robust_scale_px
        x, n = liquid_x, len(liquid_x)
        o = Rp.T @ tp
        inv_s = 1.0 / (zs + o[2])
        L0 = Rp[:, 0] - ((bx + o[0]) * inv_s)[:, None] * Rp[:, 2]  # rows of L, (Z, 3) each
        L1 = Rp[:, 1] - ((by + o[1]) * inv_s)[:, None] * Rp[:, 2]
        L2 = inv_s[:, None] * Rp[:, 2]
        Cs = ((L0[:, :, None] * L0[:, None, :] + L1[:, :, None] * L1[:, None, :]) / (r_in**2)[:, None, None]
              - L2[:, :, None] * L2[:, None, :])  # (Z, 3, 3) point conics of the inner circles
        g = (Cs[:, :2].reshape(-1, 3) @ x.T).reshape(len(zs), 2, n)  # (Cx)_0, (Cx)_1
        xCx = (f / (2 * d)) * Cs.reshape(-1, 9) @ (x[:, :, None] * x[:, None, :]).reshape(n, 9).T
        u2 = xCx * xCx / (np.einsum("zkn,zkn->zn", g, g) + 1e-300)  # (Sampson distance / d)^2
        cost += opt.sample_weight**2 * 2 * d**2 * np.sum(np.sqrt(1 + u2) - 1, axis=1)
    k = int(np.argmin(cost))
    z = zs[k]
    curv = None
    if 0 < k < len(zs) - 1:
        c0, c1, c2 = cost[k - 1], cost[k], cost[k + 1]
        den = c0 - 2 * c1 + c2
        if den > 0:
            dz = zs[1] - zs[0]
            z = zs[k] + 0.5 * dz * (c0 - c2) / den
            curv = den / dz**2
    sigma = max(opt.pixel_sigma, 1e-9)
    std = math.sqrt(2 * sigma**2 / curv) if curv else float("inf")
    return _clamp(float(z), z_lo, z_hi), std


def lift_glass(evidence: GlassEvidence, camera: Camera, plane: Plane, options: LiftOptions | None = None) -> GlassEstimate:
    """Size, pose and fill of one glass from its image evidence, the support plane and intrinsics.

    Parameters
    ----------
    evidence : GlassEvidence
        At least ``bottom_front``, ``top_left`` and ``top_right``; the more evidence the better.
    camera : Camera
    plane : Plane
        The support plane in the camera frame (normal up).
    options : LiftOptions, optional

    Returns
    -------
    GlassEstimate
        ``"ok"``, or `CAMERA_BELOW_PLANE` (the plane is not below the camera: behind it or
        above it), `BASE_OFF_PLANE` (the base keypoint's ray misses the plane),
        `TOO_FEW_KEYPOINTS`, `NOT_UPRIGHT`, `MODEL_MISMATCH` or `NO_CONVERGENCE`, with the reason.

    Examples
    --------
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> est = lift_glass(GlassEvidence(np.full((5, 2), np.nan)), cam, Plane([0.0, -1.0, 0.0], 0.2))
    >>> est.status
    'too_few_keypoints'
    >>> lift_glass(GlassEvidence(np.zeros((5, 2))), cam, Plane([0.0, -1.0, 0.0], -0.2)).status
    'camera_below_plane'
    """
    t0 = time.perf_counter()
    opt = _check(camera, plane, evidence, options)
    kp = evidence.keypoints
    has = evidence.has_keypoint
    if plane.offset <= 0:
        return failure(R.CAMERA_BELOW_PLANE, f"the camera is {'on' if plane.offset == 0 else 'below'} the support plane "
                       f"(offset {plane.offset:.3f} m): the plane is behind or above it, no glass can stand on it in view", kp)
    if not (has[0] and has[2] and has[3]):
        missing = [n for n, ok in zip(KEYPOINT_NAMES[:4], has[:4]) if not ok]
        return failure(R.TOO_FEW_KEYPOINTS, f"missing keypoints {missing}: the base's front and both rim sides are needed", kp)
    K = camera.K
    f = 0.5 * (K[0, 0] + K[1, 1])
    kp_n = np.full((5, 2), np.nan)
    # Undistorted alone (`Camera.normalized`, the keypoints validated): the iteration runs until all its points
    # converge, and the search for the start (`_initial`) needs exactly these bits.
    kp_n[has] = unproject_normalized(camera.K, camera.dist, kp[has])[:, :2]
    samples, liquid_x = _normalized_samples(camera, evidence)
    C = plane_frame(plane)
    Cinv = np.linalg.inv(C)
    Rp, tp = C[:3, :3], C[:3, 3]
    hc = float(plane.offset)
    foot = _ray_plane(np.append(kp_n[0], 1.0), plane)
    if foot is None:
        return failure(R.BASE_OFF_PLANE, "the base keypoint's ray does not meet the plane in front of the camera "
                       "(it is above the horizon)", kp)
    # Upright: base-to-rim in the image runs along the image of the plane's normal.
    if has[1]:
        a = project_points(camera.K, camera.dist, np.stack([foot, foot + 0.05 * plane.normal]))
        d_axis, d_obs = a[1] - a[0], kp[1] - kp[0]
        ang = math.acos(_clamp(float(d_axis @ d_obs) / (math.hypot(*d_axis) * math.hypot(*d_obs) + 1e-12), -1.0, 1.0))
        if ang > opt.max_axis_angle:
            return failure(R.NOT_UPRIGHT, f"base-to-rim runs {math.degrees(ang):.0f} degrees off the plane's normal in the "
                           "image: the glass is not standing upright on the plane (lying or tilted)", kp)
    v0 = _initial(kp_n[:4], has, hc, C, Cinv, plane, opt)
    if v0 is None:
        return failure(R.NO_CONVERGENCE, "no height makes the rim keypoints a circle above the base", kp)
    kw = has[:4].astype(float)
    kp4 = np.where(np.isfinite(kp_n[:4]), kp_n[:4], 0.0)
    lower = np.array([-np.inf, -np.inf, math.log(opt.radius_range[0]), math.log(opt.height_range[0]), opt.taper_range[0]])
    upper = np.array([np.inf, np.inf, math.log(opt.radius_range[1]), math.log(opt.height_range[1]), opt.taper_range[1]])

    def run(prior):
        q = np.concatenate([[hc, f], Rp.reshape(-1, order="F"), tp, kp4.reshape(-1, order="F"), kw, prior])
        fun = _residual_evaluator(q, samples, f, opt.sample_weight)
        if opt.solver == "ipopt":
            blocks = [np.zeros((0, 2))] * 3
            for k, sl in samples[1]:
                blocks[k] = samples[0][sl, :2]
            p = _parameters(hc, f, Rp, tp, kp4, kw, *blocks, prior, opt.sample_weight)
            v, its, st = _solve_ipopt(v0, p, opt, lower, upper)
            RJ = fun(v)
            r, J = RJ[:, 5], RJ[:, :5]
            w = 1.0 / np.sqrt(1 + (r / opt.robust_scale_px) ** 2)
            return v, r, J, w, its, st
        return _solve_lm(fun, v0, opt, lower, upper)

    v, r, J, w, its, st = run(np.array([0.0, 0.0]))
    n_obs = int(kw.sum() * 2 + len(samples[0]))
    used = np.abs(J).sum(axis=1) > 0
    rms = float(np.sqrt(np.mean(r[used] ** 2))) if used.any() else float("nan")
    sigma = max(opt.pixel_sigma, rms)
    cov = _covariance(J, w, sigma)
    std_taper = float(math.sqrt(max(cov[4, 4], 0.0)))
    taper_status, taper_reason = R.FITTED, "fitted to the evidence"
    diagnostics = {"solver": opt.solver, "solver_status": st, "iterations": its, "observations": n_obs}
    if not std_taper <= opt.max_taper_std:
        diagnostics["taper_unconstrained_deg"] = float(np.degrees(v[4]))
        diagnostics["taper_unconstrained_std_deg"] = float(np.degrees(std_taper))
        pw = sigma / opt.taper_prior_std
        v, r, J, w, its2, st = run(np.array([opt.taper_prior, pw]))
        its += its2
        diagnostics["solver_status"] = st
        cov = _covariance(J, w, sigma)
        taper_status = R.PRIOR
        taper_reason = (f"not identifiable from this evidence (std {np.degrees(std_taper):.1f} deg > "
                        f"{np.degrees(opt.max_taper_std):.1f}): held near {np.degrees(opt.taper_prior):.1f} +- "
                        f"{np.degrees(opt.taper_prior_std):.1f} deg")
        rms = float(np.sqrt(np.mean(r[:-1][used[:-1]] ** 2))) if used.any() else rms
    bx, by, r1, h, th = float(v[0]), float(v[1]), math.exp(v[2]), math.exp(v[3]), float(v[4])
    r0 = r1 - h * math.tan(th)
    if not math.isfinite(rms) or rms > opt.max_rms_px:
        return failure(R.MODEL_MISMATCH, f"the tapered cylinder leaves {rms:.1f} px RMS of reprojection error "
                       f"(> {opt.max_rms_px:g}): not an upright tumbler-like glass (stemmed, lying, or wrong keypoints)", kp)
    if math.hypot(bx, by) <= r1 * 1.05:
        return failure(R.MODEL_MISMATCH, "the fitted glass would stand around the camera's foot", kp)
    try:
        container = frustum("unknown-glass", bottom_outer_radius=r0, top_outer_radius=r1, height=h, wall=opt.wall, bottom=opt.bottom)
    except GeometryError as err:
        return failure(R.MODEL_MISMATCH, f"the fitted glass is not a glass with the assumed wall and bottom: {err}", kp)
    std = {"x": math.sqrt(max(cov[0, 0], 0)), "y": math.sqrt(max(cov[1, 1], 0)), "radius": r1 * math.sqrt(max(cov[2, 2], 0)),
           "height": h * math.sqrt(max(cov[3, 3], 0)), "taper": math.sqrt(max(cov[4, 4], 0))}
    dcov = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    corr = cov / np.outer(dcov, dcov)
    diagnostics["correlation"] = {"taper_height": float(corr[4, 3]), "taper_radius": float(corr[4, 2]),
                                  "taper_y": float(corr[4, 1]), "radius_height": float(corr[2, 3])}
    qs = {"radius": R.FITTED, "height": R.FITTED, "taper": taper_status, "pose": R.FITTED,
          "wall": R.ASSUMED, "bottom": R.ASSUMED}
    qr = {"taper": taper_reason, "wall": f"not visible: {opt.wall * 1e3:g} mm assumed (LiftOptions.wall)",
          "bottom": f"not visible: {opt.bottom * 1e3:g} mm assumed (LiftOptions.bottom)"}
    for name, scale in (("radius", r1), ("height", h)):
        if std[name] > 0.05 * scale:
            qs[name] = R.WEAK
            qr[name] = f"std {std[name] * 1e3:.1f} mm is over 5 % of it"
    T = _standing(C, bx, by)
    model_kp = np.full((5, 2), np.nan)
    # Liquid.
    z_c, std_z = None, float("inf")
    if has[4] or len(liquid_x):
        z_c, std_z = _liquid(kp_n[4] if has[4] else None, liquid_x, (bx, by, r1, h, th), Rp, tp, f, opt)
    hmax = container.max_height()  # the capacity is then container.volume(hmax), without computing hmax again
    if z_c is None:
        liquid_h = volume = fill = None
        qs["liquid"] = R.NOT_SEEN
        qr["liquid"] = "no fluid keypoint and no liquid line in the evidence"
    else:
        liquid_h = liquid_from_contact(z_c, opt.bottom, opt.meniscus, hmax)
        volume = container.volume(liquid_h)
        fill = liquid_h / hmax
        qs["liquid"] = R.FITTED if std_z < 0.05 * hmax else R.WEAK
        qr["liquid"] = f"contact height std {std_z * 1e3:.1f} mm; bottom {opt.bottom * 1e3:g} mm and meniscus {opt.meniscus * 1e3:g} mm assumed"
    std["contact_height"] = std_z
    model_kp = _model_keypoints(camera, T, np.array([-bx, -by, hc]), r0, r1, h, z_c if z_c is not None else h / 2, opt.wall)
    if z_c is None:
        model_kp[4] = np.nan
    conf = math.exp(-rms / (2 * opt.robust_scale_px)) * (0.8 if taper_status == R.PRIOR else 1.0) * float(evidence.score)
    if qs["liquid"] == R.WEAK:
        conf *= WEAK_LIQUID_CONFIDENCE
    std["bottom"] = opt.bottom_std
    if volume is not None:
        std["volume"] = R.volume_std(r1, h, th, opt.wall, opt.bottom, liquid_h, std, diagnostics["correlation"], opt.bottom_std, std_z)
    diagnostics["meniscus"] = opt.meniscus
    diagnostics["lift_ms"] = (time.perf_counter() - t0) * 1e3
    return GlassEstimate(status=R.OK, reason="", confidence=_clamp(conf, 0.0, 1.0), radius=r1, bottom_radius=r0, height=h,
                         taper=th, wall=opt.wall, bottom=opt.bottom, contact_height=z_c, liquid_height=liquid_h,
                         fill_fraction=fill, volume=volume, capacity=container.volume(hmax), camera_from_container=T,
                         keypoints=model_kp, observed_keypoints=kp.copy(), std=std, quantity_status=qs, quantity_reason=qr,
                         rms_px=rms, diagnostics=diagnostics)


def with_options(options: LiftOptions | None = None, **changes) -> LiftOptions:
    """``options`` (default `LiftOptions()`) with some fields changed, validated.

    Examples
    --------
    >>> with_options(wall=3e-3).wall
    0.003
    """
    return replace(options or LiftOptions(), **changes)
