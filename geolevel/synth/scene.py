"""Random scenes of liquids in transparent containers: what to render, as plain data.

A `SceneSpec` fixes everything a render needs and everything the ground truth needs: the
camera (intrinsics, distortion, pose), the containers with their poses, liquids and levels,
clutter, the table and background textures, the lighting. `sample_scene` draws one from a
seeded generator; the same seed gives the same scene.

The world frame has +z up (against gravity) and the table top at z = 0.

Examples
--------
>>> from geolevel.catalog import load
>>> spec = sample_scene(0, [load("beaker-250ml"), load("t25-flask")], width=640, height=480)
>>> 1 <= len(spec.instances) <= 4, spec.camera.width
(True, 640)
>>> all(0.0 <= i.height <= i.container.max_height(i.up_in_container) for i in spec.instances)
True
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..camera import Camera
from ..container import Container
from ..container.solids import BoxSolid, FrustumSolid
from ..errors import InputError
from ..transforms import invert, look_at, rotation_about
from ..validate import as_options, as_scalar
from .materials import LIQUIDS, Liquid

#: Gap (m) between a container's lowest point and the table: a coplanar bottom z-fights.
TABLE_GAP_M = 5e-5
LIGHTINGS = ("sky", "studio", "lab", "window", "overcast")
TABLES = ("checker", "wood", "speckle", "lines", "plain")
BACKGROUNDS = ("none", "posters", "stripes")


@dataclass(frozen=True)
class SceneOptions:
    """How scenes are drawn; the defaults are the fixture set's.

    Attributes
    ----------
    max_containers : int
        1 to this many containers per image (default 4).
    elevation_deg : (float, float)
        Camera elevation above the mean liquid surface, degrees (default -3 to 60).
    p_empty, p_full : float
        Probability of an empty / brimful container (default 0.1 each).
    p_tilted : float
        Probability that a round container is tilted 6-20 degrees (default 0.15).
    p_lying : float
        Probability that a closed box (T-flask) lies flat (default 0.4).
    p_distortion : float
        Probability of lens distortion (default 0.3).
    p_meniscus : float
        Probability that a liquid in a glass container shows its meniscus (default 1: water wets
        clean glass, so it always climbs the wall; polymer walls stay flat).
    lightings, tables, backgrounds : tuple of str
        Which setups to draw from (held-apart test sets use others).
    liquids : tuple of str
        Names in `geolevel.synth.materials.LIQUIDS`.
    """

    max_containers: int = 4
    elevation_deg: tuple[float, float] = (-3.0, 60.0)
    p_empty: float = 0.1
    p_full: float = 0.1
    p_tilted: float = 0.15
    p_lying: float = 0.4
    p_distortion: float = 0.3
    p_meniscus: float = 1.0
    lightings: tuple[str, ...] = LIGHTINGS
    tables: tuple[str, ...] = TABLES
    backgrounds: tuple[str, ...] = BACKGROUNDS
    liquids: tuple[str, ...] = tuple(LIQUIDS)

    def __post_init__(self):
        for name, values, allowed in (("lightings", self.lightings, LIGHTINGS), ("tables", self.tables, TABLES),
                                      ("backgrounds", self.backgrounds, BACKGROUNDS), ("liquids", self.liquids, tuple(LIQUIDS))):
            bad = [v for v in values if v not in allowed]
            if bad or not values:
                raise InputError(f"`{name}` must be a non-empty subset of {list(allowed)}, got {list(values)}")
        if not 1 <= self.max_containers <= 8:
            raise InputError(f"`max_containers` must be 1 to 8, got {self.max_containers}")


@dataclass(frozen=True)
class SynthInstance:
    """One container of a scene.

    Attributes
    ----------
    container : Container
    world_from_container : (4, 4) float64 array
    liquid : Liquid
    height : float
        Liquid height (m) above the cavity's lowest point along world up.
    meniscus : float
        Rise (m) of the liquid at the wall above the flat level; 0 for none.
    pose_name : str
        ``"upright"``, ``"tilted"`` or ``"lying"``.
    """

    container: Container
    world_from_container: np.ndarray
    liquid: Liquid
    height: float
    meniscus: float
    pose_name: str

    @property
    def up_in_container(self) -> np.ndarray:
        """World up in the container frame."""
        return self.world_from_container[:3, :3].T @ np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Clutter:
    """An opaque object on the table: a solid, its pose, a linear-RGB colour."""

    solid: object
    world_from_solid: np.ndarray
    color: tuple[float, float, float]


@dataclass(frozen=True)
class SceneSpec:
    """Everything to render one image and compute its ground truth."""

    camera: Camera
    camera_from_world: np.ndarray
    instances: tuple
    clutter: tuple
    lighting: str
    table: str
    background: str
    seed: int
    noise_sigma: float
    elevation_deg: float
    light_params: dict = field(default_factory=dict)

    def camera_from(self, world_from_x) -> np.ndarray:
        """``camera_from_world @ world_from_x``."""
        return self.camera_from_world @ world_from_x


def _placement(container: Container, pose: str, yaw: float, tilt: float, tilt_axis_angle: float):
    """Rotation of a container for a pose, and the height that sets its lowest point on the table."""
    Rz = rotation_about([0, 0, 1], yaw)
    if pose == "lying":
        R = Rz @ rotation_about([1, 0, 0], np.pi / 2)  # container +y -> world +z: broad face down
    elif pose == "tilted":
        axis = np.array([np.cos(tilt_axis_angle), np.sin(tilt_axis_angle), 0.0])
        R = rotation_about(axis, tilt) @ Rz
    else:
        R = Rz
    v, _ = container.outer_mesh(64)
    z_low = float((v @ R.T)[:, 2].min())
    return R, TABLE_GAP_M - z_low


def _footprint(container: Container, R: np.ndarray):
    """A circle ``(radius, centre)`` on the table around a rotated container, centre relative to its origin.

    A tilted or lying container's origin (its outer bottom's centre) is off the middle of its
    footprint, so the circle is placed by its centre, not by the origin.
    """
    v, _ = container.outer_mesh(32)
    xy = (v @ R.T)[:, :2]
    centre = xy.mean(axis=0)
    return float(np.linalg.norm(xy - centre, axis=1).max()), centre


def sample_scene(seed, containers, *, width: int, height: int, options: SceneOptions | None = None) -> SceneSpec:
    """Draw one scene from ``containers`` (a list of catalog `Container`s).

    Parameters
    ----------
    seed : int
        The scene's seed; the same seed and inputs give the same scene.
    containers : list of Container
        What may stand on the table.
    width, height : int
        Image size in pixels.
    options : SceneOptions
    """
    opt = as_options("options", options, SceneOptions)
    if not containers:
        raise InputError("`containers` must not be empty")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, opt.max_containers + 1))
    chosen = [containers[i] for i in rng.integers(0, len(containers), size=n)]
    instances, placed = [], []
    for c in chosen:
        closed_box = c.kind == "box" and bool(c.spec.get("closed"))
        pose = "upright"
        if closed_box and rng.random() < opt.p_lying:
            pose = "lying"
        elif c.kind in ("cylinder", "frustum") and rng.random() < opt.p_tilted:
            pose = "tilted"
        tilt = float(np.radians(rng.uniform(6.0, 20.0)))
        R, z = _placement(c, pose, float(rng.uniform(0, 2 * np.pi)), tilt, float(rng.uniform(0, 2 * np.pi)))
        radius, centre = _footprint(c, R)
        xy = None
        for _ in range(200):
            cand = rng.uniform(-1, 1, size=2) * (0.04 + 0.06 * len(placed))
            if all(np.linalg.norm(cand - p) > radius + r + 0.008 for p, r in placed):
                xy = cand
                break
        if xy is None:
            continue
        placed.append((xy, radius))
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [xy[0] - centre[0], xy[1] - centre[1], z]
        up = R.T @ np.array([0.0, 0.0, 1.0])
        hmax = c.max_height(up)
        u = rng.random()
        fill = 0.0 if u < opt.p_empty else (1.0 if u < opt.p_empty + opt.p_full else float(rng.uniform(0.05, 0.95)))
        h = fill * hmax * (0.995 if fill == 1.0 else 1.0)
        liquid = LIQUIDS[opt.liquids[int(rng.integers(0, len(opt.liquids)))]]
        glass = (c.material or "glass") == "glass"
        men = liquid.meniscus_glass * rng.uniform(0.8, 1.2) if (glass and h > 0 and rng.random() < opt.p_meniscus) else 0.0
        instances.append(SynthInstance(c, T, liquid, float(h), float(men), pose))
    clutter = _sample_clutter(rng, placed)
    camera, camera_from_world, elev = _sample_camera(rng, instances, placed, width, height, opt)
    lighting = opt.lightings[int(rng.integers(0, len(opt.lightings)))]
    return SceneSpec(
        camera=camera,
        camera_from_world=camera_from_world,
        instances=tuple(instances),
        clutter=tuple(clutter),
        lighting=lighting,
        table=opt.tables[int(rng.integers(0, len(opt.tables)))],
        background=opt.backgrounds[int(rng.integers(0, len(opt.backgrounds)))],
        seed=int(seed),
        noise_sigma=float(rng.uniform(0.5, 3.0)),
        elevation_deg=elev,
        light_params={"azimuth": float(rng.uniform(0, 2 * np.pi)), "strength": float(rng.uniform(0.7, 1.4)),
                      "hue": [float(x) for x in rng.uniform(0.85, 1.15, size=3)], "seed": int(rng.integers(0, 2**31))},
    )


def _sample_clutter(rng, placed):
    out = []
    for _ in range(int(rng.integers(0, 4))):
        for _ in range(50):
            xy = rng.uniform(-1, 1, size=2) * 0.25
            r = float(rng.uniform(0.015, 0.04))
            if all(np.linalg.norm(xy - p) > q + r + 0.01 for p, q in placed):
                break
        else:
            continue
        placed = placed + [(xy, r)]
        h = float(rng.uniform(0.02, 0.12))
        T = np.eye(4)
        T[:3, :3] = rotation_about([0, 0, 1], float(rng.uniform(0, np.pi)))
        T[:3, 3] = [xy[0], xy[1], TABLE_GAP_M]
        solid = BoxSolid.make(r * 0.8, r * 0.6, 0.0, h) if rng.random() < 0.5 else FrustumSolid(0.0, h, r, r * rng.uniform(0.6, 1.0))
        out.append(Clutter(solid, T, tuple(float(x) for x in rng.uniform(0.05, 0.8, size=3))))
    return out


def _sample_camera(rng, instances, placed, width, height, opt):
    hfov = float(np.radians(rng.uniform(40.0, 62.0)))
    f = width / (2 * np.tan(hfov / 2))
    cx = (width - 1) / 2 + rng.normal(0, 0.01 * width)
    cy = (height - 1) / 2 + rng.normal(0, 0.01 * height)
    dist = None
    if rng.random() < opt.p_distortion:
        dist = [float(rng.uniform(-0.12, 0.08)), float(rng.uniform(-0.03, 0.03)), 0.0, 0.0, 0.0]
    camera = Camera.from_intrinsics(f, f, cx, cy, width, height, dist)
    if placed:
        centers = np.array([p for p, _ in placed])
        extent = max(np.linalg.norm(p - centers.mean(axis=0)) + r for p, r in placed)
        center_xy = centers.mean(axis=0)
    else:
        extent, center_xy = 0.05, np.zeros(2)
    levels = [i.world_from_container[2, 3] + i.container.inner_bottom(i.up_in_container) + i.height for i in instances]
    tops = [i.container.height for i in instances] or [0.1]
    z_level = float(np.mean(levels)) if levels else 0.05
    target = np.array([center_xy[0], center_xy[1], 0.5 * max(tops) * 0.9])
    elev = float(rng.uniform(*opt.elevation_deg))
    azim = float(rng.uniform(0, 2 * np.pi))
    radius = float(np.hypot(extent, 0.6 * max(tops)))
    vfov = 2 * np.arctan(height / (2 * f))
    d = radius / np.sin(min(hfov, vfov) / 2) * rng.uniform(1.0, 1.35)
    horiz = np.array([np.cos(azim), np.sin(azim), 0.0])
    # Elevation is measured from the mean liquid surface: the camera sits d*sin(e) above it.
    eye = np.array([target[0], target[1], z_level]) - d * np.cos(np.radians(elev)) * horiz
    eye[2] = z_level + d * np.sin(np.radians(elev))
    eye[2] = max(eye[2], 0.01)
    camera_from_world = invert(look_at(eye, target))
    elev_real = float(np.degrees(np.arctan2(eye[2] - z_level, np.linalg.norm(eye[:2] - target[:2]))))
    return camera, camera_from_world, elev_real


def fill_series(seed, container: Container, volumes, *, width: int, height: int, options: SceneOptions | None = None) -> list:
    """One container standing upright at one spot, holding each of ``volumes`` (m^3) in turn.

    What a fill calibration photographs: the camera, the pose, the table and the light stay;
    only the liquid changes (and the sensor noise, drawn anew for each image).

    Examples
    --------
    >>> from geolevel import catalog
    >>> beaker = catalog.load("beaker-250ml")
    >>> specs = fill_series(3, beaker, [50e-6, 150e-6], width=640, height=480)
    >>> [round(beaker.volume(s.instances[0].height) * 1e6, 3) for s in specs]
    [50.0, 150.0]
    >>> bool(np.array_equal(specs[0].camera_from_world, specs[1].camera_from_world))
    True
    """
    base = as_options("options", options, SceneOptions)
    opt = replace(base, max_containers=1, p_empty=0.0, p_full=0.0, p_tilted=0.0, p_lying=0.0)
    spec = sample_scene(seed, [container], width=width, height=height, options=opt)
    if not spec.instances:
        raise InputError(f"`container` {container.name!r} could not be placed")
    inst = spec.instances[0]
    out = []
    for k, v in enumerate(volumes):
        h = container.height_for_volume(as_scalar(f"volumes[{k}]", v, nonnegative=True))
        men = inst.meniscus if h > 0 else 0.0
        out.append(replace(spec, instances=(replace(inst, height=float(h), meniscus=float(men)),), seed=(int(seed) * 1009 + k) % 2**32))
    return out
