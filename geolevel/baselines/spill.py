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

import numpy as np

from ..errors import DatasetError
from ..jsonfile import read_json

#: SPILL's keypoint names, in its channel order.
NAMES = ("bottom_front", "top_front", "top_left", "top_right", "fluid_level")


def spill_fill_ratio(keypoints: dict) -> float | None:
    """SPILL's fill: the fluid keypoint's pixel distance from the bottom over the glass's, or None."""
    try:
        bf, tf, fl = (np.asarray(keypoints[k], dtype=np.float64) for k in ("bottom_front", "top_front", "fluid_level"))
    except (KeyError, TypeError, ValueError):
        return None
    span = float(np.linalg.norm(tf - bf))
    if not span > 0 or not np.all(np.isfinite(fl)):
        return None
    return float(np.linalg.norm(fl - bf) / span)


def read_spill_predictions(path, dataset, split: str) -> dict:
    """A prediction file as ``{(scene, im_id, gt_idx): (5, 2) keypoints, NaN where missing}``.

    Raises
    ------
    DatasetError
        Not a list of entries, a missing field, an unknown keypoint name, an instance that is not
        in the dataset split, an instance given twice: naming the entry.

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
        key = (str(e["scene"]), int(e["im_id"]), int(e["gt_idx"]))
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
                p = np.asarray(v, dtype=np.float64)
                if p.shape != (2,):
                    raise DatasetError(f"{path}: entry {n}: `{name}` must be [x, y], got {v!r}")
                pts[j] = p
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


def score_spill(dataset, split: str, predictions: dict) -> dict:
    """Keypoint errors, SPILL's pixel fill and the level from the fluid keypoint, over a split.

    Every annotated instance counts; one without a prediction is a miss (``missing``).

    Returns
    -------
    dict
        ``keypoint_px`` (median / p95 per name and overall), ``fill_ratio_abs_err`` (SPILL's
        pixel ratio against the true height fraction, median), ``height_abs_err_mm`` (median),
        ``mape`` (misses as 100 %), ``n``, ``missing``, ``not_applicable`` (instances that are not
        upright round containers, which SPILL's keypoints do not describe).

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

    errs, fill_err, h_err, rel, missing, n, other = [], [], [], [], 0, 0, 0
    for frame in dataset.frames(split, load_images=False):
        for inst in frame.instances:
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
    E = np.array(errs) if errs else np.zeros((0, 5))

    def stats(a):
        a = a[np.isfinite(a)]
        return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "n": int(a.size)} if a.size else {"n": 0}

    return {"n": n, "missing": missing, "not_applicable": other,
            "keypoint_px": {"all": stats(E.ravel()), **{name: stats(E[:, j]) for j, name in enumerate(NAMES)}},
            "fill_ratio_abs_err": stats(np.array(fill_err)), "height_abs_err_mm": stats(np.array(h_err)),
            "mape": float(np.mean(rel)) if rel else float("nan")}
