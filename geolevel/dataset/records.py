"""Typed records that a dataset yields: one `Frame` per image, one `Instance` per container.

All lengths are metres, all poses ``(4, 4)`` camera_from_X; file units (mm) stay in the readers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..container import Container
from ..errors import DatasetError


@dataclass(frozen=True)
class LiquidTruth:
    """Ground truth of one instance's liquid (``scene_gt_liquid.json``).

    Attributes
    ----------
    height : float
        ``liquid_h`` in metres: flat far-field level above the cavity's lowest point along up.
    volume : float or None
        ``volume_ml`` in m^3, if given.
    label : dict of str to (2,) float64 arrays
        DTLD ``liquid_label``: ``A..D`` corners (boxes) or ``"0".."15"`` (round), image pixels.
    contact_line : (N, 2) float64 array or None
        Front half of the interface, left to right, pixels: the geolevel field if present,
        else derived from ``label`` by the DTLD rule (`geolevel.dataset.dtld`).
    liquid : str or None
        Free text ("water", "phenol red medium").
    visible : bool or None
        Any part of the interface is visible.
    extra : dict
        Other fields of the entry, kept for writing back.
    """

    height: float
    volume: float | None = None
    label: dict = field(default_factory=dict)
    contact_line: np.ndarray | None = None
    liquid: str | None = None
    visible: bool | None = None
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Instance:
    """One container in one image.

    Attributes
    ----------
    gt_idx : int
        Index in ``scene_gt.json``'s list for the image.
    obj_id : int
    container : Container
    camera_from_container : (4, 4) float64 array
        Container frame (origin at the outer bottom centre) to camera, metres.
    up_in_camera : (3,) float64 array
        Unit up: world +z if the camera's extrinsics are known, else the container's own +z.
    truth : LiquidTruth or None
        None when the dataset has no liquid annotation for it.
    info : dict
        ``scene_gt_info.json`` entry (``bbox_obj``, ``bbox_visib``, ``visib_fract``...) or {}.
    """

    gt_idx: int
    obj_id: int
    container: Container
    camera_from_container: np.ndarray
    up_in_camera: np.ndarray
    truth: LiquidTruth | None = None
    info: dict = field(default_factory=dict)

    @property
    def up_in_container(self) -> np.ndarray:
        """Up expressed in the container frame."""
        return self.camera_from_container[:3, :3].T @ self.up_in_camera


@dataclass(frozen=True)
class Frame:
    """One image of a dataset with its camera and its container instances.

    Attributes
    ----------
    split, scene : str
        E.g. ``"test"``, ``"000001"``.
    im_id : int
    camera : Camera
    rgb : (H, W, 3) uint8 array or None
        None when iterated with ``load_images=False``.
    depth : (H, W) float64 array or None
        Depth along z in metres, 0 where there is no reading; None if absent or not loaded.
    camera_from_world : (4, 4) float64 array or None
        Extrinsics, when the dataset has them (world +z is up).
    instances : tuple of Instance
    root : Path
        Folder of the scene, for the masks (`mask_path`).
    extra : dict
        Other ``scene_camera.json`` fields, kept for writing back.
    """

    split: str
    scene: str
    im_id: int
    camera: Camera
    rgb: np.ndarray | None
    depth: np.ndarray | None
    camera_from_world: np.ndarray | None
    instances: tuple
    root: Path
    extra: dict = field(default_factory=dict)

    @property
    def up_in_camera(self) -> np.ndarray | None:
        """World up in the camera frame if the extrinsics are known, else None."""
        if self.camera_from_world is None:
            return None
        return self.camera_from_world[:3, 2].copy()

    def mask_path(self, kind: str, gt_idx: int) -> Path:
        """Path of ``mask``, ``mask_visib`` or ``mask_liquid_surface`` for an instance."""
        from ..validate import choice

        choice("kind", kind, ("mask", "mask_visib", "mask_liquid_surface"))
        return self.root / kind / f"{self.im_id:06d}_{gt_idx:06d}.png"

    def load_mask(self, kind: str, gt_idx: int) -> np.ndarray | None:
        """An instance mask as a bool ``(H, W)`` array, or None when the file does not exist."""
        from .files import read_mask

        path = self.mask_path(kind, gt_idx)
        if not path.is_file():
            return None
        mask = read_mask(path)
        if mask.shape != (self.camera.height, self.camera.width):
            raise DatasetError(f"{path}: the mask is {mask.shape[1]}x{mask.shape[0]}, the image {self.camera.width}x{self.camera.height}")
        return mask
