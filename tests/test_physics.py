"""Physical constants and the optics of walls: Snell refraction and the flat-plate shift."""

import numpy as np
import pytest
from conftest import snell_by_angles

from geolevel.errors import InputError
from geolevel.physics import meniscus_rise, meniscus_seen, refract, wall_ior, wall_shift

GLASS = 1.5


@pytest.mark.parametrize("eta", [1 / 1.5, 1 / 1.333, 1.333 / 1.5])
def test_refract_obeys_snell_angles(eta):
    theta_i = np.radians(np.linspace(0.0, 89.0, 30))
    d = np.stack([np.sin(theta_i), np.zeros_like(theta_i), -np.cos(theta_i)], axis=1)
    n = np.tile([0.0, 0.0, 1.0], (len(d), 1))
    t = refract(d, n, eta)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    theta_t = np.arccos(np.clip(-t[:, 2], -1, 1))  # angle from the normal on the far side
    np.testing.assert_allclose(np.sin(theta_t), eta * np.sin(theta_i), atol=1e-12)
    assert np.all(t[:, 2] < 0) and np.all(t[:, 0] >= 0)  # goes through, on the far side of the normal
    np.testing.assert_allclose(t[:, 1], 0.0, atol=1e-15)  # stays in the plane of incidence


def test_refract_random_directions_match_snell_by_hand(rng):
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where((np.einsum("ij,ij->i", d, n) > 0)[:, None], -d, d)  # normals face the rays
    t = refract(d, n, 1 / GLASS)
    np.testing.assert_allclose(t, snell_by_angles(d, n, 1.0, GLASS), atol=1e-12)
    # Coplanar with the incoming ray and the normal.
    np.testing.assert_allclose(np.einsum("ij,ij->i", np.cross(d, n), t), 0.0, atol=1e-12)


def test_refract_total_internal_reflection_is_nan():
    critical = np.degrees(np.arcsin(1 / GLASS))  # glass -> air
    theta_i = np.radians([10.0, 30.0, critical - 0.5, critical + 0.5, 60.0, 85.0])
    d = np.stack([np.sin(theta_i), np.zeros_like(theta_i), -np.cos(theta_i)], axis=1)
    t = refract(d, np.tile([0.0, 0.0, 1.0], (6, 1)), GLASS)
    assert np.all(np.isfinite(t[:3])) and np.all(np.isnan(t[3:]))
    np.testing.assert_allclose(np.sin(np.arccos(-t[:3, 2])), GLASS * np.sin(theta_i[:3]), atol=1e-12)


def test_refract_shapes_and_does_not_modify_inputs():
    d = np.array([[0.6, 0.0, -0.8]])
    n = np.array([[0.0, 0.0, 1.0]])
    d0, n0 = d.copy(), n.copy()
    assert refract(d, n, 1 / GLASS).shape == (1, 3)
    assert refract(np.zeros((0, 3)), np.zeros((0, 3)), 1 / GLASS).shape == (0, 3)
    assert refract(np.tile(d, (5, 1)), np.tile(n, (5, 1)), 1 / GLASS).shape == (5, 3)
    np.testing.assert_array_equal(d, d0)
    np.testing.assert_array_equal(n, n0)
    np.testing.assert_allclose(refract(d, n, 1.0), d, atol=1e-15)  # no index change: straight on


# ---- wall_shift ------------------------------------------------------------------------------


def test_wall_shift_is_the_refracted_rays_run_along_the_plate():
    # A plate of thickness w; a ray at angle a in air crosses it at g (Snell): its run along the
    # plate is w tan(g), checked against refract() on the same ray.
    for deg in (0.0, 20.0, 45.0, 70.0, 89.0):
        a = np.radians(deg)
        d = np.array([[np.sin(a), 0.0, -np.cos(a)]])
        t = refract(d, np.array([[0.0, 0.0, 1.0]]), 1 / GLASS)[0]
        np.testing.assert_allclose(wall_shift(0.002, np.sin(a), GLASS), 0.002 * t[0] / -t[2], atol=1e-15)


def test_wall_shift_vectorised_and_zero_head_on():
    s = wall_shift(0.0013, np.array([0.0, 0.5, 0.9]), 1.59)
    assert s.shape == (3,) and s[0] == 0.0 and np.all(np.diff(s) > 0)
    assert np.all(s < 0.0013 * np.array([0.0, 0.5, 0.9]) / np.sqrt(1 - np.array([0.0, 0.5, 0.9]) ** 2) + 1e-18)


# ---- materials -------------------------------------------------------------------------------


def test_materials_and_menisci():
    assert wall_ior(None) == wall_ior("glass") == 1.5
    assert meniscus_rise("polystyrene") == meniscus_seen("polystyrene") == 0.0
    assert 0 < meniscus_seen("glass") < meniscus_rise("glass")
    with pytest.raises(InputError, match="`material`"):
        wall_ior("quartz")
