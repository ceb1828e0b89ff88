"""Physical constants of walls and liquids, shared by the estimator and the renderer.

Refractive indices at ~589 nm. The meniscus is the rise of the liquid at the wall above the
flat far-field surface: water and aqueous media wet clean glass (contact angle ~20-30 degrees)
and climb 2-3 mm; on polystyrene and polypropylene (contact angle ~80-95 degrees) they stay
nearly flat.

Examples
--------
>>> wall_ior("polystyrene")
1.59
>>> meniscus_rise("glass") * 1e3
2.5
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .tolerances import NORM_EPS

#: Wall refractive indices by catalog material (borosilicate 1.47, soda-lime 1.52: "glass" 1.5).
WALL_IOR = {"glass": 1.5, "polystyrene": 1.59, "polypropylene": 1.49, "pet": 1.575}

#: Expected meniscus rise (m) of aqueous liquids by wall material.
MENISCUS_RISE_M = {"glass": 2.5e-3, "polystyrene": 0.0, "polypropylene": 0.0, "pet": 0.0}

#: Where a camera sees a meniscus, as a fraction of its rise above the flat level. The edge of its
#: bright band lies a little below the contact point at the wall, where the liquid film is a
#: fraction of a millimetre thick (exp(-d / CAPILLARY_LENGTH_M) of the rise at d from the wall: the
#: top 15 % of the rise is a film under 0.45 mm, a pixel or less at bench distances). Measured on the
#: rendered development sets (fixtures, held-out split, seed 4001: median 0.86 over 72 glass
#: containers with a meniscus, each read within 3 mm); four later renders gave 0.92 (77) and a fresh
#: one 0.75 (21): it varies with the scene's meniscus and view, 0.85 is their middle.
MENISCUS_SEEN_FRACTION = 0.85

#: Refractive index of water and aqueous media (culture medium is 1.335).
WATER_IOR = 1.333

#: Capillary length of water (m): a meniscus decays as exp(-distance / this) from the wall.
CAPILLARY_LENGTH_M = 2.7e-3


def _check(material):
    if material is None:
        return "glass"
    if material not in WALL_IOR:
        raise InputError(f"`material` must be one of {sorted(WALL_IOR)}, got {material!r}")
    return material


def wall_ior(material: str | None) -> float:
    """Refractive index of a wall material (glass when None).

    Raises
    ------
    InputError
        A material that is named but unknown.
    """
    return WALL_IOR[_check(material)]


def meniscus_rise(material: str | None) -> float:
    """Expected rise (m) of an aqueous liquid at a wall of this material (glass when None)."""
    return MENISCUS_RISE_M[_check(material)]


def meniscus_seen(material: str | None) -> float:
    """Expected height (m) above the flat level at which a camera sees the meniscus of this wall's liquid.

    The contact line an image shows: `MENISCUS_SEEN_FRACTION` of `meniscus_rise`.

    Examples
    --------
    >>> round(meniscus_seen("glass") * 1e3, 3), meniscus_seen("polystyrene")
    (2.125, 0.0)
    """
    return MENISCUS_SEEN_FRACTION * meniscus_rise(material)


def wall_shift(thickness: float, sin_air, ior: float):
    """How far (m) along a wall light crossing it is displaced, for a parallel plate of ``thickness``.

    A ray meeting the wall at ``sin_air`` (sine of its angle to the wall's normal, in air)
    crosses the glass at the refracted angle and leaves it this far along the wall from the
    point opposite its entry: ``thickness * tan(asin(sin_air / ior))``. The estimator's level
    hypotheses move a contact point by it to where the camera sees it.

    Examples
    --------
    >>> round(float(wall_shift(0.002, np.sin(np.radians(45)), 1.5)) * 1e3, 3)   # mm, glass at 45 degrees
    1.069
    """
    sin_g = np.asarray(sin_air, dtype=np.float64) / ior
    return thickness * sin_g / np.sqrt(np.maximum(1.0 - sin_g * sin_g, NORM_EPS))


def refract(directions, normals, eta: float):
    """Snell refraction of unit ``directions`` at unit ``normals`` facing the incoming ray.

    ``eta`` is n_from / n_to. Rows with total internal reflection are NaN.

    Examples
    --------
    >>> refract(np.array([[0.0, 0.0, -1.0]]), np.array([[0.0, 0.0, 1.0]]), 1 / 1.5)
    array([[ 0.,  0., -1.]])
    """
    d = np.asarray(directions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    cosi = -np.einsum("ij,ij->i", n, d)
    k = 1.0 - eta * eta * (1.0 - cosi * cosi)
    with np.errstate(invalid="ignore"):
        t = eta * d + (eta * cosi - np.sqrt(k))[:, None] * n
    t[k < 0] = np.nan
    return t
