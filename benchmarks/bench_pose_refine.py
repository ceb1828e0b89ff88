"""Accuracy and speed of model-based pose refinement on a dataset, and the level error it causes.

For every instance the ground-truth pose is set on the support plane, perturbed (seeded:
+-15 mm in x and y, +-10 degrees of yaw by default) and refined from there with
`geolevel.pose.refine_poses`, all containers of an image together. Printed, per support plane
(the ground-truth extrinsics' table, and a RANSAC fit to the depth image):

- translation error (mm) of the container's centre, median and p95, and yaw error (degrees,
  modulo the outline's symmetry: 180 degrees for boxes; not for round upright containers,
  whose yaw is not identifiable), broken down by pose class: standing round, standing box,
  lying, tilted (a tilted container's tilt is taken from the ground truth: refinement keeps
  the rest orientation of its initial guess);
- the failures by status and reason;
- milliseconds per container on one core, wall and process CPU time (the machine may be shared:
  the fastest of ``--repeat`` runs of each image), evidence computation included (shared per image);
- the liquid level through `geolevel.estimate.estimate_levels` with the refined poses (a
  failed refinement is a miss) against the same with the ground-truth poses: median |error|
  (mm) and MAPE.

    python benchmarks/bench_pose_refine.py data/fixtures --split val --json out/pose_fixtures.json
    python benchmarks/bench_pose_refine.py data/heldout --split test --json out/pose_heldout.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

# One core, as on an embedded device: BLAS and OpenCV threads off before they load.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from geolevel.dataset import Dataset  # noqa: E402
from geolevel.estimate import estimate_levels  # noqa: E402
from geolevel.pose import Plane, RefineOptions, fit_plane_from_depth, pose_on_plane, refine_poses  # noqa: E402

cv2.setNumThreads(1)

CLASSES = ("standing round", "standing box", "lying", "tilted")


def pose_class(inst) -> str:
    """The instance's pose class from its ground truth (``pose`` field) and its container kind."""
    pose = inst.truth.extra.get("pose") if inst.truth is not None else None
    if pose == "lying":
        return "lying"
    if pose == "tilted":
        return "tilted"
    return "standing box" if inst.container.kind == "box" else "standing round"


def centre_in_camera(container, camera_from_container) -> np.ndarray:
    v, _ = container.outer_mesh(32)
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    return camera_from_container[:3, :3] @ c + camera_from_container[:3, 3]


def yaw_error_deg(est, gt, container) -> float:
    """|yaw difference| in degrees, modulo 180 for boxes (their outline repeats), else modulo 360."""
    period = np.pi if container.kind == "box" else 2 * np.pi
    d = (est - gt + period / 2) % period - period / 2
    return float(abs(np.degrees(d)))


def depth_plane(frame, seed):
    """RANSAC table from the whole depth image (no ground-truth masks: the fit must find the table itself)."""
    if frame.depth is None:
        return None, "no depth image"
    fit = fit_plane_from_depth(frame.depth, frame.camera, rng=seed)
    return (fit.plane, "") if fit.ok else (None, fit.reason)


def level_errors(frame, placements, up, insts):
    """|h error| (mm) and relative error per filled instance; None where there is no estimate."""
    out = {}
    ok_idx = [k for k, p in enumerate(placements) if p is not None]
    ests = estimate_levels(frame.rgb, frame.camera, [placements[k] for k in ok_idx], up) if ok_idx else []
    by_k = dict(zip(ok_idx, ests))
    for k, inst in enumerate(insts):
        if inst.truth is None or inst.truth.height <= 0:
            continue
        est = by_k.get(k)
        h = est.height if est is not None and est.ok else None
        out[k] = None if h is None else (abs(h - inst.truth.height) * 1e3, abs(h - inst.truth.height) / inst.truth.height)
    return out


def run(dataset, split, plane_kind, args, opt):
    rng = np.random.default_rng(args.seed)
    rows, failures, times, level_rows = [], {}, [], []
    n_frames = 0
    for frame in dataset.frames(split, load_depth=plane_kind == "depth"):
        if args.limit is not None and n_frames >= args.limit:
            break
        n_frames += 1
        insts = list(frame.instances)
        if plane_kind == "gt":
            plane = Plane.from_camera_from_world(frame.camera_from_world)
        else:
            plane, why = depth_plane(frame, args.seed)
            if plane is None:
                failures.setdefault("no_plane", []).extend([why] * len(insts))
                continue
        gts = [pose_on_plane(i.camera_from_container, plane, i.container) for i in insts]
        inits = []
        for g in gts:
            d = rng.uniform(-1, 1, 3) * np.array([args.shift_mm * 1e-3, args.shift_mm * 1e-3, np.radians(args.yaw_deg)])
            inits.append(g.with_params(g.x + d[0], g.y + d[1], g.yaw + d[2]))
        dt = dc = np.inf
        for _ in range(args.repeat):  # the same fit each time: the fastest run is the least disturbed one
            t0, c0 = time.perf_counter(), time.process_time()
            fits = refine_poses(frame.rgb, frame.camera, [i.container for i in insts], plane, inits, opt)
            dt = min(dt, (time.perf_counter() - t0) / max(1, len(insts)))
            dc = min(dc, (time.process_time() - c0) / max(1, len(insts)))
        times.extend([(dt * 1e3, dc * 1e3)] * len(insts))
        placements = []
        for inst, g, f in zip(insts, gts, fits):
            cls = pose_class(inst)
            row = {"scene": frame.scene, "im_id": frame.im_id, "gt_idx": inst.gt_idx, "container": inst.container.name,
                   "class": cls, "status": f.status, "reason": f.reason, "identifiable": list(f.identifiable),
                   "inlier_fraction": f.inlier_fraction, "support": f.support,
                   "position_std_mm": f.position_std * 1e3, "yaw_std_deg": float(np.degrees(f.yaw_std)), "residual_px": f.residual_px,
                   "iterations": f.iterations}
            if f.ok:
                e = np.linalg.norm(centre_in_camera(inst.container, f.camera_from_container)
                                   - centre_in_camera(inst.container, inst.camera_from_container))
                row["t_err_mm"] = float(e * 1e3)
                row["yaw_err_deg"] = yaw_error_deg(f.yaw, g.yaw, inst.container) if "yaw" in f.identifiable else None
                placements.append((inst.container, f.camera_from_container))
            else:
                failures.setdefault(f.status, []).append(f"{frame.scene}/{frame.im_id}/{inst.gt_idx} {inst.container.name}: {f.reason}")
                placements.append(None)
            rows.append(row)
        est = level_errors(frame, placements, plane.normal, insts)
        ref = level_errors(frame, [(i.container, i.camera_from_container) for i in insts], frame.up_in_camera, insts)
        for k in est:
            level_rows.append({"class": pose_class(insts[k]), "refined": est[k], "gt_pose": ref[k]})
    return summarize(rows, failures, times, level_rows)


def _stats(v):
    v = np.asarray([x for x in v if x is not None], dtype=np.float64)
    if len(v) == 0:
        return {"median": float("nan"), "p95": float("nan"), "n": 0}
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "n": int(len(v))}


def _level_stats(pairs):
    answered = [p for p in pairs if p is not None]
    return {"median_abs_mm": float(np.median([a for a, _ in answered])) if answered else float("nan"),
            "mape": float(np.mean([r if r is not None else 1.0 for r in [p[1] if p else None for p in pairs]])) if pairs else float("nan"),
            "mape_answered": float(np.mean([r for _, r in answered])) if answered else float("nan"),
            "answered": len(answered), "n": len(pairs)}


def summarize(rows, failures, times, level_rows):
    ok = [r for r in rows if r["status"] == "ok"]
    out = {"instances": len(rows), "ok": len(ok),
           "translation_mm": _stats([r["t_err_mm"] for r in ok]),
           "yaw_deg": _stats([r["yaw_err_deg"] for r in ok]),
           "by_class": {}, "failures": {k: {"n": len(v), "examples": v[:6]} for k, v in failures.items()},
           "ms_per_container": _stats([t for t, _ in times]), "cpu_ms_per_container": _stats([c for _, c in times]),
           "level_refined": _level_stats([r["refined"] for r in level_rows]),
           "level_gt_pose": _level_stats([r["gt_pose"] for r in level_rows]),
           "level_by_class": {}, "rows": rows}
    for cls in CLASSES:
        sel = [r for r in rows if r["class"] == cls]
        oks = [r for r in sel if r["status"] == "ok"]
        out["by_class"][cls] = {"n": len(sel), "ok": len(oks), "translation_mm": _stats([r["t_err_mm"] for r in oks]),
                                "yaw_deg": _stats([r["yaw_err_deg"] for r in oks])}
        lv = [r for r in level_rows if r["class"] == cls]
        out["level_by_class"][cls] = {"refined": _level_stats([r["refined"] for r in lv]), "gt_pose": _level_stats([r["gt_pose"] for r in lv])}
    return out


def report(name, s):
    t, y = s["translation_mm"], s["yaw_deg"]
    print(f"[{name}] {s['ok']}/{s['instances']} refined ok; translation mm median {t['median']:.2f} p95 {t['p95']:.2f}; "
          f"yaw deg median {y['median']:.2f} p95 {y['p95']:.2f} (n={y['n']}); "
          f"ms/container wall median {s['ms_per_container']['median']:.1f} p95 {s['ms_per_container']['p95']:.1f}, "
          f"CPU median {s['cpu_ms_per_container']['median']:.1f} p95 {s['cpu_ms_per_container']['p95']:.1f}")
    for cls, c in s["by_class"].items():
        print(f"    {cls:15s} {c['ok']:3d}/{c['n']:<3d} t median {c['translation_mm']['median']:6.2f} p95 {c['translation_mm']['p95']:6.2f} mm"
              f"   yaw median {c['yaw_deg']['median']:5.2f} p95 {c['yaw_deg']['p95']:5.2f} deg")
    for status, f in s["failures"].items():
        print(f"    failure {status}: {f['n']}")
        for ex in f["examples"][:3]:
            print(f"        {ex}")
    lr, lg = s["level_refined"], s["level_gt_pose"]
    print(f"    level, refined pose: median |h err| {lr['median_abs_mm']:.2f} mm, MAPE {lr['mape']:.3f} "
          f"({lr['mape_answered']:.3f} answered, {lr['answered']}/{lr['n']})")
    print(f"    level, GT pose:      median |h err| {lg['median_abs_mm']:.2f} mm, MAPE {lg['mape']:.3f} "
          f"({lg['mape_answered']:.3f} answered, {lg['answered']}/{lg['n']})")
    for cls, c in s["level_by_class"].items():
        print(f"        {cls:15s} refined {c['refined']['median_abs_mm']:.2f} mm / MAPE {c['refined']['mape']:.3f}   "
              f"GT pose {c['gt_pose']['median_abs_mm']:.2f} mm / MAPE {c['gt_pose']['mape']:.3f}  (n={c['refined']['n']})")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--json", help="write the figures (and per-instance rows) here")
    p.add_argument("--limit", type=int, help="only the first N images")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbations")
    p.add_argument("--shift-mm", type=float, default=15.0, help="perturbation of x and y, uniform in +-this (mm)")
    p.add_argument("--yaw-deg", type=float, default=10.0, help="perturbation of yaw, uniform in +-this (degrees)")
    p.add_argument("--repeat", type=int, default=3, help="time each image's refinement this often and keep the fastest run "
                   "(a shared machine's noise only ever adds time)")
    p.add_argument("--planes", default="gt,depth", help="comma-separated: gt (extrinsics), depth (RANSAC on the depth image)")
    args = p.parse_args(argv)

    ds = Dataset(args.dataset)
    opt = RefineOptions()
    out = {"dataset": str(args.dataset), "split": args.split, "seed": args.seed, "shift_mm": args.shift_mm, "yaw_deg": args.yaw_deg}
    for kind in args.planes.split(","):
        t0 = time.perf_counter()
        s = run(ds, args.split, kind, args, opt)
        s["wall_s"] = time.perf_counter() - t0
        report(f"{args.dataset} [{args.split}] plane={kind}", s)
        out[kind] = s
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
