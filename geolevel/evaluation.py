"""Run the estimator over a dataset and score it with the DTLD metrics and geolevel's errors.

Per-instance results follow the ``geolevel eval --json`` schema of the dataset format; a result
that is not "ok" counts as a miss in every metric (in MAPE as a predicted level of 0, an error
of 100 %), unless the "dtld" mode of the contact-line metric is asked for separately; another
system's line that gives no level (`score_lines`, "no_level") is still scored as a line.

A filled container whose contact line the ground truth marks as not visible anywhere (the
dataset format's ``visible``: hidden by other objects or outside the image) has no line to read:
it is not scored, by any system, and is counted in ``metrics["not_visible"]`` with how many
results gave a level for it anyway (`scored_records`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .estimate import EstimatorOptions, estimate_levels
from .metrics import abs_error_stats, cl_iou, contact_line_scores


@dataclass
class EvalRun:
    """Per-instance results (dataset-format schema, plus ground truth and timing) and metrics."""

    instances: list = field(default_factory=list)
    metrics: dict = field(default_factory=dict)


#: Where `evaluate` takes the containers' poses from.
POSE_SOURCES = ("gt", "estimated")


def evaluate(dataset, split: str, options: EstimatorOptions | None = None, *, progress=None, limit: int | None = None,
             workers: int = 1, pose: str = "gt") -> EvalRun:
    """Estimate every annotated instance of ``split`` and score it.

    ``pose="gt"`` uses the ground-truth poses. ``pose="estimated"`` runs the whole chain
    without them: the support plane from the depth image (`fit_plane_from_depth`), each
    container's ground-truth box (``bbox_obj``, standing in for a detector) and resting side
    (standing or lying, a detector's class) as the start, the model-based refinement on the
    plane (`geolevel.pose.chain`), and the level under the refined pose with the plane's
    normal as up. An instance without a pose is a miss with status ``"no_pose"`` and the reason.

    ``workers`` > 1 spreads the scenes over that many processes; the results are the same, in
    dataset order. ``limit`` (the first N images) needs ``workers == 1``.
    """
    from .dataset import Dataset
    from .errors import InputError
    from .validate import as_instance, as_int

    as_instance("dataset", dataset, Dataset, "geolevel Dataset (`Dataset(folder)`)")
    as_instance("split", split, str, "split name such as 'test'")
    workers = as_int("workers", workers, minimum=1)
    limit = None if limit is None else as_int("limit", limit, minimum=0)
    if pose not in POSE_SOURCES:
        raise InputError(f"`pose` must be one of {list(POSE_SOURCES)}, got {pose!r}")
    if limit is not None and workers > 1:
        raise InputError("`limit` works with workers=1 only")
    run = EvalRun()
    total = _preflight(dataset, split, limit)
    if workers == 1:
        for k, frame in enumerate(dataset.frames(split, load_depth=pose == "estimated")):
            if k >= total:
                break
            run.instances.extend(_frame_records(frame, options, pose))
            if progress is not None:
                progress(k + 1, total)
    else:
        import concurrent.futures as cf
        import multiprocessing as mp

        scenes = dataset.scenes(split)
        ctx = mp.get_context("spawn")  # a fresh interpreter: no forked OpenCV or BLAS threads
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_scene_records, str(dataset.root), split, sc, options, pose): sc for sc in scenes}
            by_scene = {}
            for k, fut in enumerate(cf.as_completed(futures)):
                by_scene[futures[fut]] = fut.result()
                if progress is not None:
                    progress(k + 1, len(scenes))
        for sc in scenes:
            run.instances.extend(by_scene[sc])
    run.metrics = summarize(run.instances)
    run.metrics["skipped_no_truth"] = _skipped(dataset, split, limit)
    return run


def _preflight(dataset, split, limit=None) -> int:
    """The number of images to run (the first ``limit``), after checking their files exist.

    Before any estimate, so that a run over a thousand instances does not stop at the last: a
    missing RGB image (`Dataset.frames` raises) or a missing visibility mask in a scene that has
    them is a `MissingFileError` naming the first.
    """
    n = 0
    for k, frame in enumerate(dataset.frames(split, load_images=False)):
        if limit is not None and k >= limit:
            break
        n += 1
        for inst in frame.instances:
            if inst.truth is not None:
                _check_visibility_mask(frame, inst.gt_idx)
    return n


def _check_visibility_mask(frame, gt_idx) -> None:
    """A `MissingFileError` when the scene has visibility masks but not this instance's: scoring it unmasked would change its CL-IoU silently."""
    path = frame.mask_path("mask_visib", gt_idx)
    if not path.is_file() and path.parent.is_dir():
        from .errors import MissingFileError

        raise MissingFileError(f"{path} does not exist (the scene's other instances have visibility masks)")


def _skipped(dataset, split, limit=None) -> dict:
    """The instances of ``split`` (its first ``limit`` images) without liquid ground truth: counted, never scored.

    An instance whose image has no entry in ``scene_gt_liquid.json`` (or a scene without that
    file) has no level to score against: the count and the first keys go into the metrics and
    the report, so that a truncated or mismatched ground-truth file shows.
    """
    keys = []
    for k, frame in enumerate(dataset.frames(split, load_images=False)):
        if limit is not None and k >= limit:
            break
        keys += [[frame.scene, frame.im_id, i.gt_idx] for i in frame.instances if i.truth is None]
    return {"n": len(keys), "first": keys[:5]}


def _frame_records(frame, options, pose="gt"):
    if pose == "estimated":
        return _estimated_pose_records(frame, options)
    pl = [(i.container, i.camera_from_container) for i in frame.instances]
    t0 = time.perf_counter()
    ests = estimate_levels(frame.rgb, frame.camera, pl, frame.up_in_camera, options)
    dt = (time.perf_counter() - t0) / max(1, len(pl))
    return [_record(frame, inst, est, dt) for inst, est in zip(frame.instances, ests) if inst.truth is not None]


def _estimated_pose_records(frame, options):
    """The whole chain on one frame: plane from depth, box starts, refinement, then the level."""
    from .estimate.result import NO_POSE, failure
    from .pose.chain import pose_errors, poses_from_boxes
    from .pose.plane import fit_plane_from_depth

    insts = list(frame.instances)
    t0 = time.perf_counter()
    if frame.depth is None:
        fits, why = None, "the frame has no depth image for the support plane"
    else:
        plane_fit = fit_plane_from_depth(frame.depth, frame.camera, rng=0)
        fits, why = None, f"no support plane: {plane_fit.reason}"
        if plane_fit.ok:
            plane = plane_fit.plane
            boxes = [i.info.get("bbox_obj") for i in insts]
            usable = [k for k, b in enumerate(boxes) if b is not None and b[2] > 0 and b[3] > 0]
            rests = ["lying" if (i.truth is not None and i.truth.extra.get("pose") == "lying") else "standing" for i in insts]
            got = poses_from_boxes(frame.rgb, frame.camera, [insts[k].container for k in usable], plane,
                                   [boxes[k] for k in usable], [rests[k] for k in usable])
            fits = [None] * len(insts)
            for k, f in zip(usable, got):
                fits[k] = f
    t_pose = (time.perf_counter() - t0) / max(1, len(insts))
    ests = [failure(NO_POSE, why) for _ in insts]
    dt = 0.0
    if fits is not None:
        ok = [k for k, f in enumerate(fits) if f is not None and f.ok]
        for k, f in enumerate(fits):
            if f is None:
                ests[k] = failure(NO_POSE, "no box to start from (the container is outside the image)")
            elif not f.ok:
                ests[k] = failure(NO_POSE, f"pose refinement: {f.status}: {f.reason}")
        if ok:
            t1 = time.perf_counter()
            got = estimate_levels(frame.rgb, frame.camera, [(insts[k].container, fits[k].camera_from_container) for k in ok],
                                  plane.normal, options)
            dt = (time.perf_counter() - t1) / len(ok)
            for k, e in zip(ok, got):
                ests[k] = e
    out = []
    for k, (inst, est) in enumerate(zip(insts, ests)):
        if inst.truth is None:
            continue
        rec = _record(frame, inst, est, dt)
        f = fits[k] if fits is not None else None
        rec["pose"] = {"source": "estimated", "status": "no_plane" if fits is None else ("no_box" if f is None else f.status),
                       "ms_per_container": t_pose * 1e3}
        if f is not None and f.ok:
            dtr, ang = pose_errors(f.camera_from_container, inst.camera_from_container, inst.container)
            rec["pose"].update({"translation_err_mm": dtr * 1e3, "rotation_err_deg": float(np.degrees(ang))})
        out.append(rec)
    return out


def _scene_records(root, split, scene, options, pose="gt"):
    from .dataset import Dataset

    out = []
    for frame in Dataset(root).frames(split, scene, load_depth=pose == "estimated"):
        out.extend(_frame_records(frame, options, pose))
    return out


def _record(frame, inst, est, dt):
    t = inst.truth
    _check_visibility_mask(frame, inst.gt_idx)
    visib = frame.load_mask("mask_visib", inst.gt_idx)
    gt_line = t.contact_line if t.contact_line is not None else np.zeros((0, 2))
    has_line = len(gt_line) >= 4 and t.height > 0
    iou = None
    if has_line and (est.ok or getattr(est, "predicted", False)):
        iou = cl_iou(est.contact_line, gt_line, (frame.camera.height, frame.camera.width), visib)
    scene_meta = frame.extra.get("geolevel_scene", {})
    return {
        "scene": frame.scene, "im_id": frame.im_id, "gt_idx": inst.gt_idx, "obj_id": inst.obj_id,
        "status": est.status, "reason": est.reason,
        "liquid_h_mm": None if est.height is None else est.height * 1e3,
        "volume_ml": est.volume_ml, "confidence": est.confidence,
        "contact_line": est.contact_line.tolist(), "bezier": None if est.bezier is None else est.bezier.tolist(),
        "liquid_h_bezier_mm": None if est.height_from_bezier is None else est.height_from_bezier * 1e3,
        "curve_agreement_px": est.curve_agreement_px,
        "gt": {"liquid_h_mm": t.height * 1e3, "volume_ml": None if t.volume is None else t.volume * 1e6,
               "container": inst.container.name, "liquid": t.liquid, "has_line": has_line,
               "visible": t.visible, "visib_fract": inst.info.get("visib_fract"),
               "elevation_deg": scene_meta.get("elevation_deg"), "lighting": scene_meta.get("lighting"),
               "pose": t.extra.get("pose"), "fill_fraction": t.extra.get("fill_fraction")},
        "cl_iou": iou, "ms_per_container": dt * 1e3, "diagnostics": est.diagnostics,
    }


def scored_records(records) -> list:
    """The records the metrics score: all but filled containers whose interface is marked not visible.

    Hidden means the ground truth has a contact line (``has_line``) and says that no point of it
    shows in the image (``visible`` False). A ``visible`` that is unknown (None: datasets that
    do not say) or False for want of a line (a renderer that draws none for a container filled
    to the brim) is scored: the level may well be seen.

    Examples
    --------
    >>> rows = [{"gt": {"liquid_h_mm": 20.0, "visible": False, "has_line": True}},
    ...         {"gt": {"liquid_h_mm": 20.0, "visible": None, "has_line": True}},
    ...         {"gt": {"liquid_h_mm": 20.0, "visible": False, "has_line": False}}]
    >>> len(scored_records(rows))
    2
    """
    return [r for r in records if not _hidden(r)]


def _hidden(record) -> bool:
    g = record["gt"]
    return g["liquid_h_mm"] > 0 and g.get("visible") is False and bool(g.get("has_line"))


def _not_visible(records) -> dict:
    """The filled instances not scored because their interface is hidden: count, levels given anyway, first keys."""
    hidden = [r for r in records if _hidden(r)]
    return {"n": len(hidden), "estimated": sum(r["status"] == "ok" for r in hidden), "statuses": _statuses(hidden),
            "first": [[r["scene"], r["im_id"], r["gt_idx"]] for r in hidden[:5]]}


def _statuses(records) -> dict:
    """Count per ``status`` of records (or of pose results), in first-seen order."""
    out = {}
    for r in records:
        out[r["status"]] = out.get(r["status"], 0) + 1
    return out


def summarize(records) -> dict:
    """Metrics of a list of per-instance records (see `evaluate`).

    Hidden interfaces (`scored_records`) are counted in ``not_visible`` with their statuses and
    left out of every other figure but ``instances`` (all records), the pose summary and the
    latency; ``statuses`` are those of the scored records.
    """
    hidden = _not_visible(records)
    ms = [r["ms_per_container"] for r in records]
    n_all, poses = len(records), _pose_summary(records)   # a pose is scored whether or not its line shows
    records = scored_records(records)
    statuses = _statuses(records)
    lines = [r for r in records if r["gt"]["has_line"]]
    # A line scored (an estimate, or another system's line even without a level) has its CL-IoU; None is a miss.
    ious = [r["cl_iou"] for r in lines]
    strict = contact_line_scores(ious, "strict")
    dtld = contact_line_scores(ious, "dtld")
    filled = [r for r in records if r["gt"]["liquid_h_mm"] > 0]
    ok = [r for r in filled if r["status"] == "ok"]
    err = abs_error_stats([r["liquid_h_mm"] for r in ok], [r["gt"]["liquid_h_mm"] for r in ok])
    mape_strict = float(np.mean([abs((r["liquid_h_mm"] or 0.0) - r["gt"]["liquid_h_mm"]) / r["gt"]["liquid_h_mm"]
                                 if r["status"] == "ok" else 1.0 for r in filled])) if filled else float("nan")
    mape_ok = float(np.mean([abs(r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]) / r["gt"]["liquid_h_mm"] for r in ok])) if ok else float("nan")
    vol = [(r["volume_ml"], r["gt"]["volume_ml"]) for r in ok if r["gt"]["volume_ml"]]
    vol_err = abs_error_stats([a for a, _ in vol], [b for _, b in vol])
    vol_pct = abs_error_stats([100 * a / b for a, b in vol], [100.0 for _ in vol])
    confident = [r for r in ok if r["confidence"] >= 0.5]
    worst_conf = max((abs(r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]) for r in confident), default=float("nan"))
    return {
        "instances": n_all, "filled": len(filled), "estimated": len(ok), "statuses": statuses, "not_visible": hidden,
        "height_abs_err_mm": err.__dict__, "mape": mape_strict, "mape_answered": mape_ok,
        "volume_abs_err_ml": vol_err.__dict__, "volume_abs_err_pct": vol_pct.__dict__,
        "confident_n": len(confident), "confident_max_err_mm": worst_conf,
        "cl": {"mean_iou": strict.mean_iou, "p50": strict.precision[0.5], "r50": strict.recall[0.5],
               "f1_50": strict.f1[0.5], "f1_75": strict.f1[0.75], "mf1": strict.mf1, "n": strict.n_instances},
        "cl_dtld_mode": {"mean_iou": dtld.mean_iou, "f1_50": dtld.f1[0.5], "mf1": dtld.mf1, "n": dtld.n_instances},
        "median_ms_per_container": float(np.median(ms)) if ms else float("nan"),
        **poses,
    }


def _pose_summary(records) -> dict:
    """Pose figures of an estimated-pose run (nothing for ground-truth poses)."""
    poses = [r["pose"] for r in records if "pose" in r]
    if not poses:
        return {}
    ok = [p for p in poses if p["status"] == "ok"]
    statuses = _statuses(poses)
    tr = [p["translation_err_mm"] for p in ok]
    rot = [p["rotation_err_deg"] for p in ok]
    return {"pose": {"n": len(poses), "ok": len(ok), "statuses": statuses,
                     "translation_err_mm": abs_error_stats(tr, [0.0] * len(tr)).__dict__,
                     "rotation_err_deg": abs_error_stats(rot, [0.0] * len(rot)).__dict__,
                     "median_ms_per_container": float(np.median([p["ms_per_container"] for p in poses]))}}


def score_lines(dataset, split: str, lines: dict, *, meniscus_top: bool = False) -> EvalRun:
    """Score another system's contact lines with the same code as the estimator.

    Parameters
    ----------
    lines : dict of (scene, im_id, gt_idx) to (N, 2) array or None
        Its lines in image pixels; None, ``[]``, fewer than 4 points or a missing key is an
        instance without a prediction, counted as a miss and reported in ``metrics["missing"]`` (hidden
        interfaces, which are not scored, are not counted there).
        A line that gives no level (status ``"no_level"``) is a prediction: its CL-IoU counts,
        its level is a miss. Keys of instances without liquid truth are counted as skipped.
    meniscus_top : bool
        The system's line is the top of the meniscus (subtract the wall's expected rise).

    Levels come from the lines and the ground-truth poses by the DTLD method (`level_from_line`).
    """
    from collections.abc import Mapping

    from .dataset import Dataset
    from .errors import DTypeError, GeolevelError
    from .estimate import level_from_line
    from .physics import meniscus_rise
    from .validate import as_instance, as_points

    as_instance("dataset", dataset, Dataset, "geolevel Dataset (`Dataset(folder)`)")
    as_instance("split", split, str, "split name such as 'test'")
    if not isinstance(lines, Mapping):
        raise DTypeError(f"`lines` must be a dict of (scene, im_id, gt_idx) to (N, 2) lines, got {type(lines).__name__}")
    known = set()
    run = EvalRun()
    missing = 0
    for frame in dataset.frames(split, load_images=False):
        for inst in frame.instances:
            key = (frame.scene, frame.im_id, inst.gt_idx)
            known.add(key)  # an instance without liquid truth is known, and counted as skipped
            if inst.truth is None:
                continue
            line = lines.get(key)
            if line is not None and np.size(line) == 0:
                line = None  # [] is "no detection" (TCLD's own value)
            if line is not None:
                line = as_points(f"lines[{key}]", line, 2, finite=False)
                line = line[np.all(np.isfinite(line), axis=1)]
            h, why = None, ""
            # A container posed so that it holds no liquid (upside down on a rack) has no level to read.
            if line is not None and len(line) >= 4 and inst.container.max_height(inst.up_in_container) > 0:
                lift = meniscus_rise(inst.container.material) if meniscus_top else 0.0
                try:
                    h = level_from_line(frame.camera, inst.camera_from_container, inst.container, line, frame.up_in_camera,
                                        meniscus=lift)
                except GeolevelError as err:  # a line far off the image: its rays do not reach the container
                    why = f"no level from the line: {err}"
                if h is None and not why:
                    why = "no level from the line: fewer than 4 of its rays meet the container's inner wall"
            est = _LineEstimate(line, h, inst.container.volume(h, inst.up_in_container) if h is not None else None, why)
            run.instances.append(_record(frame, inst, est, 0.0))
            if (line is None or len(line) < 4) and not _hidden(run.instances[-1]):
                missing += 1
    extra = sorted(set(lines) - known)
    if extra:
        from .errors import DatasetError

        raise DatasetError(f"{len(extra)} predicted instances are not in {dataset.root} [{split}]; first: {extra[0]}")
    run.metrics = summarize(run.instances)
    run.metrics["missing"] = missing
    run.metrics["skipped_no_truth"] = _skipped(dataset, split)
    return run


@dataclass(frozen=True)
class _LineEstimate:
    """A contact line and its DTLD-method level, shaped like a `LevelEstimate` for `_record`.

    A line of 4 points or more is a prediction: its CL-IoU counts (`predicted`) even when no
    level comes from it (status ``"no_level"``, a miss in the level's metrics only); without
    one the status is ``"no_prediction"``.
    """

    line: object
    height: float | None
    volume: float | None
    reason: str = ""

    @property
    def ok(self):
        return self.height is not None

    @property
    def predicted(self):
        return self.line is not None and len(self.line) >= 4

    @property
    def status(self):
        return "ok" if self.ok else ("no_level" if self.predicted else "no_prediction")

    confidence = 1.0
    bezier = None
    height_from_bezier = None
    curve_agreement_px = None
    diagnostics = {}

    @property
    def contact_line(self):
        return np.zeros((0, 2)) if self.line is None else np.asarray(self.line, dtype=np.float64)

    @property
    def volume_ml(self):
        return None if self.volume is None else self.volume * 1e6
