"""Shared fixtures: containers of every kind, random rigid poses, a small written dataset."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from geolevel.container import box, cylinder, frustum

# Hypothesis reports a failing example through libcst, whose import raises a third-party
# DeprecationWarning (mypy_extensions.TypedDict); under `filterwarnings = error` that turns a
# failing test into an INTERNALERROR that ends the run. Import it once here, quietly.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    try:
        import hypothesis.extra._patching  # noqa: F401
    except ImportError:
        pass


def random_rotation(rng) -> np.ndarray:
    """A uniformly random proper rotation (QR of a Gaussian matrix, sign-fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_pose(rng, scale: float = 1.0) -> np.ndarray:
    """A random rigid ``(4, 4)`` transform with translation of size ~``scale`` (m)."""
    T = np.eye(4)
    T[:3, :3] = random_rotation(rng)
    T[:3, 3] = rng.normal(size=3) * scale
    return T


def tilted_up(angle: float, azimuth: float = 0.0) -> np.ndarray:
    """Unit up at ``angle`` (rad) from the container axis, toward ``azimuth`` (rad) about it."""
    return np.array([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth), np.cos(angle)])


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture
def tube():
    """An open cylinder: outer radius 20 mm, inner 19 mm, cavity from z = 2 mm to 100 mm."""
    return cylinder("tube", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)


@pytest.fixture
def cup():
    """An open frustum widening upward (30 -> 45 mm outer radius), 120 mm tall."""
    return frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.045, height=0.12, wall=0.002, bottom=0.005)


@pytest.fixture
def open_box():
    """An open box 60 x 25 x 90 mm."""
    return box("open-box", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015)


@pytest.fixture
def flask():
    """A closed box (a T-flask body) 100 x 40 x 150 mm: holds liquid lying flat."""
    return box("flask", width=0.1, depth=0.04, height=0.15, wall=0.001, bottom=0.001, closed=True)


# ---- a small dataset, written by DatasetWriter, with its ground truth -----------------------

W, H = 64, 48


def dataset_containers():
    from geolevel.container import from_spec

    return {
        1: from_spec(
            {
                "kind": "cylinder",
                "name": "beaker",
                "outer_radius": 35,
                "height": 95,
                "wall": 1.3,
                "bottom": 1.5,
                "material": "glass",
                "capacity_ml": 250,
                "description": "a beaker",
            }
        ),
        15: from_spec(
            {
                "kind": "box",
                "name": "t25",
                "width": 45,
                "depth": 22,
                "height": 59,
                "wall": 1,
                "bottom": 1,
                "closed": True,
                "material": "polystyrene",
            }
        ),
    }


def write_dataset(root, rng):
    """Write a dataset of 2 splits, 3 scenes, 4 frames; return what was written, by frame."""
    from geolevel import Camera
    from geolevel.dataset import DatasetWriter, InstanceRecord

    containers = dataset_containers()
    writer = DatasetWriter(root, containers, segments=32)
    cam = Camera.from_intrinsics(70.0, 72.5, 31.5, 23.25, W, H, dist=[-0.1, 0.02, 0.001, -0.002, 0.003])
    plain = Camera.from_intrinsics(70.0, 70.0, 31.5, 23.5, W, H)
    truth = {}
    frames = [("test", 1, 0, cam, True), ("test", 1, 3, cam, False), ("test", 2, 7, plain, False), ("train", 5, 1, plain, True)]
    for split, scene, im_id, camera, with_world in frames:
        rgb = rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)
        depth = rng.integers(3000, 9000, size=(H, W)) * 1e-4  # on the 0.1 mm grid of the PNG
        depth[0, :5] = 0.0  # no reading
        camera_from_world = random_pose(rng, 0.3) if with_world else None
        instances = []
        for gt_idx, obj_id in enumerate((1, 15)):
            pose = random_pose(rng, 0.2)
            liquid = {
                "liquid_h": float(rng.uniform(5, 50)),
                "volume_ml": float(rng.uniform(10, 100)),
                "liquid": "water",
                "visible": bool(gt_idx == 0),
                "note": "kept",
            }
            if obj_id == 1:
                liquid["contact_line"] = rng.uniform(0, 60, size=(20, 2)).tolist()
            else:
                liquid["liquid_label"] = {"A": [10.0, 30.0], "B": [12.0, 20.0], "C": [50.0, 31.0], "D": [48.0, 21.0]}
            masks = {kind: rng.random((H, W)) > 0.5 for kind in ("mask", "mask_visib", "mask_liquid_surface")}
            info = {"bbox_obj": [1, 2, 30, 40], "visib_fract": 0.9}
            instances.append(InstanceRecord(obj_id, pose, liquid=liquid, info=info, masks=masks))
        writer.add_frame(split, scene, im_id, camera, rgb, instances, depth_m=depth, camera_from_world=camera_from_world)
        truth[(split, f"{scene:06d}", im_id)] = {
            "camera": camera,
            "rgb": rgb,
            "depth": depth,
            "camera_from_world": camera_from_world,
            "instances": instances,
        }
    writer.close()
    return containers, truth


@pytest.fixture
def written(tmp_path, rng):
    """``(root, containers, truth)`` of a freshly written dataset."""
    root = tmp_path / "ds"
    containers, truth = write_dataset(root, rng)
    return root, containers, truth


def draw_liquid(camera, container, camera_from_container, h, rng, tint=(60, -20, -30), meniscus=True, up_in_container=(0.0, 0.0, 1.0)):
    """A textured background with a tinted liquid at flat level ``h`` (m) in a posed container.

    Its body below the seen contact line is tinted fully, its surface seen from above inside
    the contact curve half as much: both halves of the curve are step edges.
    """
    import cv2

    from geolevel.estimate import EstimatorOptions
    from geolevel.estimate.hypotheses import project_curves

    W, H = camera.width, camera.height
    img = rng.integers(90, 150, size=(H, W, 3)).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 2.0)
    opt = EstimatorOptions(meniscus=meniscus)
    up = np.asarray(up_in_container, dtype=np.float64)
    curves = project_curves(camera, camera_from_container, container, np.array([h]), up, opt)
    xy, front = curves.xy[0], curves.front[0]
    ok = np.all(np.isfinite(xy), axis=1)
    bottom = project_curves(camera, camera_from_container, container, np.array([0.0005]), up, opt).xy[0]
    fr = xy[ok & front]
    fr = fr[np.argsort(fr[:, 0])]
    bt = bottom[np.all(np.isfinite(bottom), axis=1)]
    bt = bt[np.argsort(-bt[:, 0])]
    ring = xy[ok]
    ring = ring[np.argsort(np.arctan2(*(ring - ring.mean(0)).T))]
    body = np.zeros((H, W), np.float32)
    cv2.fillPoly(body, [np.round(np.vstack([fr, bt]) * 16).astype(np.int32)], 1.0, lineType=cv2.LINE_8, shift=4)
    surface = np.zeros((H, W), np.float32)
    cv2.fillPoly(surface, [np.round(ring * 16).astype(np.int32)], 0.5, lineType=cv2.LINE_8, shift=4)
    soft = cv2.GaussianBlur(np.maximum(body, surface), (0, 0), 0.7)[..., None]
    img = img + soft * np.asarray(tint, np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


# ---- an independent tracer: camera ray -> outer wall -> Snell -> inner wall -------------------
# By hand for distortion-free cameras, cylinders and boxes: what `geolevel.projection.through_wall`
# and the ground truth's `seen_through_wall` are checked against.


def pixel_rays(camera, xy):
    """Unit directions (camera frame) of pixels of a distortion-free camera, by hand."""
    K = camera.K
    d = np.stack([(xy[:, 0] - K[0, 2]) / K[0, 0], (xy[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(xy))], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def hit_cylinder(o, d, radius, z0, z1, inside):
    """First crossing of rays with a cylinder's side (x^2 + y^2 = r^2): points and outward normals."""
    A = d[:, 0] ** 2 + d[:, 1] ** 2
    B = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
    C = o[:, 0] ** 2 + o[:, 1] ** 2 - radius**2
    root = np.sqrt(B * B - 4 * A * C)
    t = (-B + root) / (2 * A) if inside else (-B - root) / (2 * A)
    p = o + t[:, None] * d
    assert np.all(t > 0) and np.all((p[:, 2] > z0) & (p[:, 2] < z1))
    return p, np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], axis=1) / radius


def hit_box(o, d, lo, hi):
    """Entry of rays into an axis-aligned box (slab method): points and the entered face's outward normal."""
    with np.errstate(divide="ignore", invalid="ignore"):  # a ray parallel to a slab: +-inf, as the method wants
        t1, t2 = (lo - o) / d, (hi - o) / d
    tmin = np.minimum(t1, t2)
    axis = np.argmax(tmin, axis=1)
    t = tmin[np.arange(len(o)), axis]
    assert np.all(t > 0) and np.all(t < np.maximum(t1, t2).min(axis=1))
    n = np.zeros_like(o)
    n[np.arange(len(o)), axis] = -np.sign(d[np.arange(len(o)), axis])
    return o + t[:, None] * d, n


def snell_by_angles(d, n, n1, n2):
    """Refract unit rays d at unit normals n (facing d) by the angles of Snell's law."""
    cos_i = -np.einsum("ij,ij->i", d, n)
    tangent = d + cos_i[:, None] * n
    sin_i = np.linalg.norm(tangent, axis=1)
    sin_t = n1 / n2 * sin_i
    cos_t = np.sqrt(1 - sin_t**2)
    return sin_t[:, None] * tangent / np.maximum(sin_i, 1e-300)[:, None] - cos_t[:, None] * n


def trace_through_wall(camera, container, T, xy, ior):
    """Where the rays of pixels xy meet the inner wall after refraction at the outer wall (index ``ior``)."""
    from geolevel.container.solids import FrustumSolid
    from geolevel.transforms import invert

    Tinv = invert(T)
    d = pixel_rays(camera, xy) @ Tinv[:3, :3].T
    o = np.broadcast_to(Tinv[:3, 3], d.shape).copy()
    oc, cav = container.outer, container.cavity
    if isinstance(oc, FrustumSolid):
        p, n = hit_cylinder(o, d, oc.r0, oc.z0, oc.z1, inside=False)
        t = snell_by_angles(d, n, 1.0, ior)
        q, _ = hit_cylinder(p, t, cav.r0, cav.z0, cav.z1, inside=False)
    else:
        p, n = hit_box(o, d, np.array([-oc.half_x, -oc.half_y, oc.z0]), np.array([oc.half_x, oc.half_y, oc.z1]))
        t = snell_by_angles(d, n, 1.0, ior)
        q, _ = hit_box(p, t, np.array([-cav.half_x, -cav.half_y, cav.z0]), np.array([cav.half_x, cav.half_y, cav.z1]))
    return q
