"""A `SceneSpec` as a Mitsuba 3 scene, rendered to linear RGB (extra ``render``).

Facts this module relies on (checked by the tests and by the render smoke test):
- Mitsuba's perspective sensor looks along +z with +x to the left and +y up; its ``to_world``
  is `geolevel.conventions.world_from_camera_mitsuba` of the OpenCV pose. Square pixels only
  (fx == fy). Its principal point offset is in image widths/heights, with pixel centres at +0.5:
  see `sensor_dict`.
- A `dielectric`'s normal points to its exterior (``ext_ior``) side; a medium is attached to a
  surface as its ``interior`` (against the normal) or ``exterior`` (along the normal).
- An ``rgb`` sigma_t above 1 is rejected as a reflectance: it is normalised and its magnitude put
  in ``scale``. Environment maps are y-up: rotated +90 degrees about x for a z-up world.
- ``llvm_ad_rgb`` needs libLLVM (Debian's libllvm19; LLVM 15 aborts mid-render): the path is
  taken from ``$DRJIT_LIBLLVM_PATH`` or found under /usr/lib. ``scalar_rgb`` needs none.
- Mitsuba starts every ray it spawns from a surface ``RayEpsilon * (1 + max|p|)`` scene units off
  it along the normal (``RayEpsilon`` = 1500 float32 epsilons, 8.9e-5). In metres that is 90 um at
  each interface: 7 % of a 1.3 mm glass wall, which moved the rendered contact line by 0.03-0.09
  px at 640x480. The scene is therefore built in millimetres (`SCENE_UNITS_PER_M`), where the
  offset is about 1500 float ulps of the position (3-20 um): lengths, positions and absorption
  coefficients are converted in `scene_dict` and `sensor_dict`, and nowhere else.
"""

from __future__ import annotations

import glob
import os

import numpy as np

from ..conventions import MM_PER_M, world_from_camera_mitsuba
from ..errors import InputError, require
from ..physics import wall_ior
from ..transforms import invert
from . import textures
from .scene import SceneSpec
from .surfaces import container_surfaces

_VARIANT = None
#: Mitsuba scene units per metre: the scene is built in millimetres (see the module docstring).
SCENE_UNITS_PER_M = MM_PER_M


def init_mitsuba(variant: str | None = None):
    """Import mitsuba and set its variant (``llvm_ad_rgb`` when libLLVM is found, else scalar)."""
    global _VARIANT
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        found = sorted(glob.glob("/usr/lib/*/libLLVM.so.1[6-9]*") + glob.glob("/usr/lib/*/libLLVM-1[6-9].so*"))
        if found:
            os.environ["DRJIT_LIBLLVM_PATH"] = found[-1]
    mi = require("mitsuba", "render")
    want = variant or ("llvm_ad_rgb" if "DRJIT_LIBLLVM_PATH" in os.environ else "scalar_rgb")
    if _VARIANT != want:
        mi.set_variant(want)
        _VARIANT = want
    return mi


def sensor_dict(mi, K, camera_from_world, width, height, spp, seed=0):
    """Mitsuba perspective sensor equal to an OpenCV pinhole camera (fx == fy)."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if abs(fx - fy) > 1e-9 * fx or abs(K[0, 1]) > 0:
        raise InputError(f"the renderer needs square pixels without skew, got fx={fx}, fy={fy}, skew={K[0, 1]}")
    to_world = world_from_camera_mitsuba(invert(camera_from_world))
    to_world[:3, 3] *= SCENE_UNITS_PER_M  # a sensor's to_world must stay rigid: only its position scales
    return {
        "type": "perspective",
        "fov_axis": "x",
        "fov": float(np.degrees(2 * np.arctan(width / (2 * fx)))),
        "principal_point_offset_x": float((width / 2 - 0.5 - cx) / width),
        "principal_point_offset_y": float((height / 2 - 0.5 - cy) / height),
        "near_clip": 1e-3 * SCENE_UNITS_PER_M,
        "far_clip": 100.0 * SCENE_UNITS_PER_M,
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
        "film": {"type": "hdrfilm", "width": int(width), "height": int(height), "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
    }


def _mesh(mi, name, V, F, N=None, props=None):
    p = mi.Properties()
    for k, v in (props or {}).items():
        p[k] = v
    m = mi.Mesh(name, len(V), len(F), p, has_vertex_normals=N is not None)
    params = mi.traverse(m)
    # Buffers are built with the type the variant's mesh holds (a JIT array under llvm_ad_rgb,
    # a dynamic scalar array under scalar_rgb, where mi.Float is a plain float).
    for key, arr, dtype in (("vertex_positions", V, np.float32), ("faces", F, np.uint32), ("vertex_normals", N, np.float32)):
        if arr is not None:
            params[key] = type(params[key])(np.asarray(arr, dtype).ravel())
    params.update()
    return m


def _medium(mi, sigma_a):
    """A purely absorbing medium of ``sigma_a`` (1/m, linear RGB), in 1/scene unit."""
    peak = float(max(sigma_a)) / SCENE_UNITS_PER_M
    if peak <= 0:
        return None
    return mi.load_dict({"type": "homogeneous", "albedo": 0.0,
                         "sigma_t": {"type": "rgb", "value": [float(s) / max(sigma_a) for s in sigma_a]}, "scale": peak})


def _transform(V, T):
    """Vertices (m) of a solid posed by ``T`` (world from solid, m), in scene units."""
    return (V @ T[:3, :3].T + T[:3, 3]) * SCENE_UNITS_PER_M


def _shape_to_world(M):
    """A shape's ``to_world`` (world from its unit shape, m) in scene units, as Mitsuba takes it."""
    return (np.diag([SCENE_UNITS_PER_M] * 3 + [1.0]) @ np.asarray(M, dtype=np.float64)).tolist()


def scene_dict(spec: SceneSpec, *, width, height, K, spp, max_depth=16, segments=256):
    """The Mitsuba scene of a spec for a (possibly enlarged) pinhole canvas ``K``, width x height."""
    mi = init_mitsuba()
    tinted = any(max(i.liquid.sigma_a) > 0 and i.height > 0 for i in spec.instances)
    d = {
        "type": "scene",
        "integrator": {"type": "volpathmis" if tinted else "path", "max_depth": int(max_depth), "rr_depth": 64},
        "sensor": sensor_dict(mi, K, spec.camera_from_world, width, height, spp, seed=spec.seed),
    }
    rng = np.random.default_rng(spec.light_params["seed"])
    env, lights = textures.lighting(spec.lighting, spec.light_params, rng)
    d["env"] = {"type": "envmap", "bitmap": mi.Bitmap(env), "scale": 1.0,
                "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], 90)}
    for k, (to_world, radiance) in enumerate(lights):
        d[f"light_{k}"] = {"type": "rectangle", "to_world": mi.ScalarTransform4f(_shape_to_world(to_world)),
                           "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [float(x) for x in radiance]}}}
    tex, tile_m = textures.table(spec.table, rng)
    reps = 4.0 / tile_m
    d["table"] = {"type": "rectangle", "to_world": mi.ScalarTransform4f(_shape_to_world(np.diag([2.0, 2.0, 1.0, 1.0]))),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "bitmap": mi.Bitmap(tex),
                           "filter_type": "bilinear", "wrap_mode": "repeat",
                           "to_uv": mi.ScalarTransform4f().scale([reps, reps, 1.0])}}}
    wall = textures.background(spec.background, rng)
    if wall is not None:
        img, to_world = wall(spec)
        d["background"] = {"type": "rectangle", "to_world": mi.ScalarTransform4f(_shape_to_world(to_world)),
                           "bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "bitmap": mi.Bitmap(img)}}}
    for k, c in enumerate(spec.clutter):
        V, F = c.solid.mesh(64)
        d[f"clutter_{k}"] = _mesh(mi, f"clutter_{k}", _transform(V, c.world_from_solid), F,
                                  props={"bsdf": mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": list(c.color)}})})
    for k, inst in enumerate(spec.instances):
        n_wall = wall_ior(inst.container.material)
        n_liq = inst.liquid.ior
        medium = _medium(mi, inst.liquid.sigma_a)
        bsdfs = {
            "wall/air": mi.load_dict({"type": "dielectric", "int_ior": n_wall, "ext_ior": 1.000277}),
            "wall/liquid": mi.load_dict({"type": "dielectric", "int_ior": n_wall, "ext_ior": n_liq}),
            "liquid/air": mi.load_dict({"type": "dielectric", "int_ior": n_liq, "ext_ior": 1.000277}),
        }
        T = inst.world_from_container
        for s in container_surfaces(inst.container, inst.height, inst.up_in_container, meniscus=inst.meniscus, segments=segments):
            props = {"bsdf": bsdfs[s.interface]}
            if medium is not None and s.interface == "wall/liquid":
                props["exterior"] = medium
            if medium is not None and s.interface == "liquid/air":
                props["interior"] = medium
            N = None if s.normals is None else s.normals @ T[:3, :3].T
            name = f"c{k}_{s.name}"
            d[name] = _mesh(mi, name, _transform(s.vertices, T), s.faces, N, props)
    return d


def render_linear(spec: SceneSpec, *, width, height, K, spp, max_depth=16, segments=256) -> np.ndarray:
    """Render a spec to an ``(height, width, 3)`` float32 linear-RGB image."""
    mi = init_mitsuba()
    scene = mi.load_dict(scene_dict(spec, width=width, height=height, K=K, spp=spp, max_depth=max_depth, segments=segments))
    img = mi.render(scene, spp=int(spp), seed=int(spec.seed))
    return np.asarray(img, dtype=np.float32)[..., :3]
