"""One tiny Mitsuba render: the pipeline runs, and the renderer's camera is the projection's."""

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from geolevel.catalog import load  # noqa: E402
from geolevel.synth.render import RenderOptions, annotate, render_frame  # noqa: E402
from geolevel.synth.scene import SceneOptions, sample_scene  # noqa: E402

pytestmark = pytest.mark.render

W, H = 96, 72
OPTIONS = SceneOptions(max_containers=1, lightings=("overcast",), p_distortion=0.0, elevation_deg=(15.0, 30.0), p_empty=0.0, p_full=0.0)
RENDER = RenderOptions(spp=4, segments=64, depth=False)


@pytest.fixture(scope="module")
def spec():
    s = sample_scene(3, [load("beaker-250ml")], width=W, height=H, options=OPTIONS)
    assert len(s.instances) == 1 and s.instances[0].height > 0
    return s


@pytest.fixture(scope="module")
def mi():
    from geolevel.synth.mitsuba_scene import init_mitsuba

    return init_mitsuba()


def test_render_frame_output(spec, mi):
    rgb, records, depth = render_frame(spec, RENDER)
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8
    assert depth is None
    assert rgb.std() > 5.0 and len(np.unique(rgb.reshape(-1, 3), axis=0)) > 100  # an image, not a constant
    assert len(records) == 1 and records[0].masks["mask_visib"].any()


@pytest.fixture(scope="module")
def jit_mi(mi):
    """Mitsuba in a JIT variant: the ray-level checks trace rays in bulk, which scalar_rgb cannot."""
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip(f"needs Mitsuba's llvm variant (libLLVM 16-19; .ci/run installs libllvm19), got {mi.variant()}")
    return mi


def rendered_silhouette(mi, spec):
    """Pixels whose camera ray first meets a surface of container 0, from a shape-index render."""
    import drjit as dr

    from geolevel.synth.mitsuba_scene import scene_dict

    scene = mi.load_dict(scene_dict(spec, width=W, height=H, K=spec.camera.K, spp=1, segments=RENDER.segments))
    index = np.asarray(mi.render(scene, integrator=mi.load_dict({"type": "aov", "aovs": "si:shape_index"}), spp=1))[..., 0]
    ours = [int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0]) for s in scene.shapes() if s.id().startswith("c0_")]
    assert len(ours) >= 5
    return np.isin(np.round(index).astype(np.int64), ours)


def test_rendered_silhouette_is_where_the_projection_puts_it(spec, jit_mi):
    silhouette = rendered_silhouette(jit_mi, spec)
    records, _ = annotate(spec)
    visib = records[0].masks["mask_visib"]
    iou = (silhouette & visib).sum() / (silhouette | visib).sum()
    assert iou > 0.9
    # A half-pixel slip of the principal point would move the centroid by 0.5 px.
    ys, xs = np.nonzero(silhouette)
    ya, xa = np.nonzero(visib)
    assert abs(xs.mean() - xa.mean()) < 0.25 and abs(ys.mean() - ya.mean()) < 0.25


def test_bright_emitter_lands_where_the_projection_puts_it(spec, mi):
    from geolevel.synth.mitsuba_scene import SCENE_UNITS_PER_M, scene_dict

    # A small emitting square facing the camera, between it and the scene, in the dark.
    world_from_camera = np.linalg.inv(spec.camera_from_world)
    v, _ = spec.instances[0].container.outer_mesh(32)
    nearest = float((v @ spec.camera_from(spec.instances[0].world_from_container)[:3, :3].T
                     + spec.camera_from(spec.instances[0].world_from_container)[:3, 3])[:, 2].min())
    centre_in_camera = np.array([0.12, -0.07, 1.0]) * 0.5 * nearest  # right of and above the optical axis
    side = 4.0 * centre_in_camera[2] / spec.camera.K[0, 0]  # 4 px wide
    to_world = world_from_camera.copy()
    to_world[:3, :3] = world_from_camera[:3, :3] @ np.diag([side / 2, side / 2, -1.0]) @ np.diag([1.0, -1.0, 1.0])
    to_world[:3, 3] = world_from_camera[:3, :3] @ centre_in_camera + world_from_camera[:3, 3]
    d = scene_dict(spec, width=W, height=H, K=spec.camera.K, spp=16, segments=RENDER.segments)
    for key in [k for k in d if k == "env" or k.startswith("light_")]:
        del d[key]
    to_world = np.diag([SCENE_UNITS_PER_M] * 3 + [1.0]) @ to_world  # the scene's units (mm), not metres
    d["probe"] = {"type": "rectangle", "to_world": mi.ScalarTransform4f(to_world.tolist()),
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 100.0}}}
    img = np.asarray(mi.render(mi.load_dict(d), spp=16)).sum(axis=2)
    expected = spec.camera.project(centre_in_camera[None])[0]
    assert spec.camera.in_image(expected[None], margin=10)[0]
    bright = img > 0.1 * img.max()
    ys, xs = np.nonzero(bright)
    assert 9 <= bright.sum() <= 36 and np.ptp(xs) <= 5 and np.ptp(ys) <= 5  # one small square
    w = img[ys, xs]
    centroid = np.array([np.sum(w * xs), np.sum(w * ys)]) / w.sum()
    np.testing.assert_allclose(centroid, expected, atol=0.2)


def test_refraction_chain_meets_the_analytic_contact_points(spec, jit_mi):
    mi = jit_mi
    # The pixels where the ground truth sees contact points through the wall: Mitsuba's rays from
    # them, refracted at its outer wall, must reach the inner wall at those points. Mitsuba's ray
    # offsets (RayEpsilon x scene scale) once put them 20-40 um off at metre units.
    import drjit as dr

    from geolevel.physics import wall_ior
    from geolevel.synth.groundtruth import seen_through_wall
    from geolevel.synth.mitsuba_scene import SCENE_UNITS_PER_M, scene_dict

    inst = spec.instances[0]
    c, T = inst.container, spec.camera_from(inst.world_from_container)
    curve = c.contact_curve(inst.height + inst.meniscus, inst.up_in_container, n=64)
    P = curve.points_in_container @ T[:3, :3].T + T[:3, 3]
    front = np.argsort(P[:, 2])[:8]  # the points nearest the camera
    X = curve.points_in_container[front]
    xy = seen_through_wall(spec.camera, T, c, X, wall_ior=wall_ior(c.material))
    assert np.all(np.isfinite(xy))
    scene = mi.load_dict(scene_dict(spec, width=W, height=H, K=spec.camera.K, spp=1, segments=256))
    pos = mi.Point2f(mi.Float(((xy[:, 0] + 0.5) / W).astype(np.float32)), mi.Float(((xy[:, 1] + 0.5) / H).astype(np.float32)))
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.5, pos, mi.Point2f(0.5, 0.5))
    names = {int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0]): s.id() for s in scene.shapes()}
    si = scene.ray_intersect(ray)
    assert {names[i] for i in np.array(dr.reinterpret_array(mi.UInt32, si.shape))} == {"c0_outer_side"}
    bs, _ = si.bsdf().sample(mi.BSDFContext(), si, 0.999999, mi.Point2f(0.5, 0.5))  # transmission
    si = scene.ray_intersect(si.spawn_ray(si.to_world(bs.wo)))
    assert {names[i] for i in np.array(dr.reinterpret_array(mi.UInt32, si.shape))} <= {"c0_inner_side_wet", "c0_inner_side_dry"}
    world = np.array(si.p).T / SCENE_UNITS_PER_M
    Tw = inst.world_from_container
    hit = (world - Tw[:3, 3]) @ Tw[:3, :3]
    # 256-gon walls: hits sit up to a 2.6 um sagitta off the analytic cylinders.
    assert np.linalg.norm(hit - X, axis=1).max() < 1e-5


def test_synth_fill_series_writes_one_scene_per_series(tmp_path, mi):
    from geolevel.cli import main
    from geolevel.dataset import Dataset

    out = tmp_path / "fill"
    assert main(["synth", "--out", str(out), "--scenes", "1", "--seed", "4", "--size", "64x48", "--spp", "2",
                 "--containers", "beaker-250ml", "--fill-ml", "50", "150", "--no-depth"]) == 0
    frames = list(Dataset(out).frames("test"))
    assert [f.scene for f in frames] == ["000001", "000001"]
    vols = [f.instances[0].truth.volume * 1e6 for f in frames]
    assert vols == pytest.approx([50.0, 150.0])
    np.testing.assert_allclose(frames[0].instances[0].camera_from_container, frames[1].instances[0].camera_from_container)


def test_synth_fill_series_needs_one_container(tmp_path, capsys):
    from geolevel.cli import main

    assert main(["synth", "--out", str(tmp_path / "x"), "--scenes", "1", "--seed", "4", "--fill-ml", "50",
                 "--containers", "beaker-250ml", "tapered-cup"]) == 2
    assert "exactly one with `--containers`, got 2" in capsys.readouterr().err


@pytest.mark.parametrize("extra, message", [
    (["--spp", "0"], "`spp` must be >= 1, got 0"),
    (["--scenes", "0"], "--scenes must be >= 1, got 0"),
    (["--seed", "-5"], "--seed must be >= 0, got -5"),
    (["--max-containers", "0"], "--max-containers must be >= 1, got 0"),
    (["--images-per-scene", "0"], "`images_per_scene` must be >= 1, got 0"),
    (["--first-scene", "-1"], "`first_scene` must be >= 0, got -1"),
    (["--split", "../x"], "`split` must be a plain folder name"),
    (["--size", "100000x100000"], "`width` x `height` must be at most 40 Mpx"),
])
def test_synth_refuses_what_it_cannot_render_before_writing(tmp_path, capsys, extra, message):
    from geolevel.cli import main

    args = {"--out": str(tmp_path / "x"), "--scenes": "1", "--seed": "4", "--size": "64x48"}
    flags = [f for f in extra[::2]]
    base = [v for k, val in args.items() if k not in flags for v in (k, val)]
    assert main(["synth", *base, *extra, "--containers", "beaker-250ml"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_synth_does_not_replace_rendered_scenes_without_force(tmp_path, capsys):
    from geolevel.cli import main

    scene = tmp_path / "x" / "test" / "000002"
    scene.mkdir(parents=True)
    (scene / "scene_gt.json").write_text("{}")
    args = ["synth", "--out", str(tmp_path / "x"), "--scenes", "3", "--seed", "4", "--size", "64x48", "--images-per-scene", "1"]
    assert main([*args, "--containers", "beaker-250ml"]) == 2
    assert "000002 exists already (1 of the 3 scene folders to write): pass --force" in capsys.readouterr().err
    assert (scene / "scene_gt.json").read_text() == "{}"
