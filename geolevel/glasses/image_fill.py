"""The fill of a glass from the image alone: a cross-ratio on its front generator (no depth, no extrinsics).

Assumption: the glass is a circular **cylinder** standing upright (its wall's generators are
parallel to its axis). Then the front generator, the wall's line nearest the camera, carries
``bottom_front`` (height 0, the base ellipse's crossing with the axis), the liquid line's front
point (height ``z``), ``top_front`` (height ``h``, the rim ellipse's crossing with the axis) and,
at infinite height, the vertical vanishing point, where the silhouette's two side lines meet
(they are generators too). A perspective camera keeps cross-ratios on a line, so::

    z / h = u (1 - s) / (1 - u s),   u = |L - B| / |T - B|,   s = |T - B| / |V - B|

(signed along the line; ``s = 0`` when the side lines are parallel in the image, and the
ratio is the pixel ratio SPILL uses). It needs no intrinsics, no plane and no size.

For a tapered glass (a frustum) the side lines meet at the cone's apex ``A``, a finite point
of the front generator at height ``z_a = -h r0 / (r1 - r0)``, not at the vertical vanishing
point. The same cross-ratio with ``A`` in place of ``V`` then gives, whatever the camera,
``f = q (1 + a) / (q + a)`` for the true ``q = z / h`` with ``a = r0 / (r1 - r0)``: biased high
(8.8 points at half height for r0/r1 = 0.7). Given the ratio ``r0 / r1`` (`height_fraction`'s
``radius_ratio``) the inversion ``q = f a / (1 + a - f)`` is exact. The image points alone do not
give that ratio: they are a 1-D projection of the glass's symmetry plane, one unknown short
without intrinsics; with intrinsics and the support plane, `geolevel.glasses.lifting` measures it.

The liquid's line is on the inner wall, inset by the wall's thickness behind the outer
generator: seen from above it reads a little high (about ``wall * tan(elevation)`` of height,
~1 % of a 10 cm glass for 2 mm at 30 degrees); refraction by the wall is ignored.

The fraction is of the **outer** height, up to the line seen: turning it into the fill of the
cavity needs the bottom thickness, the meniscus and a metric height, which an image alone
does not give.

Examples
--------
>>> import numpy as np
>>> B, L, T = [100.0, 400.0], [100.0, 300.0], [100.0, 200.0]
>>> round(height_fraction([B, L, T], [100.0, 1e9]), 6)        # side lines nearly parallel: the pixel ratio
0.5
>>> round(height_fraction([B, L, T], [100.0, -400.0]), 4)      # V above: the lower half looks bigger
0.4286
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, ShapeError
from ..fitting import LineModel
from .evidence import GlassEvidence

#: Collinearity the three points must keep (px of the middle one off the B-T line, per 100 px of B-T): beyond, not one generator.
MAX_OFF_LINE_PER_100PX = 6.0


def _homogeneous(v, name):
    p = np.asarray(v, dtype=np.float64).reshape(-1)
    if p.shape == (2,):
        p = np.append(p, 1.0)
    if p.shape != (3,):
        raise ShapeError(f"`{name}` must be (x, y) or homogeneous (x, y, w), got shape {np.shape(v)}")
    if not np.all(np.isfinite(p)) or not np.any(p):
        raise InputError(f"`{name}` must be finite and not all zero, got {p.tolist()}")
    return p


def height_fraction(points, vanishing_point, radius_ratio: float = 1.0) -> float:
    """Height of the level over the glass's outer height, ``z / h``, by the cross-ratio.

    Parameters
    ----------
    points : (3, 2) array
        ``bottom_front``, the level's front point, ``top_front`` (pixels), on one image line.
    vanishing_point : (2,) or (3,) array
        The vertical vanishing point: pixels, or homogeneous ``(x, y, w)`` (``w = 0``: at
        infinity, the image's verticals parallel). For a frustum: the side lines' meeting point
        (the apex), with ``radius_ratio``.
    radius_ratio : float
        ``r0 / r1``, base over rim outer radius, in (0, 1]; 1 (default): a cylinder.

    Returns
    -------
    float
        ``z / h``; below 0 or above 1 when the level point lies outside the base-rim segment.

    Raises
    ------
    ShapeError, InputError
        Wrong shapes; coincident bottom and top; points far from one line; the vanishing point
        between the bottom and the top (not a camera looking at an upright glass).

    Examples
    --------
    >>> height_fraction([[0, 10], [0, 5], [0, 0]], [0.0, 1.0, 0.0])
    0.5
    >>> height_fraction([[0, 10], [0, 5], [0, 10]], [0.0, 1.0, 0.0])
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `points`: bottom_front and top_front coincide
    """
    P = np.asarray(points, dtype=np.float64)
    if P.shape != (3, 2):
        raise ShapeError(f"`points` must be a (3, 2) array (bottom_front, level, top_front), got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise InputError("`points` must be finite")
    V = _homogeneous(vanishing_point, "vanishing_point")
    B, L, T = P
    e = T - B
    n = float(np.linalg.norm(e))
    if n < 1e-9:
        raise InputError("`points`: bottom_front and top_front coincide")
    e /= n
    off = abs(float((L - B) @ np.array([-e[1], e[0]])))
    if off > MAX_OFF_LINE_PER_100PX * max(n, 100.0) / 100.0:
        raise InputError(f"`points`: the level point is {off:.1f} px off the bottom-top line: not one generator")
    u = float((L - B) @ e) / n
    # s = |T - B| / |V - B| along the line, from homogeneous V (0 at infinity).
    dv = float((V[:2] - V[2] * B) @ e)
    if abs(dv) < 1e-12:
        raise InputError("`vanishing_point` lies at the bottom point")
    s = V[2] * n / dv
    if 0.0 < s and 1.0 / s <= 1.0:
        raise InputError(f"`vanishing_point` lies between bottom_front and top_front (at {1 / s:.2f} of the way): not an upright glass")
    f = u * (1 - s) / (1 - u * s)
    rho = float(radius_ratio)
    if not 0.0 < rho <= 1.0:
        raise InputError(f"`radius_ratio` must be in (0, 1] (base over rim radius), got {radius_ratio}")
    if rho < 1.0:
        a = rho / (1.0 - rho)
        f = f * a / (1.0 + a - f)
    return float(f)


def side_lines_meet(evidence: GlassEvidence) -> np.ndarray:
    """The meeting point ``(3,)`` (homogeneous pixels) of the two side lines of the evidence.

    The side points are split at the middle of ``top_left`` and ``top_right``; each side gets a
    total-least-squares line (`geolevel.fitting.LineModel`).

    Raises
    ------
    InputError
        No side keypoints or fewer than 2 side points on a side.

    Examples
    --------
    >>> ev = GlassEvidence(np.array([[50, 100], [50, 20], [10, 10], [90, 10], [np.nan, np.nan]], float),
    ...                    side_points=[[10, 20], [11, 80], [90, 20], [89, 80]])
    >>> v = side_lines_meet(ev)
    >>> (v[:2] / v[2]).round(1).tolist()
    [50.0, 2420.0]
    """
    if not isinstance(evidence, GlassEvidence):
        raise InputError(f"`evidence` must be a GlassEvidence, got {type(evidence).__name__}")
    if not evidence.has_keypoint[[2, 3]].all():
        raise InputError("`evidence` needs top_left and top_right to split its side points")
    mid = 0.5 * (evidence.keypoints[2, 0] + evidence.keypoints[3, 0])
    sp = evidence.side_points
    lines = []
    for side in (sp[sp[:, 0] < mid], sp[sp[:, 0] >= mid]):
        m = LineModel.from_estimate(side)
        if not m:
            raise InputError(f"`evidence` has {len(side)} side points on one side: a line needs 2")
        lines.append(np.append(m.normal, -m.offset))
    v = np.cross(lines[0], lines[1])
    return v / np.linalg.norm(v)


def image_height_fraction(evidence: GlassEvidence, radius_ratio: float = 1.0) -> float | None:
    """`height_fraction` from one glass's evidence: its front keypoints and its side lines' meeting point.

    ``radius_ratio`` (``r0 / r1``) as in `height_fraction`: 1 assumes a cylinder.

    None when ``bottom_front``, ``fluid_level`` or ``top_front`` is missing, or the points do not
    make one upright generator (see `height_fraction`).

    Examples
    --------
    >>> ev = GlassEvidence(np.array([[50, 100], [50, 20], [10, 10], [90, 10], [50, 60]], float),
    ...                    side_points=[[10, 20], [10, 80], [90, 20], [90, 80]])
    >>> image_height_fraction(ev)
    0.5
    """
    if not evidence.has_keypoint[[0, 1, 4]].all():
        return None
    try:
        v = side_lines_meet(evidence)
        return height_fraction(evidence.keypoints[[0, 4, 1]], v, radius_ratio)
    except InputError:
        return None
