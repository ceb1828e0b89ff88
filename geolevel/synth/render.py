"""Render datasets: sample scenes, render them with Mitsuba, compute the analytic ground truth, write.

`render_frame` turns one `SceneSpec` into an 8-bit image and its annotations; `render_dataset`
writes many in the geolevel dataset format. Images are grouped ``images_per_scene`` to a BOP
scene folder; each image is its own random arrangement (its seed is ``seed * 100003 + index``).

Post-processing after the physically based render, in this order: auto-exposure (the 99.5th
percentile of luminance maps to 0.92), sRGB encoding, lens distortion (the render is made on a
larger undistorted canvas and remapped through the OpenCV model), sensor noise (Gaussian with a
signal-dependent sigma), 8-bit quantisation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..conventions import ML_PER_M3, MM_PER_M
from ..dataset.writer import DatasetWriter, InstanceRecord
from ..errors import InputError
from ..physics import wall_ior
from ..validate import as_bool, as_int, as_options
from .groundtruth import SceneSolid, dtld_label, liquid_surface_mask, raycast, seen_contact_line
from .scene import SceneOptions, SceneSpec, sample_scene

#: Largest image rendered (pixels): 8K UHD is 33 Mpx; the float buffers of a bigger one need tens of GiB.
MAX_RENDER_PIXELS = 40e6
#: Contact-curve points used for the ground truth (before the front half is taken).
GT_CURVE_POINTS = 512
#: Points kept in the written contact lines (the format asks for at least 20).
GT_LINE_POINTS = 64
#: Range (m) of the simulated depth sensor: farther surfaces read 0, as on a RealSense D435.
DEPTH_RANGE_M = 4.0
#: Depth PNG units (mm per unit): 1 mm like a RealSense; finer units only store noise.
DEPTH_SCALE_MM = 1.0


@dataclass(frozen=True)
class RenderOptions:
    """How to render.

    Attributes
    ----------
    spp : int
        Samples per pixel (default 64; the low-discrepancy-free independent sampler is used).
    max_depth : int
        Path length; nested dielectrics need 12 or more (default 16).
    segments : int
        Polygon segments around round containers (default 256).
    depth : bool
        Also write a depth image as a depth sensor sees glass (default True).
    """

    spp: int = 64
    max_depth: int = 16
    segments: int = 256
    depth: bool = True

    def __post_init__(self):
        # spp 0 made Mitsuba divide by zero (SIGFPE, no message), a negative one raise from C++.
        as_int("spp", self.spp, minimum=1)
        as_int("max_depth", self.max_depth, minimum=1)
        as_int("segments", self.segments, minimum=3)
        as_bool("depth", self.depth)


def _canvas(camera: Camera):
    """An undistorted pinhole canvas covering the distorted image: (K, width, height, map_x, map_y)."""
    K = camera.K.copy()
    if not camera.has_distortion:
        return K, camera.width, camera.height, None
    W, H = camera.width, camera.height
    ys, xs = np.mgrid[0:H, 0:W]
    xy = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64)
    xn = camera.normalized(xy)[:, :2]
    u = K[0, 0] * xn[:, 0] + K[0, 2]
    v = K[1, 1] * xn[:, 1] + K[1, 2]
    x0, y0 = int(np.floor(u.min())) - 2, int(np.floor(v.min())) - 2
    x1, y1 = int(np.ceil(u.max())) + 3, int(np.ceil(v.max())) + 3
    Kc = K.copy()
    Kc[0, 2] -= x0
    Kc[1, 2] -= y0
    maps = ((u - x0).reshape(H, W).astype(np.float32), (v - y0).reshape(H, W).astype(np.float32))
    return Kc, x1 - x0, y1 - y0, maps


def _tonemap(linear: np.ndarray) -> np.ndarray:
    lum = linear @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    scale = 0.92 / max(float(np.percentile(lum, 99.5)), 1e-6)
    x = np.clip(linear * scale, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def postprocess(linear: np.ndarray, spec: SceneSpec, maps) -> np.ndarray:
    """Linear render -> the camera's 8-bit RGB image (exposure, sRGB, distortion, noise)."""
    import cv2

    srgb = _tonemap(linear).astype(np.float32)
    if maps is not None:
        srgb = cv2.remap(srgb, maps[0], maps[1], interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    rng = np.random.default_rng(spec.seed + 1)
    dn = srgb * 255.0
    sigma = spec.noise_sigma * np.sqrt(0.25 + dn / 255.0)
    dn = dn + rng.normal(size=dn.shape) * sigma
    return np.clip(np.round(dn), 0, 255).astype(np.uint8)


def annotate(spec: SceneSpec):
    """Analytic ground truth of every instance: a list of `InstanceRecord` and the depth image (m)."""
    cam = spec.camera
    solids = []
    for k, inst in enumerate(spec.instances):
        solids.append(SceneSolid(inst.container.outer, spec.camera_from(inst.world_from_container), "container", k))
    for c in spec.clutter:
        solids.append(SceneSolid(c.solid, spec.camera_from(c.world_from_solid), "opaque"))
    up_c = spec.camera_from_world[:3, 2].copy()
    n = up_c
    d = float(spec.camera_from_world[:3, 3] @ up_c)  # table z=0: n . x_cam - n . t = 0
    plane = np.array([n[0], n[1], n[2], -d])
    depth_each, depth = raycast(cam, solids, plane)
    # Depth of what is behind the transparent containers (tables, clutter): what a sensor sees.
    opaque = [s for s in solids if s.kind == "opaque"]
    _, depth_behind = raycast(cam, opaque, plane)
    records = []
    for k, inst in enumerate(spec.instances):
        T = spec.camera_from(inst.world_from_container)
        c = inst.container
        up_in = inst.up_in_container
        others = np.delete(depth_each, k, axis=0)
        other_min = others.min(axis=0) if len(others) else np.full(depth.shape, np.inf)
        full = np.isfinite(depth_each[k])
        visib = full & (depth_each[k] <= other_min)
        masks = {"mask": full, "mask_visib": visib}
        entry = {"liquid_h": inst.height * MM_PER_M, "volume_ml": c.volume(inst.height, up_in) * ML_PER_M3,
                 "liquid": inst.liquid.name if inst.height > 0 else "none",
                 "meniscus_mm": inst.meniscus * MM_PER_M, "pose": inst.pose_name,
                 "fill_fraction": inst.height / max(c.max_height(up_in), 1e-12)}
        visible_line = False
        h_contact = min(inst.height + inst.meniscus, c.max_height(up_in))
        if inst.height > 0:
            curve = c.contact_curve(h_contact, up_in, n=GT_CURVE_POINTS)
            seen, pinhole = seen_contact_line(cam, T, c, curve, wall_ior=wall_ior(c.material))
            entry["contact_line"] = _resample(seen)
            entry["contact_line_pinhole"] = _resample(pinhole)
            entry["liquid_label"] = dtld_label(c, cam, T, curve)
            surf = liquid_surface_mask(cam, T, c, c.contact_curve(inst.height, up_in, n=GT_CURVE_POINTS), occluder_depth=other_min)
            masks["mask_liquid_surface"] = surf
            line = np.asarray(entry["contact_line"])
            if len(line):
                xi = np.clip(np.round(line).astype(int), 0, [cam.width - 1, cam.height - 1])
                visible_line = bool(np.any(visib[xi[:, 1], xi[:, 0]]))
        else:
            entry["contact_line"] = []
            entry["liquid_label"] = {}
        entry["visible"] = visible_line
        info = _info(full, visib)
        records.append(InstanceRecord(obj_id=-1, camera_from_container=T, liquid=entry, info=info, masks=masks))
    # Glass corrupts depth: inside visible container silhouettes the sensor reads through (or nothing).
    sensed = depth.copy()
    any_container = np.zeros(depth.shape, dtype=bool)
    for r in records:
        any_container |= r.masks["mask_visib"]
    rng = np.random.default_rng(spec.seed + 2)
    drop = rng.random(depth.shape) < 0.35
    sensed[any_container] = np.where(drop[any_container], 0.0, depth_behind[any_container])
    sensed = np.where((sensed > 0) & (sensed < DEPTH_RANGE_M), sensed + rng.normal(0, 0.0005, size=depth.shape) * sensed, 0.0)
    return records, sensed


def _resample(xy: np.ndarray) -> list:
    if len(xy) < 2:
        return [[float(x), float(y)] for x, y in xy]
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], GT_LINE_POINTS)
    out = np.stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])], axis=1)
    return [[float(x), float(y)] for x, y in out]


def _info(full, visib):
    def bbox(m):
        ys, xs = np.nonzero(m)
        if len(xs) == 0:
            return [-1, -1, 0, 0]
        return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]

    n_all, n_vis = int(full.sum()), int(visib.sum())
    return {"bbox_obj": bbox(full), "bbox_visib": bbox(visib), "px_count_all": n_all, "px_count_valid": n_all,
            "px_count_visib": n_vis, "visib_fract": float(n_vis / n_all) if n_all else 0.0}


def render_frame(spec: SceneSpec, options: RenderOptions | None = None):
    """Render one scene: ``(rgb uint8 (H, W, 3), instance records, sensed depth (m) or None)``."""
    from .mitsuba_scene import render_linear

    opt = as_options("options", options, RenderOptions)
    K, w, h, maps = _canvas(spec.camera)
    linear = render_linear(spec, width=w, height=h, K=K, spp=opt.spp, max_depth=opt.max_depth, segments=opt.segments)
    rgb = postprocess(linear, spec, maps)
    records, depth = annotate(spec)
    return rgb, records, (depth if opt.depth else None)


def render_dataset(out, containers: dict, *, n_images: int, seed: int, split: str = "test", width: int = 1280,
                   height: int = 720, scene_options: SceneOptions | None = None, render_options: RenderOptions | None = None,
                   images_per_scene: int = 10, first_scene: int = 1, progress=None, rgb_ext: str = ".png"):
    """Render ``n_images`` random scenes of ``containers`` (``{obj_id: Container}``) into ``out``.

    ``progress(i, n)`` is called after each image, if given.
    """
    as_int("seed", seed, minimum=0)
    w, h = as_int("width", width, minimum=8), as_int("height", height, minimum=8)
    if w * h > MAX_RENDER_PIXELS:
        raise InputError(f"`width` x `height` must be at most {MAX_RENDER_PIXELS / 1e6:g} Mpx, got {w}x{h}")
    pool = list(containers.values())
    specs = (sample_scene(seed * 100003 + i, pool, width=width, height=height, options=scene_options) for i in range(n_images))
    write_scenes(out, containers, specs, n_images=n_images, split=split, render_options=render_options,
                 images_per_scene=images_per_scene, first_scene=first_scene, progress=progress, rgb_ext=rgb_ext)


def write_scenes(out, containers: dict, specs, *, n_images: int, split: str = "test", render_options: RenderOptions | None = None,
                 images_per_scene: int = 10, first_scene: int = 1, progress=None, rgb_ext: str = ".png"):
    """Render scenes (an iterable of ``n_images`` `SceneSpec`) into a dataset at ``out``, with their ground truth."""
    as_int("n_images", n_images, minimum=1)
    as_int("images_per_scene", images_per_scene, minimum=1)
    as_int("first_scene", first_scene, minimum=0)  # scene folders are numbered: a negative one is never read back
    if not isinstance(split, str) or not split or split != Path(split).name or split.startswith("."):
        raise InputError(f"`split` must be a plain folder name (test, val, train...), got {split!r}")
    ids = {c.name: k for k, c in containers.items()}
    writer = DatasetWriter(out, containers)
    for i, spec in enumerate(specs):
        rgb, records, depth = render_frame(spec, render_options)
        for r, inst in zip(records, spec.instances):
            r.obj_id = ids[inst.container.name]
        extra = {"geolevel_scene": {"seed": spec.seed, "lighting": spec.lighting, "table": spec.table,
                                    "background": spec.background, "elevation_deg": spec.elevation_deg,
                                    "noise_sigma": spec.noise_sigma}}
        writer.add_frame(split, first_scene + i // images_per_scene, i % images_per_scene, spec.camera, rgb, records,
                         depth_m=depth, depth_scale=DEPTH_SCALE_MM, camera_from_world=spec.camera_from_world, extra=extra,
                         rgb_ext=rgb_ext)
        if progress is not None:
            progress(i + 1, n_images)
    writer.close()
