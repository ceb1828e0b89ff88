"""Tests of geolevel.glasses.result: the volume's uncertainty."""

import math

import numpy as np
import pytest

from geolevel.container import frustum
from geolevel.glasses import result as R
from geolevel.glasses.result import GlassEstimate, _liquid_frustum_volume, liquid_volume_std, volume_std


def test_the_closed_form_volume_is_the_containers():
    r1, h, taper, wall, bottom = 0.041, 0.105, math.radians(7.0), 0.0021, 0.0063
    c = frustum("g", bottom_outer_radius=r1 - h * math.tan(taper), top_outer_radius=r1, height=h, wall=wall, bottom=bottom)
    for lh in (0.004, 0.03, 0.09):
        assert _liquid_frustum_volume(r1, h, taper, wall, bottom, bottom + lh) == pytest.approx(c.volume(lh), rel=1e-9)


def test_the_propagation_matches_sampling():
    rng = np.random.default_rng(4)
    r1, h, taper, wall, bottom, lh = 0.04, 0.1, math.radians(5.0), 0.002, 0.007, 0.025
    std = {"radius": 0.4e-3, "height": 1.5e-3, "taper": math.radians(1.0)}
    corr = {"taper_radius": 0.6, "taper_height": -0.5, "radius_height": -0.2}
    s = volume_std(r1, h, taper, wall, bottom, lh, std, corr, 2e-3, 0.5e-3)
    C = np.eye(5)
    C[0, 2] = C[2, 0] = 0.6
    C[1, 2] = C[2, 1] = -0.5
    C[0, 1] = C[1, 0] = -0.2
    sd = np.array([std["radius"], std["height"], std["taper"], 2e-3, 0.5e-3])
    draws = rng.multivariate_normal([r1, h, taper, bottom, bottom + lh], C * np.outer(sd, sd), 20000)
    v = [_liquid_frustum_volume(a, b, t, wall, bt, z) for a, b, t, bt, z in draws]
    assert s == pytest.approx(float(np.std(v)), rel=0.05)


def test_no_volume_no_std_and_an_unknown_input_is_infinite():
    assert math.isnan(liquid_volume_std(R.failure(R.NO_GLASS, "none"), 2e-3))
    est = GlassEstimate(status=R.OK, radius=0.04, height=0.1, taper=0.0, wall=0.002, bottom=0.007, liquid_height=0.02, volume=1e-4,
                        std={"radius": 1e-4, "height": 1e-4, "taper": 0.01})
    assert liquid_volume_std(est, 2e-3, level_std=float("inf")) == float("inf")
    # The bottom's share: pi r_in^2 per metre of bottom.
    assert liquid_volume_std(est, 2e-3) > liquid_volume_std(est, 0.0) > 0.0
