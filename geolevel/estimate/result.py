"""What the estimator returns: a `LevelEstimate` per container, with a status and a reason."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..conventions import ML_PER_M3

#: Statuses: "ok", or why there is no estimate.
OK = "ok"
OUT_OF_VIEW = "out_of_view"
BEHIND_CAMERA = "behind_camera"
OCCLUDED = "occluded"
NO_EDGE = "no_edge"
TOO_SMALL = "too_small"
NO_POSE = "no_pose"


@dataclass(frozen=True)
class LevelEstimate:
    """The liquid level of one container in one image.

    Attributes
    ----------
    status : str
        ``"ok"`` or the reason there is no estimate (``"out_of_view"``, ``"behind_camera"``,
        ``"occluded"``, ``"no_edge"``, ``"too_small"``; ``"no_pose"`` when the pose chain found none).
    reason : str
        A sentence for people.
    height : float or None
        Flat far-field liquid height (m) above the cavity's lowest point along up.
    volume : float or None
        Liquid volume (m^3) below that level.
    fill_fraction : float or None
        ``height / max_height``: 0 empty, 1 to the brim.
    confidence : float
        In [0, 1]: how clearly one level stands out of the evidence (0 when not ok).
    contact_line : (N, 2) float64 array
        The contact line seen in the image (front half, left to right, pixels).
    bezier : (4, 2) float64 array or None
        Control points of the cubic Bezier fit to the edge points (pixels).
    height_from_bezier : float or None
        Second estimate (m): the Bezier's points mapped onto the inner wall, heights averaged.
    curve_agreement_px : float or None
        RMS distance (px) from the geometric contact line's points to the Bezier, continued a
        little past its ends (`geolevel.fitting.CubicBezierModel.reach_residuals`): the edge
        points that the Bezier is fitted to can stop short of the wall, where the line ends.
    profile : (J, 2) float64 array
        ``(height m, score)`` of the level hypotheses, for diagnostics.
    diagnostics : dict
        Evidence behind the confidence: ``peak_ratio`` (second-best level's score over the
        best's), ``region_support`` (the region split's weight at the level, 0..1) and
        ``region_split`` (its unnormalised value), ``visible_points``, ``coverage``,
        ``behind_fraction``, ``continuation``, ``edge_prominence`` (edge score over its median),
        ``snr`` (the level's prominence in MADs of the profile); with the background check,
        ``delta_e_liquid``, ``delta_e_air`` and ``background_agreement`` (`background`). A
        ``no_edge`` result whose level did not stand out carries ``snr`` and ``inside_delta_e``
        (how far the inside is from the background beside it; its reason says what that hints),
        and where some level scored, ``candidate_height`` (m) and ``candidate_peak_ratio``: the
        best level and how close the best one 3 mm or more from it came, for a caller that wants
        to look again; they are not an estimate.
    """

    status: str
    reason: str = ""
    height: float | None = None
    volume: float | None = None
    fill_fraction: float | None = None
    confidence: float = 0.0
    contact_line: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    bezier: np.ndarray | None = None
    height_from_bezier: float | None = None
    curve_agreement_px: float | None = None
    profile: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    diagnostics: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when there is an estimate."""
        return self.status == OK

    @property
    def volume_ml(self) -> float | None:
        """Volume in millilitres (output units)."""
        return None if self.volume is None else self.volume * ML_PER_M3

    def __bool__(self) -> bool:
        return self.ok


def failure(status: str, reason: str) -> LevelEstimate:
    """A `LevelEstimate` with no estimate."""
    return LevelEstimate(status=status, reason=reason)
