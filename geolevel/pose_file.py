"""Pose files: a container's pose in the camera, the form ``geolevel estimate --pose`` reads.

``{"camera_from_container": [16 floats, row-major 4x4, translation in mm],
"up_in_camera": [x, y, z]}`` (``up_in_camera`` optional). The container frame is the
dataset format's: origin at the centre of the outer bottom, +z along the axis.

Examples
--------
>>> import os, tempfile, numpy as np
>>> p = os.path.join(tempfile.mkdtemp(), "pose.json")
>>> T = np.eye(4); T[2, 3] = 0.4
>>> save_pose(p, T, up_in_camera=[0, -1, 0])
>>> T2, up = load_pose(p)
>>> float(T2[2, 3]), up.tolist()
(0.4, [0.0, -1.0, 0.0])
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .conventions import MM_PER_M
from .errors import DatasetError, GeolevelError, InputError
from .jsonfile import read_json
from .transforms import as_rigid
from .validate import as_direction


def load_pose(path):
    """``(camera_from_container (4, 4) in m, up_in_camera (3,) or None)`` from a pose file."""
    path = Path(path)
    data = read_json(path, what="pose file")
    if not isinstance(data, dict) or "camera_from_container" not in data:
        raise DatasetError(f"{path}: must be an object with `camera_from_container` (16 floats, mm)")
    unknown = set(data) - {"camera_from_container", "up_in_camera"}
    if unknown:
        raise DatasetError(f"{path}: unknown fields {sorted(unknown)}")
    try:
        T = np.asarray(data["camera_from_container"], dtype=np.float64)
        if T.size != 16:
            raise InputError(f"`camera_from_container` must be 16 numbers (a 4x4 matrix, row-major, mm), got {T.size}")
        T = T.reshape(4, 4).copy()
        T[:3, 3] /= MM_PER_M
        T = as_rigid("camera_from_container", T)
        up = None if data.get("up_in_camera") is None else as_direction("up_in_camera", data["up_in_camera"])
    except (GeolevelError, ValueError, TypeError) as err:
        raise DatasetError(f"{path}: {err}") from err
    return T, up


def save_pose(path, camera_from_container, up_in_camera=None) -> None:
    """Write a pose file (translation in mm)."""
    T = as_rigid("camera_from_container", camera_from_container).copy()
    T[:3, 3] *= MM_PER_M
    data = {"camera_from_container": [float(v) for v in T.reshape(16)]}
    if up_in_camera is not None:
        data["up_in_camera"] = [float(v) for v in as_direction("up_in_camera", up_in_camera)]
    Path(path).write_text(json.dumps(data, indent=1) + "\n")
