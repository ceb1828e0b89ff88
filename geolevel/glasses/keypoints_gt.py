"""Ground-truth SPILL keypoints of a glass of known geometry and pose (a dataset instance).

Examples
--------
>>> from geolevel import Camera
>>> from geolevel.container import frustum
>>> from geolevel.transforms import invert, look_at
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> g = frustum("g", bottom_outer_radius=0.03, top_outer_radius=0.04, height=0.1, wall=0.002, bottom=0.006)
>>> T = invert(look_at([0, -0.4, 0.25], [0, 0, 0.05]))
>>> truth_keypoints(cam, T, g, 0.0).shape
(5, 2)
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..container import Container
from ..errors import DTypeError, GeometryError
from ..validate import as_scalar
from .model import spill_keypoints


def truth_keypoints(camera: Camera, camera_from_container, container: Container, liquid_height: float, meniscus: float = 0.0) -> np.ndarray:
    """The five keypoints ``(5, 2)`` (px) of an upright frustum or cylinder container.

    ``fluid_level`` is the front point of the visible liquid line: the contact curve at
    ``liquid_height + meniscus`` above the inner bottom (the renderer's contact line); at height
    0 it is the front of the inner bottom.

    Raises
    ------
    GeometryError
        For containers that are not frustums or cylinders (no tapered-cylinder keypoints).
    """
    if not isinstance(container, Container):
        raise DTypeError(f"`container` must be a geolevel Container, got {type(container).__name__}")
    if container.kind not in ("cylinder", "frustum"):
        raise GeometryError(f"{container.name!r}: keypoints are defined for cylinders and frustums, got {container.kind}")
    h = as_scalar("liquid_height", liquid_height, nonnegative=True)
    m = as_scalar("meniscus", meniscus, nonnegative=True) if h > 0 else 0.0
    o, c = container.outer, container.cavity
    z = min(c.z0 + h + m, c.z1)
    wall = container.wall_thickness or 0.0
    return spill_keypoints(camera, camera_from_container, o.r0, o.r1, o.z1, z, wall)


def instance_keypoints(camera: Camera, instance) -> np.ndarray:
    """`truth_keypoints` of a `geolevel.dataset.Instance` (its liquid truth and meniscus).

    An instance without liquid truth counts as empty.
    """
    t = instance.truth
    h = 0.0 if t is None else float(t.height)
    men = 0.0 if t is None else float(t.extra.get("meniscus_mm", 0.0)) / 1000.0
    return truth_keypoints(camera, instance.camera_from_container, instance.container, h, men)
