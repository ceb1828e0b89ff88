"""Level hypotheses: under a known pose the whole contact line is a function of one height.

For each candidate height the contact curve is built on the inner wall (lifted by the expected
meniscus), moved to where it is seen through the front wall (parallel-plate refraction), and
projected. Its scores are the oriented edge response along it and the change of appearance
across it, each averaged over the visible points of a half; where the back half is seen, the
two halves combine as a weighted geometric mean (the back half weighted less), so that a line
on one half only (an object's edge) scores low.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import project_points
from ..physics import meniscus_seen, wall_ior, wall_shift
from ..tolerances import NORM_EPS
from ..validate import as_direction, as_options
from .evidence import Evidence, oriented_response, sample
from .options import EstimatorOptions


@dataclass(frozen=True)
class CurveSet:
    """Projected contact curves of J hypotheses, n generators each.

    Attributes
    ----------
    xy : (J, n, 2) float64 array
        Image pixels (NaN where there is no point).
    normals : (J, n, 2) float64 array
        Unit image normals of the curves.
    front : (J, n) bool array
        The point is on the wall half facing the camera.
    points_in_container : (J, n, 3) float64 array
        Contact points on the inner wall.
    """

    xy: np.ndarray
    normals: np.ndarray
    front: np.ndarray
    points_in_container: np.ndarray


def seen_offset(container, options: EstimatorOptions) -> float:
    """Height (m) of the seen contact line above the flat level: where the meniscus is seen (`meniscus_seen`), or 0."""
    return meniscus_seen(container.material) if options.meniscus else 0.0


def project_curves(camera, camera_from_container, container, heights, up_in_container, options: EstimatorOptions) -> CurveSet:
    """Contact curves of the flat levels ``heights`` (m), as seen in the image."""
    T = camera_from_container
    lift = seen_offset(container, options)
    u = as_direction("up_in_container", up_in_container)  # checked once for the container's queries
    top = container._max_height(u)
    hs = np.minimum(np.asarray(heights, dtype=np.float64) + lift, top)
    P, N = container._wall_points(hs.reshape(-1), u, options.generators)
    # Vector algebra on (J, n) planes of components: numpy broadcasts a (3,) or (J, n, 1)
    # operand against (J, n, 3) ones three elements at a time, many times slower.
    C = -T[:3, :3].T @ T[:3, 3]  # camera centre in the container frame
    p = [P[..., i] for i in range(3)]
    nrm_wall = [N[..., i] for i in range(3)]
    v = [C[i] - p[i] for i in range(3)]
    dist = np.maximum(np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), NORM_EPS)
    v = [vi / dist for vi in v]
    cos_a = v[0] * nrm_wall[0] + v[1] * nrm_wall[1] + v[2] * nrm_wall[2]
    front = cos_a > 0
    seen = P
    w = container.wall_thickness
    if options.refraction and w:
        # Light from the contact point crosses the wall (thickness w, normal N) and refracts once
        # into air: the camera sees it at the outer-wall exit point, shifted along the wall.
        tang = [v[i] - cos_a * nrm_wall[i] for i in range(3)]
        sin_a = np.sqrt(tang[0] * tang[0] + tang[1] * tang[1] + tang[2] * tang[2])
        shift, sin_safe = wall_shift(w, sin_a, wall_ior(container.material)), np.maximum(sin_a, NORM_EPS)
        seen = np.empty_like(P)
        for i in range(3):  # P + w N + shift * unit tangent, on the front half
            seen[..., i] = np.where(front, p[i] + w * nrm_wall[i] + shift * (tang[i] / sin_safe), p[i])
    flat = seen.reshape(-1, 3)
    # The functional core keeps NaN rows (no point on the wall there) as NaN.
    xy = project_points(camera.K, camera.dist, flat @ T[:3, :3].T + T[:3, 3]).reshape(seen.shape[:-1] + (2,))
    dx = _next(xy[..., 0]) - _previous(xy[..., 0])
    dy = _next(xy[..., 1]) - _previous(xy[..., 1])
    length = np.maximum(np.sqrt(dx * dx + dy * dy), NORM_EPS)
    return CurveSet(xy, _stack_xy(-dy / length, dx / length), front, P)


def _finite_xy(xy: np.ndarray) -> np.ndarray:
    """``(...)`` bool: both coordinates of each ``(..., 2)`` point are finite."""
    return np.isfinite(xy[..., 0]) & np.isfinite(xy[..., 1])


def _next(a: np.ndarray) -> np.ndarray:
    """Each loop's next point: ``np.roll(a, -1, axis=1)`` (which is slower on views)."""
    return np.concatenate([a[:, 1:], a[:, :1]], axis=1)


def _previous(a: np.ndarray) -> np.ndarray:
    """Each loop's previous point: ``np.roll(a, 1, axis=1)``."""
    return np.concatenate([a[:, -1:], a[:, :-1]], axis=1)


def _stack_xy(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``(..., 2)`` points from their coordinate planes (``np.stack(..., axis=-1)``, cheaper)."""
    out = np.empty(x.shape + (2,), dtype=np.result_type(x, y))
    out[..., 0], out[..., 1] = x, y
    return out


@dataclass(frozen=True)
class ScorePlan:
    """The image-free part of `score_curves` for one `CurveSet`: where to sample, with what weight.

    Attributes
    ----------
    edge_xy : (J, n, 2) float32 array
        Crop pixels of the curve points (far outside where there is no point).
    normals : (J, n, 2) float64 array
        Their unit normals (0 where undefined).
    band_xy : (6, J, n, 2) float32 array
        The contrast bands' sample points: above at 1, 2, 3 ``contrast_px``, then below.
    weight : (J, n) float64 array
        Weight of each point in the mean (0 where not visible or its normal is undefined).
    front : (J, n) bool array
    back : (J,) float64 array
        Weight of the back half per hypothesis (0 where it does not count).
    has_back : (J,) bool array
        The back half takes part in the geometric mean (`score_curves`).
    visible_front : (J,) int array
        Visible front points per hypothesis.
    """

    edge_xy: np.ndarray
    normals: np.ndarray
    band_xy: np.ndarray
    weight: np.ndarray
    front: np.ndarray
    back: np.ndarray
    has_back: np.ndarray
    visible_front: np.ndarray


def plan_scores(origin, curves: CurveSet, visible_fn, options: EstimatorOptions, back_ok=True) -> ScorePlan:
    """The `ScorePlan` of ``curves`` seen in a crop at ``origin``; arguments as in `score_curves`."""
    x, y = curves.xy[..., 0] - origin[0], curves.xy[..., 1] - origin[1]
    finite = np.isfinite(x) & np.isfinite(y)
    vis = finite & visible_fn(curves.xy)
    back = np.where(np.broadcast_to(np.asarray(back_ok), curves.front.shape[:1]), options.back_weight, 0.0)
    # Normals of points next to a missing one are NaN: such points carry no weight.
    has_normal = _finite_xy(curves.normals)
    weight = np.where(curves.front, 1.0, back[:, None]) * (vis & has_normal)
    nrm = _stack_xy(np.where(has_normal, curves.normals[..., 0], 0.0), np.where(has_normal, curves.normals[..., 1], 0.0))
    xy0 = _stack_xy(np.where(finite, x, -10.0), np.where(finite, y, -10.0))
    d = options.contrast_px * nrm
    # Each band computed in float64 and rounded once into the float32 plan, as a cast would.
    band = np.empty((6,) + xy0.shape, np.float32)
    for i, k in enumerate((1.0, 2.0, 3.0)):
        np.subtract(xy0, k * d, out=band[i], casting="same_kind")
        np.add(xy0, k * d, out=band[3 + i], casting="same_kind")
    nb = ((weight > 0) & ~curves.front).sum(axis=1)
    has_back = (back > 0) & (nb >= max(3, options.min_points // 2))
    return ScorePlan(xy0.astype(np.float32), nrm, band, weight, curves.front, back, has_back,
                     (vis & curves.front).sum(axis=1))


def score_curves(ev: Evidence, curves: CurveSet | ScorePlan, visible_fn=None, options: EstimatorOptions | None = None, back_ok=True):
    """Edge and contrast scores ``(J,)`` of each hypothesis, and its visible front point count ``(J,)``.

    With ``options.both_halves`` each score is the geometric mean of the halves' means, the
    back half weighted ``back_weight``, where at least ``min_points / 2`` back points are
    visible; else (and without ``both_halves``) the weighted mean over all visible points.
    ``back_ok`` (bool or ``(J,)`` bool) says whether the back half counts: not when the camera
    is below the surface and sees it through the liquid body.

    ``curves`` may be a `ScorePlan` made by `plan_scores` (then ``visible_fn`` and ``back_ok``
    were given to it; ``options`` still says whether both halves combine): a fixed set of
    hypotheses is planned once and scored on every image.
    """
    opt = as_options("options", options, EstimatorOptions)
    plan = curves if isinstance(curves, ScorePlan) else plan_scores(ev.origin, curves, visible_fn, opt, back_ok)
    edge = oriented_response(ev, plan.edge_xy, plan.normals)
    # Appearance change: mean colour of a band on each side (contrast_px to 3 contrast_px away).
    bands = sample(ev.channels, plan.band_xy)
    # (above - below) in float64, summed in this order, in place (fresh temporaries cost more
    # than the arithmetic); its squared norm over the channels summed plane by plane, in order,
    # as numpy sums a short trailing axis (whose reduction is slow).
    diff = bands[0].astype(np.float64)
    diff += bands[1]
    diff += bands[2]
    diff -= bands[3]
    diff -= bands[4]
    diff -= bands[5]
    diff *= diff
    norm2 = diff[..., 0].copy()
    for k in range(1, diff.shape[-1]):
        norm2 += diff[..., k]
    contrast = np.sqrt(norm2) / 3.0
    weight = plan.weight
    if opt.both_halves:
        # A level is a closed curve: where its back half is seen, it must show there too. An
        # edge of something else (an opaque object's top, a shelf seen through) fits one half
        # only; the weighted geometric mean of the halves' means keeps it low.
        wf = np.where(plan.front, weight, 0.0)
        wb = weight - wf
        sf, sb = np.maximum(wf.sum(axis=1), NORM_EPS), np.maximum(wb.sum(axis=1), NORM_EPS)
        back = plan.back

        def combine(v):
            vf = (wf * v).sum(axis=1) / sf
            vb = (wb * v).sum(axis=1) / sb
            g = np.exp((np.log(np.maximum(vf, NORM_EPS)) + back * np.log(np.maximum(vb, NORM_EPS))) / (1.0 + back))
            return np.where(plan.has_back, g, vf)

        e, c = combine(edge), combine(contrast)
    else:
        safe = np.maximum(weight.sum(axis=1), NORM_EPS)
        e = (weight * edge).sum(axis=1) / safe
        c = (weight * contrast).sum(axis=1) / safe
    return e, c, plan.visible_front


def upper_envelopes(curves: CurveSet, box) -> np.ndarray:
    """``(J, w)`` image row of the top of each hypothesis' liquid region per crop column.

    Seen through a transparent container the liquid covers, in each column, everything from the
    top of its closed contact curve down (the surface seen from above, or the body seen through
    the wall). NaN where the curve does not cover the column.
    """
    x0, y0, x1, y1 = box
    w = x1 - x0
    J, n = curves.xy.shape[:2]
    # Segment i of a curve runs from its point i to point i + 1 (the loop closes); a segment
    # takes part when both ends are finite. Flat arrays over all J * n segments.
    ax, ay = curves.xy[..., 0] - x0, curves.xy[..., 1] - y0
    bx, by = _next(ax).ravel(), _next(ay).ravel()
    finite = _finite_xy(curves.xy)
    ok = (finite & _next(finite)).ravel()
    if not ok.any():
        return np.full((J, w), np.nan)
    ax, ay = ax.ravel(), ay.ravel()
    # Each segment meets the integer columns between its ends: one row per crossing, by linear
    # interpolation (a segment within one column gives its upper end), then the top per column.
    lo = np.maximum(np.ceil(np.minimum(ax, bx)), 0)
    hi = np.minimum(np.floor(np.maximum(ax, bx)), w - 1)
    count = np.where(ok, np.maximum(hi - lo + 1, 0), 0).astype(np.int64)
    start = np.cumsum(count) - count  # of each segment's crossings in the flat list of all
    dx = bx - ax
    steep = np.abs(dx) > 1e-12
    # Crossing columns; ``lo`` is NaN on segments that do not take part (they repeat 0 times).
    col = np.arange(int(count.sum())) + np.repeat(np.where(ok, lo, 0).astype(np.int64) - start, count)
    row = np.repeat(ay, count) + (col - np.repeat(ax, count)) / np.repeat(np.where(steep, dx, 1.0), count) * np.repeat(by - ay, count)
    upper = np.minimum(ay, by)
    # A segment narrower than 1e-12 px meets one column at most: its upper end there.
    vertical = np.flatnonzero(~steep & (count > 0))
    row[start[vertical]] = upper[vertical]
    # env[j, c] is the flat env[j * w + c]: ufunc.at is many times faster on 1-D indices.
    row_start = np.arange(J * n) // n * w  # of each segment's hypothesis
    env = np.full(J * w, np.inf)
    np.minimum.at(env, col + np.repeat(row_start, count), row)
    # Segments inside one column (no crossing) still mark their column with their upper end.
    inside = ok & (count == 0)
    c_in = np.round(0.5 * (ax[inside] + bx[inside]))
    keep = (c_in >= 0) & (c_in < w)
    np.minimum.at(env, row_start[inside][keep] + c_in[keep].astype(np.int64), upper[inside][keep])
    env = env.reshape(J, w)
    return np.where(np.isfinite(env), env, np.nan)


@dataclass(frozen=True)
class SplitIndex:
    """Which pixels each hypothesis calls liquid: the geometry of the region split, image-free.

    The pixels that take part are those in the mask, covered by some hypothesis but not by the
    lowest; each belongs to the liquid of the lowest hypothesis that covers it and of all above.

    Attributes
    ----------
    hypotheses : int
        J, the number of hypotheses.
    order : (P,) int64 array
        Flat crop indices of those pixels sorted by the lowest hypothesis covering each: each
        hypothesis' liquid is a prefix of them.
    liquid_count : (J,) int64 array
        Length of that prefix per hypothesis.
    """

    hypotheses: int
    order: np.ndarray
    liquid_count: np.ndarray


def split_index(envelopes: np.ndarray, mask: np.ndarray) -> SplitIndex:
    """The `SplitIndex` of hypotheses with liquid tops ``envelopes`` ``(J, w)`` over ``mask``.

    Envelopes rise (smaller row) with the level: a pixel's first covering hypothesis is the
    number of hypotheses whose liquid top is still below it, ``J - #{j : env_j <= row}``. For an
    integer row r, env <= r exactly when ceil(env) <= r: a histogram of ceil(env) per column,
    summed down the rows, counts them for every pixel at once.
    """
    J, w = envelopes.shape
    h_img = mask.shape[0]
    finite = np.isfinite(envelopes)
    top = np.clip(np.ceil(np.where(finite, envelopes, h_img)), 0, h_img).astype(np.int64)  # h_img: never
    # The histogram is laid out column by column, so that the sums down the rows run over
    # contiguous memory; ``count`` is their (h_img, w) transposed view.
    hist = np.bincount((np.arange(w)[None, :] * (h_img + 1) + top).ravel(), minlength=(h_img + 1) * w).reshape(w, h_img + 1)
    count = np.cumsum(hist[:, :h_img], axis=1).T
    # Covered by some hypothesis (count > 0) but not by the lowest (count < J).
    sel = mask & (count > 0) & (count < J)
    first_sel = J - count[sel]
    # A stable sort of small integers is a radix sort: give it the smallest type that holds them.
    key = first_sel.astype(np.uint16) if J <= np.iinfo(np.uint16).max else first_sel
    order = np.flatnonzero(sel)[np.argsort(key, kind="stable")]
    return SplitIndex(J, order, np.cumsum(np.bincount(first_sel, minlength=J)))


def region_split_scores(ev: Evidence, index: SplitIndex) -> np.ndarray:
    """How well each hypothesis splits the container's pixels into two unlike regions.

    Each pixel gets the lowest hypothesis whose liquid region covers it (`split_index`); the
    score of hypothesis j is the between-class separation ``n_l n_a / n^2 * |mean_l - mean_a|^2``
    of the rectified colours of the pixels it calls liquid and air. Pixels covered at the lowest
    hypothesis (the base) or never (above the brim) take no part.
    """
    J = index.hypotheses
    if len(index.order) < 20:
        return np.zeros(J)
    # Sums over each hypothesis' liquid: running sums of the pixels in level order.
    px = np.take(ev.channels.reshape(-1, ev.channels.shape[-1]), index.order, axis=0)
    at = np.append(np.maximum(index.liquid_count - 1, 0), len(index.order) - 1)
    sums = _running_sums_at(px, at)  # (C, J + 1)
    n_l = index.liquid_count.astype(np.float64)
    s_l = np.where(index.liquid_count > 0, sums[:, :-1], 0.0)  # (C, J)
    n = float(len(index.order))
    total = sums[:, -1:]
    n_a = n - n_l
    ok = (n_l > 0) & (n_a > 0)
    out = np.zeros(J)
    mean_l = s_l[:, ok] / n_l[ok]
    mean_a = (total - s_l[:, ok]) / n_a[ok]
    gap = mean_l - mean_a
    gap *= gap
    # Over the channels in order, as numpy sums a short trailing axis.
    out[ok] = (n_l[ok] * n_a[ok] / (n * n)) * gap.sum(axis=0)
    return out


def _running_sums_at(values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``(C, K)`` float64 running sums of the columns of ``values`` ``(P, C)`` at rows ``at`` ``(K,)``.

    ``np.cumsum(values, axis=0, dtype=np.float64)[at].T`` to the bit. A running sum is a chain
    of dependent additions, each waiting for the one before: two columns go as the real and
    imaginary parts of one complex running sum, whose additions are the same, two at a time.
    """
    P, C = values.shape
    out = np.empty((C, len(at)))
    for c in range(0, C - 1, 2):
        z = np.empty(P, np.complex128)
        z.view(np.float64).reshape(P, 2)[...] = values[:, c:c + 2]  # (real, imaginary) parts
        z = np.cumsum(z, out=z)[at]
        out[c], out[c + 1] = z.real, z.imag
    if C % 2:
        out[-1] = np.cumsum(values[:, -1], dtype=np.float64)[at]
    return out


def outside_response(ev: Evidence, curves: CurveSet, reach_px=(6.0, 20.0), samples: int = 8) -> np.ndarray:
    """Edge response ``(J,)`` on the continuation of each hypothesis' line outside the container.

    A contact line ends at the wall; a background edge seen through the container (the table's
    horizon, a shelf) runs on outside it at the same place. The line through the ends of the
    seen front curve is followed outward on both sides and its response averaged.
    """
    xy = curves.xy
    J = xy.shape[0]
    ok = _finite_xy(xy) & curves.front
    has = np.count_nonzero(ok, axis=1) >= 2
    # The leftmost and rightmost seen front points (the first of equals; point 0 where there
    # are fewer than two): np.nanargmin / nanargmax, the other points put at +inf / -inf.
    ok &= has[:, None]
    rows = np.arange(J)
    left = xy[rows, np.argmin(np.where(ok, xy[..., 0], np.inf), axis=1)]
    right = xy[rows, np.argmax(np.where(ok, xy[..., 0], -np.inf), axis=1)]
    d = right - left
    L = np.sqrt(np.add.reduce(d * d, axis=1))  # np.linalg.norm(d, axis=1)
    good = has & (L >= 1.0) & _finite_xy(d)
    d = np.where(good[:, None], d / np.maximum(L, NORM_EPS)[:, None], [1.0, 0.0])
    nrm = _stack_xy(-d[:, 1], d[:, 0])
    t = np.linspace(reach_px[0], reach_px[1], samples)
    pts = np.concatenate([left[:, None, :] - t[None, :, None] * d[:, None, :],
                          right[:, None, :] + t[None, :, None] * d[:, None, :]], axis=1) - ev.origin  # (J, 2S, 2)
    h, w = ev.jxx.shape
    inside = (pts[..., 0] >= 0) & (pts[..., 1] >= 0) & (pts[..., 0] <= w - 1) & (pts[..., 1] <= h - 1) & good[:, None]
    pts = np.where(inside[..., None], pts, 0.0)
    r = oriented_response(ev, pts, np.broadcast_to(nrm[:, None, :], pts.shape))
    cnt = inside.sum(axis=1)
    return np.where(cnt >= 2, (r * inside).sum(axis=1) / np.maximum(cnt, 1), 0.0)
