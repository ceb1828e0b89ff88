"""Unknown glassware on a rendered dataset: keypoint error, size, fill, volume and timings.

For every glass (a frustum/cylinder instance) of a split: the classical keypoints in its
ground-truth box (``bbox_obj``), lifted on the support plane (from the extrinsics, or fitted to
the depth image with ``--plane depth``), the level refined by the contact-line estimator on the
lifted glass (``*_refined``), then compared with the ground truth::

    python benchmarks/bench_glasses.py DATASET [--split test] [--plane extrinsics|depth] [--json OUT.json]

Prints medians: keypoint error (px, per keypoint and overall), radius and height errors (%),
fill fraction (percentage points), volume (%), ms per glass for the keypoints and the lifting.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from geolevel.dataset import Dataset  # noqa: E402
from geolevel.glasses.keypoints import detect_keypoints  # noqa: E402
from geolevel.glasses.keypoints_gt import instance_keypoints  # noqa: E402
from geolevel.glasses.lifting import lift_glass  # noqa: E402
from geolevel.glasses.model import KEYPOINT_NAMES  # noqa: E402
from geolevel.glasses.pipeline import refine_with_contact_line  # noqa: E402
from geolevel.metrics import keypoint_errors  # noqa: E402
from geolevel.pose import Plane  # noqa: E402
from geolevel.pose.plane import PlaneOptions, fit_plane_from_depth  # noqa: E402


def run(root, split, plane_source):
    ds = Dataset(root)
    rows = []
    for frame in ds.frames(split, load_depth=plane_source == "depth"):
        if plane_source == "depth":
            fit = fit_plane_from_depth(frame.depth, frame.camera, options=PlaneOptions(backend="numpy"), rng=0)
            plane = fit.plane if fit.ok else None
        else:
            plane = Plane.from_camera_from_world(frame.camera_from_world)
        for inst in frame.instances:
            if inst.container.kind not in ("cylinder", "frustum"):
                continue
            gt_kp = instance_keypoints(frame.camera, inst)
            t0 = time.perf_counter()
            ev = detect_keypoints(frame.rgb, inst.info["bbox_obj"])
            t1 = time.perf_counter()
            est = lift_glass(ev, frame.camera, plane) if plane is not None else None
            t2 = time.perf_counter()
            refined = refine_with_contact_line(frame.rgb, frame.camera, plane, est) if est is not None and est.ok else None
            t3 = time.perf_counter()
            c = inst.container
            h_true = inst.truth.height
            row = {"scene": frame.scene, "im_id": frame.im_id, "gt_idx": inst.gt_idx, "glass": c.name,
                   "kp_err_px": [float(e) for e in keypoint_errors(np.nan_to_num(ev.keypoints, nan=1e6), gt_kp)],
                   "kp_ms": (t1 - t0) * 1e3, "lift_ms": (t2 - t1) * 1e3, "refine_ms": (t3 - t2) * 1e3, "status": est.status if est else "no_plane",
                   "true_fill": h_true / c.max_height(), "true_h_mm": h_true * 1e3}
            if est is not None and est.ok:
                row.update({"radius_err": est.radius / c.outer.r1 - 1, "height_err": est.height / c.outer.z1 - 1,
                            "taper_deg": float(np.degrees(est.taper)), "true_taper_deg": float(c.spec.get("taper_deg", np.nan)),
                            "taper_status": est.quantity_status["taper"]})
                if est.fill_fraction is not None:
                    v_true = c.volume(h_true)
                    row.update({"fill_err_pp": 100 * (est.fill_fraction - h_true / c.max_height()),
                                "volume_err": (est.volume - v_true) / max(v_true, 1e-12) if v_true > 0 else None,
                                "volume_err_ml": (est.volume - v_true) * 1e6})
                if refined is not None and refined.diagnostics.get("level_source") == "contact_line":
                    v_true = c.volume(h_true)
                    row.update({"fill_err_pp_refined": 100 * (refined.fill_fraction - h_true / c.max_height()),
                                "volume_err_refined": (refined.volume - v_true) / v_true if v_true > 0 else None})
            rows.append(row)
    return rows


def summarise(rows):
    def med(key, absolute=True, scale=1.0):
        v = [r[key] for r in rows if r.get(key) is not None]
        return float(np.median(np.abs(v) if absolute else v) * scale) if v else None

    kp = np.array([r["kp_err_px"] for r in rows]) if rows else np.zeros((0, 5))
    kp = np.where(kp > 1e5, np.nan, kp)
    per = {n: float(np.nanmedian(kp[:, i])) if len(kp) and np.isfinite(kp[:, i]).any() else None for i, n in enumerate(KEYPOINT_NAMES)}
    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {"glasses": len(rows), "statuses": statuses,
            "keypoint_median_px": float(np.nanmedian(kp)) if np.isfinite(kp).any() else None,
            "keypoint_median_px_by_name": per,
            "keypoints_missing": int(np.isnan(kp).any(axis=1).sum()) if len(kp) else 0,
            "radius_err_median_pct": med("radius_err", scale=100), "height_err_median_pct": med("height_err", scale=100),
            "fill_err_median_pp": med("fill_err_pp"), "volume_err_median_pct": med("volume_err", scale=100),
            "volume_err_median_ml": med("volume_err_ml"),
            "fill_err_median_pp_refined": med("fill_err_pp_refined"), "volume_err_median_pct_refined": med("volume_err_refined", scale=100),
            "refine_ms_median": med("refine_ms"),
            "keypoints_ms_median": med("kp_ms"), "lift_ms_median": med("lift_ms"),
            "chain_ms_median": float(np.median([r["kp_ms"] + r["lift_ms"] for r in rows])) if rows else None}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--plane", default="extrinsics", choices=("extrinsics", "depth"))
    p.add_argument("--json", help="write per-glass rows and the summary here")
    args = p.parse_args(argv)
    rows = run(args.dataset, args.split, args.plane)
    summary = summarise(rows)
    print(json.dumps(summary, indent=1))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
