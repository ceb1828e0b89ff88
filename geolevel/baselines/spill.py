"""SPILL keypoint predictions, scored on a dataset's instances with the same code as geolevel.

A prediction file holds SPILL's five keypoints per instance, in image pixels (SPILL predicts
them in a 256x256 crop; un-cropping is the predicting side's job)::

    [{"scene": "000001", "im_id": 0, "gt_idx": 1,
      "keypoints": {"bottom_front": [x, y], "top_front": [x, y], "top_left": [x, y],
                    "top_right": [x, y], "fluid_level": [x, y] or null}}, ...]

Scored are the keypoint L2 errors against the keypoints of the ground-truth geometry
(`geolevel.glasses.keypoints_gt`), SPILL's fill as it reports it (the pixel ratio
``|fluid - bottom_front| / |top_front - bottom_front|``), and the level the fluid-level keypoint
gives under the ground-truth pose: its ray meets the inner wall, that point's height is the
level (the DTLD method with one point).

Examples
--------
>>> pred = {"bottom_front": [100, 400], "top_front": [100, 100], "fluid_level": [100, 250]}
>>> spill_fill_ratio(pred)
0.5
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import DatasetError, InputError, ShapeError
from ..jsonfile import read_json
from ..validate import as_array, as_instance, as_points

#: SPILL's keypoint names, in its channel order.
NAMES = ("bottom_front", "top_front", "top_left", "top_right", "fluid_level")


def spill_fill_ratio(keypoints: Mapping) -> float | None:
    """SPILL's fill: the fluid keypoint's pixel distance from the bottom over the glass's, or None.

    Parameters
    ----------
    keypoints : dict of name to [x, y]
        Image pixels; ``bottom_front``, ``top_front`` and ``fluid_level`` are read. A keypoint
        that is absent, None or NaN is missing.

    Returns
    -------
    float or None
        None when one of the three is missing or the glass has no height in the image.

    Raises
    ------
    DTypeError, ShapeError, InputError
        ``keypoints`` is not a dict, or a keypoint is not a point ``[x, y]`` or is infinite.

    Examples
    --------
    >>> spill_fill_ratio({"bottom_front": [0, 10], "top_front": [0, 0], "fluid_level": [0, 7.5]})
    0.25
    >>> spill_fill_ratio({"bottom_front": [0, 10], "top_front": [0, 0]}) is None
    True
    >>> spill_fill_ratio({"bottom_front": [0, 10], "top_front": [0, float("inf")], "fluid_level": [0, 7.5]})
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `keypoints['top_front']` must be finite (NaN or None: missing), got [0.0, inf]
    """
    as_instance("keypoints", keypoints, Mapping, "dict of keypoint name to [x, y]")
    pts = []
    for k in ("bottom_front", "top_front", "fluid_level"):
        v = keypoints.get(k)
        if v is None:
            pts.append(None)
            continue
        name = f"keypoints[{k!r}]"
        p = as_array(name, v, "an [x, y] point").astype(np.float64)
        if p.shape != (2,):
            raise ShapeError(f"`{name}` must be an [x, y] point, got shape {p.shape}")
        if np.any(np.isinf(p)):
            raise InputError(f"`{name}` must be finite (NaN or None: missing), got {p.tolist()}")
        pts.append(p if np.all(np.isfinite(p)) else None)
    if any(p is None for p in pts):
        return None
    bf, tf, fl = pts
    span = float(np.linalg.norm(tf - bf))
    if not span > 0:
        return None
    return float(np.linalg.norm(fl - bf) / span)


def _index(path, n, e, field):
    """The integer ``e[field]`` of entry ``n`` (a JSON integer: not a bool, not 0.7 nor "0")."""
    v = e[field]
    if isinstance(v, bool) or not isinstance(v, int):
        raise DatasetError(f"{path}: entry {n}: `{field}` must be an integer, got {type(v).__name__} {v!r}")
    return v


def _point(path, n, name, v):
    """A keypoint value of entry ``n`` as a finite ``(2,)`` array, or an error naming both."""
    ok = isinstance(v, list) and len(v) == 2 and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
    if not ok:
        raise DatasetError(f"{path}: entry {n}: `{name}` must be [x, y] (numbers) or null, got {v!r}")
    p = np.asarray(v, dtype=np.float64)
    if not np.all(np.isfinite(p)):
        raise DatasetError(f"{path}: entry {n}: `{name}` must be finite (null for a missing keypoint), got {v!r}")
    return p


def read_spill_predictions(path, dataset, split: str) -> dict:
    """A prediction file as ``{(scene, im_id, gt_idx): (5, 2) keypoints, NaN where missing}``.

    Raises
    ------
    DatasetError
        Not a list of entries, a missing field, an ``im_id`` or ``gt_idx`` that is not an integer,
        an unknown keypoint name, a keypoint that is not ``[x, y]`` of finite numbers or null, an
        instance that is not in the dataset split, an instance given twice: naming the entry.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from geolevel.dataset import Dataset
    >>> p = Path(tempfile.mkdtemp()) / "spill.json"
    >>> _ = p.write_text(json.dumps([{"scene": "000001", "im_id": 0, "gt_idx": 0, "keypoints": {"top_front": [1, 2]}}]))
    >>> read_spill_predictions(p, Dataset("data/calibration/beaker-250ml"), "val")[("000001", 0, 0)][1].tolist()
    [1.0, 2.0]
    """
    raw = read_json(path, what="SPILL prediction file")
    if not isinstance(raw, list):
        raise DatasetError(f"{path}: must be a list of {{scene, im_id, gt_idx, keypoints}} entries")
    known = {(f.scene, f.im_id, i.gt_idx) for f in dataset.frames(split, load_images=False) for i in f.instances}
    out = {}
    for n, e in enumerate(raw):
        if not isinstance(e, dict) or set(e) != {"scene", "im_id", "gt_idx", "keypoints"}:
            raise DatasetError(f"{path}: entry {n} must have exactly scene, im_id, gt_idx and keypoints")
        key = (str(e["scene"]), _index(path, n, e, "im_id"), _index(path, n, e, "gt_idx"))
        if key not in known:
            raise DatasetError(f"{path}: entry {n} {key} names no instance of {dataset.root} [{split}]")
        if key in out:
            raise DatasetError(f"{path}: entry {n} {key} is given twice")
        kp = e["keypoints"]
        bad = set(kp) - set(NAMES) if isinstance(kp, dict) else {"(not an object)"}
        if bad:
            raise DatasetError(f"{path}: entry {n}: unknown keypoints {sorted(bad)}; expected names among {list(NAMES)}")
        pts = np.full((5, 2), np.nan)
        for j, name in enumerate(NAMES):
            v = kp.get(name)
            if v is not None:
                pts[j] = _point(path, n, name, v)
        out[key] = pts
    return out


def level_from_fluid_keypoint(camera, camera_from_container, container, xy, up_in_camera=None) -> float | None:
    """Liquid height (m) where the fluid keypoint's ray enters the cavity; None when it misses the wall.

    Examples
    --------
    >>> from geolevel import Camera
    >>> from geolevel.container import cylinder
    >>> from geolevel.transforms import invert, look_at
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> T = invert(look_at([0, -0.4, 0.2], [0, 0, 0.05]))
    >>> front = c.contact_curve(0.04, n=64).points_in_container
    >>> p = front[np.argmin(front @ T[2, :3])]                  # the point nearest the camera
    >>> xy = cam.project((T[:3, :3] @ p + T[:3, 3])[None])[0]
    >>> round(level_from_fluid_keypoint(cam, T, c, xy) * 1e3, 3)
    40.0
    """
    from ..transforms import invert

    T = np.asarray(camera_from_container, dtype=np.float64)
    p = np.asarray(xy, dtype=np.float64).reshape(1, 2)
    if not np.all(np.isfinite(p)):
        return None
    up_c = T[:3, 2] if up_in_camera is None else np.asarray(up_in_camera, dtype=np.float64)
    up_in = T[:3, :3].T @ up_c
    Tinv = invert(T)
    ray = camera.rays(p) @ Tinv[:3, :3].T
    origin = Tinv[:3, 3][None]
    hits = container.intersect_inner(origin, ray)
    if not (hits.hit[0] and hits.t_near[0] > 0):
        return None
    h = float(container.heights_of(origin + hits.t_near[:, None] * ray, up_in)[0])
    return float(np.clip(h, 0.0, container.max_height(up_in)))


def _keypoints(key, pred) -> np.ndarray:
    """One prediction of `score_spill` as a ``(5, 2)`` float64 array, NaN (missing) but no infinity."""
    name = f"predictions[{key!r}]"
    p = as_points(name, pred, 2, finite=False)
    if p.shape != (len(NAMES), 2):
        raise ShapeError(f"`{name}` must be ({len(NAMES)}, 2) keypoints ({', '.join(NAMES)}), got shape {p.shape}")
    if np.any(np.isinf(p)):
        raise InputError(f"`{name}` must be finite or NaN (a missing keypoint), got {int(np.sum(np.isinf(p)))} infinite values")
    return p


def score_spill(dataset, split: str, predictions: dict) -> dict:
    """Keypoint errors, SPILL's pixel fill and the level from the fluid keypoint, over a split.

    Every annotated instance counts; one without a prediction (or with None) is a miss (``missing``).

    Parameters
    ----------
    predictions : dict of (scene, im_id, gt_idx) to (5, 2) float64 array or None
        Keypoints in image pixels in `NAMES` order, NaN where missing
        (`read_spill_predictions`).

    Returns
    -------
    dict
        ``keypoint_px`` (median / p95 per name and overall), ``fill_ratio_abs_err`` (SPILL's
        pixel ratio against the true height fraction, median), ``height_abs_err_mm`` (median),
        ``mape`` (misses as 100 %), ``n``, ``missing``, ``not_applicable`` (instances that are not
        upright round containers, which SPILL's keypoints do not describe).

    Raises
    ------
    DTypeError
        ``predictions`` is not a dict.
    ShapeError, InputError
        A prediction that is not ``(5, 2)`` or holds infinite values, naming its key.
    DatasetError
        Predicted instances that are not in the split, naming the first.

    Examples
    --------
    >>> from geolevel.dataset import Dataset
    >>> from geolevel.glasses.keypoints_gt import instance_keypoints
    >>> ds = Dataset("data/calibration/beaker-250ml")
    >>> f = next(iter(ds.frames("val", load_images=False)))
    >>> pred = {(f.scene, f.im_id, 0): instance_keypoints(f.camera, f.instances[0]) + [2.0, 0.0]}
    >>> s = score_spill(ds, "val", pred)
    >>> s["n"], s["missing"], round(s["keypoint_px"]["all"]["median"], 3)
    (12, 11, 2.0)
    """
    from ..glasses.keypoints_gt import instance_keypoints
    from ..metrics import keypoint_errors

    as_instance("predictions", predictions, Mapping, "dict of (scene, im_id, gt_idx) to (5, 2) keypoints")
    predictions = {key: None if pred is None else _keypoints(key, pred) for key, pred in predictions.items()}
    errs, fill_err, h_err, rel, missing, n, other = [], [], [], [], 0, 0, 0
    known = set()
    for frame in dataset.frames(split, load_images=False):
        for inst in frame.instances:
            known.add((frame.scene, frame.im_id, inst.gt_idx))
            t = inst.truth
            if t is None:
                continue
            if inst.container.kind not in ("cylinder", "frustum") or inst.up_in_container[2] < np.cos(np.radians(2.0)):
                other += 1           # SPILL's keypoints are defined for upright round glasses only
                continue
            n += 1
            pred = predictions.get((frame.scene, frame.im_id, inst.gt_idx))
            if pred is None:
                missing += 1
                if t.height > 0:
                    rel.append(1.0)
                continue
            gt = instance_keypoints(frame.camera, inst)
            errs.append(keypoint_errors(pred, gt))
            hmax = inst.container.max_height(inst.up_in_container)
            ratio = spill_fill_ratio(dict(zip(NAMES, pred.tolist())))
            if ratio is not None and hmax > 0:
                fill_err.append(abs(ratio - t.height / hmax))
            h = level_from_fluid_keypoint(frame.camera, inst.camera_from_container, inst.container, pred[4], inst.up_in_camera)
            if t.height > 0:
                if h is None:
                    rel.append(1.0)
                else:
                    h_err.append(abs(h - t.height) * 1e3)
                    rel.append(abs(h - t.height) / t.height)
    extra = sorted(set(predictions) - known, key=repr)
    if extra:
        raise DatasetError(f"{len(extra)} predicted instances are not in {dataset.root} [{split}]; first: {extra[0]}")
    E = np.array(errs) if errs else np.zeros((0, 5))

    def stats(a):
        a = a[np.isfinite(a)]
        return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "n": int(a.size)} if a.size else {"n": 0}

    return {"n": n, "missing": missing, "not_applicable": other,
            "keypoint_px": {"all": stats(E.ravel()), **{name: stats(E[:, j]) for j, name in enumerate(NAMES)}},
            "fill_ratio_abs_err": stats(np.array(fill_err)), "height_abs_err_mm": stats(np.array(h_err)),
            "mape": float(np.mean(rel)) if rel else float("nan")}
