"""The bottom thickness of a lifted glass, read off the edge of its solid base seen through the wall.

A drinking glass stands on a solid base (4-11 mm of pressed glass); the liquid sits on its top,
the inner bottom. `lift_glass` sees only the outer surface and assumes the bottom
(`LiftOptions.bottom`), so its error moves the liquid height one for one. Yet the inner
bottom shows: seen through the front wall, rays above its circle cross into the cavity, rays
below it run inside the solid base, and the image changes across the circle's front arc.

On the lifted glass (outer radii, height, pose; the assumed wall), the front arc of the inner
bottom's circle is projected at each candidate thickness (seen through the wall as the
contact-line estimator sees a contact line, `geolevel.estimate.hypotheses.project_curves`), and
the gradient across it scored. The thickness is the profile's peak, refined between grid steps,
when the peak stands out of the profile (`BottomOptions.min_prominence`) and is not at an end of
the search; otherwise the assumed bottom stays, with the reason. The search stops below the
glass's liquid line when one is known, which would otherwise be the strongest edge.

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
>>> reading = measure_bottom(np.full((480, 640, 3), 128, np.uint8), cam, est)   # a blank image
>>> reading.status, reading.bottom
('assumed', None)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..camera import Camera
from ..errors import InputError
from ..fitting import parabolic_peaks
from ..validate import as_image, as_instance, as_options, as_scalar
from . import result as R
from .lifting import liquid_from_contact
from .result import GlassEstimate

#: Smallest vertical component of a front-arc point's image normal for it to be scored
#: (cos 45 degrees): the arc's middle, not its ends along the silhouette.
ARC_MIN_NORMAL_Y = math.cos(math.radians(45.0))
#: Bottom (m) of the reference frustum whose liquid heights place the candidate inner bottoms:
#: below every candidate, above the outer bottom.
_REFERENCE_BOTTOM = 0.5e-3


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
        Grid step (m), 0.25 mm (about 0.5 px at 640x480 and 0.5 m); the peak is refined between steps.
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
        if isinstance(self.min_points, bool) or not isinstance(self.min_points, (int, np.integer)) or self.min_points < 3:
            raise InputError(f"`min_points` must be an integer of at least 3, got {self.min_points!r}")
        try:
            lo, hi = (as_scalar("search_range", v) for v in self.search_range)
        except (TypeError, ValueError):
            raise InputError(f"`search_range` must be a (low, high) pair of metres, got {self.search_range!r}") from None
        if not _REFERENCE_BOTTOM < lo < hi:
            raise InputError(f"`search_range` must be (low, high) with {_REFERENCE_BOTTOM} < low < high (m), got {self.search_range!r}")
        object.__setattr__(self, "search_range", (lo, hi))


@dataclass(frozen=True)
class BottomReading:
    """What `measure_bottom` found.

    Attributes
    ----------
    status : str
        `geolevel.glasses.result.FITTED` (the edge was seen) or `ASSUMED` (it was not: the
        estimate's bottom stays), with ``reason``.
    bottom : float or None
        Bottom thickness (m) when fitted.
    prominence : float
        The profile's peak over its lower quartile (NaN without a profile).
    thicknesses, scores : (K,) float64 arrays
        The profile: candidate thicknesses (m) and the mean gradient across each one's front arc.
    """

    status: str
    reason: str
    bottom: float | None = None
    prominence: float = float("nan")
    thicknesses: np.ndarray = field(default_factory=lambda: np.zeros(0))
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
    mx = (pts[:, 0] - x0).astype(np.float32).reshape(1, -1)
    my = (pts[:, 1] - y0).astype(np.float32).reshape(1, -1)
    sx = cv2.remap(gx, mx, my, cv2.INTER_LINEAR).reshape(len(pts), -1)
    sy = cv2.remap(gy, mx, my, cv2.INTER_LINEAR).reshape(len(pts), -1)
    n = normals.reshape(-1, 2)
    across = sx * n[:, :1] + sy * n[:, 1:]
    return np.sqrt((across * across).sum(axis=1)).reshape(xy.shape[:-1])


def measure_bottom(image, camera: Camera, estimate: GlassEstimate, options: BottomOptions | None = None) -> BottomReading:
    """The bottom thickness of a lifted glass from the image, or why it stays assumed.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) array
        The image the glass was lifted from (the camera's size).
    camera : Camera
    estimate : GlassEstimate
        An ok estimate (`lift_glass`); its ``contact_height``, when there is one, ends the search.
    options : BottomOptions, optional

    Returns
    -------
    BottomReading

    Examples
    --------
    See the module's.
    """
    from ..container import frustum
    from ..estimate.hypotheses import project_curves
    from ..estimate.options import EstimatorOptions

    opt = as_options("options", options, BottomOptions)
    as_instance("camera", camera, Camera, "geolevel Camera")
    as_instance("estimate", estimate, GlassEstimate, "GlassEstimate")
    img = as_image("image", image)
    if img.shape[:2] != (camera.height, camera.width):
        raise InputError(f"`image` is {img.shape[1]}x{img.shape[0]}, the camera is {camera.width}x{camera.height}")
    if not estimate.ok:
        return BottomReading(R.ASSUMED, f"no glass to measure ({estimate.status})")
    lo, hi = opt.search_range
    hi = min(hi, estimate.height - opt.liquid_margin)
    if estimate.contact_height is not None:
        hi = min(hi, estimate.contact_height - opt.liquid_margin)
    b = np.arange(lo, hi + 1e-12, opt.step)
    if len(b) < 3:
        return BottomReading(R.ASSUMED, f"the liquid line ({(estimate.contact_height or 0.0) * 1e3:.1f} mm up) leaves no room "
                                        f"to search the bottom in {opt.search_range[0] * 1e3:g}-{opt.search_range[1] * 1e3:g} mm")
    ref = frustum("glass-bottom-search", bottom_outer_radius=estimate.bottom_radius, top_outer_radius=estimate.radius,
                  height=estimate.height, wall=estimate.wall, bottom=_REFERENCE_BOTTOM)
    curves = project_curves(camera, estimate.camera_from_container, ref, b - _REFERENCE_BOTTOM, np.array([0.0, 0.0, 1.0]),
                            EstimatorOptions(meniscus=False))
    xy = curves.xy
    inside = curves.front & np.isfinite(xy).all(axis=-1)
    inside &= (xy[..., 0] >= 0) & (xy[..., 0] <= camera.width - 1) & (xy[..., 1] >= 0) & (xy[..., 1] <= camera.height - 1)
    # Only where the arc runs across the glass: towards the silhouette it turns along the side
    # lines, whose edges answer at every height.
    inside &= np.abs(curves.normals[..., 1]) >= ARC_MIN_NORMAL_Y
    counts = inside.sum(axis=1)
    if not inside.any():
        return BottomReading(R.ASSUMED, "the inner bottom's front arc is outside the image")
    pts = np.where(inside[..., None], xy, xy[inside][0])
    vals = np.where(inside, _gradient_across(img, pts, curves.normals, opt.blur_px), 0.0)
    scores = np.where(counts >= opt.min_points, vals.sum(axis=1) / np.maximum(counts, 1), 0.0)
    k = int(np.argmax(scores))
    # Over the profile's lower quartile: the background's level, whether the search is long or
    # short next to the peak's width (the edge answers over +-2 px of the arc's position).
    low = float(np.quantile(scores, 0.25))
    prominence = float(scores[k] / low) if low > 0 else float("inf") if scores[k] > 0 else float("nan")
    reading = dict(prominence=prominence, thicknesses=b, scores=scores)
    if scores[k] <= 0:
        return BottomReading(R.ASSUMED, "no front arc of the inner bottom has enough points in the image", **reading)
    if k == 0 or k == len(b) - 1:
        return BottomReading(R.ASSUMED, f"the strongest edge is at the end of the search ({b[k] * 1e3:.2f} mm): no inner bottom inside it",
                             **reading)
    if not prominence >= opt.min_prominence:
        return BottomReading(R.ASSUMED, f"no edge stands out (peak {prominence:.2f} times the lower quartile, "
                                        f"{opt.min_prominence:g} needed)", **reading)
    sub = float(parabolic_peaks(scores[k - 1:k + 2][None], np.array([-1.0, 0.0, 1.0]))[0])
    bottom = float(b[k] + sub * opt.step)
    return BottomReading(R.FITTED, f"the solid base's edge seen through the wall (peak {prominence:.2f} times the lower quartile)",
                         bottom=bottom, **reading)


def with_bottom(estimate: GlassEstimate, reading: BottomReading, options: BottomOptions | None = None) -> GlassEstimate:
    """``estimate`` with a fitted bottom: the liquid height, volume, fill and capacity under it.

    The liquid line stays where it was seen (``contact_height``); the flat level under it is
    taken anew from the measured inner bottom (`geolevel.glasses.lifting.liquid_from_contact`,
    with the meniscus the lift used). A reading that is not fitted returns ``estimate`` as it
    is, with the reason in ``diagnostics["bottom"]``.

    Examples
    --------
    >>> est = GlassEstimate(status="ok", radius=0.04, bottom_radius=0.04, height=0.1, taper=0.0, wall=0.002,
    ...                     bottom=0.007, contact_height=0.05, diagnostics={"meniscus": 0.0})
    >>> new = with_bottom(est, BottomReading("fitted", "seen", bottom=0.009))
    >>> round(new.liquid_height * 1e3, 3), new.quantity_status["bottom"]
    (41.0, 'fitted')
    """
    opt = as_options("options", options, BottomOptions)
    as_instance("estimate", estimate, GlassEstimate, "GlassEstimate")
    as_instance("reading", reading, BottomReading, "BottomReading")
    diag = dict(estimate.diagnostics)
    diag["bottom"] = {"status": reading.status, "reason": reading.reason, "prominence": reading.prominence}
    if not estimate.ok or not reading.fitted:
        return replace(estimate, diagnostics=diag)
    bottom = reading.bottom
    qs, qr = dict(estimate.quantity_status), dict(estimate.quantity_reason)
    qs["bottom"], qr["bottom"] = R.FITTED, f"{bottom * 1e3:.1f} mm: {reading.reason}"
    std = dict(estimate.std)
    std["bottom"] = opt.fitted_std
    new = replace(estimate, bottom=bottom, quantity_status=qs, quantity_reason=qr, std=std, diagnostics=diag)
    container = new.to_container()
    hmax = container.max_height()
    liquid_h = volume = fill = None
    if estimate.contact_height is not None:
        liquid_h = liquid_from_contact(estimate.contact_height, bottom, float(diag.get("meniscus", 0.0)), hmax)
        volume = container.volume(liquid_h)
        fill = liquid_h / hmax
        std["volume"] = R.volume_std(new.radius, new.height, new.taper, new.wall, bottom, liquid_h, std,
                                     diag.get("correlation", {}), opt.fitted_std, std.get("contact_height", 0.0))
    return replace(new, liquid_height=liquid_h, volume=volume, fill_fraction=fill, capacity=container.volume(hmax))
