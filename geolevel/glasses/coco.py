"""Glasses-in-the-Wild's COCO keypoints (``<split>/images/annotations.json``) and scoring on them.

Keypoints are mapped by name (the category's ``keypoints`` list), never by index: a file whose
names are ordered differently, or named with dashes (``top-left``), reads the same. Visibility
0 is a missing keypoint (NaN).

Examples
--------
>>> import json, os, tempfile
>>> root = tempfile.mkdtemp(); os.makedirs(f"{root}/val/images")
>>> cat = {"id": 1, "name": "glass", "keypoints": ["top-left", "top-right", "top-front", "bottom-front", "fluid-level"]}
>>> ann = {"id": 7, "image_id": 3, "category_id": 1, "keypoints": [10, 20, 2, 90, 20, 2, 50, 30, 2, 50, 200, 2, 0, 0, 0]}
>>> data = {"images": [{"id": 3, "file_name": "a.png", "width": 256, "height": 256}], "annotations": [ann], "categories": [cat]}
>>> with open(f"{root}/val/images/annotations.json", "w") as fh:
...     _ = fh.write(json.dumps(data))
>>> g = read_glasses_in_the_wild(root, "val")[0]
>>> g.file_name, g.keypoints[0].tolist(), bool(np.isnan(g.keypoints[4]).all())
('a.png', [50.0, 200.0], True)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DatasetError, InputError, MissingFileError, ShapeError
from ..jsonfile import read_json
from ..metrics import keypoint_errors
from ..validate import as_array
from .model import KEYPOINT_NAMES


@dataclass(frozen=True)
class CocoGlass:
    """One annotated glass: its image file and its five keypoints ``(5, 2)`` (`KEYPOINT_NAMES`, NaN missing)."""

    image_path: Path
    file_name: str
    keypoints: np.ndarray
    annotation_id: int


def _canonical(name: str) -> str:
    return str(name).strip().lower().replace("-", "_").replace(" ", "_")


def _is_id(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _entries(path: Path, data: dict, key: str) -> list:
    """``data[key]``, checked to be a list of JSON objects."""
    entries = data[key]
    if not isinstance(entries, list):
        raise DatasetError(f"{path}: `{key}` must be a list, got {type(entries).__name__}")
    for i, e in enumerate(entries):
        if not isinstance(e, dict):
            raise DatasetError(f"{path}: {key}[{i}] must be an object, got {type(e).__name__} {e!r}")
    return entries


def _unique_ids(path: Path, entries: list, key: str) -> None:
    seen = set()
    for i, e in enumerate(entries):
        if "id" not in e:
            raise DatasetError(f"{path}: {key}[{i}] lacks `id`")
        if not _is_id(e["id"]):
            raise DatasetError(f"{path}: {key}[{i}].id must be an integer, got {e['id']!r}")
        if e["id"] in seen:
            raise DatasetError(f"{path}: {key}[{i}] repeats id {e['id']}")
        seen.add(e["id"])


def read_glasses_in_the_wild(root, split: str = "val") -> list[CocoGlass]:
    """All annotations of a split, keypoints mapped by name.

    Raises
    ------
    MissingFileError
        No ``<root>/<split>/images/annotations.json``.
    DatasetError
        A malformed entry (a missing or mistyped field, an id that is not an integer or is
        repeated), a category without the five names or naming one twice, a keypoint list of the
        wrong length or with a labelled point that is not finite, an annotation of an unknown
        image or category; the message names the file, the entry and the field.

    Examples
    --------
    >>> import json, os, tempfile
    >>> root = tempfile.mkdtemp(); os.makedirs(f"{root}/val/images")
    >>> data = {"images": [{"id": 3}], "annotations": [], "categories": []}
    >>> with open(f"{root}/val/images/annotations.json", "w") as fh:
    ...     _ = fh.write(json.dumps(data))
    >>> read_glasses_in_the_wild(root, "val")   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.DatasetError: ...annotations.json: images[0] lacks `file_name`
    """
    path = Path(root) / split / "images" / "annotations.json"
    if not path.is_file():
        raise MissingFileError(f"{path} does not exist: Glasses-in-the-Wild keeps a split's COCO keypoints there")
    data = read_json(path, what="COCO keypoints")
    if not isinstance(data, dict) or not all(k in data for k in ("images", "annotations", "categories")):
        raise DatasetError(f"{path}: a COCO file needs `images`, `annotations` and `categories`")
    categories, images, annotations = (_entries(path, data, k) for k in ("categories", "images", "annotations"))
    _unique_ids(path, categories, "categories")
    _unique_ids(path, images, "images")
    order = {}
    for i, cat in enumerate(categories):
        raw = cat.get("keypoints", [])
        if not isinstance(raw, list) or not all(isinstance(n, str) for n in raw):
            raise DatasetError(f"{path}: categories[{i}].keypoints must be a list of names, got {raw!r}")
        names = [_canonical(n) for n in raw]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise DatasetError(f"{path}: categories[{i}] (id {cat['id']}) names keypoints {twice} more than once; it has {raw}")
        missing = [n for n in KEYPOINT_NAMES if n not in names]
        if missing:
            raise DatasetError(f"{path}: categories[{i}] (id {cat['id']}) lacks keypoints {missing}; it has {raw}")
        order[cat["id"]] = [names.index(n) for n in KEYPOINT_NAMES]
    for i, im in enumerate(images):
        if "file_name" not in im:
            raise DatasetError(f"{path}: images[{i}] lacks `file_name`")
        if not (isinstance(im["file_name"], str) and im["file_name"]):
            raise DatasetError(f"{path}: images[{i}].file_name must be a file name (a string), got {im['file_name']!r}")
    images = {im["id"]: im for im in images}
    out = []
    for i, ann in enumerate(annotations):
        src = f"{path}: annotations[{i}]" + (f" (id {ann['id']!r})" if "id" in ann else "")
        if "id" in ann and not _is_id(ann["id"]):
            raise DatasetError(f"{path}: annotations[{i}].id must be an integer, got {ann['id']!r}")
        if not _is_id(ann.get("category_id")) or ann["category_id"] not in order:
            raise DatasetError(f"{src}: unknown category {ann.get('category_id')!r}")
        if not _is_id(ann.get("image_id")) or ann["image_id"] not in images:
            raise DatasetError(f"{src}: unknown image {ann.get('image_id')!r}")
        raw = ann.get("keypoints", [])
        if not isinstance(raw, list):
            raise DatasetError(f"{src}: `keypoints` must be a flat list of x, y, v numbers, got {type(raw).__name__}")
        for k, v in enumerate(raw):
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                raise DatasetError(f"{src}: `keypoints` must be a flat list of x, y, v numbers, got {v!r} at {k}")
        kp = np.asarray(raw, dtype=np.float64)
        idx = order[ann["category_id"]]
        if kp.size % 3 or kp.size // 3 < max(idx) + 1:
            raise DatasetError(f"{src}: `keypoints` must be x, y, v triples for every named keypoint, got {kp.size} values")
        kp = kp.reshape(-1, 3)[idx]
        # A labelled point (v > 0) needs both coordinates; an unlabelled one's x, y are ignored.
        bad = ~np.isfinite(kp[:, 2]) | ((kp[:, 2] > 0) & ~np.isfinite(kp[:, :2]).all(axis=1))
        if bad.any():
            k = int(np.argmax(bad))
            raise DatasetError(f"{src}: `keypoints` of {KEYPOINT_NAMES[k]} must be finite where labelled (v > 0), "
                               f"got x, y, v = {kp[k].tolist()}")
        xy = np.where(kp[:, 2:3] > 0, kp[:, :2], np.nan)
        name = images[ann["image_id"]]["file_name"]
        out.append(CocoGlass(path.parent / name, name, xy, int(ann.get("id", -1))))
    return out


def _keypoints(name: str, value) -> np.ndarray:
    kp = as_array(name, value, "a (5, 2) float array").astype(np.float64)
    if kp.shape != (len(KEYPOINT_NAMES), 2):
        raise ShapeError(f"`{name}` must be a (5, 2) array (one row per KEYPOINT_NAMES), got {kp.shape}")
    return kp


def score_keypoints(predicted, truth) -> dict:
    """Median and mean L2 error (px) over present keypoints, overall and per name.

    ``predicted`` and ``truth`` are sequences of ``(5, 2)`` arrays (NaN missing), one pair per
    glass. A keypoint missing in the truth is skipped; one missing in the prediction counts as missed.

    Raises
    ------
    InputError
        ``predicted`` and ``truth`` have different lengths.
    ShapeError
        An entry is not a ``(5, 2)`` array.

    Examples
    --------
    >>> t = [np.array([[0.0, 0], [1, 1], [2, 2], [3, 3], [np.nan, np.nan]])]
    >>> s = score_keypoints([t[0] + [3.0, 4.0]], t)
    >>> s["median_px"], s["missed"]
    (5.0, 0)
    >>> score_keypoints([t[0][:4]], t)
    Traceback (most recent call last):
    ...
    geolevel.errors.ShapeError: `predicted[0]` must be a (5, 2) array (one row per KEYPOINT_NAMES), got (4, 2)
    """
    predicted, truth = list(predicted), list(truth)
    if len(predicted) != len(truth):
        raise InputError(f"`predicted` and `truth` must have the same length, got {len(predicted)} and {len(truth)}")
    errs = {n: [] for n in KEYPOINT_NAMES}
    missed = 0
    for k, (p, t) in enumerate(zip(predicted, truth)):
        p, t = _keypoints(f"predicted[{k}]", p), _keypoints(f"truth[{k}]", t)
        for i, n in enumerate(KEYPOINT_NAMES):
            if not np.all(np.isfinite(t[i])):
                continue
            if not np.all(np.isfinite(p[i])):
                missed += 1
                continue
            errs[n].append(float(keypoint_errors(p[i:i + 1], t[i:i + 1])[0]))
    allv = [e for v in errs.values() for e in v]
    return {"median_px": float(np.median(allv)) if allv else None, "mean_px": float(np.mean(allv)) if allv else None,
            "by_name": {n: (float(np.median(v)) if v else None) for n, v in errs.items()}, "missed": missed, "count": len(allv)}
