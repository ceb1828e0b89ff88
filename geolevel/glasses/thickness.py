"""The wall and bottom thickness of a lifted glass, from the edges they leave in the image.

`lift_glass` fits the outer surface only, so it assumes the wall (`LiftOptions.wall`) and the
bottom (`LiftOptions.bottom`); both move the volume: the wall through the inner radius (1 mm
off is 6 % of a 35 mm glass's volume), the bottom one for one through the liquid height. Both
leave an edge in the image, at a place the lifted glass fixes up to the one thickness:

``measure_wall``
    The rim's top is a ring from the outer radius in by the wall (measured across the rim:
    ``wall sqrt(1 + tan^2 taper)`` for a tapered glass); seen from above, its inner edge is a
    circle at the rim's height, clearest at the rim's left and right where the ring is seen
    widest. Candidate walls are scored by the gradient across that circle there.
``measure_bottom``
    A glass stands on a solid base; seen through the front wall, rays above the inner bottom's
    circle cross into the cavity, rays below it run inside the base, and the image changes
    across the circle's front arc (projected through the wall as the contact-line estimator
    projects a contact line, `geolevel.estimate.hypotheses.project_curves`). The search stops
    below the glass's liquid line when one is known: the line is the stronger edge.

Each takes the profile's peak, refined between grid steps, when it stands out of the profile
(``min_prominence``, over its lower quartile) and is not at an end of the search; otherwise the
assumption stays, with the reason. `with_thickness` puts the readings into an estimate.

Examples
--------
>>> import numpy as np
>>> from geolevel import Camera
>>> from geolevel.glasses.result import GlassEstimate
>>> from geolevel.transforms import invert, look_at
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> T = invert(look_at([0.0, -0.3, 0.15], [0.0, 0.0, 0.03]))   # camera 23 deg above the table
>>> est = GlassEstimate(status="ok", radius=0.04, bottom_radius=0.035, height=0.1, taper=np.arctan(0.05),
...                     wall=0.002, bottom=0.007, camera_from_container=T)
>>> blank = np.full((480, 640, 3), 128, np.uint8)
>>> measure_wall(blank, cam, est).status, measure_bottom(blank, cam, est).value
('assumed', None)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..camera import Camera
from ..errors import InputError
from ..fitting import parabolic_peaks
from ..validate import as_camera_image, as_instance, as_int, as_options, as_range, as_scalar
from . import result as R
from .lifting import liquid_from_contact
from .result import GlassEstimate

#: Smallest vertical component of an inner-bottom arc point's image normal for it to be scored
#: (cos 45 degrees): the arc's middle, not its ends along the silhouette.
ARC_MIN_NORMAL_Y = math.cos(math.radians(45.0))
#: Most points a wall search scores per candidate (`WallOptions.samples`), and most candidates
#: a search holds (its range over its step): beyond them a search only costs time.
MAX_SAMPLES = 4096
MAX_CANDIDATES = 2000
#: Fewest candidates with points in the image for a profile to have a peak to speak of.
MIN_PROFILE = 5
#: Bottom (m) of the reference frustum whose liquid heights place the candidate inner bottoms:
#: below every candidate, above the outer bottom.
_REFERENCE_BOTTOM = 0.5e-3


def _check_count(search_range, step):
    n = (search_range[1] - search_range[0]) / step
    if n > MAX_CANDIDATES:
        raise InputError(f"`step` {step:g} m cuts `search_range` {search_range} into {n:.0f} candidates, more than {MAX_CANDIDATES}")


@dataclass(frozen=True)
class WallOptions:
    """Settings of `measure_wall`.

    Attributes
    ----------
    search_range : (float, float)
        Wall thicknesses (m) searched, measured across the rim (horizontally): 0.8-6 mm. Closer
        to the outer edge, the inner one merges with it; drinking glasses are 1-4 mm. A ring
        seen less than about 2.5 px wide reads thick, its two edges blurred into one (1.2 mm
        seen at 1.5 px/mm reads 1.5).
    step : float
        Grid step (m), 0.1 mm.
    arc : (float, float)
        The part of the rim scored, as angles (rad) from the rim point nearest the camera, on
        both sides: 50-130 degrees, the rim's left and right, where the ring is seen widest.
    min_elevation : float
        Lowest angle (rad) of the camera above the rim's plane for the ring to be read, 10
        degrees: below it the rim's top is a sliver a pixel or two high (on the development
        glasses, the one wall read from 5-10 degrees was 1.7 mm off; from 15 and more, 0.1 mm).
    min_prominence : float
        Peak score over the profile's lower quartile for the edge to count as seen, 2.5 (set on
        the development glasses, seeds 101, 404, 505, 606).
    fitted_std : float
        One-sigma error (m) of a measured wall, 0.3 mm (the spread of those readings).
    blur_px : float
        Gaussian blur (px) before the gradient, 0.8: the ring is a few pixels wide.
    samples : int
        Points on the scored part of the rim circle, 96, half on each side (8-4096).
    """

    search_range: tuple = (0.8e-3, 6.0e-3)
    step: float = 0.1e-3
    arc: tuple = (math.radians(50.0), math.radians(130.0))
    min_elevation: float = math.radians(10.0)
    min_prominence: float = 2.5
    fitted_std: float = 0.3e-3
    blur_px: float = 0.8
    samples: int = 96

    def __post_init__(self):
        for name in ("step", "min_prominence", "fitted_std", "blur_px"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), positive=True))
        object.__setattr__(self, "samples", as_int("samples", self.samples, minimum=8))
        if self.samples > MAX_SAMPLES:
            raise InputError(f"`samples` must be at most {MAX_SAMPLES}, got {self.samples}")
        object.__setattr__(self, "search_range", as_range("search_range", self.search_range, 0.0, bounds="0 < low < high (m)"))
        _check_count(self.search_range, self.step)
        try:
            a0, a1 = (as_scalar("arc", v) for v in self.arc)
        except (TypeError, ValueError):
            raise InputError(f"`arc` must be a (from, to) pair of angles (rad), got {self.arc!r}") from None
        if not 0.0 <= a0 < a1 <= math.pi:
            raise InputError(f"`arc` must be (from, to) radians with 0 <= from < to <= pi, got {self.arc!r}")
        object.__setattr__(self, "arc", (a0, a1))
        object.__setattr__(self, "min_elevation", as_scalar("min_elevation", self.min_elevation, nonnegative=True))
        if self.min_elevation >= math.pi / 2:
            raise InputError(f"`min_elevation` must be below pi/2 (radians), got {self.min_elevation}")


@dataclass(frozen=True)
class BottomOptions:
    """Settings of `measure_bottom`.

    Attributes
    ----------
    search_range : (float, float)
        Bottom thicknesses (m) searched, 3-15 mm: thinner bottoms put the inner bottom's edge
        on the outer base's own edge (the base's front arc, blurred, reaches 2 mm up); 15 mm is
        beyond pressed tumblers' 4-11 mm.
    step : float
        Grid step (m), 0.25 mm (about 0.5 px at 640x480 and 0.5 m).
    liquid_margin : float
        The search ends this far (m) below the liquid line (``contact_height``) when the
        estimate has one, 3 mm: the line itself is a stronger edge.
    min_prominence : float
        Peak score over the profile's lower quartile for the edge to count as seen, 3.0 (on
        renders of the glasses this was set on, seeds 101, 404, 505 and 606: 34 of 53 glasses
        reached it, their bottoms within 0.58 mm in median, two off by more than 2 mm; below
        it, 6 of 19 were).
    fitted_std : float
        One-sigma error (m) of a measured bottom, 1 mm (the spread of those readings; the
        assumed bottom's is `LiftOptions.bottom_std`, 2 mm).
    blur_px : float
        Gaussian blur (px) before the gradient, 1.0.
    min_points : int
        Fewest front-arc points inside the image for a candidate to be scored, 8.
    """

    search_range: tuple = (3.0e-3, 15.0e-3)
    step: float = 0.25e-3
    liquid_margin: float = 3.0e-3
    min_prominence: float = 3.0
    fitted_std: float = 1.0e-3
    blur_px: float = 1.0
    min_points: int = 8

    def __post_init__(self):
        for name in ("step", "min_prominence", "fitted_std", "blur_px"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name), positive=True))
        object.__setattr__(self, "liquid_margin", as_scalar("liquid_margin", self.liquid_margin, nonnegative=True))
        object.__setattr__(self, "min_points", as_int("min_points", self.min_points, minimum=3))
        object.__setattr__(self, "search_range", as_range("search_range", self.search_range, _REFERENCE_BOTTOM, bounds=f"{_REFERENCE_BOTTOM:g} < low < high (m)"))
        _check_count(self.search_range, self.step)


@dataclass(frozen=True)
class ThicknessReading:
    """What `measure_wall` or `measure_bottom` found.

    Attributes
    ----------
    status : str
        `geolevel.glasses.result.FITTED` (the edge was seen) or `ASSUMED` (it was not: the
        estimate's value stays).
    reason : str
        What was seen, or why nothing was.
    value : float or None
        The thickness (m) when fitted: the wall normal to itself (as `geolevel.container.frustum`
        takes it), the bottom along the axis.
    std : float or None
        Its one-sigma error (m) when fitted (the options' ``fitted_std``).
    prominence : float
        The profile's peak over its lower quartile (NaN without a profile).
    candidates, scores : (K,) float64 arrays
        The profile: candidate thicknesses (m; the wall's across the rim) and their scores.
    """

    status: str
    reason: str
    value: float | None = None
    std: float | None = None
    prominence: float = float("nan")
    candidates: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scores: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def fitted(self) -> bool:
        return self.status == R.FITTED


def _gradient_across(image, xy, normals, blur_px):
    """Colour gradient across ``normals`` at ``(..., 2)`` points: the root sum of squares of the channels' derivatives.

    Colour, not grey: a tinted liquid over a clear base can change hue more than brightness.
    Only the points' bounding crop is filtered.
    """
    import cv2

    H, W = image.shape[:2]
    pts = xy.reshape(-1, 2)
    pad = int(math.ceil(3 * blur_px)) + 2
    x0, y0 = max(0, int(np.floor(pts[:, 0].min())) - pad), max(0, int(np.floor(pts[:, 1].min())) - pad)
    x1, y1 = min(W, int(np.ceil(pts[:, 0].max())) + pad + 1), min(H, int(np.ceil(pts[:, 1].max())) + pad + 1)
    crop = cv2.GaussianBlur(image[y0:y1, x0:x1].astype(np.float32), (0, 0), blur_px)
    gx, gy = cv2.Sobel(crop, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(crop, cv2.CV_32F, 0, 1, ksize=3)
    # remap takes maps of fewer than 32767 columns: lay the points out 1024 to a row.
    n_pts = len(pts)
    cols = min(n_pts, 1024)
    rows = -(-n_pts // cols)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:n_pts], my[:n_pts] = pts[:, 0] - x0, pts[:, 1] - y0
    sx = cv2.remap(gx, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR).reshape(rows * cols, -1)[:n_pts]
    sy = cv2.remap(gy, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR).reshape(rows * cols, -1)[:n_pts]
    n = normals.reshape(-1, 2)
    across = sx * n[:, :1] + sy * n[:, 1:]
    return np.sqrt((across * across).sum(axis=1)).reshape(xy.shape[:-1])


def _profile(image, xy, normals, inside, blur_px, min_points):
    """Scores ``(K,)`` of ``K`` candidate curves ``(K, M, 2)`` and which have ``min_points`` points inside the image.

    A score is the mean colour gradient across the candidate's points inside (``inside``,
    ``(K, M)``); a candidate with fewer has none (0, and False in the second array).
    """
    pts = np.where(inside[..., None], xy, xy[inside][0])
    vals = np.where(inside, _gradient_across(image, pts, normals, blur_px), 0.0)
    counts = inside.sum(axis=1)
    valid = counts >= min_points
    return np.where(valid, vals.sum(axis=1) / np.maximum(counts, 1), 0.0), valid


def _inputs(image, camera, estimate):
    """The validated image; an ok ``estimate`` must hold a finite glass (a pose, positive sizes)."""
    as_instance("camera", camera, Camera, "geolevel Camera")
    as_instance("estimate", estimate, GlassEstimate, "GlassEstimate")
    img = as_camera_image("image", image, camera)
    if estimate.ok:
        for name in ("radius", "bottom_radius", "height", "wall"):
            v = getattr(estimate, name)
            if v is None or not math.isfinite(v) or v <= 0:
                raise InputError(f"`estimate.{name}` must be a positive number of metres, got {v!r}")
        for name in ("taper", "bottom"):
            v = getattr(estimate, name)
            if v is None or not math.isfinite(v):
                raise InputError(f"`estimate.{name}` must be finite, got {v!r}")
        if estimate.contact_height is not None and not math.isfinite(estimate.contact_height):
            raise InputError(f"`estimate.contact_height` must be finite or None, got {estimate.contact_height!r}")
        T = estimate.camera_from_container
        if T is None or np.shape(T) != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError("`estimate.camera_from_container` must be a finite (4, 4) pose")
    return img


def _in_image(camera, xy):
    """``(...)`` bool for ``(..., 2)`` points: within the pixel centres' span, where bilinear sampling has four neighbours."""
    return camera.in_image(xy.reshape(-1, 2), margin=0.5).reshape(xy.shape[:-1])


def _peak(what, candidates, scores, valid, min_prominence, step, seen):
    """The reading from a profile: its refined peak, or why there is none.

    Only the longest run of candidates with enough points in the image (``valid``) counts: a
    candidate without points has no score, and zeros in the profile would make any peak stand out.
    """
    runs, start = [], None
    for k, ok in enumerate(list(valid) + [False]):
        if ok and start is None:
            start = k
        elif not ok and start is not None:
            runs.append((start, k))
            start = None
    lo, hi = max(runs, key=lambda r: r[1] - r[0]) if runs else (0, 0)
    if hi - lo < MIN_PROFILE:
        return ThicknessReading(R.ASSUMED, f"fewer than {MIN_PROFILE} {what} candidates have enough points in the image",
                                candidates=candidates, scores=scores)
    profile = dict(candidates=candidates, scores=scores)
    c, v = candidates[lo:hi], scores[lo:hi]
    k = int(np.argmax(v))
    # Over the profile's lower quartile: the background's level, whether the search is long or
    # short next to the peak's width (an edge answers over +-2 px of its position).
    low = float(np.quantile(v, 0.25))
    prominence = float(v[k] / low) if low > 0 else math.inf if v[k] > 0 else float("nan")
    profile["prominence"] = prominence
    if not v[k] > 0:
        return ThicknessReading(R.ASSUMED, f"no gradient across any {what} candidate", **profile)
    if k == 0 or k == len(c) - 1:
        return ThicknessReading(R.ASSUMED, f"the strongest edge is at the end of the search ({c[k] * 1e3:.2f} mm): "
                                           f"no {what} inside it", **profile)
    if not prominence >= min_prominence:
        return ThicknessReading(R.ASSUMED, f"no {what} stands out (peak {prominence:.2f} times the lower quartile, "
                                           f"{min_prominence:g} needed)", **profile)
    sub = float(parabolic_peaks(v[k - 1:k + 2][None], np.array([-1.0, 0.0, 1.0]))[0])
    return ThicknessReading(R.FITTED, f"{seen} (peak {prominence:.2f} times the lower quartile)", value=float(c[k] + sub * step),
                            **profile)


def measure_wall(image, camera: Camera, estimate: GlassEstimate, options: WallOptions | None = None) -> ThicknessReading:
    """The wall thickness of a lifted glass from its rim's inner edge, or why it stays assumed.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
        The image the glass was lifted from (the camera's size).
    camera : Camera
    estimate : GlassEstimate
        An ok estimate (`lift_glass`).
    options : WallOptions, optional

    Returns
    -------
    ThicknessReading
        ``value`` is the wall normal to itself; ``candidates`` are across the rim.

    Examples
    --------
    See the module's.
    """
    from ..transforms import apply, invert

    opt = as_options("options", options, WallOptions)
    img = _inputs(image, camera, estimate)
    if not estimate.ok:
        return ThicknessReading(R.ASSUMED, f"no glass to measure ({estimate.status})")
    T = estimate.camera_from_container
    centre = invert(T)[:3, 3]
    if centre[2] <= estimate.height:
        return ThicknessReading(R.ASSUMED, "the camera is not above the rim: its top is not seen")
    elevation = math.atan2(centre[2] - estimate.height, math.hypot(centre[0], centre[1]))
    if elevation < opt.min_elevation:
        return ThicknessReading(R.ASSUMED, f"the rim is seen {math.degrees(elevation):.1f} degrees from above, "
                                           f"{math.degrees(opt.min_elevation):g} needed: its top is a sliver")
    toward = math.atan2(centre[1], centre[0])
    a0, a1 = opt.arc
    half = np.linspace(a0, a1, opt.samples // 2)
    a = toward + np.concatenate([half, -half])
    w = np.arange(opt.search_range[0], opt.search_range[1] + 1e-12, opt.step)
    rho = estimate.radius - w
    if rho[-1] <= 0:
        return ThicknessReading(R.ASSUMED, f"the rim ({estimate.radius * 1e3:.1f} mm) is narrower than the search")
    ca, sa = np.cos(a), np.sin(a)
    P = np.stack([rho[:, None] * ca, rho[:, None] * sa, np.full((len(w), len(a)), estimate.height)], axis=-1)
    xy = camera.project(apply(T, P.reshape(-1, 3))).reshape(len(w), len(a), 2)
    # The image of the radial direction, by a 0.1 mm step outward.
    d = camera.project(apply(T, (P + 1e-4 * np.stack([ca, sa, np.zeros_like(a)], axis=-1)).reshape(-1, 3))).reshape(xy.shape) - xy
    normals = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    inside = _in_image(camera, xy)
    if not inside.any():
        return ThicknessReading(R.ASSUMED, "the rim is outside the image")
    scores, valid = _profile(img, xy, normals, inside, opt.blur_px, opt.samples // 4)
    got = _peak("rim's inner edge", w, scores, valid, opt.min_prominence, opt.step, "the rim's inner edge")
    if not got.fitted:
        return got
    # Across the rim (horizontal) to normal to the wall, as the frustum takes it.
    t = math.tan(estimate.taper)
    return replace(got, value=got.value / math.sqrt(1.0 + t * t), std=opt.fitted_std)


def measure_bottom(image, camera: Camera, estimate: GlassEstimate, options: BottomOptions | None = None) -> ThicknessReading:
    """The bottom thickness of a lifted glass from the solid base's edge, or why it stays assumed.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
        The image the glass was lifted from (the camera's size).
    camera : Camera
    estimate : GlassEstimate
        An ok estimate (`lift_glass`; its wall is used, so measure that first); its
        ``contact_height``, when there is one, ends the search.
    options : BottomOptions, optional

    Returns
    -------
    ThicknessReading

    Examples
    --------
    See the module's.
    """
    from ..container import frustum
    from ..estimate.hypotheses import project_curves
    from ..estimate.options import EstimatorOptions

    opt = as_options("options", options, BottomOptions)
    img = _inputs(image, camera, estimate)
    if not estimate.ok:
        return ThicknessReading(R.ASSUMED, f"no glass to measure ({estimate.status})")
    lo, hi = opt.search_range
    hi = min(hi, estimate.height - opt.liquid_margin)
    if estimate.contact_height is not None:
        hi = min(hi, estimate.contact_height - opt.liquid_margin)
    b = np.arange(lo, hi + 1e-12, opt.step)
    if len(b) < MIN_PROFILE:
        what = (f"the liquid line ({estimate.contact_height * 1e3:.1f} mm up)" if estimate.contact_height is not None
                and estimate.contact_height - opt.liquid_margin < min(opt.search_range[1], estimate.height - opt.liquid_margin)
                else f"the glass ({estimate.height * 1e3:.1f} mm high)")
        return ThicknessReading(R.ASSUMED, f"{what} leaves fewer than {MIN_PROFILE} steps of {opt.step * 1e3:g} mm to search "
                                           f"the bottom in {opt.search_range[0] * 1e3:g}-{opt.search_range[1] * 1e3:g} mm")
    ref = frustum("glass-bottom-search", bottom_outer_radius=estimate.bottom_radius, top_outer_radius=estimate.radius,
                  height=estimate.height, wall=estimate.wall, bottom=_REFERENCE_BOTTOM)
    curves = project_curves(camera, estimate.camera_from_container, ref, b - _REFERENCE_BOTTOM, np.array([0.0, 0.0, 1.0]),
                            EstimatorOptions(meniscus=False))
    # Only where the arc runs across the glass: towards the silhouette it turns along the side
    # lines, whose edges answer at every height.
    inside = curves.front & _in_image(camera, curves.xy) & (np.abs(curves.normals[..., 1]) >= ARC_MIN_NORMAL_Y)
    if not inside.any():
        return ThicknessReading(R.ASSUMED, "the inner bottom's front arc is outside the image")
    scores, valid = _profile(img, curves.xy, curves.normals, inside, opt.blur_px, opt.min_points)
    got = _peak("inner bottom", b, scores, valid, opt.min_prominence, opt.step, "the solid base's edge seen through the wall")
    return replace(got, std=opt.fitted_std) if got.fitted else got


def with_thickness(estimate: GlassEstimate, *, wall: ThicknessReading | None = None,
                   bottom: ThicknessReading | None = None) -> GlassEstimate:
    """``estimate`` with its fitted wall and bottom: the liquid height, volume, fill and capacity under them.

    The liquid line stays where it was seen (``contact_height``); the flat level under it is
    taken anew from the measured inner bottom (`geolevel.glasses.lifting.liquid_from_contact`,
    with the meniscus the lift used, ``diagnostics["meniscus"]``, else `LiftOptions.meniscus`),
    the volume from the measured inner radius. A lift's contact height was solved against its
    wall: measure the wall first and lift again with it (`geolevel.glasses.pipeline.measured_thickness`
    does). A reading that is not fitted leaves its assumption, and so does one the glass cannot
    hold (a wall as thick as its base's radius); every reading's status and reason go into
    ``diagnostics["wall"]`` / ``diagnostics["bottom"]``.

    Examples
    --------
    >>> est = GlassEstimate(status="ok", radius=0.04, bottom_radius=0.04, height=0.1, taper=0.0, wall=0.002,
    ...                     bottom=0.007, contact_height=0.05, diagnostics={"meniscus": 0.0})
    >>> new = with_thickness(est, bottom=ThicknessReading("fitted", "seen", value=0.009, std=0.001))
    >>> round(new.liquid_height * 1e3, 3), new.quantity_status["bottom"], new.wall
    (41.0, 'fitted', 0.002)
    """
    from ..errors import GeometryError
    from .lifting import LiftOptions

    as_instance("estimate", estimate, GlassEstimate, "GlassEstimate")
    readings = {"wall": wall, "bottom": bottom}
    for name, r in readings.items():
        if r is None:
            continue
        as_instance(name, r, ThicknessReading, "ThicknessReading")
        if r.fitted and (r.value is None or not math.isfinite(r.value) or r.value <= 0 or r.std is None or not r.std >= 0):
            raise InputError(f"`{name}` is fitted but its value ({r.value!r}) or std ({r.std!r}) is not a positive length")
    diag = dict(estimate.diagnostics)
    for name, r in readings.items():
        if r is not None:
            diag[name] = {"status": r.status, "reason": r.reason, "prominence": r.prominence}
    fitted = {name: r for name, r in readings.items() if r is not None and r.fitted}
    if not estimate.ok or not fitted:
        return replace(estimate, diagnostics=diag)
    new = replace(estimate, **{name: r.value for name, r in fitted.items()})
    try:
        container = new.to_container()
    except GeometryError as err:
        for name in fitted:
            diag[name] = {"status": R.ASSUMED, "reason": f"not applied, the fitted glass cannot hold it: {err}",
                          "prominence": fitted[name].prominence}
        return replace(estimate, diagnostics=diag)
    qs, qr, std = dict(estimate.quantity_status), dict(estimate.quantity_reason), dict(estimate.std)
    for name, r in fitted.items():
        qs[name], qr[name] = R.FITTED, f"{r.value * 1e3:.2f} mm: {r.reason}"
        std[name] = r.std
    hmax = container.max_height()
    liquid_h = volume = fill = None
    if estimate.contact_height is not None:
        meniscus = float(diag.get("meniscus", LiftOptions.meniscus))
        liquid_h = liquid_from_contact(estimate.contact_height, new.bottom, meniscus, hmax)
        volume = container.volume(liquid_h)
        fill = liquid_h / hmax
        if estimate.liquid_height is not None and "liquid" in qr and diag.get("level_source") is None:
            # The lift's own level: say how the bottom under it was had.
            how = "measured" if qs.get("bottom") == R.FITTED else "assumed"
            qr["liquid"] = (f"contact height std {std.get('contact_height', math.inf) * 1e3:.1f} mm; bottom "
                            f"{new.bottom * 1e3:.3g} mm {how}, meniscus {meniscus * 1e3:g} mm assumed")
    new = replace(new, quantity_status=qs, quantity_reason=qr, std=std, diagnostics=diag, liquid_height=liquid_h, volume=volume,
                  fill_fraction=fill, capacity=container.volume(hmax))
    if volume is not None:
        std["volume"] = R.liquid_volume_std(new, std.get("bottom", 0.0), std.get("contact_height", 0.0))
    return replace(new, std=std)
