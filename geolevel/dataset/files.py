"""File access of the dataset format: JSON and PNG readers and writers whose errors name the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import DatasetError, MissingFileError
from ..jsonfile import read_json as _read_json


def read_json(path, *, required: bool = True):
    """Parsed JSON of a dataset file; None if absent and not required (errors name the file)."""
    return _read_json(path, required=required)


def _make_parent(path: Path) -> None:
    """Create ``path``'s folder, or a `DatasetError` naming ``path`` and the OS's reason."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DatasetError(f"{path}: cannot create the folder {path.parent}: {err.strerror or err}") from err


def write_json(path, data) -> None:
    """Write JSON with full float precision, creating folders."""
    path = Path(path)
    _make_parent(path)
    path.write_text(json.dumps(data, indent=1) + "\n")


def read_rgb(path) -> np.ndarray:
    """An 8-bit image file as ``(H, W, 3)`` uint8 RGB."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"image {path} does not exist")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DatasetError(f"{path}: not a readable image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


#: JPEG quality of images written as .jpg (BOP's PBR renders use JPEG too).
JPEG_QUALITY = 95


def output_path(path) -> Path:
    """``path`` as a file to write: its folder created, an error naming it if it is a folder or a file is in the way.

    A folder that cannot be created (no permission, a read-only or virtual file system) is a
    `DatasetError` naming ``path`` and the OS's reason.

    Examples
    --------
    >>> import tempfile
    >>> output_path(tempfile.mkdtemp())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.DatasetError: ... is a folder: give a file path to write
    >>> output_path("/proc/no/such/folder/x.json")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.DatasetError: /proc/no/such/folder/x.json: cannot create the folder /proc/no/such/folder: ...
    """
    path = Path(path)
    if path.is_dir():
        raise DatasetError(f"{path} is a folder: give a file path to write")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise DatasetError(f"{path}: {parent} is a file, not a folder")
            break
    _make_parent(path)
    return path


def image_output_path(path) -> Path:
    """`output_path` for an image: also an error naming it if its extension has no image format.

    Commands check their image outputs with it before the work, not after it.

    Examples
    --------
    >>> import os, tempfile
    >>> image_output_path(os.path.join(tempfile.mkdtemp(), "overlay.txt"))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.DatasetError: .../overlay.txt: no image format for the extension '.txt'; use .png or .jpg
    """
    import cv2

    path = Path(path)
    if not cv2.haveImageWriter(str(path)):
        raise DatasetError(f"{path}: no image format for the extension {path.suffix!r}; use .png or .jpg")
    return output_path(path)


def write_rgb(path, rgb: np.ndarray) -> None:
    """Write an ``(H, W, 3)`` uint8 RGB image; PNG or JPEG by the file's extension."""
    import cv2

    path = image_output_path(path)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise DatasetError(f"{path}: rgb must be an (H, W, 3) uint8 array, got {rgb.dtype} {rgb.shape}")
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY] if path.suffix.lower() in (".jpg", ".jpeg") else []
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params):
        raise DatasetError(f"{path}: could not write image")


def read_depth_raw(path) -> np.ndarray:
    """A 16-bit depth PNG as ``(H, W)`` uint16, unscaled."""
    import cv2

    path = Path(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetError(f"{path}: not a readable depth image")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise DatasetError(f"{path}: depth must be a single-channel 16-bit PNG, got {img.dtype} {img.shape}")
    return img


def write_depth_raw(path, raw: np.ndarray) -> None:
    """Write an ``(H, W)`` uint16 depth PNG."""
    import cv2

    path = Path(path)
    _make_parent(path)
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise DatasetError(f"{path}: depth must be an (H, W) uint16 array, got {raw.dtype} {raw.shape}")
    cv2.imwrite(str(path), raw)


def read_mask(path) -> np.ndarray:
    """A mask PNG as ``(H, W)`` bool (True where the value is > 127)."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise DatasetError(f"{path}: not a readable mask image")
    return img > 127


def write_mask(path, mask: np.ndarray) -> None:
    """Write an ``(H, W)`` bool mask as a PNG of 0 and 255."""
    import cv2

    path = Path(path)
    _make_parent(path)
    cv2.imwrite(str(path), np.where(np.asarray(mask, dtype=bool), 255, 0).astype(np.uint8))
