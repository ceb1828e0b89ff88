"""Unknown glassware for the glasses issue: random tumblers and tapered cups, and datasets of them.

The glasses are frustum `Container`s that are in no catalog: rim radius, height, taper, wall
and bottom thickness are drawn per glass, so an estimator scored on them cannot have been tuned
on their dimensions. Two kinds are drawn:

``tumbler``
    rim outer radius 30-42 mm, height 75-120 mm, taper 0-3 degrees.
``tapered``
    rim outer radius 34-48 mm, height 90-150 mm, taper 4-11 degrees (a pint or a plastic cup).

Walls are 1.2-3.5 mm, bottoms 4-11 mm (pressed-glass tumblers are thick at the base). The scenes
are `geolevel.synth.scene.sample_scene`'s, with options that keep the glasses standing on the
table (`glass_scene_options`), rendered and written by `geolevel.synth.render.write_scenes`.

Examples
--------
>>> g = random_glass(0)
>>> g.kind, g.material, 0.03 <= g.outer.r1 <= 0.048
('frustum', 'glass', True)
>>> sorted(random_glasses(1, 3))
[1, 2, 3]
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..container import Container, frustum
from ..validate import as_int, choice
from .scene import SceneOptions

#: The kinds of glass `random_glass` draws.
GLASS_KINDS = ("tumbler", "tapered")

#: Ranges (mm, degrees) per kind: rim outer radius, height, taper.
_RANGES = {
    "tumbler": {"radius": (30.0, 42.0), "height": (75.0, 120.0), "taper": (0.0, 3.0)},
    "tapered": {"radius": (34.0, 48.0), "height": (90.0, 150.0), "taper": (4.0, 11.0)},
}
#: Wall and bottom thickness ranges (mm), common to both kinds.
_WALL_MM = (1.2, 3.5)
_BOTTOM_MM = (4.0, 11.0)


def random_glass(rng=None, kind: str | None = None, name: str | None = None) -> Container:
    """One random glass (a frustum `Container`, material glass), not from the catalog.

    Parameters
    ----------
    rng : numpy.random.Generator or int or None
        Randomness.
    kind : {"tumbler", "tapered"} or None
        The kind; None draws one of the two evenly.
    name : str, optional
        Container name; default ``"glass-<kind>-<r>x<h>"`` from its dimensions.

    Returns
    -------
    Container
        Its spec carries ``taper_deg`` (the wall's angle to the axis) besides the frustum fields.

    Examples
    --------
    >>> g = random_glass(3, "tumbler")
    >>> bool(g.outer.r1 >= g.outer.r0), float(g.spec["taper_deg"]) <= 3.0
    (True, True)
    """
    gen = np.random.default_rng(rng)
    k = choice("kind", kind, GLASS_KINDS) if kind is not None else GLASS_KINDS[int(gen.integers(0, 2))]
    r = _RANGES[k]
    R1 = float(gen.uniform(*r["radius"]))
    H = float(gen.uniform(*r["height"]))
    taper = float(gen.uniform(*r["taper"]))
    wall = float(gen.uniform(*_WALL_MM))
    bottom = float(gen.uniform(*_BOTTOM_MM))
    R0 = R1 - H * math.tan(math.radians(taper))
    label = name or f"glass-{k}-{R1:.1f}x{H:.1f}-{int(gen.integers(0, 10**6)):06d}"
    extra = {"material": "glass", "taper_deg": round(taper, 6), "source": "geolevel.synth.glassware"}
    return frustum(label, bottom_outer_radius=R0 / 1e3, top_outer_radius=R1 / 1e3, height=H / 1e3,
                   wall=wall / 1e3, bottom=bottom / 1e3, extra=extra)


def random_glasses(rng=None, n: int = 8) -> dict[int, Container]:
    """``n`` random glasses as ``{obj_id: Container}`` (obj_ids 1..n), the form datasets take.

    Examples
    --------
    >>> gs = random_glasses(0, 2)
    >>> len({g.name for g in gs.values()})
    2
    """
    gen = np.random.default_rng(rng)
    n = as_int("n", n, minimum=1)
    return {k + 1: random_glass(gen) for k in range(n)}


def glass_scene_options(base: SceneOptions | None = None) -> SceneOptions:
    """Scene options for glasses: 1-2 standing glasses, seen from 12-50 degrees above the liquid.

    SPILL's assumptions hold in these scenes: glasses stand upright on the table (no tilted
    ones), the camera looks down at them as a robot's or a person's would.

    Examples
    --------
    >>> glass_scene_options().p_tilted
    0.0
    """
    opt = base or SceneOptions()
    return replace(opt, max_containers=2, p_tilted=0.0, p_lying=0.0, elevation_deg=(12.0, 50.0), p_empty=0.1, p_full=0.05)


def render_glasses_dataset(out, *, n_images: int, seed: int, n_glasses: int = 12, split: str = "test", width: int = 640,
                           height: int = 480, spp: int = 32, progress=None):
    """Render ``n_images`` scenes of random glasses into a dataset at ``out`` (needs mitsuba).

    The glasses are `random_glasses(seed, n_glasses)`; image ``i`` is
    ``sample_scene(seed * 100003 + i, glasses, options=glass_scene_options())``. The ground truth
    (poses, liquid heights, masks, the glasses' geometry in ``models/containers.json``) is the
    renderer's.

    Returns
    -------
    dict of int to Container
        The glasses rendered.
    """
    from .render import RenderOptions, write_scenes
    from .scene import sample_scene

    glasses = random_glasses(seed, n_glasses)
    pool = list(glasses.values())
    opt = glass_scene_options()
    specs = (sample_scene(seed * 100003 + i, pool, width=width, height=height, options=opt) for i in range(n_images))
    write_scenes(out, glasses, specs, n_images=n_images, split=split, render_options=RenderOptions(spp=spp),
                 progress=progress)
    return glasses
