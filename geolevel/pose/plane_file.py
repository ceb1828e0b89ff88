"""Plane files: the support plane in the camera frame, the form ``geolevel estimate --plane`` reads.

``{"normal": [x, y, z], "offset_mm": d}``: the plane ``dot(normal, x) + d = 0`` in the camera
frame (mm), ``normal`` pointing up (against gravity).

Examples
--------
>>> import os, tempfile
>>> p = os.path.join(tempfile.mkdtemp(), "table.json")
>>> save_plane(p, Plane([0.0, -0.6, -0.8], 0.4))
>>> back = load_plane(p)
>>> back.normal.tolist(), round(back.offset, 9)
([0.0, -0.6, -0.8], 0.4)
"""

from __future__ import annotations

import json
from pathlib import Path

from ..conventions import MM_PER_M
from ..errors import DatasetError, GeolevelError
from ..jsonfile import read_json
from .plane import Plane


def load_plane(path) -> Plane:
    """The `Plane` (m) of a plane file; errors name the file and the field."""
    path = Path(path)
    data = read_json(path, what="plane file")
    if not isinstance(data, dict) or set(data) != {"normal", "offset_mm"}:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise DatasetError(f"{path}: must be an object with exactly `normal` (3 floats) and `offset_mm`, got {got}")
    try:
        return Plane(data["normal"], float(data["offset_mm"]) / MM_PER_M)
    except (GeolevelError, ValueError, TypeError) as err:
        raise DatasetError(f"{path}: {err}") from err


def save_plane(path, plane: Plane) -> None:
    """Write a plane file (offset in mm)."""
    data = {"normal": [float(v) for v in plane.normal], "offset_mm": float(plane.offset * MM_PER_M)}
    Path(path).write_text(json.dumps(data, indent=1) + "\n")
