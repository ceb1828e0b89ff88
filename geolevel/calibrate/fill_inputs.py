"""Where fill-calibration images come from: a samples file a user writes, or a dataset.

A samples file (JSON, paths relative to it) lists the images of one container holding known
volumes, with the camera and each image's pose (`geolevel.pose_file` format)::

    {"camera": "camera.json",
     "images": [{"image": "050ml.png", "pose": "pose.json", "volume_ml": 50.0},
                {"image": "120ml.png", "pose": "pose.json", "volume_ml": 120.0, "camera": "other.json"}]}

A dataset in the geolevel format gives the same from its ground truth: the pose and the
``volume_ml`` of each instance of the container.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import load_camera
from ..conventions import ML_PER_M3
from ..dataset.files import read_rgb
from ..errors import DatasetError, DTypeError, MissingFileError
from ..jsonfile import read_json
from ..pose_file import load_pose
from ..validate import as_instance, as_items
from .fill import FillImage

_ITEM_KEYS = {"image", "pose", "volume_ml", "camera"}


def images_from_samples_file(path) -> list[FillImage]:
    """The `FillImage` list of a samples file.

    Raises
    ------
    DatasetError
        A malformed file or item, naming the item's index and field.
    MissingFileError
        A listed image, pose or camera file that does not exist.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> p = Path(tempfile.mkdtemp()) / "samples.json"
    >>> _ = p.write_text(json.dumps({"camera": "cam.json", "images": [{"image": "a.png", "volume_ml": 5}]}))
    >>> images_from_samples_file(p)
    Traceback (most recent call last):
    ...
    geolevel.errors.DatasetError: ...samples.json: images[0] lacks `pose`
    """
    path = Path(path)
    data = read_json(path, what="samples file")
    if not isinstance(data, dict) or not isinstance(data.get("images"), list) or not data["images"]:
        raise DatasetError(f"{path}: must be an object with a non-empty `images` list")
    unknown = set(data) - {"camera", "images"}
    if unknown:
        raise DatasetError(f"{path}: unknown fields {sorted(unknown)}")
    if "camera" in data and not (isinstance(data["camera"], str) and data["camera"]):
        raise DatasetError(f"{path}: `camera` must be a file path (a string), got {data['camera']!r}")
    cameras = {}

    def camera(rel, where):
        if rel is None:
            raise DatasetError(f"{path}: {where} has no `camera` and the file gives none")
        if rel not in cameras:
            cameras[rel] = load_camera(path.parent / rel)
        return cameras[rel]

    out, seen = [], {}
    for k, item in enumerate(data["images"]):
        where = f"images[{k}]"
        if not isinstance(item, dict):
            raise DatasetError(f"{path}: {where} must be an object")
        bad = set(item) - _ITEM_KEYS
        if bad:
            raise DatasetError(f"{path}: {where} has unknown fields {sorted(bad)}")
        for key in ("image", "pose", "volume_ml"):
            if key not in item:
                raise DatasetError(f"{path}: {where} lacks `{key}`")
        for key in ("image", "pose", "camera"):
            if key in item and not (isinstance(item[key], str) and item[key]):
                raise DatasetError(f"{path}: {where}.{key} must be a file path (a string), got {item[key]!r}")
        vol = item["volume_ml"]
        if not isinstance(vol, (int, float)) or isinstance(vol, bool) or not vol >= 0:
            raise DatasetError(f"{path}: {where}.volume_ml must be a number >= 0, got {vol!r}")
        image_path = path.parent / item["image"]
        if not image_path.is_file():
            raise MissingFileError(f"{path}: {where}.image {image_path} does not exist")
        # One image is one observation: listed twice it would count twice and tighten the fit.
        key = image_path.resolve()
        if key in seen:
            raise DatasetError(f"{path}: {where}.image {item['image']} is listed already ({seen[key]})")
        seen[key] = where
        T, up = load_pose(path.parent / item["pose"])
        out.append(FillImage(str(item["image"]), read_rgb(image_path), camera(item.get("camera", data.get("camera")), where),
                             T, float(vol) / ML_PER_M3, up))
    return out


def images_from_dataset(dataset, split: str, container_name: str, scenes=None) -> list[FillImage]:
    """The instances of ``container_name`` in a dataset split, with their true volumes.

    Other containers of each image become its ``placements`` (occluders).

    Raises
    ------
    DatasetError
        The container does not occur, or an instance has no ``volume_ml``.

    Examples
    --------
    >>> from geolevel.dataset import Dataset
    >>> items = images_from_dataset(Dataset("data/calibration/beaker-250ml"), "val", "beaker-250ml")
    >>> len(items), items[0].name, round(items[0].volume * 1e6)
    (12, 'val/000001/000000[0]', 30)
    """
    from ..dataset import Dataset

    as_instance("dataset", dataset, Dataset, "geolevel Dataset (`Dataset(folder)`)")
    as_instance("split", split, str, "split name such as 'val'")
    as_instance("container_name", container_name, str, "catalog name")
    if scenes is not None:
        # Scene folder names ("000001"): a bare string is one scene, not its characters.
        scenes = (scenes,) if isinstance(scenes, str) else as_items("scenes", scenes, "scene folder names such as '000001'", array_ndim=(1,))
        scenes = [str(x) if isinstance(x, np.str_) else x for x in scenes]
        bad = [s for s in scenes if not isinstance(s, str)]
        if bad:
            raise DTypeError(f"`scenes` must be scene folder names such as '000001', got {bad[0]!r}")
    out = []
    for frame in dataset.frames(split):
        if scenes is not None and frame.scene not in scenes:
            continue
        for inst in frame.instances:
            if inst.container.name != container_name:
                continue
            name = f"{split}/{frame.scene}/{frame.im_id:06d}[{inst.gt_idx}]"
            if inst.truth is None or inst.truth.volume is None:
                raise DatasetError(f"{name}: no `volume_ml` in the ground truth")
            others = tuple((o.container, o.camera_from_container) for o in frame.instances if o is not inst)
            out.append(FillImage(name, frame.rgb, frame.camera, inst.camera_from_container, inst.truth.volume,
                                 inst.up_in_camera, others))
    if not out:
        raise DatasetError(f"split {split!r} has no instance of {container_name!r}")
    return out
