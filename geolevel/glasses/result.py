"""What the glasses estimator returns: a `GlassEstimate` per glass, with statuses and reasons."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..validate import as_scalar

#: Statuses of a whole estimate: "ok", or why there is none.
OK = "ok"
NO_GLASS = "no_glass"
TOO_FEW_KEYPOINTS = "too_few_keypoints"
CAMERA_BELOW_PLANE = "camera_below_plane"
BASE_OFF_PLANE = "base_off_plane"
NOT_UPRIGHT = "not_upright"
STEMMED = "stemmed"
MODEL_MISMATCH = "model_mismatch"
NO_CONVERGENCE = "no_convergence"

#: Statuses of one quantity of an ok estimate.
FITTED = "fitted"            # determined by the evidence
PRIOR = "prior"              # not identifiable from the evidence: held near a stated prior
ASSUMED = "assumed"          # not measured: an option's value (wall, bottom, when their edges do not show)
NOT_SEEN = "not_seen"        # no evidence of it in the image (the liquid line)
WEAK = "weak"                # fitted, but its standard deviation is large


@dataclass(frozen=True)
class GlassEstimate:
    """Size, pose and fill of one glass (metres, radians, m^3, camera frame).

    Attributes
    ----------
    status, reason : str
        ``"ok"`` or why there is no estimate (`NO_GLASS`, `TOO_FEW_KEYPOINTS`,
        `CAMERA_BELOW_PLANE`, `BASE_OFF_PLANE`, `NOT_UPRIGHT`, `STEMMED`, `MODEL_MISMATCH`,
        `NO_CONVERGENCE`), and a sentence.
    confidence : float
        In [0, 1]; 0 when not ok.
    radius, bottom_radius, height : float or None
        Outer rim radius, outer radius at the base, outer height (m).
    taper : float or None
        Wall angle to the axis (rad), positive when the glass widens upward.
    wall, bottom : float
        Wall and bottom thickness (m): the lift's assumptions (`LiftOptions`), or measured from
        the image (`geolevel.glasses.thickness`); ``quantity_status`` says which.
    contact_height : float or None
        Height (m) of the visible liquid line above the outer bottom.
    liquid_height : float or None
        Flat liquid height (m) above the inner bottom (`geolevel.conventions`).
    fill_fraction : float or None
        ``liquid_height / max_height``, metric.
    volume, capacity : float or None
        Liquid volume and brimful volume (m^3).
    camera_from_container : (4, 4) float64 array or None
        Container frame (origin outer bottom centre, +z the axis = the plane's normal).
    keypoints : (5, 2) float64 array
        The fitted model's five keypoints in the image (pixels), `KEYPOINT_NAMES` order.
    observed_keypoints : (5, 2) float64 array
        The keypoints the fit was given (NaN rows missing).
    std : dict of str to float
        One-sigma uncertainties from the fit's Jacobian (``radius``, ``height``, ``taper``,
        ``x``, ``y`` in m/rad; ``contact_height``); ``bottom``, the bottom's spread (assumed or measured)
        (`LiftOptions.bottom_std`); ``volume`` (m^3) when there is one (`liquid_volume_std`).
    quantity_status : dict of str to str
        Per quantity: `FITTED`, `WEAK`, `PRIOR`, `ASSUMED` or `NOT_SEEN`, with
        ``quantity_reason`` saying why.
    rms_px : float
        RMS reprojection error of the evidence (px).
    diagnostics : dict
        Solver status, iterations, correlations between parameters.
    """

    status: str
    reason: str = ""
    confidence: float = 0.0
    radius: float | None = None
    bottom_radius: float | None = None
    height: float | None = None
    taper: float | None = None
    wall: float = 0.0
    bottom: float = 0.0
    contact_height: float | None = None
    liquid_height: float | None = None
    fill_fraction: float | None = None
    volume: float | None = None
    capacity: float | None = None
    camera_from_container: np.ndarray | None = None
    keypoints: np.ndarray = field(default_factory=lambda: np.full((5, 2), np.nan))
    observed_keypoints: np.ndarray = field(default_factory=lambda: np.full((5, 2), np.nan))
    std: dict = field(default_factory=dict)
    quantity_status: dict = field(default_factory=dict)
    quantity_reason: dict = field(default_factory=dict)
    rms_px: float = float("nan")
    diagnostics: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == OK

    def to_container(self, name: str = "unknown-glass"):
        """The glass as a frustum `Container` (with its wall and bottom, assumed or measured), or None if not ok.

        The contact-line estimator (`geolevel.estimate.estimate_level`) can refine its level::

            estimate_level(image, camera, est.to_container(), est.camera_from_container)
        """
        if not self.ok:
            return None
        from ..container import frustum

        return frustum(name, bottom_outer_radius=self.bottom_radius, top_outer_radius=self.radius, height=self.height,
                       wall=self.wall, bottom=self.bottom,
                       extra={"material": "glass", "source": "geolevel.glasses (estimated)", "taper_deg": float(np.degrees(self.taper))})

    @property
    def max_height(self) -> float | None:
        """Highest liquid height (m) above the inner bottom: the brim."""
        return None if not self.ok else self.height - self.bottom

    @property
    def pour_target(self) -> np.ndarray | None:
        """``(3,)`` the rim centre in the camera frame (m): where to pour; None if not ok."""
        if not self.ok:
            return None
        return (self.camera_from_container @ np.array([0.0, 0.0, self.height, 1.0]))[:3]

    def free_volume(self, target_fraction: float = 0.75) -> float | None:
        """Volume (m^3) to add to reach ``target_fraction`` of the brim height; 0 if already above.

        None when not ok or when the liquid was not seen. The target is a fraction of the
        height (SPILL fills to 75 %), so of a tapered glass's brimful volume it is more than 75 %.
        """
        t = as_scalar("target_fraction", target_fraction, nonnegative=True)
        if t > 1:
            from ..errors import InputError

            raise InputError(f"`target_fraction` must be in [0, 1], got {t}")
        if not self.ok or self.volume is None:
            return None
        c = self.to_container()
        return max(0.0, c.volume(t * c.max_height()) - self.volume)


def _liquid_frustum_volume(r1: float, h: float, taper: float, wall: float, bottom: float, z_level: float) -> float:
    """Volume (m^3) between the inner bottom and ``z_level`` (m above the outer bottom) of a frustum glass.

    The inner radius at height ``z`` is the outer one less the wall measured normal to itself,
    ``r1 - (h - z) tan(taper) - wall sqrt(1 + tan^2)``, as `geolevel.container.frustum` builds it.
    """
    t = math.tan(taper)
    dr = wall * math.sqrt(1.0 + t * t)
    ra, rb = r1 - (h - bottom) * t - dr, r1 - (h - z_level) * t - dr
    return math.pi / 3.0 * (z_level - bottom) * (ra * ra + ra * rb + rb * rb)


def liquid_volume_std(est: GlassEstimate, bottom_std: float, level_std: float = 0.0) -> float:
    """Standard deviation (m^3) of an estimate's liquid volume, from its geometry, bottom and level.

    First-order propagation (`volume_std`) of the fitted rim radius, height and taper with
    their correlations (``est.std``, ``est.diagnostics["correlation"]``), the bottom
    thickness (``bottom_std``, m; assumed or measured) and the seen level's height (``level_std``, m). NaN when there
    is no volume; inf when an input's std is.

    Examples
    --------
    >>> est = GlassEstimate(status=OK, radius=0.04, height=0.1, taper=0.0, wall=0.002, bottom=0.007,
    ...                     liquid_height=0.02, volume=0.0, std={"radius": 0.0, "height": 0.0, "taper": 0.0})
    >>> round(liquid_volume_std(est, 0.002) * 1e6, 2)            # pi r_in^2 x 2 mm, r_in 38 mm
    9.07
    """
    if not est.ok or est.liquid_height is None or est.volume is None:
        return float("nan")
    return volume_std(est.radius, est.height, est.taper, est.wall, est.bottom, est.liquid_height, est.std,
                      est.diagnostics.get("correlation", {}), bottom_std, level_std)


def volume_std(r1, h, taper, wall, bottom, liquid_height, std, correlation, bottom_std, level_std) -> float:
    """`liquid_volume_std` on plain values: ``std`` with ``radius``, ``height``, ``taper`` (m, rad).

    The liquid line is what is seen, at ``bottom + liquid_height`` above the outer bottom: a
    thicker bottom leaves less liquid below the same line (``-A(bottom)`` per metre). The wall
    is left out (``std["wall"]`` is not read): measured, it is 0.1-0.2 mm off; assumed, up to
    1.5 mm, which changes the volume by twice its share of the inner radius (4-8 %).
    """
    p = [r1, h, taper, bottom, bottom + liquid_height]
    sd = np.array([std.get("radius", 0.0), std.get("height", 0.0), std.get("taper", 0.0), bottom_std, level_std])
    if not np.all(np.isfinite(sd)):
        return float("inf")
    corr = np.eye(5)
    for (i, j), key in (((0, 2), "taper_radius"), ((1, 2), "taper_height"), ((0, 1), "radius_height")):
        corr[i, j] = corr[j, i] = correlation.get(key, 0.0)
    grad = np.empty(5)
    for k in range(5):
        step = 1e-6 if k == 2 else 1e-6 * max(abs(p[k]), 1e-3)
        hi, lo = list(p), list(p)
        hi[k] += step
        lo[k] -= step
        grad[k] = (_liquid_frustum_volume(*hi[:3], wall, *hi[3:]) - _liquid_frustum_volume(*lo[:3], wall, *lo[3:])) / (2 * step)
    g = grad * sd
    return float(math.sqrt(max(float(g @ corr @ g), 0.0)))


def failure(status: str, reason: str, observed=None) -> GlassEstimate:
    """A `GlassEstimate` with no values: the status and the reason.

    Examples
    --------
    >>> failure(NO_GLASS, "nothing glass-like in the region").ok
    False
    """
    kp = np.full((5, 2), np.nan) if observed is None else np.asarray(observed, dtype=np.float64)
    return GlassEstimate(status=status, reason=reason, observed_keypoints=kp)
