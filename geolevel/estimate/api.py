"""Estimate liquid levels: one container (`estimate_level`) or all of an image (`estimate_levels`).

Examples
--------
>>> import numpy as np
>>> from geolevel import Camera
>>> from geolevel.container import cylinder
>>> from geolevel.transforms import invert, look_at
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> T = invert(look_at([0, -0.4, 0.2], [0, 0, 0.05]))
>>> blank = np.full((480, 640, 3), 128, np.uint8)
>>> est = estimate_level(blank, cam, beaker, T)
>>> est.status, est.height is None
('no_edge', True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..container import Container, check_placements
from ..errors import DTypeError, InputError
from ..fitting import CubicBezierModel, parabolic_peaks, ransac
from ..physics import wall_ior
from ..projection import through_wall
from ..tolerances import MIN_DEPTH_M, NORM_EPS
from ..transforms import apply, as_rigid, invert
from ..validate import as_bool, as_camera_image, as_direction, as_image, as_instance, as_options, as_points, as_scalar
from . import result as R
from .background import BesideIndex, background_check, beside_index, inside_delta_e, no_line_hint
from .evidence import evidence, oriented_response
from .hypotheses import (
    CurveSet,
    ScorePlan,
    SplitIndex,
    outside_response,
    plan_scores,
    project_curves,
    region_split_scores,
    score_curves,
    seen_offset,
    split_index,
    upper_envelopes,
)
from .options import EstimatorOptions
from .regions import Region, region, structure_mask
from .result import LevelEstimate, failure

#: A peak is "another level" when it lies farther than this (m) from the best one.
_SECOND_PEAK_SEP_M = 3e-3
#: Confidence lost when a farther container fills this one's whole outline.
_BEHIND_PENALTY = 0.6
#: Profile prominence, in MADs of the profile, below which no level is reported.
_MIN_SNR = 3.0


def _check_image(image, camera):
    img = as_camera_image("image", image, camera)
    return img


def _check_geometry(camera, container, camera_from_container, up_in_camera):
    as_instance("camera", camera, Camera, "geolevel Camera")
    as_instance("container", container, Container, "geolevel Container")
    T = as_rigid("camera_from_container", camera_from_container)
    up = T[:3, 2].copy() if up_in_camera is None else as_direction("up_in_camera", up_in_camera)
    if container.holds_camera(T):
        raise InputError(f"`camera_from_container` puts the camera inside the container ({np.linalg.norm(T[:3, 3]):.3g} m away; "
                         "translations are metres in the library, mm only in files)")
    return T, up


@dataclass(frozen=True)
class PreparedLevel:
    """What the estimate of one posed container needs that does not depend on the image.

    Its region and the background beside it, its own rim and bottom edges, the level hypotheses'
    projected curves and the pixels each calls liquid: `prepare_level` makes it once for a
    camera and a pose, `read_level` reads any number of images with it (a fixed camera over a
    rack, a container watched while it fills).

    Attributes
    ----------
    camera : Camera
    container : Container
    camera_from_container : (4, 4) float64 array
    up_in_camera, up_in_container : (3,) float64 arrays
    options : EstimatorOptions
    region : Region
    keep : (h, w) float32 array or None
        1 off the container's own edges, 0 on them (`structure_mask`); None when not used.
    max_height : float
        Brim height (m) along up.
    camera_height : float
        The camera's height (m) above the inner bottom along up.
    heights : (J,) float64 array
        The coarse level hypotheses (m).
    curves : CurveSet
        Their contact curves as seen.
    plan : ScorePlan
        Where their scores sample the image, and with what weights.
    beside : BesideIndex or None
        The background pixels beside the container each row takes (`beside_index`).
    split : SplitIndex or None
        The region split's geometry; None when ``options.region_weight`` is 0.
    """

    camera: Camera
    container: Container
    camera_from_container: np.ndarray
    up_in_camera: np.ndarray
    up_in_container: np.ndarray
    options: EstimatorOptions
    region: Region
    keep: np.ndarray | None
    max_height: float
    camera_height: float
    heights: np.ndarray
    curves: CurveSet
    plan: ScorePlan
    beside: BesideIndex | None
    split: SplitIndex | None


def prepare_level(camera: Camera, container: Container, camera_from_container, up_in_camera=None,
                  options: EstimatorOptions | None = None, occluders=(), behind=()):
    """The image-free part of `estimate_level`: a `PreparedLevel`, or the `LevelEstimate` failure.

    Parameters are `estimate_level`'s without the image. A failure here (the container behind
    the camera, out of view, hidden, too small, unable to hold liquid) holds for every image.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> prep = prepare_level(cam, beaker, invert(look_at([0, -0.4, 0.2], [0, 0, 0.05])))
    >>> frames = [np.full((480, 640, 3), v, np.uint8) for v in (100, 150)]
    >>> [read_level(f, prep).status for f in frames]
    ['no_edge', 'no_edge']
    """
    return _prepare_level(camera, container, camera_from_container, up_in_camera, options, occluders, behind)


def _prepare_level(camera, container, camera_from_container, up_in_camera, options, occluders, behind, outline=None):
    """`prepare_level`, with the container's outline (`silhouette_polygon`) when the caller has it."""
    opt = as_options("options", options, EstimatorOptions)
    T, up_c = _check_geometry(camera, container, camera_from_container, up_in_camera)
    occluders = [as_points(f"occluders[{i}]", o, 2) for i, o in enumerate(occluders)]
    behind = [as_points(f"behind[{i}]", o, 2) for i, o in enumerate(behind)]
    v, _ = container.outer_mesh(32)
    depth = apply(T, v)[:, 2]
    if np.all(depth <= MIN_DEPTH_M):
        return failure(R.BEHIND_CAMERA, "the container is behind the camera")
    if np.any(depth <= MIN_DEPTH_M):
        return failure(R.OUT_OF_VIEW, "the container reaches behind the camera plane")
    reg = region(camera, T, container, occluders, margin_px=opt.silhouette_margin_px, behind=behind, beside_px=opt.background_px,
                 outline=outline)
    if reg is None:
        return failure(R.OUT_OF_VIEW, "the container's outline misses the image")
    if reg.usable.sum() < 50:
        return failure(R.TOO_SMALL if reg.visible_fraction > 0.5 else R.OCCLUDED,
                       f"only {int(reg.usable.sum())} usable pixels (visible fraction {reg.visible_fraction:.2f})")
    up_in = T[:3, :3].T @ up_c
    hmax = container.max_height(up_in)
    if hmax <= 0:
        return failure(R.NO_EDGE, f"the container cannot hold liquid in this orientation: up is {_tilt_deg(up_in):.0f} degrees from its axis, "
                                  "its opening at its lowest point (is `up_in_camera` right?)")
    # The rim and the bottom are edges of the container itself: no evidence of the liquid.
    keep = (~structure_mask(camera, T, container, reg.box, opt.structure_px)).astype(np.float32) if opt.structure_px > 0 else None
    # The camera below the surface sees the back half through the liquid body: it does not count.
    cam_height = float(up_in @ invert(T)[:3, 3]) - container.inner_bottom(up_in)
    heights = np.minimum(np.arange(0.0, hmax + 0.5 * opt.height_step, opt.height_step), hmax)
    curves = project_curves(camera, T, container, heights, up_in, opt)
    plan = plan_scores(np.array(reg.box[:2]), curves, reg.visible, opt, back_ok=heights < cam_height)
    beside = beside_index(reg.beside) if reg.beside is not None else None
    # The liquid changes how the container's inside looks: which pixels each level calls liquid.
    split = split_index(upper_envelopes(curves, reg.box), reg.mask) if opt.region_weight > 0 else None
    return PreparedLevel(camera, container, T, up_c, up_in, opt, reg, keep, float(hmax), cam_height, heights, curves, plan, beside, split)


def estimate_level(image, camera: Camera, container: Container, camera_from_container, up_in_camera=None,
                   options: EstimatorOptions | None = None, occluders=(), behind=()) -> LevelEstimate:
    """The liquid level of one container whose pose is known.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array, uint8 or float
        RGB image from ``camera``.
    camera : Camera
    container : Container
    camera_from_container : (4, 4) array
        Pose (m) of the container frame (origin at the outer bottom centre, +z the axis).
    up_in_camera : (3,) array, optional
        Gravity's opposite in the camera frame; default: the container's own axis (upright).
    options : EstimatorOptions
    occluders : sequence of (M, 2) arrays
        Image outlines of nearer objects that hide this container.
    behind : sequence of (M, 2) arrays
        Image outlines of farther containers seen through this one (they lower the confidence).

    Returns
    -------
    LevelEstimate
        ``status == "ok"`` with height, volume, contact line and confidence, or the reason.
    """
    img = as_image("image", image)
    prepared = prepare_level(camera, container, camera_from_container, up_in_camera, options, occluders, behind)
    return read_level(img, prepared)


def read_level(image, prepared) -> LevelEstimate:
    """The level in ``image`` of a container prepared by `prepare_level` (its failure passes through).

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
        RGB image from the prepared camera.
    prepared : PreparedLevel or LevelEstimate

    Returns
    -------
    LevelEstimate
    """
    if isinstance(prepared, LevelEstimate):
        return prepared
    if not isinstance(prepared, PreparedLevel):
        raise DTypeError(f"`prepared` must come from prepare_level, got {type(prepared).__name__}")
    p = prepared
    camera, container, T, up_in, opt, reg = p.camera, p.container, p.camera_from_container, p.up_in_container, p.options, p.region
    hmax, cam_height = p.max_height, p.camera_height
    img = _check_image(image, camera)
    ev = evidence(img, reg.box, reg.mask, rectified=opt.rectify)
    if p.keep is not None:
        ev = ev.masked(p.keep)

    def raw_scores(hs):
        curves = project_curves(camera, T, container, hs, up_in, opt)
        return curves, *score_curves(ev, curves, reg.visible, opt, back_ok=hs < cam_height)

    heights, curves = p.heights, p.curves
    e, c, n = score_curves(ev, p.plan, options=opt)
    # The inner bottom and the rim are edges of every container, full or empty: hypotheses
    # there would always win, so the level is searched between them.
    interior = (heights >= opt.end_margin) & (heights <= hmax - opt.top_margin)
    # The caller's range bounds the choice only; the profile's normalisation sees the whole container.
    in_range = np.ones_like(interior) if opt.height_range is None else (
        (heights >= opt.height_range[0] - 0.5 * opt.height_step) & (heights <= opt.height_range[1] + 0.5 * opt.height_step))
    usable = (n >= opt.min_points) & interior
    if not np.any(usable & in_range):
        if not np.any(interior):
            return failure(R.NO_EDGE, f"`end_margin` {opt.end_margin * 1e3:g} mm and `top_margin` {opt.top_margin * 1e3:g} mm, "
                                      f"with levels every {opt.height_step * 1e3:g} mm (`height_step`), leave no level to "
                                      f"search in this container (0-{hmax * 1e3:.1f} mm)")
        if opt.height_range is not None and not np.any(interior & in_range):
            return failure(R.NO_EDGE, f"`height_range` {opt.height_range[0] * 1e3:.1f}-{opt.height_range[1] * 1e3:.1f} mm "
                                      f"leaves no level to search in this container (0-{hmax * 1e3:.1f} mm)")
        return failure(R.OCCLUDED, f"fewer than {opt.min_points} contact-line points are visible at any level")
    es = np.median(e[usable]) + NORM_EPS
    cs = np.median(c[usable]) + NORM_EPS
    raw = e / es + opt.contrast_weight * c / cs
    # A contact line is sharp in height; texture seen through the liquid is broad: keep what
    # stands above the running median over +-tophat_window (a morphological top-hat).
    base = _running_median(raw, usable, max(1, int(round(opt.tophat_window / opt.height_step))))
    edge = np.where(usable, raw - base, -np.inf)
    region_w = np.ones_like(heights)
    split = np.zeros_like(heights)
    if p.split is not None:
        # The liquid changes how the container's inside looks: a level that splits its pixels
        # into two unlike regions is preferred over an edge of the bottom or the rim.
        split = region_split_scores(ev, p.split)
        top = split[usable].max() if np.any(usable) else 0.0
        if top > 0:
            region_w = (1.0 - opt.region_weight) + opt.region_weight * (np.clip(split / top, 0.0, 1.0) ** opt.region_power)
    # A line that runs on outside the container is background seen through it, not the level.
    cont = outside_response(ev, curves) / np.maximum(e, NORM_EPS)
    continuation = np.clip(1.0 - opt.continuation_weight * cont, 0.0, 1.0)
    score = np.where(usable & in_range, np.maximum(edge, 0.0) * region_w * continuation, -np.inf)
    j = int(np.argmax(score))
    conf, snr = _confidence(heights, score, j, edge[usable & in_range])
    # Fewer visible points than a whole front half (occluded, out of the image): less sure.
    front_total = max(1, int(curves.front[j].sum()))
    coverage = min(1.0, n[j] / front_total)
    # Another container seen through this one can mimic its line: less sure, in proportion.
    conf *= coverage * (1.0 - _BEHIND_PENALTY * reg.behind_fraction)
    # An edge the region split does not back (the pixels above and below look alike) is more
    # likely structure or background than the liquid's line.
    conf *= float(region_w[j])
    diag = {"snr": snr, "peak_ratio": _peak_ratio(heights, score, j), "region_support": float(region_w[j]), "region_split": float(split[j]),
            "visible_points": int(n[j]), "coverage": coverage, "behind_fraction": reg.behind_fraction,
            "continuation": float(continuation[j]), "edge_prominence": float(edge[j] / (np.median(np.abs(edge[usable])) + NORM_EPS))}
    prof = np.stack([heights, np.where(np.isfinite(score), score, np.nan)], axis=1)
    if snr < _MIN_SNR:
        d_in = inside_delta_e(ev.lab, p.beside, reg.usable)
        hint = no_line_hint(d_in)
        refused = {"snr": snr, "inside_delta_e": d_in}
        best = ""
        if score[j] > 0:
            # What a caller may look at, not an estimate: the best level and its nearest rival.
            refused.update(candidate_height=float(heights[j]), candidate_peak_ratio=diag["peak_ratio"])
            rival = (f"a level {_SECOND_PEAK_SEP_M * 1e3:.0f} mm or more from it scores {diag['peak_ratio']:.2f} of it"
                     if diag["peak_ratio"] >= 0.05 else "it barely rises above the profile's spread")
            best = f"; the best level, {heights[j] * 1e3:.0f} mm, is not taken ({rival})"
        return LevelEstimate(status=R.NO_EDGE, reason=f"no level stands out (prominence {snr:.1f} MAD < {_MIN_SNR})"
                                                      + best + (f"; {hint}" if hint else ""), profile=prof, diagnostics=refused)
    h = float(heights[j])
    if opt.subpixel:
        # Fine pass around the coarse peak, on the same normalisation and baseline.
        lo, hi = max(opt.end_margin, h - opt.height_step), min(hmax - opt.top_margin, h + opt.height_step)
        if opt.height_range is not None:
            lo, hi = max(lo, opt.height_range[0]), min(hi, opt.height_range[1])
        fine = np.arange(lo, hi + 1e-12, opt.fine_step)
        _, ef, cf, nf = raw_scores(fine)
        sf = ef / es + opt.contrast_weight * cf / cs - np.interp(fine, heights, base)
        sf = np.where(nf >= opt.min_points, sf, -np.inf)
        k = int(np.argmax(sf))
        h = float(fine[k])
        if 0 < k < len(fine) - 1 and np.all(np.isfinite(sf[k - 1:k + 2])):
            a, b, cc = sf[k - 1], sf[k], sf[k + 1]
            den = a - 2 * b + cc
            if den < 0:
                h = float(np.clip(h + 0.5 * (a - cc) / den * opt.fine_step, lo, hi))
    final = project_curves(camera, T, container, np.array([h]), up_in, opt)  # the chosen level's curve
    if opt.background_px > 0:
        # Above the level the container must let the background through as it is beside it.
        env = upper_envelopes(final, reg.box)[0]
        chk = background_check(ev.lab, p.beside, reg.usable, env)
        if chk is not None:
            conf *= min(1.0, chk.agreement / opt.background_agreement)
            if opt.liquid_delta_e > 0:
                # What the level calls liquid looks like the background: perhaps no liquid at all.
                conf *= min(1.0, chk.delta_e_liquid / opt.liquid_delta_e)
            diag.update(delta_e_liquid=chk.delta_e_liquid, delta_e_air=chk.delta_e_air, background_agreement=chk.agreement)
    line = _seen_line(final)
    bez, h_bez, agree = _bezier(camera, T, container, ev, line, up_in, hmax, opt)
    vol = container.volume(h, up_in)
    return LevelEstimate(status=R.OK, reason="", height=h, volume=vol, fill_fraction=h / hmax, confidence=conf,
                         contact_line=line, bezier=bez, height_from_bezier=h_bez, curve_agreement_px=agree, profile=prof,
                         diagnostics=diag)


def _running_median(raw, usable, k):
    """Running median of ``raw`` over ``2k + 1`` samples (unusable samples ignored), 0 if none."""
    vals = np.where(usable, raw, np.nan)
    pad = np.pad(vals, k, mode="constant", constant_values=np.nan)
    # Each window sorted (NaN last), the median of its n usable values taken by position.
    win = np.sort(np.lib.stride_tricks.sliding_window_view(pad, 2 * k + 1), axis=1)
    n = np.isfinite(win).sum(axis=1)
    rows = np.arange(len(win))
    lo, hi = win[rows, np.maximum(n - 1, 0) // 2], win[rows, n // 2]
    return np.where(n > 0, 0.5 * (lo + hi), 0.0)


def _peak_ratio(heights, score, j):
    """Best score farther than `_SECOND_PEAK_SEP_M` from the peak, over the peak's (0..1)."""
    ok = np.isfinite(score)
    far = ok & (np.abs(heights - heights[j]) > _SECOND_PEAK_SEP_M)
    return float(np.clip(np.max(score[far]) / score[j], 0.0, 1.0)) if np.any(far) and score[j] > 0 else 1.0


def _confidence(heights, score, j, spread_of):
    """Confidence from the profile: a single peak vs several comparable ones; its prominence.

    The noise scale is the MAD of the unclipped top-hat profile ``spread_of``: the score itself
    is clipped at 0, so over half of it can be exactly 0 and its own MAD would be 0.
    """
    ok = np.isfinite(score)
    base = float(np.median(spread_of))
    spread = float(np.median(np.abs(spread_of - base)) * 1.4826) + NORM_EPS
    p1 = score[j] - max(base, 0.0)
    far = ok & (np.abs(heights - heights[j]) > _SECOND_PEAK_SEP_M)
    p2 = float(np.max(score[far]) - max(base, 0.0)) if np.any(far) else 0.0
    snr = p1 / spread
    ratio = max(p2, 0.0) / p1 if p1 > 0 else 1.0
    # The prominence gates the estimate (`_MIN_SNR`); above it, what makes a level doubtful is
    # a second level that scores nearly as well.
    conf = float(np.clip(1.0 - ratio, 0.0, 1.0))
    return conf, float(snr)


def _seen_line(curves):
    """The front half of the one contact curve in ``curves`` as seen (refraction included), left to right.

    Its points are the curve's front-facing ones in loop order: the loop is cut at the widest
    gap between them (the back half), so the arc stays whole where the loop's start falls
    among them (a lying flask's front face).
    """
    xy = curves.xy[0]
    idx = np.flatnonzero(np.all(np.isfinite(xy), axis=1) & curves.front[0])
    if len(idx) < 2:
        return np.zeros((0, 2))
    gaps = np.diff(np.append(idx, idx[0] + len(xy)))
    line = xy[np.roll(idx, -(int(np.argmax(gaps)) + 1))]
    return line[::-1] if line[0, 0] > line[-1, 0] else line


def _bezier(camera, T, container, ev, line, up_in, hmax, opt):
    """RANSAC cubic Bezier on the strongest edge points near the line; its height by the DTLD method."""
    if opt.bezier is None or len(line) < 6:
        return None, None, None
    t = np.gradient(line, axis=0)
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), NORM_EPS)
    offs = np.arange(-opt.bezier.search_px, opt.bezier.search_px + 0.25, 0.5)
    cand = line[:, None, :] + offs[None, :, None] * nrm[:, None, :]
    resp = oriented_response(ev, cand - ev.origin, np.broadcast_to(nrm[:, None, :], cand.shape))
    # Edge profiles of neighbouring points are averaged (a contact line is continuous), then
    # each point takes its profile's sub-sample maximum.
    kernel = np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0
    padded = np.pad(resp, ((2, 2), (0, 0)), mode="edge")
    smooth = sum(w * padded[i:i + len(resp)] for i, w in enumerate(kernel))
    off = parabolic_peaks(smooth, offs)
    pts = line + off[:, None] * nrm
    peak = smooth[np.arange(len(line)), np.clip(np.argmax(smooth, axis=1), 1, len(offs) - 2)]
    strong = peak > 0.5 * np.median(smooth.max(axis=1))
    pts = pts[strong]
    model, inl = ransac(pts, CubicBezierModel, min_samples=4, residual_threshold=opt.bezier.threshold_px,
                        max_trials=opt.bezier.max_trials, stop_inlier_fraction=0.9, rng=0)
    if not model:
        return None, None, None
    curve = model.points(50)
    agree = float(np.sqrt(np.mean(model.reach_residuals(line) ** 2)))
    h_bez = _line_level(camera, T, container, curve, up_in, hmax, seen_offset(container, opt), opt.refraction)
    return model.control_points.copy(), h_bez, agree


def level_from_line(camera: Camera, camera_from_container, container: Container, xy_in_image, up_in_camera=None,
                    meniscus: float = 0.0, refraction: bool = True) -> float | None:
    """Liquid height (m) from a contact line in the image and a pose: the DTLD paper's method.

    Each line point's viewing ray is intersected with the inner wall (where it enters the
    cavity) and the heights of those wall points are averaged; ``meniscus`` (m) is subtracted
    when the line is the meniscus top. None when fewer than 4 rays meet the wall. Works for any
    system's line (TCLD's Bezier, a mask's top boundary), so all are measured alike.

    With ``refraction`` (the default) the line is taken as seen through the wall: each ray is
    bent by Snell's law where it enters the glass (`geolevel.projection.through_wall`), as the
    light it sees came, and a ray through the opening goes on to the wall it meets inside. A
    straight ray through a 1.3 mm glass wall seen 60 degrees from above meets the inner wall
    1.3 mm below where the light came from. ``False`` takes straight rays to where they enter
    the cavity, as DTLD's released code does (through the opening: its plane, the brim).

    Raises
    ------
    InputError
        ``up_in_camera`` turns the container so that it holds no liquid, or ``meniscus`` is
        negative or not below the brim.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> from geolevel.estimate.hypotheses import project_curves
    >>> from geolevel.estimate.options import EstimatorOptions
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> T = invert(look_at([0, -0.3, 0.3], [0, 0, 0.05]))   # 40 degrees from above
    >>> seen = project_curves(cam, T, c, [0.04], [0, 0, 1], EstimatorOptions(meniscus=False))
    >>> front = seen.xy[0][seen.front[0]]   # the front half as seen (its wall modelled as a flat plate)
    >>> round(level_from_line(cam, T, c, front) * 1e3, 2), round(level_from_line(cam, T, c, front, refraction=False) * 1e3, 2)
    (39.96, 38.28)
    """
    as_instance("camera", camera, Camera, "geolevel Camera")
    as_instance("container", container, Container, "geolevel Container")
    T = as_rigid("camera_from_container", camera_from_container)
    xy = as_points("xy_in_image", xy_in_image, 2)
    up_c = T[:3, 2] if up_in_camera is None else as_direction("up_in_camera", up_in_camera)
    up_in = T[:3, :3].T @ up_c
    hmax = container.max_height(up_in)
    if hmax <= 0:
        raise InputError(f"`up_in_camera` is {_tilt_deg(up_in):.0f} degrees from the container's axis: in this orientation it "
                         "holds no liquid (its opening at its lowest point)")
    men = as_scalar("meniscus", meniscus, nonnegative=True)
    if men >= hmax:
        raise InputError(f"`meniscus` {men * 1e3:.4g} mm is not below the brim ({hmax * 1e3:.1f} mm; m in the library)")
    return _line_level(camera, T, container, xy, up_in, hmax, men, as_bool("refraction", refraction))


def _tilt_deg(up_in) -> float:
    """Angle (degrees) of ``up_in`` (container frame) from the container's axis."""
    return float(np.degrees(np.arccos(np.clip(up_in[2] / max(np.linalg.norm(up_in), 1e-12), -1.0, 1.0))))


def _line_level(camera, T, container, xy, up_in, hmax, meniscus, refraction=True):
    """`level_from_line` on checked inputs: ``T`` camera_from_container, ``hmax`` the brim height."""
    if refraction:
        P = through_wall(camera, T, container, xy, wall_ior(container.material))
        P = P[np.all(np.isfinite(P), axis=1)]
    else:
        Tinv = invert(T)
        rays = camera.rays(xy) @ Tinv[:3, :3].T
        o = np.broadcast_to(Tinv[:3, 3], rays.shape).copy()
        hits = container.intersect_inner(o, rays)
        good = hits.hit & (hits.t_near > 0)
        P = o[good] + hits.t_near[good, None] * rays[good]
    if len(P) < 4:
        return None
    hs = container.heights_of(P, up_in) - meniscus
    return float(np.clip(np.mean(hs), 0.0, hmax))


def outlines_by_depth(camera: Camera, placements):
    """Per placement, the image outlines of the nearer containers (occluders) and of the farther ones.

    Depth order is the distance of each container frame's origin from the camera.

    Returns
    -------
    list of (occluders, behind), each a list of ``(M, 2)`` outline arrays, in placement order
    """
    as_instance("camera", camera, Camera, "geolevel Camera")
    items = check_placements(placements)
    return _by_depth(items, _outlines(camera, items))


def _outlines(camera, items):
    """The image outline (`silhouette_polygon`) of each ``(container, checked pose)``."""
    from ..projection import silhouette_polygon

    return [silhouette_polygon(camera, T, c) for c, T in items]


def _by_depth(items, outlines):
    """`outlines_by_depth` of checked ``items`` whose ``outlines`` are known."""
    dist = [float(np.linalg.norm(T[:3, 3])) for _, T in items]
    others = [[k for k in range(len(items)) if k != i] for i in range(len(items))]
    return [([outlines[k] for k in ks if dist[k] < dist[i]], [outlines[k] for k in ks if dist[k] >= dist[i]])
            for i, ks in enumerate(others)]


def estimate_levels(image, camera: Camera, placements, up_in_camera=None, options: EstimatorOptions | None = None):
    """Levels of all containers of one image; nearer containers hide the parts of farther ones.

    Parameters
    ----------
    placements : sequence of (Container, camera_from_container)

    Returns
    -------
    list of LevelEstimate, in the order of ``placements``
    """
    img = as_image("image", image)
    return [read_level(img, p) for p in prepare_levels(camera, placements, up_in_camera, options)]


def prepare_levels(camera: Camera, placements, up_in_camera=None, options: EstimatorOptions | None = None) -> list:
    """`prepare_level` for all containers of a scene, each hidden in part by the nearer ones.

    Returns
    -------
    list of PreparedLevel or LevelEstimate (failures), in the order of ``placements``; read an
    image with ``[read_level(image, p) for p in prepared]``.
    """
    as_instance("camera", camera, Camera, "geolevel Camera")
    items = check_placements(placements)
    outlines = _outlines(camera, items)
    return [_prepare_level(camera, c, T, up_in_camera, options, occ, far, outline=own)
            for (c, T), own, (occ, far) in zip(items, outlines, _by_depth(items, outlines))]
