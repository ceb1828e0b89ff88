"""Random unknown glasses and their scenes."""

from __future__ import annotations

import numpy as np
import pytest

from geolevel.catalog import load
from geolevel.errors import InputError
from geolevel.glasses.keypoints_gt import truth_keypoints
from geolevel.synth.glassware import glass_scene_options, random_glass, random_glasses
from geolevel.synth.scene import sample_scene


def test_glasses_are_varied_valid_frustums():
    gs = random_glasses(0, 30)
    r = np.array([g.outer.r1 for g in gs.values()])
    taper = np.array([g.spec["taper_deg"] for g in gs.values()])
    assert r.std() > 0.003 and taper.min() < 3 <= taper.max()
    assert all(g.capacity() > 0 for g in gs.values())
    assert random_glass(5).name == random_glass(5).name
    with pytest.raises(InputError, match="kind"):
        random_glass(0, "wine")


def test_scenes_stand_glasses_upright_and_keypoints_project():
    gs = list(random_glasses(1, 4).values())
    spec = sample_scene(3, gs, width=640, height=480, options=glass_scene_options())
    assert 1 <= len(spec.instances) <= 2
    for inst in spec.instances:
        assert inst.pose_name == "upright"
        kp = truth_keypoints(spec.camera, spec.camera_from(inst.world_from_container), inst.container, inst.height, inst.meniscus)
        assert np.isfinite(kp).all()


def test_truth_keypoints_reject_boxes():
    from geolevel.errors import GeometryError

    with pytest.raises(GeometryError, match="cylinders and frustums"):
        truth_keypoints(None, np.eye(4), load("t25-flask"), 0.0)
