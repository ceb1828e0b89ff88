"""sample_scene: seeded, physically placed scenes; SceneOptions validation."""

import dataclasses

import cv2
import numpy as np
import pytest

from geolevel.catalog import load, names
from geolevel.errors import InputError
from geolevel.synth.materials import LIQUIDS
from geolevel.synth.scene import LIGHTINGS, TABLE_GAP_M, SceneOptions, SceneSpec, sample_scene

CONTAINERS = [load(n) for n in names()]
SEEDS = range(120)
#: Lowest camera height (m) that sample_scene allows: it clamps a camera below it up to it.
CAMERA_MIN_Z = 0.01


def scenes(options=None, seeds=SEEDS):
    return [sample_scene(s, CONTAINERS, width=160, height=120, options=options) for s in seeds]


ALL = scenes()


def world_points(inst, segments=64):
    v, _ = inst.container.outer_mesh(segments)
    T = inst.world_from_container
    return v @ T[:3, :3].T + T[:3, 3]


def footprint(inst):
    """Convex hull (M, 2) of the container's outline on the table, world xy (m)."""
    return cv2.convexHull(world_points(inst)[:, :2].astype(np.float32)).reshape(-1, 2).astype(np.float64)


def convex_overlap(a, b) -> bool:
    """Separating-axis test for two convex polygons."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for n in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
            pa, pb = a @ n, b @ n
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def assert_specs_equal(s1: SceneSpec, s2: SceneSpec):
    for f in dataclasses.fields(SceneSpec):
        v1, v2 = getattr(s1, f.name), getattr(s2, f.name)
        if f.name == "camera":
            np.testing.assert_array_equal(v1.K, v2.K)
            np.testing.assert_array_equal(v1.dist, v2.dist)
            assert v1.size == v2.size
        elif f.name == "instances":
            assert len(v1) == len(v2)
            for i1, i2 in zip(v1, v2, strict=True):
                assert i1.container is i2.container and i1.liquid == i2.liquid and i1.pose_name == i2.pose_name
                assert i1.height == i2.height and i1.meniscus == i2.meniscus
                np.testing.assert_array_equal(i1.world_from_container, i2.world_from_container)
        elif f.name == "clutter":
            assert len(v1) == len(v2)
            for c1, c2 in zip(v1, v2, strict=True):
                assert type(c1.solid) is type(c2.solid) and c1.color == c2.color
                for a1, a2 in zip(c1.solid.mesh(16), c2.solid.mesh(16), strict=True):
                    np.testing.assert_array_equal(a1, a2)
                np.testing.assert_array_equal(c1.world_from_solid, c2.world_from_solid)
        elif isinstance(v1, np.ndarray):
            np.testing.assert_array_equal(v1, v2)
        else:
            assert v1 == v2, f.name


# ---- determinism -----------------------------------------------------------------------------


def test_same_seed_same_scene():
    for seed in (0, 7, 123456):
        assert_specs_equal(sample_scene(seed, CONTAINERS, width=640, height=480),
                           sample_scene(seed, CONTAINERS, width=640, height=480))


def test_different_seeds_differ():
    a, b = sample_scene(1, CONTAINERS, width=640, height=480), sample_scene(2, CONTAINERS, width=640, height=480)
    assert a.seed == 1 and b.seed == 2
    assert not np.array_equal(a.camera_from_world, b.camera_from_world)


def test_smoke_fields():
    spec = ALL[0]
    assert spec.camera.size == (160, 120)
    assert spec.camera_from_world.shape == (4, 4)
    assert spec.lighting in LIGHTINGS
    assert 0.5 <= spec.noise_sigma <= 3.0
    np.testing.assert_allclose(spec.camera_from(np.eye(4)), spec.camera_from_world)
    for s in ALL:
        assert 1 <= len(s.instances) <= SceneOptions().max_containers
        assert all(i.liquid in LIQUIDS.values() for i in s.instances)


# ---- placement ---------------------------------------------------------------------------------


def test_instances_stand_on_the_table():
    n_tilted = 0
    for s in ALL:
        for inst in s.instances:
            T = inst.world_from_container
            # The placement puts the lowest vertex of the 64-gon outer mesh exactly TABLE_GAP_M up...
            assert world_points(inst, 64)[:, 2].min() == pytest.approx(TABLE_GAP_M, abs=1e-12)
            # ... so the exact solid's lowest point is at most a 64-gon's sagitta lower, never below the table.
            lowest = inst.container.outer.support(inst.up_in_container)[0] + T[2, 3]
            if inst.pose_name == "tilted":
                n_tilted += 1
                r = max(inst.container.outer.r0, inst.container.outer.r1)
                assert TABLE_GAP_M - r * (1 - np.cos(np.pi / 64)) <= lowest <= TABLE_GAP_M + 1e-12
            else:
                assert lowest == pytest.approx(TABLE_GAP_M, abs=1e-12)
            assert lowest > 0.0
            assert world_points(inst, 256)[:, 2].min() > 0.0  # the rendered mesh neither
    assert n_tilted > 5


def test_poses():
    seen = set()
    for s in ALL:
        for inst in s.instances:
            R = inst.world_from_container[:3, :3]
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
            tilt = np.degrees(np.arccos(np.clip(R[2, 2], -1, 1)))  # container axis vs world up
            seen.add(inst.pose_name)
            if inst.pose_name == "upright":
                assert tilt == pytest.approx(0.0, abs=1e-6)
            elif inst.pose_name == "tilted":
                assert inst.container.kind in ("cylinder", "frustum") and 6.0 - 1e-9 <= tilt <= 20.0 + 1e-9
            else:
                assert inst.pose_name == "lying" and inst.container.kind == "box" and inst.container.spec.get("closed")
                assert abs(R[2, 1]) == pytest.approx(1.0, abs=1e-12)  # broad face (+-y) down
    assert seen == {"upright", "tilted", "lying"}


def test_containers_do_not_overlap_on_the_table():
    pairs = 0
    for s in ALL:
        hulls = [footprint(i) for i in s.instances]
        for i in range(len(hulls)):
            for j in range(i + 1, len(hulls)):
                pairs += 1
                assert not convex_overlap(hulls[i], hulls[j]), (s.seed, s.instances[i].pose_name, s.instances[j].pose_name)
    assert pairs > 100


def test_clutter_stays_clear_of_the_containers():
    for s in ALL:
        hulls = [footprint(i) for i in s.instances]
        for c in s.clutter:
            v, _ = c.solid.mesh(32)
            xy = (v @ c.world_from_solid[:3, :3].T + c.world_from_solid[:3, 3])[:, :2]
            hc = cv2.convexHull(xy.astype(np.float32)).reshape(-1, 2).astype(np.float64)
            assert not any(convex_overlap(hc, h) for h in hulls), s.seed
            assert c.world_from_solid[2, 3] == TABLE_GAP_M


# ---- liquids ---------------------------------------------------------------------------------


def test_heights_within_zero_and_max_height():
    heights = []
    for s in ALL:
        for inst in s.instances:
            hmax = inst.container.max_height(inst.up_in_container)
            assert 0.0 <= inst.height <= hmax
            heights.append(inst.height / hmax)
            glass = (inst.container.material or "glass") == "glass"
            if inst.height == 0 or not glass:
                assert inst.meniscus == 0.0
            else:
                assert 0.8 * 2.5e-3 - 1e-12 <= inst.meniscus <= 1.2 * 2.5e-3 + 1e-12
    heights = np.array(heights)
    assert np.any(heights == 0.0) and np.any(heights > 0.99) and np.any((heights > 0.1) & (heights < 0.9))


# ---- camera ------------------------------------------------------------------------------------


def real_elevation(spec):
    """Elevation (deg) of the camera above the mean liquid level, seen from the look-at target."""
    world_from_camera = np.linalg.inv(spec.camera_from_world)
    eye, axis = world_from_camera[:3, 3], world_from_camera[:3, 2]
    levels = [i.world_from_container[2, 3] + i.container.inner_bottom(i.up_in_container) + i.height for i in spec.instances]
    target_z = 0.45 * max(i.container.height for i in spec.instances)  # where sample_scene aims
    target = eye + (target_z - eye[2]) / axis[2] * axis
    return np.degrees(np.arctan2(eye[2] - np.mean(levels), np.linalg.norm(eye[:2] - target[:2]))), eye


def test_elevation_within_the_options_range_and_true():
    lo, hi = SceneOptions().elevation_deg
    for s in ALL:
        assert lo <= s.elevation_deg <= hi
        elev, eye = real_elevation(s)
        assert s.elevation_deg == pytest.approx(elev, abs=1e-9)
        assert eye[2] >= CAMERA_MIN_Z - 1e-15


def test_narrow_elevation_range():
    opts = SceneOptions(elevation_deg=(25.0, 26.0))
    for s in scenes(opts, range(30)):
        assert 25.0 <= s.elevation_deg <= 26.0


def test_camera_below_the_table_is_clamped_and_reports_its_real_elevation():
    # Asked to look from 2-3 degrees below the liquid, a camera that would sit below 1 cm is lifted
    # to 1 cm: the reported elevation is the real one, which is then above the asked range.
    opts = SceneOptions(elevation_deg=(-3.0, -2.0))
    clamped = 0
    for s in scenes(opts, range(30)):
        elev, eye = real_elevation(s)
        assert s.elevation_deg == pytest.approx(elev, abs=1e-9)
        assert eye[2] >= CAMERA_MIN_Z - 1e-15
        assert s.elevation_deg >= -3.0
        if eye[2] == pytest.approx(CAMERA_MIN_Z, abs=1e-15):
            clamped += 1
        else:
            assert s.elevation_deg <= -2.0
    assert clamped > 0


def test_containers_are_in_view():
    for s in ALL[:40]:
        for inst in s.instances:
            centre = s.camera_from(inst.world_from_container)[:3, 3]
            assert centre[2] > 0.05  # in front of the camera
        xy = s.camera.project(np.array([s.camera_from(i.world_from_container)[:3, 3] for i in s.instances]))
        assert np.all(s.camera.in_image(xy, margin=-0.25 * s.camera.width))  # within a quarter width of the frame


# ---- options -----------------------------------------------------------------------------------


def test_scene_options_reject_unknown_lighting():
    with pytest.raises(InputError, match=r"`lightings` must be a non-empty subset of .*got \['sky', 'disco'\]"):
        SceneOptions(lightings=("sky", "disco"))
    with pytest.raises(ValueError, match="`lightings`"):
        SceneOptions(lightings=())


@pytest.mark.parametrize(("field", "value"), [("tables", ("marble",)), ("backgrounds", ("sunset",)), ("liquids", ("wine",))])
def test_scene_options_reject_unknown_names(field, value):
    with pytest.raises(InputError, match=f"`{field}`"):
        SceneOptions(**{field: value})


@pytest.mark.parametrize("n", [0, 9])
def test_scene_options_reject_container_count(n):
    with pytest.raises(InputError, match="`max_containers` must be 1 to 8"):
        SceneOptions(max_containers=n)


def test_sample_scene_needs_containers():
    with pytest.raises(InputError, match="`containers` must not be empty"):
        sample_scene(0, [], width=64, height=48)


def test_options_restrict_what_is_drawn():
    opts = SceneOptions(max_containers=1, lightings=("lab",), tables=("plain",), backgrounds=("none",), liquids=("water",))
    for s in scenes(opts, range(10)):
        assert len(s.instances) == 1 and s.lighting == "lab" and s.table == "plain" and s.background == "none"
        assert s.instances[0].liquid.name == "water"


def test_fill_series_keeps_the_set_up_and_changes_only_the_liquid():
    from geolevel.synth.scene import fill_series

    cup = load("tapered-cup")
    vols = [0.0, 100e-6, 300e-6]
    specs = fill_series(5, cup, vols, width=320, height=240)
    assert len(specs) == 3
    for s, v in zip(specs, vols):
        assert len(s.instances) == 1 and s.instances[0].pose_name == "upright"
        assert cup.volume(s.instances[0].height) == pytest.approx(v, abs=1e-12)
        np.testing.assert_array_equal(s.camera_from_world, specs[0].camera_from_world)
        np.testing.assert_array_equal(s.instances[0].world_from_container, specs[0].instances[0].world_from_container)
        assert (s.lighting, s.table, s.light_params) == (specs[0].lighting, specs[0].table, specs[0].light_params)
    assert specs[0].instances[0].meniscus == 0.0                     # no liquid, no meniscus
    assert len({s.seed for s in specs}) == 3                          # fresh sensor noise per image


def test_fill_series_refuses_a_volume_the_container_cannot_hold():
    from geolevel.synth.scene import fill_series

    with pytest.raises(InputError, match="more than 'tapered-cup' holds"):
        fill_series(5, load("tapered-cup"), [1e-3], width=320, height=240)
    with pytest.raises(InputError, match=r"volumes\[1\]"):
        fill_series(5, load("tapered-cup"), [1e-5, -1e-5], width=320, height=240)
