"""Robust model fitting with one open protocol (after scikit-image's ``measure.fit``).

A model class has ``from_estimate(data)`` returning a fitted model, or a falsy `FitFailure`
carrying a message, and a ``residuals(data)`` method giving one distance per row of ``data``.
`ransac` fits any such class: lines, ellipses, cubic Bezier curves, anything written to the protocol.
A class may also offer ``sample_residuals(data, samples)`` with a ``SAMPLE_SIZE``: for ``T``
minimal samples ``(T, SAMPLE_SIZE)`` at once, the ``(T, N)`` residuals of their models and a
``(T,)`` bool saying which samples gave one: the models ``from_estimate`` would fit, to
floating-point rounding (a degenerate sample decided by rounding can go either way: about 1 in
10,000 on integer grids and line pairs); `ransac` then scores its trials in small batches.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> x = np.linspace(0, 100, 50)
>>> pts = np.stack([x, 0.2 * x + 5], axis=1)
>>> pts[[3, 17, 30]] += [0, 40]                       # three outliers at known indices
>>> model, inliers = ransac(pts, LineModel, min_samples=2, residual_threshold=1.0, rng=rng)
>>> np.flatnonzero(~inliers).tolist()
[3, 17, 30]
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np

from .errors import InputError

#: Refits on the grown inlier set after the search (`ransac`'s local optimisation).
LO_STEPS = 2

#: Trials `ransac` scores at once for a class with ``sample_residuals``.
RANSAC_BATCH = 16

#: `CubicBezierModel`'s refinement stops once a step moves the curve's points by less than this
#: (rms, in the data's unit: px for image curves). Contact-line points scatter by tenths of a
#: pixel; the last iterations of a linearly converging fit only move the curve by hundredths.
BEZIER_STEP_TOL = 0.01


@dataclass(frozen=True)
class FitFailure:
    """A failed fit: falsy, with the reason."""

    message: str

    def __bool__(self) -> bool:
        return False


@dataclass(frozen=True)
class LineModel:
    """A 2D line ``{p : dot(normal, p) = offset}`` fitted by total least squares.

    Examples
    --------
    >>> m = LineModel.from_estimate(np.array([[0.0, 1.0], [2.0, 1.0]]))
    >>> m.residuals(np.array([[5.0, 3.0]]))
    array([2.])
    """

    normal: np.ndarray
    offset: float

    @classmethod
    def from_estimate(cls, data):
        p = np.asarray(data, dtype=np.float64)
        if len(p) < 2:
            return FitFailure(f"a line needs 2 points, got {len(p)}")
        c = p.mean(axis=0)
        _, s, vt = np.linalg.svd(p - c, full_matrices=False)
        if s[0] <= 0:
            return FitFailure("all points coincide")
        n = vt[-1]
        return cls(n, float(n @ c))

    def residuals(self, data) -> np.ndarray:
        return np.abs(np.asarray(data, dtype=np.float64) @ self.normal - self.offset)

    SAMPLE_SIZE = 2

    @classmethod
    def sample_residuals(cls, data, samples):
        """Residuals of ``data`` to the lines through each row of point pairs ``samples`` ``(T, 2)``, at once.

        The batched form of ``from_estimate`` on 2 points (the line through both) then
        ``residuals``; a pair of coinciding points gives no line (its row is inf).

        Examples
        --------
        >>> pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
        >>> res, ok = LineModel.sample_residuals(pts, np.array([[0, 1], [0, 0]]))
        >>> res[0].tolist(), ok.tolist()
        ([0.0, 0.0, 2.0], [True, False])
        """
        p = np.asarray(data, dtype=np.float64)
        idx = np.asarray(samples, dtype=np.int64).reshape(-1, cls.SAMPLE_SIZE)
        a, b = p[idx[:, 0]], p[idx[:, 1]]
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        ok = (length > 0) & np.isfinite(length)
        n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.where(ok, length, 1.0)[:, None]
        res = np.abs(p @ n.T - (n * a).sum(axis=1)).T
        return np.where(ok[:, None], res, np.inf), ok


def parabolic_peaks(values, offsets) -> np.ndarray:
    """``(N,)`` sub-sample peak positions of ``(N, K)`` profiles sampled at ``(K,)`` evenly spaced ``offsets``.

    Each row's maximum (kept off the ends) is refined by the parabola through it and its two
    neighbours, by at most half a step; a row whose neighbourhood is not concave keeps the sample.

    Examples
    --------
    >>> offs = np.arange(-2.0, 2.5, 0.5)
    >>> parabolic_peaks(-(offs[None, :] - 0.3) ** 2, offs).round(6).tolist()
    [0.3]
    """
    v = np.asarray(values, dtype=np.float64)
    offs = np.asarray(offsets, dtype=np.float64)
    k = np.clip(np.argmax(v, axis=1), 1, len(offs) - 2)
    rows = np.arange(len(v))
    a, b, c = v[rows, k - 1], v[rows, k], v[rows, k + 1]
    den = a - 2 * b + c
    frac = np.where(den < 0, 0.5 * (a - c) / np.where(den < 0, den, -1.0), 0.0)
    return offs[k] + np.clip(frac, -0.5, 0.5) * (offs[1] - offs[0])


#: Parameter range beyond [0, 1] over which a minimal sample's curve is scored (`sample_residuals`).
SAMPLE_EXTEND = 0.25


def bezier_basis(t) -> np.ndarray:
    """``(N, 4)`` cubic Bernstein basis at parameters ``t``.

    Examples
    --------
    >>> bezier_basis([0.0, 0.5]).tolist()
    [[1.0, 0.0, 0.0, 0.0], [0.125, 0.375, 0.375, 0.125]]
    """
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    s = 1.0 - t
    st = s * t
    # Columns written in place: the fits call this on a few dozen points, where np.stack's
    # Python costs more than the arithmetic.
    out = np.empty((len(t), 4))
    np.multiply(s * s, s, out=out[:, 0])
    np.multiply(3.0 * s, st, out=out[:, 1])
    np.multiply(3.0 * st, t, out=out[:, 2])
    np.multiply(t * t, t, out=out[:, 3])
    return out


@dataclass(frozen=True)
class CubicBezierModel:
    """A cubic Bezier curve in the image: 4 control points, fit to ordered points.

    ``from_estimate`` orders the points along their principal direction, assigns chord-length
    parameters, solves the least-squares control points, then refines control points and
    parameters jointly (Levenberg-Marquardt); four points are interpolated exactly.

    Examples
    --------
    >>> t = np.linspace(0, 1, 30)
    >>> ctrl = np.array([[0.0, 0.0], [30.0, 20.0], [70.0, 20.0], [100.0, 0.0]])
    >>> pts = bezier_basis(t) @ ctrl
    >>> m = CubicBezierModel.from_estimate(pts)
    >>> float(m.residuals(pts).max()) < 0.05  # px, for points 100 px apart
    True
    """

    control_points: np.ndarray

    @classmethod
    def from_estimate(cls, data, iterations: int | None = None):
        """Least-squares fit; 4 points are interpolated exactly (no parameter correction)."""
        p = np.asarray(data, dtype=np.float64)
        if len(p) < 4:
            return FitFailure(f"a cubic Bezier needs 4 points, got {len(p)}")
        if not np.all(np.isfinite(p)):
            return FitFailure("non-finite points")
        iterations = (0 if len(p) == 4 else 6) if iterations is None else iterations
        # A few dozen points: numpy's wrappers cost more than the arithmetic, so the steps below
        # take the direct forms of the same computations (LAPACK's gesdd and gelsd, as
        # np.linalg.svd and lstsq call them; the norm and the parameters from their parts).
        q = p - p.mean(axis=0)
        _, s, vt = _svd(q)
        if s[0] <= 1e-9:
            return FitFailure("all points coincide")
        d = vt[0] if vt[0][0] >= 0 else -vt[0]
        p = p[np.argsort(q @ d, kind="stable")]
        step = p[1:] - p[:-1]
        seg = np.sqrt(np.add.reduce(step * step, axis=1))  # np.linalg.norm(step, axis=1)
        if len(p) == 4 and np.any(seg <= 0):
            return FitFailure("repeated points")
        t = np.empty(len(p))
        t[0] = 0.0
        np.cumsum(seg, out=t[1:])
        t /= seg.sum()
        ctrl = _lstsq(bezier_basis(t), p)
        if iterations > 0:
            ctrl, t = _refine_joint(ctrl, p, t, iterations)
        if not np.all(np.isfinite(ctrl)):
            return FitFailure("degenerate point set")
        return cls(ctrl)

    #: Points of a minimal sample (`sample_residuals`).
    SAMPLE_SIZE = 4

    @classmethod
    def sample_residuals(cls, data, samples):
        """Residuals of ``data`` to the curves through each row of ``samples`` ``(T, 4)``, at once.

        The batched form of ``from_estimate`` on 4 points (ordered along their principal
        direction, chord-length parameters, exact interpolation) then
        ``residuals(data, extend=SAMPLE_EXTEND)``.

        Returns
        -------
        residuals : (T, N) float64 array
        ok : (T,) bool array
            Which samples gave a curve (the others' rows are inf).

        Examples
        --------
        >>> t = np.linspace(0, 1, 12)
        >>> pts = bezier_basis(t) @ np.array([[0.0, 0.0], [30.0, 20.0], [70.0, 20.0], [100.0, 0.0]])
        >>> r, ok = CubicBezierModel.sample_residuals(pts, np.array([[0, 4, 7, 11], [1, 2, 3, 5], [2, 2, 2, 2]]))
        >>> one = CubicBezierModel.from_estimate(pts[[1, 2, 3, 5]]).residuals(pts, extend=SAMPLE_EXTEND)
        >>> r.shape, ok.tolist(), bool(np.allclose(r[1], one))
        ((3, 12), [True, True, False], True)
        """
        p = np.asarray(data, dtype=np.float64)
        idx = np.asarray(samples, dtype=np.int64).reshape(-1, cls.SAMPLE_SIZE)
        S = p[idx]  # (T, 4, 2)
        finite = np.isfinite(S).all(axis=(1, 2))
        S = np.where(finite[:, None, None], S, 0.0)
        Q = S - S.mean(axis=1, keepdims=True)
        _, sv, vt = np.linalg.svd(Q, full_matrices=False)
        d = vt[:, 0, :]
        d = np.where(d[:, :1] >= 0, d, -d)
        order = np.argsort(np.einsum("tkd,td->tk", Q, d), axis=1, kind="stable")
        S = S[np.arange(len(S))[:, None], order]
        step = S[:, 1:] - S[:, :-1]
        seg = np.sqrt(np.add.reduce(step * step, axis=2))  # np.linalg.norm(step, axis=2)
        ok = finite & (sv[:, 0] > 1e-9) & (seg > 0).all(axis=1)
        tt = np.zeros((len(S), 4))
        np.cumsum(seg, axis=1, out=tt[:, 1:])
        tt /= np.maximum(seg.sum(axis=1, keepdims=True), 1e-300)
        B = bezier_basis(tt.ravel()).reshape(len(S), 4, 4)
        B = np.where(ok[:, None, None], B, np.eye(4))
        ctrl = np.linalg.solve(B, S)  # (T, 4, 2)
        ok &= np.isfinite(ctrl).all(axis=(1, 2))
        # A minimal sample's curve runs on past its outer points: the good points beyond them
        # must count for it, so it is scored over parameters extended by SAMPLE_EXTEND each way.
        poly = _polyline_basis(SAMPLE_EXTEND) @ ctrl  # (T, 49, 2)
        dist = _polyline_distance(p, poly)  # (T, N)
        return np.where(ok[:, None], dist, np.inf), ok

    def points(self, n: int = 50) -> np.ndarray:
        """``(n, 2)`` points at uniform parameters (TCLD samples 50)."""
        return bezier_basis(np.linspace(0.0, 1.0, n)) @ self.control_points

    def reach_residuals(self, data) -> np.ndarray:
        """Distances to the curve continued by `SAMPLE_EXTEND` each way (`ransac`'s growth step)."""
        return self.residuals(data, extend=SAMPLE_EXTEND)

    def residuals(self, data, extend: float = 0.0) -> np.ndarray:
        """Distance of each point to the curve (to its 32-segment polyline: ~0.02 px off).

        ``extend`` > 0 measures to the curve continued over parameters ``[-extend, 1 + extend]``
        (32 segments per unit of parameter).
        """
        p = np.asarray(data, dtype=np.float64)
        return _polyline_distance(p, _polyline_basis(extend) @ self.control_points)


def _svd(a: np.ndarray):
    """``np.linalg.svd(a, full_matrices=False)`` of a float64 ``(M, N)`` array: ``(u, s, vt)``.

    LAPACK's gesdd with the optimal workspace, as numpy calls it, without numpy's wrapper.
    """
    from scipy.linalg import lapack

    m, n = a.shape
    lwork, _ = lapack.dgesdd_lwork(m, n, compute_uv=1, full_matrices=0)
    u, s, vt, info = lapack.dgesdd(a, compute_uv=1, full_matrices=0, lwork=int(lwork))
    if info > 0:
        raise np.linalg.LinAlgError("SVD did not converge")
    return u, s, vt


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for a small float64 system, without numpy's ~5 us of Python per call.

    LAPACK's gesv, as numpy calls it; the LM loops here solve 5x5 and 8x8 systems thousands of
    times. Raises `numpy.linalg.LinAlgError` on a singular ``a``, as numpy does.

    Examples
    --------
    >>> solve(np.diag([2.0, 4.0]), np.array([1.0, 1.0])).tolist()
    [0.5, 0.25]
    """
    from scipy.linalg import lapack

    *_, x, info = lapack.dgesv(a, b)
    if info > 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return x


def _lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.lstsq(a, b, rcond=None)[0]`` for float64 ``a`` ``(M, N)``, ``b`` ``(M, K)``.

    LAPACK's gelsd with numpy's default cutoff and the optimal workspace, as numpy calls it.
    """
    from scipy.linalg import lapack

    m, n = a.shape
    rcond = np.finfo(np.float64).eps * max(m, n)
    work, iwork, _ = lapack.dgelsd_lwork(m, n, b.shape[1], cond=rcond)
    x, _, _, info = lapack.dgelsd(a, b, int(work), int(iwork), cond=rcond)
    if info > 0:
        raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")
    return x[:n]


def _polyline_params(extend: float) -> np.ndarray:
    """Parameters of the polyline a Bezier's distances are measured to: 32 segments per unit, over ``[-extend, 1 + extend]``."""
    return np.linspace(-extend, 1.0 + extend, 1 + int(round(32 * (1 + 2 * extend))))


@lru_cache(maxsize=4)
def _polyline_basis(extend: float) -> np.ndarray:
    """Read-only `bezier_basis` of `_polyline_params`: the same few matrices for every curve."""
    B = bezier_basis(_polyline_params(extend))
    B.setflags(write=False)
    return B


def _polyline_distance(p, poly):
    """``(..., N)`` distances of points ``p`` ``(N, 2)`` to polylines ``poly`` ``(..., M, 2)``."""
    # x and y apart (a trailing axis of 2 reduces slowly); the (..., N, M - 1) products are
    # computed in place: fresh temporaries of that size cost more than the arithmetic.
    ax, ay = poly[..., None, :-1, 0], poly[..., None, :-1, 1]  # (..., 1, M - 1)
    dx, dy = poly[..., None, 1:, 0] - ax, poly[..., None, 1:, 1] - ay
    L2 = np.maximum(dx * dx + dy * dy, 1e-30)
    wx, wy = p[:, None, 0] - ax, p[:, None, 1] - ay  # (..., N, M - 1)
    t = wx * dx
    t += wy * dy
    t /= L2
    np.maximum(t, 0.0, out=t)  # np.clip(t, 0, 1), without its Python
    np.minimum(t, 1.0, out=t)
    dx = t * dx
    wx -= dx  # the offset from the nearest point of each segment
    np.multiply(t, dy, out=dx)
    wy -= dx
    wx *= wx
    wy *= wy
    wx += wy
    return np.sqrt(wx.min(axis=-1))


def _derivative(ctrl, t):
    """``(N, 2)`` derivative of the curve ``ctrl`` at parameters ``t``."""
    s = 1.0 - t
    # Columns written in place, as in `bezier_basis`.
    basis = np.empty((len(t), 3))
    np.multiply(3.0 * s, s, out=basis[:, 0])
    np.multiply(6.0 * s, t, out=basis[:, 1])
    np.multiply(3.0 * t, t, out=basis[:, 2])
    return basis @ (ctrl[1:] - ctrl[:-1])


def _refine_joint(ctrl, p, t, iterations):
    """Levenberg-Marquardt on control points and parameters together (Schur complement on t).

    Alternating control-point solves and parameter projections converge linearly and stall;
    the joint problem has 8 + N unknowns whose normal equations reduce to an 8x8 system. The
    x and y control coordinates are kept apart (unknowns ``[c_x (4), c_y (4)]``): their blocks
    of the normal matrix are both ``B^T B``, and only the parameters couple them.

    The points are a few dozen: the cost is numpy's per-call overhead, so each step computes
    what it needs once (the accepted trial's basis and residuals start the next iteration).
    It stops after ``iterations`` steps, or once a step moves the points by less than
    `BEZIER_STEP_TOL` rms.
    """
    lam = 1e-3
    tol = len(p) * BEZIER_STEP_TOL**2
    B = bezier_basis(t)  # (N, 4)
    r = B @ ctrl - p  # (N, 2)
    f = float((r * r).sum())
    A = np.zeros((8, 8))
    A_diag = A.reshape(-1)[::9]  # a view of A's diagonal
    Cm = np.empty((8, len(p)))
    g_c = np.empty(8)
    for _ in range(iterations):
        d = _derivative(ctrl, t)  # (N, 2): d r_i / d t_i
        BtB = B.T @ B
        A[:4, :4] = BtB
        A[4:, 4:] = BtB
        # Cross terms d r_i / d c_kj . d r_i / d t_i = B_ik d_ij, at (4 j + k, i).
        np.multiply(B.T, d[:, 0], out=Cm[:4])
        np.multiply(B.T, d[:, 1], out=Cm[4:])
        D = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]  # (N,)
        g_c[:4] = B.T @ r[:, 0]
        g_c[4:] = B.T @ r[:, 1]
        g_t = d[:, 0] * r[:, 0] + d[:, 1] * r[:, 1]
        diag_a = A_diag.copy()
        for _ in range(8):
            Dl = D * (1 + lam) + 1e-12
            Dl[0] = Dl[-1] = 1e30  # the ends keep t = 0 and 1: the curve starts and ends at them
            S = A - (Cm / Dl) @ Cm.T
            S.reshape(-1)[::9] += lam * diag_a
            rhs = Cm @ (g_t / Dl) - g_c
            try:
                dc = solve(S, rhs)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            # A non-finite step (from a non-finite system) gives a non-finite cost: rejected below.
            dt = -(g_t + Cm.T @ dc) / Dl
            c_new = ctrl + dc.reshape(2, 4).T
            t_new = np.minimum(np.maximum(t + dt, 0.0), 1.0)
            B_new = bezier_basis(t_new)
            r_new = B_new @ c_new - p
            f_new = float((r_new * r_new).sum())
            if f_new < f:
                # For a least-squares step the cost falls by about the squared move of the points.
                settled = f - f_new < tol
                ctrl, t, f, B, r = c_new, t_new, f_new, B_new, r_new
                lam = max(lam / 10, 1e-9)
                break
            lam *= 10
        else:
            break
        if settled:
            break
    return ctrl, t


@dataclass(frozen=True)
class EllipseModel:
    """A 2D ellipse ``{p : [x y 1] C [x y 1]' = 0}``, any rotation, fitted by direct least squares.

    ``from_estimate`` is Fitzgibbon's ellipse-specific fit in Halir and Flusser's numerically
    stable form on centred, scaled points (5 points at least); ``residuals`` are Sampson
    distances (the algebraic distance over its gradient's norm: the geometric distance to first
    order, within a few per cent near the curve).

    Attributes
    ----------
    conic : (3, 3) float64 array
        Symmetric, scaled to unit Frobenius norm, negative inside.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    >>> pts = np.stack([50 + 30 * np.cos(t), 40 + 10 * np.sin(t)], axis=1)
    >>> m = EllipseModel.from_estimate(pts)
    >>> [round(float(v), 6) for v in m.center], [round(float(v), 6) for v in m.axes]
    ([50.0, 40.0], [30.0, 10.0])
    >>> round(float(m.residuals(np.array([[50.0, 50.5]]))[0]), 2)    # 0.5 px outside the lowest point
    0.49
    """

    conic: np.ndarray

    @classmethod
    def from_estimate(cls, data):
        p = np.asarray(data, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise InputError(f"`data` must be an (N, 2) array, got shape {p.shape}")
        if len(p) < 5:
            return FitFailure(f"an ellipse needs 5 points, got {len(p)}")
        if len(np.unique(p, axis=0)) < 5:
            return FitFailure("fewer than 5 distinct points: no single ellipse through them")
        m = p.mean(axis=0)
        s = float(np.sqrt(((p - m) ** 2).sum(axis=1).mean()))
        if not s > 0:
            return FitFailure("all points coincide")
        x, y = ((p - m) / s).T
        D1 = np.stack([x * x, x * y, y * y], axis=1)
        D2 = np.stack([x, y, np.ones_like(x)], axis=1)
        S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
        if not _scatter_ok(S3):
            return FitFailure("degenerate point set (collinear)")
        T = -np.linalg.solve(S3, S2.T)
        M = S1 + S2 @ T
        M = np.array([M[2] / 2, -M[1], M[0] / 2])  # C1^-1 M with C1 = [[0, 0, 2], [0, -1, 0], [2, 0, 0]]
        w, v = np.linalg.eig(M)
        if not _unique_conic(w):
            return FitFailure("the points fit a family of conics (two lines, or too few distinct points)")
        v = np.real(v)
        cond = 4 * v[0] * v[2] - v[1] ** 2
        ok = np.flatnonzero(cond > 0)
        if len(ok) == 0:
            return FitFailure("the points lie on no ellipse (a hyperbola or a line fits them)")
        a1 = v[:, ok[np.argmin(np.abs(np.real(w[ok])))]]
        a, b, c = a1
        d, e, f = T @ a1
        Cn = np.array([[a, b / 2, d / 2], [b / 2, c, e / 2], [d / 2, e / 2, f]])
        if not _ellipse_ok(Cn):
            return FitFailure("the fitted conic is not an ellipse")
        H = np.array([[1 / s, 0, -m[0] / s], [0, 1 / s, -m[1] / s], [0, 0, 1]])  # pixels to normalized
        C = H.T @ Cn @ H
        C = C / np.linalg.norm(C)
        centre = np.linalg.solve(C[:2, :2], -C[:2, 2])
        if np.append(centre, 1.0) @ C @ np.append(centre, 1.0) > 0:
            C = -C
        if not np.all(np.isfinite(C)):
            return FitFailure("degenerate point set")
        return cls(C)

    #: Points of a minimal sample (`sample_residuals`).
    SAMPLE_SIZE = 5

    @classmethod
    def sample_residuals(cls, data, samples):
        """Residuals of ``data`` to the ellipses through each row of ``samples`` ``(T, 5)``, at once.

        The batched form of ``from_estimate`` on 5 points then ``residuals``, with the same
        degeneracy tests (`_scatter_ok`, `_ellipse_ok`).

        Returns
        -------
        residuals : (T, N) float64 array
        ok : (T,) bool array
            Which samples gave an ellipse (the others' rows are inf).

        Examples
        --------
        >>> t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        >>> pts = np.stack([50 + 30 * np.cos(t), 40 + 10 * np.sin(t)], axis=1)
        >>> r, ok = EllipseModel.sample_residuals(pts, np.array([[0, 2, 5, 7, 9], [0, 1, 2, 3, 4]]))
        >>> bool(np.allclose(r[0], EllipseModel.from_estimate(pts[[0, 2, 5, 7, 9]]).residuals(pts))), r.shape, ok.tolist()
        (True, (2, 12), [True, True])
        """
        p = np.asarray(data, dtype=np.float64)
        idx = np.asarray(samples, dtype=np.int64).reshape(-1, cls.SAMPLE_SIZE)
        P = p[idx]  # (T, 5, 2)
        nT = len(P)
        finite = np.all(np.isfinite(P), axis=(1, 2))
        P = np.where(finite[:, None, None], P, 0.0)
        same = np.all(P[:, :, None, :] == P[:, None, :, :], axis=3)  # (T, 5, 5) identical points
        finite &= same.sum(axis=(1, 2)) == cls.SAMPLE_SIZE  # only the diagonal: 5 distinct points
        m = P.mean(axis=1)
        s = np.sqrt(((P - m[:, None]) ** 2).sum(axis=2).mean(axis=1))
        ok = finite & (s > 0)
        s_safe = np.where(ok, s, 1.0)
        q = (P - m[:, None]) / s_safe[:, None, None]
        x, y = q[..., 0], q[..., 1]
        D1 = np.stack([x * x, x * y, y * y], axis=2)
        D2 = np.stack([x, y, np.ones_like(x)], axis=2)
        S1 = np.einsum("tki,tkj->tij", D1, D1)
        S2 = np.einsum("tki,tkj->tij", D1, D2)
        S3 = np.einsum("tki,tkj->tij", D2, D2)
        near = _near_boundary(_scatter_rel(S3), SCATTER_REL_DET)
        ok &= _scatter_ok(S3)
        S3 = np.where(ok[:, None, None], S3, np.eye(3))
        Tm = -np.linalg.solve(S3, np.transpose(S2, (0, 2, 1)))
        M = S1 + S2 @ Tm
        M = np.stack([M[:, 2] / 2, -M[:, 1], M[:, 0] / 2], axis=1)
        ok &= np.all(np.isfinite(M), axis=(1, 2))
        M = np.where(ok[:, None, None], M, np.eye(3))
        w, v = np.linalg.eig(M)
        ok &= _unique_conic(w)
        v = np.real(v)
        cond = 4 * v[:, 0, :] * v[:, 2, :] - v[:, 1, :] ** 2  # (T, 3) per eigenvector
        score = np.where(cond > 0, np.abs(np.real(w)), np.inf)
        ok &= np.isfinite(score).any(axis=1)
        pick = np.argmin(score, axis=1)
        a1 = v[np.arange(nT), :, pick]  # (T, 3)
        def_ = np.einsum("tij,tj->ti", Tm, a1)
        a, b, c = a1[:, 0], a1[:, 1], a1[:, 2]
        d, e, f = def_[:, 0], def_[:, 1], def_[:, 2]
        Cn = np.stack([np.stack([a, b / 2, d / 2], 1), np.stack([b / 2, c, e / 2], 1), np.stack([d / 2, e / 2, f], 1)], 1)
        near |= _near_boundary(_ellipse_rel(Cn), ELLIPSE_REL_DET)
        ok &= _ellipse_ok(Cn)
        H = np.zeros((nT, 3, 3))
        H[:, 0, 0] = H[:, 1, 1] = 1 / s_safe
        H[:, 0, 2], H[:, 1, 2], H[:, 2, 2] = -m[:, 0] / s_safe, -m[:, 1] / s_safe, 1.0
        C = np.transpose(H, (0, 2, 1)) @ Cn @ H
        C = C / np.maximum(np.linalg.norm(C, axis=(1, 2)), 1e-300)[:, None, None]
        A = np.where(ok[:, None, None], C[:, :2, :2], np.eye(2))
        centre = np.linalg.solve(A, -C[:, :2, 2:3])[..., 0]
        ch = np.concatenate([centre, np.ones((nT, 1))], axis=1)
        flip = np.einsum("ti,tij,tj->t", ch, C, ch) > 0
        C = np.where(flip[:, None, None], -C, C)
        ok &= np.all(np.isfinite(C), axis=(1, 2))
        X = np.concatenate([p, np.ones((len(p), 1))], axis=1)  # (N, 3)
        g = np.einsum("ni,tij->tnj", X, C)
        r = np.where(ok[:, None], np.abs((g * X[None]).sum(axis=2)) / (2 * np.hypot(g[..., 0], g[..., 1]) + 1e-300), np.inf)
        # A sample whose degeneracy test is decided within rounding is refit one by one, so that
        # both paths agree on which samples give an ellipse.
        for t in np.flatnonzero(near & finite):
            one = cls.from_estimate(p[idx[t]])
            ok[t] = bool(one)
            r[t] = one.residuals(p) if one else np.inf
        return r, ok

    @property
    def center(self) -> np.ndarray:
        """``(2,)`` the ellipse's centre (px)."""
        return np.linalg.solve(self.conic[:2, :2], -self.conic[:2, 2])

    @property
    def shape_matrix(self) -> np.ndarray:
        """``(2, 2)`` S with the ellipse ``{c + S^(1/2) u : |u| = 1}``: its extent along a unit n is ``sqrt(n' S n)``."""
        A = self.conic[:2, :2]
        c = self.center
        k = -(np.append(c, 1.0) @ self.conic @ np.append(c, 1.0))
        return k * np.linalg.inv(A)

    @property
    def axes(self) -> np.ndarray:
        """``(2,)`` semi-axes (px), larger first."""
        return np.sqrt(np.maximum(np.linalg.eigvalsh(self.shape_matrix), 0.0))[::-1]

    def points(self, t) -> np.ndarray:
        """``(N, 2)`` points at parameters ``t`` (rad) of ``c + S^(1/2) [cos t, sin t]``."""
        w, V = np.linalg.eigh(self.shape_matrix)
        R = V * np.sqrt(np.maximum(w, 0.0))
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        return self.center + np.stack([np.cos(t), np.sin(t)], axis=1) @ R.T

    def residuals(self, data) -> np.ndarray:
        p = np.asarray(data, dtype=np.float64)
        x = np.concatenate([p, np.ones((len(p), 1))], axis=1)
        g = x @ self.conic
        return np.abs((g * x).sum(axis=1)) / (2 * np.hypot(g[:, 0], g[:, 1]) + 1e-300)


#: Relative size below which a conic fit's point scatter (``det S3 / (tr S3 / 3)^3``) is
#: singular: the points lie on a line.
SCATTER_REL_DET = 1e-12
#: Relative size below which a normalised conic's ``det A / |C|^2`` is not an ellipse's: a
#: parabola, a line pair (two straight edges) or a hyperbola. An ellipse of axis ratio r gives
#: about 1 / r^2 (a rim seen at 1 degree of elevation about 3e-4).
ELLIPSE_REL_DET = 1e-6


def _scatter_rel(S3):
    tr = np.trace(S3, axis1=-2, axis2=-1) / 3.0
    return np.linalg.det(S3) / np.maximum(tr, 1e-300) ** 3


def _scatter_ok(S3):
    """Whether ``(..., 3, 3)`` scatter matrices of ``[x, y, 1]`` are regular (not all points on one line)."""
    return _scatter_rel(S3) > SCATTER_REL_DET


def _ellipse_rel(Cn):
    return np.linalg.det(Cn[..., :2, :2]) / np.maximum(np.sum(Cn * Cn, axis=(-2, -1)), 1e-300)


def _ellipse_ok(Cn):
    """Whether ``(..., 3, 3)`` conics (in normalised coordinates) are ellipses with some margin."""
    return _ellipse_rel(Cn) > ELLIPSE_REL_DET


#: Second-smallest over largest eigenvalue magnitude of the direct fit's 3x3 problem below
#: which the conic is not unique: a pencil of conics fits the points (two lines, a repeat).
UNIQUE_CONIC_REL = 1e-9


def _unique_conic(w):
    """Whether ``(..., 3)`` eigenvalues leave one conic: only one of them near zero."""
    a = np.sort(np.abs(w), axis=-1)
    return a[..., 1] > UNIQUE_CONIC_REL * np.maximum(a[..., 2], 1e-300)


def _near_boundary(rel, threshold):
    """Whether relative sizes lie within a factor of 2 of a degeneracy threshold (decided by rounding)."""
    return (rel > 0.5 * threshold) & (rel < 2.0 * threshold)


def ransac(data, model_class, *, min_samples: int, residual_threshold: float, max_trials: int = 100,
           stop_inlier_fraction: float = 1.0, rng=None):
    """Fit ``model_class`` robustly: best consensus of random minimal samples, then a refit.

    Parameters
    ----------
    data : (N, D) array
    model_class : class with ``from_estimate`` and ``residuals`` (see module docstring)
    min_samples : int
    residual_threshold : float
        Inlier distance.
    stop_inlier_fraction : float
        Stop early once a model has this share of inliers (1.0: only when all are).
    rng : np.random.Generator, int or None

    Returns
    -------
    model : fitted model, or a falsy `FitFailure` with the reason
    inliers : (N,) bool array (all False on failure)
    """
    pts = np.asarray(data, dtype=np.float64)
    if pts.ndim != 2:
        raise InputError(f"`data` must be an (N, D) array, got shape {pts.shape}")
    if not residual_threshold > 0:
        raise InputError(f"`residual_threshold` must be > 0, got {residual_threshold}")
    n = len(pts)
    none = np.zeros(n, dtype=bool)
    if n < min_samples:
        return FitFailure(f"{n} points, {min_samples} needed"), none
    gen = np.random.default_rng(rng)
    best, best_count, best_err = None, -1, np.inf
    trials = min(max_trials, comb(n, min_samples))
    batched = hasattr(model_class, "sample_residuals") and getattr(model_class, "SAMPLE_SIZE", None) == min_samples
    done = 0
    while done < trials:
        # Batched classes score RANSAC_BATCH trials at a time (memory stays bounded); others
        # one by one. Each trial's sample: the indices of the min_samples smallest of n uniform
        # draws, a uniform subset without replacement.
        k = min(RANSAC_BATCH if batched else 1, trials - done)
        samples = np.argpartition(gen.random((k, n)), min_samples - 1, axis=1)[:, :min_samples] if n > min_samples else \
            np.broadcast_to(np.arange(n), (k, n)).copy()
        done += k
        if batched:
            res_all, ok_all = model_class.sample_residuals(pts, samples)
        else:
            model = model_class.from_estimate(pts[samples[0]])
            res_all, ok_all = (model.residuals(pts)[None], np.array([True])) if model else (np.full((1, n), np.inf), np.array([False]))
        inl_all = res_all < residual_threshold
        counts = np.where(ok_all, inl_all.sum(axis=1), -1)
        # Truncated squared errors; np.fmin takes NaN residuals to the threshold (as infinite).
        errs = np.where(ok_all, (np.fmin(res_all, residual_threshold) ** 2).sum(axis=1), np.inf)
        # The trials in order until the first that reaches the stop share (it stops the search):
        # the best of them by inlier count, then by truncated squared error, then by order.
        reach = np.flatnonzero(ok_all & (counts / n >= stop_inlier_fraction))
        upto = int(reach[0]) + 1 if len(reach) else k
        t = int(np.lexsort((np.arange(upto), errs[:upto], -counts[:upto]))[0])
        if ok_all[t] and (counts[t] > best_count or (counts[t] == best_count and errs[t] < best_err)):
            best, best_count, best_err = inl_all[t], int(counts[t]), float(errs[t])
        if len(reach):
            break
    if best is None or best_count < min_samples:
        return FitFailure("no sample gave a model with enough inliers"), none
    final = model_class.from_estimate(pts[best])
    if not final:
        return final, none
    # Local optimisation: a minimal sample's consensus misses good points that its refit
    # takes in; refit on the grown set while it grows (at most LO_STEPS times). A curve is
    # grown along its continuation (``reach_residuals``), so good points past its ends join.
    for _ in range(LO_STEPS):
        reach = getattr(final, "reach_residuals", final.residuals)(pts) < residual_threshold
        if reach.sum() <= best.sum():
            break
        better = model_class.from_estimate(pts[reach])
        if not better:
            break
        best, final = reach, better
    return final, final.residuals(pts) < residual_threshold
