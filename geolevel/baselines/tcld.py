"""TCLD prediction files: ``{"<path of the mask_visib png>": [[[x, y] x 50]]}`` in 512-crop pixels.

TCLD crops each instance by its box ``[x, y, w, h]``, scales the long side to 512 and pads at the
bottom/right; a predicted point ``p`` goes back to the image as ``p / (512 / max(w, h)) + (x, y)``
(as its code does). A value holds one curve (TCLD predicts one Bezier per instance); an empty
list means no detection.

Examples
--------
>>> uncrop(np.array([[256.0, 128.0]]), [100, 50, 200, 100]).tolist()
[[200.0, 100.0]]
"""

from __future__ import annotations

import re
from pathlib import PurePosixPath

import numpy as np

from ..errors import DatasetError, InputError, ShapeError
from ..jsonfile import read_json
from ..validate import as_array, as_matrix

#: TCLD's crop size (px).
CROP = 512

#: How far (crop px) a predicted point may lie outside ``[0, CROP]``: a whole crop. Nothing bounds
#: a regressed Bezier to the crop, and the box is a detector's or the ground truth's (a line of
#: the fixtures lies 3.5 crop px outside its box; a small box makes each image pixel 6 crop px):
#: CL-IoU scores what is outside anyway. What this catches is another frame: image pixels or
#: another crop size put points thousands of pixels out.
CROP_SLACK_PX = float(CROP)

# Anchored at a path separator: "1000001/mask_visib/..." is no scene 000001.
_MASK_NAME = re.compile(r"(?:^|/)(?P<scene>\d{6})/mask_visib/(?P<im>\d{6})_(?P<gt>\d{6})\.png$")


def _outside_crop(p) -> str | None:
    """Why the ``(N, 2)`` crop points ``p`` are not in the crop, or None if they are."""
    lo, hi = -CROP_SLACK_PX, CROP + CROP_SLACK_PX
    out = np.any((p < lo) | (p > hi), axis=1)
    if not out.any():
        return None
    first = p[np.argmax(out)].tolist()
    return (f"must lie in the {CROP}x{CROP} crop ([0, {CROP}] +- {CROP_SLACK_PX:g} px), "
            f"got {int(out.sum())} of {len(p)} points outside, first {first}")


def uncrop(points_in_crop, box) -> np.ndarray:
    """512-crop pixels to full-image pixels for an instance box ``[x, y, w, h]``.

    Parameters
    ----------
    points_in_crop : (N, 2) float64 array
        Points in crop pixels, within ``[0, CROP]`` (+- `CROP_SLACK_PX`); a flat
        ``[x, y, x, y, ...]`` is read as pairs.
    box : (4,) sequence
        The instance box ``[x, y, w, h]`` in image pixels (BOP's ``bbox_obj``), finite, w, h > 0.

    Returns
    -------
    (N, 2) float64 array
        The points in image pixels.

    Raises
    ------
    ShapeError
        ``box`` is not 4 numbers, or ``points_in_crop`` holds an odd number of values.
    InputError
        A non-finite value, w or h <= 0 (a `DatasetError`), or a point outside the crop.

    Examples
    --------
    >>> uncrop([[0.0, 512.0]], [10, 20, 64, 32]).tolist()
    [[10.0, 84.0]]
    >>> uncrop([[5000.0, 0.0]], [10, 20, 64, 32])
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `points_in_crop` must lie in the 512x512 crop ([0, 512] +- 512 px), got 1 of 1 points outside, first [5000.0, 0.0]
    """
    x, y, w, h = (float(v) for v in as_matrix("box", box, (4,)))
    if not (w > 0 and h > 0):
        raise DatasetError(f"instance box must have w, h > 0, got {list(box)}")
    p = as_array("points_in_crop", points_in_crop, "an (N, 2) array of crop pixels").astype(np.float64)
    if p.size % 2:
        raise ShapeError(f"`points_in_crop` must be an (N, 2) array, got shape {p.shape}")
    p = p.reshape(-1, 2)
    if not np.all(np.isfinite(p)):
        raise InputError(f"`points_in_crop` must be finite, got {int(np.sum(~np.isfinite(p)))} non-finite values")
    why = _outside_crop(p)
    if why:
        raise InputError(f"`points_in_crop` {why}")
    return p / (CROP / max(w, h)) + [x, y]


def _curve(path, key, value):
    """The ``(N, 2)`` crop points of one file value, None for an empty list (no detection)."""
    where = f"{path}: key {key!r}"
    if not isinstance(value, list):
        raise DatasetError(f"{where}: value must be a list holding one curve [[x, y], ...] (or empty: no detection), "
                           f"got {type(value).__name__} {value!r}")
    if not value:
        return None
    if len(value) != 1:
        raise DatasetError(f"{where}: value holds {len(value)} curves; TCLD predicts one per instance")
    try:
        pts = np.asarray(value[0])
    except ValueError:                # ragged
        pts = np.asarray(value[0], dtype=object)
    if pts.dtype.kind not in "iuf" or pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        got = f"shape {pts.shape}" if pts.dtype.kind in "iuf" and (pts.ndim != 2 or pts.shape[1] != 2) \
            else "non-finite values" if pts.dtype.kind in "iuf" else f"{value[0]!r}"[:80]
        raise DatasetError(f"{where}: points must be [[x, y], ...] of finite numbers, got {got}")
    pts = pts.astype(np.float64)
    why = _outside_crop(pts)
    if why:
        raise DatasetError(f"{where}: points {why}")
    return pts


def read_predictions(path, dataset, split: str, box_field: str = "bbox_obj") -> dict:
    """A TCLD prediction file as ``{(scene, im_id, gt_idx): (N, 2) line in image pixels or None}``.

    Keys are read with ``/`` or ``\\`` separators; a key naming its split (``.../val/SCENE/...``)
    must name ``split``. A key under another dataset's root is not told apart from this one's.

    Raises
    ------
    DatasetError
        A key that is not a ``mask_visib`` path of this dataset and split, an instance that does
        not exist or is given twice (by two keys, or one key repeated), an instance without
        ``box_field`` in ``scene_gt_info.json``, a value that is not one curve of finite
        ``[x, y]`` points inside the crop (`CROP_SLACK_PX`): naming the file and key.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from geolevel.dataset import Dataset
    >>> p = Path(tempfile.mkdtemp()) / "tcld.json"
    >>> _ = p.write_text(json.dumps({"val/000001/mask_visib/000000_000000.png": []}))
    >>> read_predictions(p, Dataset("data/calibration/beaker-250ml"), "val")
    {('000001', 0, 0): None}
    """
    raw = read_json(path, what="TCLD prediction file", unique_keys=True)
    if not isinstance(raw, dict):
        raise DatasetError(f"{path}: must be an object keyed by mask paths")
    boxes = {}
    for frame in dataset.frames(split, load_images=False):
        for inst in frame.instances:
            boxes[(frame.scene, frame.im_id, inst.gt_idx)] = inst.info.get(box_field)
    out, seen = {}, {}
    for key, value in raw.items():
        norm = str(key).replace("\\", "/")
        m = _MASK_NAME.search(norm)
        if m is None:
            raise DatasetError(f"{path}: key {key!r} is not a .../SCENE/mask_visib/IMID_GTIDX.png path")
        parents = PurePosixPath(norm).parents
        split_dir = parents[2].name if len(parents) > 2 else ""
        if split_dir and split_dir != split:
            raise DatasetError(f"{path}: key {key!r} is from split {split_dir!r}, not {split!r}")
        k = (m["scene"], int(m["im"]), int(m["gt"]))
        if k not in boxes:
            raise DatasetError(f"{path}: key {key!r} names no instance of {dataset.root} [{split}]")
        if k in seen:
            raise DatasetError(f"{path}: keys {seen[k]!r} and {key!r} both name instance {k}")
        seen[k] = key
        pts = _curve(path, key, value)
        if pts is None:
            out[k] = None
            continue
        box = boxes[k]
        if box is None:
            raise DatasetError(f"{path}: instance {k} has no `{box_field}` in scene_gt_info.json to un-crop with")
        out[k] = uncrop(pts, box)
    return out
