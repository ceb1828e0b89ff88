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

from ..errors import DatasetError, MissingFileError
from ..jsonfile import read_json
from ..metrics import keypoint_errors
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


def read_glasses_in_the_wild(root, split: str = "val") -> list[CocoGlass]:
    """All annotations of a split, keypoints mapped by name.

    Raises
    ------
    MissingFileError
        No ``<root>/<split>/images/annotations.json``.
    DatasetError
        A category without the five names, a keypoint list of the wrong length, an annotation
        of an unknown image; the message names the file.
    """
    path = Path(root) / split / "images" / "annotations.json"
    if not path.is_file():
        raise MissingFileError(f"{path} does not exist: Glasses-in-the-Wild keeps a split's COCO keypoints there")
    data = read_json(path, what="COCO keypoints")
    if not isinstance(data, dict) or not all(k in data for k in ("images", "annotations", "categories")):
        raise DatasetError(f"{path}: a COCO file needs `images`, `annotations` and `categories`")
    order = {}
    for cat in data["categories"]:
        names = [_canonical(n) for n in cat.get("keypoints", [])]
        missing = [n for n in KEYPOINT_NAMES if n not in names]
        if missing:
            raise DatasetError(f"{path}: category {cat.get('id')} lacks keypoints {missing}; it has {cat.get('keypoints')}")
        order[cat["id"]] = [names.index(n) for n in KEYPOINT_NAMES]
    images = {im["id"]: im for im in data["images"]}
    out = []
    for ann in data["annotations"]:
        src = f"{path}: annotation {ann.get('id')}"
        if ann.get("category_id") not in order:
            raise DatasetError(f"{src}: unknown category {ann.get('category_id')}")
        if ann.get("image_id") not in images:
            raise DatasetError(f"{src}: unknown image {ann.get('image_id')}")
        kp = np.asarray(ann.get("keypoints", []), dtype=np.float64)
        idx = order[ann["category_id"]]
        if kp.size % 3 or kp.size // 3 < max(idx) + 1:
            raise DatasetError(f"{src}: `keypoints` must be x, y, v triples for every named keypoint, got {kp.size} values")
        kp = kp.reshape(-1, 3)[idx]
        xy = np.where(kp[:, 2:3] > 0, kp[:, :2], np.nan)
        name = images[ann["image_id"]]["file_name"]
        out.append(CocoGlass(path.parent / name, name, xy, int(ann.get("id", -1))))
    return out


def score_keypoints(predicted, truth) -> dict:
    """Median and mean L2 error (px) over present keypoints, overall and per name.

    ``predicted`` and ``truth`` are sequences of ``(5, 2)`` arrays (NaN missing). A keypoint
    missing in the truth is skipped; one missing in the prediction counts as missed.

    Examples
    --------
    >>> t = [np.array([[0.0, 0], [1, 1], [2, 2], [3, 3], [np.nan, np.nan]])]
    >>> s = score_keypoints([t[0] + [3.0, 4.0]], t)
    >>> s["median_px"], s["missed"]
    (5.0, 0)
    """
    errs = {n: [] for n in KEYPOINT_NAMES}
    missed = 0
    for p, t in zip(predicted, truth):
        p, t = np.asarray(p, dtype=np.float64), np.asarray(t, dtype=np.float64)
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
