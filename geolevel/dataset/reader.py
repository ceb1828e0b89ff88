"""Read a dataset in the geolevel format: BOP scene-wise layout + DTLD liquid file + containers.

A real DTLD release reads once ``models/containers.json`` describes its objects. Its known
quirks are tolerated and recorded in `Dataset.notes`: a truncated ``scene_gt_info.json``
(ignored), the liquid file under ``liquid_label/``, ``depth_scale`` in metres instead of mm per
unit (values <= `DEPTH_SCALE_M_MAX` are read as metres).

Examples
--------
>>> ds = Dataset("data/fixtures")                                         # doctest: +SKIP
>>> for frame in ds.frames("test"):                                       # doctest: +SKIP
...     for inst in frame.instances:
...         print(frame.im_id, inst.container.name, inst.truth.height)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..container import Container, from_spec
from ..conventions import ML_PER_M3, MM_PER_M, pose_from_bop
from ..errors import DatasetError, GeolevelError, MissingFileError
from ..tolerances import DEPTH_SCALE_M_MAX
from ..transforms import as_rigid
from .dtld import contact_line_from_label, parse_label
from .files import read_depth_raw, read_json, read_rgb
from .records import Frame, Instance, LiquidTruth

SPLITS = ("train", "val", "test")
LIQUID_FILES = ("scene_gt_liquid.json", "liquid_label/scene_gt_liquid.json")

#: How far (mm) ``liquid_h`` may reach above the top of the container's cavity along up: water
#: stands a few mm above a brimful glass's rim (surface tension; its capillary length is 2.7 mm).
LIQUID_ABOVE_TOP_MM = 5.0


def load_containers(models_dir) -> dict[int, Container]:
    """``models/containers.json`` as ``{obj_id: Container}``; the error names the file.

    Examples
    --------
    >>> load_containers("/nonexistent/models")
    Traceback (most recent call last):
    ...
    geolevel.errors.MissingFileError: /nonexistent/models/containers.json does not exist: describe each obj_id's geometry there (see the dataset format)
    """
    path = Path(models_dir) / "containers.json"
    if not path.is_file():
        raise MissingFileError(f"{path} does not exist: describe each obj_id's geometry there (see the dataset format)")
    raw = read_json(path)
    if not isinstance(raw, dict):
        raise DatasetError(f"{path}: must be an object keyed by obj_id")
    out = {}
    for key, entry in raw.items():
        try:
            obj_id = int(key)
        except ValueError:
            raise DatasetError(f"{path}: key {key!r} is not an obj_id") from None
        out[obj_id] = from_spec(entry, base_dir=path.parent, source=f"{path} [{key}]")
    return out


class Dataset:
    """A dataset folder in the geolevel format.

    Parameters
    ----------
    root : path
        The folder holding ``models/`` and the split folders.

    Attributes
    ----------
    containers : dict of int to Container
        From ``models/containers.json``.
    notes : list of str
        Quirks met and tolerated while reading (grows as frames are read).
    """

    def __init__(self, root):
        self.root = Path(root)
        if not self.root.is_dir():
            raise MissingFileError(f"dataset folder {self.root} does not exist")
        self.containers = load_containers(self.root / "models")
        self.notes: list[str] = []

    def splits(self) -> list[str]:
        """Split folders present, in the order train, val, test, then others."""
        present = [p.name for p in self.root.iterdir() if p.is_dir() and p.name != "models" and self._has_scenes(p)]
        return sorted(present, key=lambda s: (SPLITS.index(s) if s in SPLITS else len(SPLITS), s))

    @staticmethod
    def _has_scenes(path: Path) -> bool:
        return any(p.is_dir() and p.name.isdigit() for p in path.iterdir())

    def scenes(self, split: str) -> list[str]:
        """Scene folder names (6 digits) of a split, sorted."""
        folder = self.root / split
        if not folder.is_dir():
            raise MissingFileError(f"split folder {folder} does not exist; present: {self.splits()}")
        return sorted(p.name for p in folder.iterdir() if p.is_dir() and p.name.isdigit())

    def frames(self, split: str = "test", scene: str | None = None, *, load_images: bool = True, load_depth: bool = False):
        """Iterate the frames of a split (or of one scene), in scene then image order.

        Yields
        ------
        Frame
        """
        for sc in [scene] if scene is not None else self.scenes(split):
            yield from self._scene_frames(split, sc, load_images, load_depth)

    def __len__(self) -> int:
        return sum(len(read_json(self.root / sp / sc / "scene_gt.json")) for sp in self.splits() for sc in self.scenes(sp))

    def _scene_frames(self, split, scene, load_images, load_depth):
        folder = self.root / split / scene
        cams = _as_object(read_json(folder / "scene_camera.json"), folder / "scene_camera.json")
        gts = _as_object(read_json(folder / "scene_gt.json"), folder / "scene_gt.json")
        info = self._read_info(folder / "scene_gt_info.json")
        liquid, liquid_path = self._read_liquid(folder)
        for key in sorted(gts, key=_im_key(folder / "scene_gt.json")):
            if key not in cams:
                raise DatasetError(f"{folder / 'scene_camera.json'}: no entry for im_id {key} of scene_gt.json")
            yield self._frame(split, scene, folder, key, cams[key], gts[key], info.get(key, []), liquid, liquid_path, load_images, load_depth)

    def _read_info(self, path):
        try:
            return read_json(path, required=False) or {}
        except DatasetError as err:
            self.notes.append(f"{path}: ignored, unreadable ({str(err).split(': ', 1)[-1][:80]})")
            return {}

    def _read_liquid(self, folder):
        for rel in LIQUID_FILES:
            path = folder / rel
            if path.is_file():
                if rel != LIQUID_FILES[0]:
                    self.notes.append(f"{path}: liquid file read from its DTLD location under liquid_label/")
                return _as_object(read_json(path), path), path
        return {}, None

    def _frame(self, split, scene, folder, key, cam, gt_list, info_list, liquid, liquid_path, load_images, load_depth):
        im_id = int(key)
        src = f"{folder / 'scene_camera.json'} [{key}]"
        if not isinstance(cam, dict):
            raise DatasetError(f"{src}: must be an object, got {type(cam).__name__}")
        if not isinstance(gt_list, list):
            raise DatasetError(f"{folder / 'scene_gt.json'} [{key}]: must be a list of instances, got {type(gt_list).__name__}")
        rgb_path = _image_path(folder / "rgb", im_id)
        rgb = read_rgb(rgb_path) if load_images or "width" not in cam else None
        width = cam.get("width", rgb.shape[1] if rgb is not None else None)
        height = cam.get("height", rgb.shape[0] if rgb is not None else None)
        try:
            K = np.asarray(cam["cam_K"], dtype=np.float64).reshape(3, 3)
            camera = Camera(K, width, height, cam.get("dist"))
        except KeyError:
            raise DatasetError(f"{src}: `cam_K` is missing") from None
        except (GeolevelError, ValueError, TypeError) as err:
            raise DatasetError(f"{src}: invalid camera: {err}") from err
        if rgb is not None and rgb.shape[:2] != (camera.height, camera.width):
            raise DatasetError(f"{rgb_path}: image is {rgb.shape[1]}x{rgb.shape[0]}, scene_camera says {camera.width}x{camera.height}")
        camera_from_world = None
        if "cam_R_w2c" in cam:
            try:
                camera_from_world = as_rigid("cam_R_w2c/cam_t_w2c", pose_from_bop(cam["cam_R_w2c"], cam.get("cam_t_w2c", [0, 0, 0])))
            except (GeolevelError, ValueError) as err:
                raise DatasetError(f"{src}: {err}") from err
        depth = self._depth(folder, im_id, cam, src, camera) if load_depth else None
        known = {"cam_K", "depth_scale", "cam_R_w2c", "cam_t_w2c", "width", "height", "dist"}
        extra = {k: v for k, v in cam.items() if k not in known}
        instances = []
        liquid_list = liquid.get(key) if liquid else None
        if liquid_list is not None and not isinstance(liquid_list, list):
            raise DatasetError(f"{liquid_path} [{key}]: must be a list of instances, got {type(liquid_list).__name__}")
        if liquid_list is not None and len(liquid_list) != len(gt_list):
            raise DatasetError(f"{liquid_path} [{key}]: {len(liquid_list)} instances, scene_gt.json has {len(gt_list)}")
        for gt_idx, g in enumerate(gt_list):
            isrc = f"{folder / 'scene_gt.json'} [{key}][{gt_idx}]"
            instances.append(self._instance(gt_idx, g, isrc, camera_from_world, info_list, liquid_list, liquid_path, key))
        return Frame(split, scene, im_id, camera, rgb if load_images else None, depth, camera_from_world, tuple(instances), folder, extra)

    def _instance(self, gt_idx, g, src, camera_from_world, info_list, liquid_list, liquid_path, key):
        try:
            obj_id = _obj_id(g["obj_id"])
            camera_from_model = as_rigid("cam_R_m2c/cam_t_m2c", pose_from_bop(g["cam_R_m2c"], g["cam_t_m2c"]))
        except KeyError as err:
            raise DatasetError(f"{src}: field {err} is missing") from None
        except (GeolevelError, ValueError, TypeError) as err:
            raise DatasetError(f"{src}: {err}") from err
        if obj_id not in self.containers:
            raise DatasetError(f"{src}: obj_id {obj_id} is not described in {self.root / 'models' / 'containers.json'}")
        container = self.containers[obj_id]
        camera_from_container = camera_from_model @ container.model_from_container
        _check_camera_outside(container, camera_from_container, src)
        up = camera_from_world[:3, 2].copy() if camera_from_world is not None else camera_from_container[:3, 2].copy()
        truth = None
        if liquid_list is not None:
            lsrc = f"{liquid_path} [{key}][{gt_idx}]"
            try:
                truth = _truth(liquid_list[gt_idx], lsrc, obj_id)
            except DatasetError:
                raise
            except (TypeError, ValueError) as err:  # a field of the wrong type: "abc" for a number...
                raise DatasetError(f"{lsrc}: {err}") from err
            _check_height_in_cavity(truth.height, container, camera_from_container[:3, :3].T @ up, lsrc)
        info = info_list[gt_idx] if isinstance(info_list, list) and gt_idx < len(info_list) else {}
        return Instance(gt_idx, obj_id, container, camera_from_container, up, truth, info)

    def _depth(self, folder, im_id, cam, src, camera):
        path = _image_path(folder / "depth", im_id, required=False)
        if path is None:
            return None
        if "depth_scale" not in cam:
            raise DatasetError(f"{src}: `depth_scale` is missing but {path} exists")
        try:
            scale = float(cam["depth_scale"])
        except (TypeError, ValueError):
            raise DatasetError(f"{src}: `depth_scale` must be a number, got {cam['depth_scale']!r}") from None
        if not scale > 0:
            raise DatasetError(f"{src}: `depth_scale` must be > 0, got {scale}")
        raw = read_depth_raw(path).astype(np.float64)
        if raw.shape != (camera.height, camera.width):
            raise DatasetError(f"{path}: depth is {raw.shape[1]}x{raw.shape[0]}, scene_camera says {camera.width}x{camera.height}")
        if scale <= DEPTH_SCALE_M_MAX:
            note = f"{folder}: depth_scale {scale:g} read as metres per unit"
            if note not in self.notes:
                self.notes.append(note)
            return raw * scale
        return raw * scale / MM_PER_M


def _check_camera_outside(container, camera_from_container, src):
    """An error naming ``src`` when the pose puts the camera inside the container: ``cam_t_m2c`` in metres, not mm."""
    if container.holds_camera(camera_from_container):
        raise DatasetError(f"{src}: `cam_R_m2c/cam_t_m2c` puts the camera inside the container (its origin "
                           f"{np.linalg.norm(camera_from_container[:3, 3]) * MM_PER_M:.3g} mm away): `cam_t_m2c` is in mm, not metres")


def _check_height_in_cavity(height, container, up_in_container, src):
    """An error naming ``src`` when ``liquid_h`` is above the container's cavity along up (its extent along up, plus a slack).

    Not its brim (`Container.max_height`): a written dataset may hold liquid in a container posed upside down.
    """
    lo, hi = container.cavity.support(up_in_container)
    if height * MM_PER_M > (hi - lo) * MM_PER_M + LIQUID_ABOVE_TOP_MM:
        raise DatasetError(f"{src}: `liquid_h` {height * MM_PER_M:g} mm is above the top of the cavity of {container.name!r} "
                           f"({(hi - lo) * MM_PER_M:.1f} mm along up from its inner bottom): `liquid_h` is in mm")


def _obj_id(value, src=None) -> int:
    """An obj_id: an integer (a JSON 6.0 too), not a bool or 6.7; the error names ``src`` if given."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer)) or not math.isfinite(value) or float(value) != int(value):
        raise DatasetError((f"{src}: " if src else "") + f"`obj_id` must be an integer, got {value!r}")
    return int(value)


def _truth(entry, src, obj_id) -> LiquidTruth:
    if not isinstance(entry, dict):
        raise DatasetError(f"{src}: a liquid entry must be an object")
    if "liquid_h" not in entry:
        raise DatasetError(f"{src}: `liquid_h` is missing")
    if "obj_id" in entry and _obj_id(entry["obj_id"], src) != obj_id:
        raise DatasetError(f"{src}: obj_id {entry['obj_id']} differs from scene_gt.json's {obj_id}")
    h = entry["liquid_h"]
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h) or h < 0:
        raise DatasetError(f"{src}: `liquid_h` must be a finite height >= 0 mm, got {h!r}")
    label = parse_label(entry.get("liquid_label", {}), source=src)
    if "contact_line" in entry:
        cl = np.asarray(entry["contact_line"], dtype=np.float64)
        if cl.size == 0:
            cl = np.zeros((0, 2))
        if cl.ndim != 2 or cl.shape[1] != 2 or not np.all(np.isfinite(cl)):
            raise DatasetError(f"{src}: `contact_line` must be a list of finite [x, y] points")
    else:
        cl = contact_line_from_label(label)
    vol = entry.get("volume_ml")
    if vol is not None and (isinstance(vol, bool) or not isinstance(vol, (int, float)) or not math.isfinite(vol) or vol < 0):
        raise DatasetError(f"{src}: `volume_ml` must be a finite volume >= 0 mL, got {vol!r}")
    known = {"obj_id", "liquid_h", "liquid_label", "contact_line", "volume_ml", "liquid", "visible"}
    return LiquidTruth(
        height=float(h) / MM_PER_M,
        volume=None if vol is None else float(vol) / ML_PER_M3,
        label=label,
        contact_line=cl,
        liquid=entry.get("liquid"),
        visible=entry.get("visible"),
        extra={k: v for k, v in entry.items() if k not in known},
    )


def _as_object(data, path):
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: must be an object keyed by im_id, got {type(data).__name__}")
    return data


def _im_key(path):
    def key(k):
        try:
            return int(k)
        except ValueError:
            raise DatasetError(f"{path}: key {k!r} is not an im_id") from None

    return key


def _image_path(folder: Path, im_id: int, required: bool = True):
    for ext in (".png", ".jpg", ".jpeg", ".tif"):
        p = folder / f"{im_id:06d}{ext}"
        if p.is_file():
            return p
    if required:
        raise MissingFileError(f"{folder / f'{im_id:06d}'}.png, .jpg, .jpeg or .tif does not exist")
    return None
