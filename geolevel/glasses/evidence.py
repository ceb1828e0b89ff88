"""What the image says about one glass: the five keypoints and the richer evidence behind them.

Pixels follow `geolevel.conventions`. A missing keypoint is a row of NaN. The sampled points
are edge pixels believed to lie on one curve of the glass's outline: the rim ellipse, the
front arc of the base ellipse, the two side lines, the front arc of the liquid line.

Examples
--------
>>> import numpy as np
>>> ev = GlassEvidence.from_keypoints({"bottom_front": [320, 400], "top_front": [320, 200]})
>>> ev.keypoints.shape, int(ev.has_keypoint.sum())
((5, 2), 2)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ShapeError
from ..validate import as_array, as_matrix, as_points, as_scalar
from .model import KEYPOINT_NAMES


def _empty():
    return np.zeros((0, 2))


@dataclass(frozen=True)
class GlassEvidence:
    """Keypoints and sampled outline points of one glass (pixels).

    Attributes
    ----------
    keypoints : (5, 2) float64 array
        `KEYPOINT_NAMES` order; NaN rows are missing.
    rim_points, base_points, side_points, liquid_points : (N, 2) float64 arrays
        Edge points on the rim ellipse, the base's front arc, the two side lines and the
        liquid line's front arc; any may be empty.
    bbox : (4,) float64 array or None
        The glass's region ``[x, y, w, h]``, if known.
    score : float
        How sure the keypoint stage is, in [0, 1] (1 for given keypoints).
    """

    keypoints: np.ndarray
    rim_points: np.ndarray = field(default_factory=_empty)
    base_points: np.ndarray = field(default_factory=_empty)
    side_points: np.ndarray = field(default_factory=_empty)
    liquid_points: np.ndarray = field(default_factory=_empty)
    bbox: np.ndarray | None = None
    score: float = 1.0

    def __post_init__(self):
        kp = as_points("keypoints", self.keypoints, 2, finite=False)  # NaN rows: missing keypoints
        if kp.shape != (5, 2):
            raise ShapeError(f"`keypoints` must be a (5, 2) array, got {kp.shape}")
        if np.any(np.isinf(kp)):
            raise InputError("`keypoints` must be finite or NaN (missing), got inf")
        object.__setattr__(self, "keypoints", kp)
        for name in ("rim_points", "base_points", "side_points", "liquid_points"):
            object.__setattr__(self, name, as_points(name, getattr(self, name), 2))
        if self.bbox is not None:
            object.__setattr__(self, "bbox", as_matrix("bbox", self.bbox, (4,)))
        score = as_scalar("score", self.score)
        if not 0.0 <= score <= 1.0:
            raise InputError(f"`score` must be in [0, 1], got {score}")
        object.__setattr__(self, "score", score)

    @property
    def has_keypoint(self) -> np.ndarray:
        """``(5,)`` bool: the keypoint is present."""
        return np.all(np.isfinite(self.keypoints), axis=1)

    def keypoint(self, name: str) -> np.ndarray | None:
        """One keypoint by name, ``(2,)``, or None when missing."""
        if name not in KEYPOINT_NAMES:
            raise InputError(f"`name` must be one of {list(KEYPOINT_NAMES)}, got {name!r}")
        p = self.keypoints[KEYPOINT_NAMES.index(name)]
        return None if not np.all(np.isfinite(p)) else p.copy()

    @classmethod
    def from_keypoints(cls, keypoints, **kwargs) -> GlassEvidence:
        """Evidence from keypoints only: a ``(5, 2)`` array or a ``{name: (x, y)}`` mapping.

        Examples
        --------
        >>> GlassEvidence.from_keypoints({"rim": [0, 0]})
        Traceback (most recent call last):
        ...
        geolevel.errors.InputError: `keypoints` has unknown names ['rim']; expected some of ['bottom_front', 'top_front', 'top_left', 'top_right', 'fluid_level']
        """
        if isinstance(keypoints, dict):
            unknown = sorted(set(keypoints) - set(KEYPOINT_NAMES))
            if unknown:
                raise InputError(f"`keypoints` has unknown names {unknown}; expected some of {list(KEYPOINT_NAMES)}")
            kp = np.full((5, 2), np.nan)
            for k, v in keypoints.items():
                if v is not None:
                    p = as_array(f"keypoints[{k!r}]", v, "an (x, y) pair").astype(np.float64)
                    if p.shape != (2,):
                        raise ShapeError(f"`keypoints[{k!r}]` must be an (x, y) pair, got shape {p.shape}")
                    kp[KEYPOINT_NAMES.index(k)] = p  # NaN: missing, as in the array form
            return cls(kp, **kwargs)
        return cls(keypoints, **kwargs)
