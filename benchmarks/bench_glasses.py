"""Unknown glassware on a rendered dataset: keypoints, size, fill (lifted, refined, image-only), volume, timings.

For every glass (a frustum/cylinder instance) of a split, the chain `estimate_glass` runs: the
classical keypoints in its ground-truth box (``bbox_obj``), the lifting on the support plane
(from the extrinsics, or fitted to the depth image with ``--plane depth``), the wall and bottom
thickness from the image (`geolevel.glasses.pipeline.measured_thickness`), then the level by
the contact-line estimator on the lifted glass when the lift is ok (the ``fluid_level``
keypoint becomes its front point). Each stage is timed separately on this process's core::

    python benchmarks/bench_glasses.py DATASET [--split test] [--plane extrinsics|depth] [--json OUT.json]

Prints medians:

- keypoint error (px) per name and overall, of the detector (``detector``) and of the chain's
  output (``final``: the lifted model's keypoints, the fluid one from the contact line; the
  detector's where the lift failed); glasses whose detector found nothing count as missing;
- radius and height errors (%), over the ok estimates;
- fill fraction (percentage points) and volume (%): of the chain (``final``, over the glasses it
  gives a level for; ``final_level`` counts the others and lists their true fills), of the
  lift's own keypoint-based level (``keypoints``), and of the contact line where it gave one;
- the image-only height fraction (`geolevel.glasses.image_fill`, cylinder assumption) against
  the true contact height over the outer height: with the detector's points, with the true
  fluid point on the detected geometry, and with all-true points (the construction's own
  error, split into tumblers and tapered glasses); SPILL's pixel ratio for comparison;
- the wall and the bottom thickness (off with ``--no-thickness``): how many were measured and
  the error (mm) of the measured and of the assumed ones;
- ms per glass for keypoints, lifting, the thicknesses and refinement, and the chain.

Datasets: ``render_glasses_dataset(out, n_images=12, seed=SEED)``
(`geolevel.synth.glassware`); dev seed 101, held-out seeds 202 and 303.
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
from geolevel.glasses.image_fill import height_fraction, image_height_fraction  # noqa: E402
from geolevel.glasses.keypoints import detect_keypoints  # noqa: E402
from geolevel.glasses.keypoints_gt import instance_keypoints  # noqa: E402
from geolevel.glasses.lifting import lift_glass  # noqa: E402
from geolevel.glasses.model import KEYPOINT_NAMES  # noqa: E402
from geolevel.glasses.pipeline import measured_thickness, refine_with_contact_line  # noqa: E402
from geolevel.metrics import keypoint_errors  # noqa: E402
from geolevel.pose import Plane  # noqa: E402
from geolevel.pose.plane import PlaneOptions, fit_plane_from_depth  # noqa: E402

#: Taper (degrees) up to which a glass counts as a tumbler (near-cylinder) in the image-only split.
TUMBLER_TAPER_DEG = 3.0


def _kp_err(pred, truth):
    return [float(e) for e in keypoint_errors(np.nan_to_num(pred, nan=1e6), truth)]


def _image_only(ev, gt_kp, vp_true):
    """Image-only height fractions: detected points; true fluid point on detected geometry; all true."""
    out = {"detected": image_height_fraction(ev)}
    if ev.has_keypoint[[0, 1, 2, 3]].all() and len(ev.side_points):
        kp = ev.keypoints.copy()
        kp[4] = gt_kp[4]
        from geolevel.glasses.evidence import GlassEvidence

        out["true_fluid"] = image_height_fraction(GlassEvidence(kp, side_points=ev.side_points))
    else:
        out["true_fluid"] = None
    out["all_true"] = height_fraction(gt_kp[[0, 4, 1]], vp_true)
    B, L, T = gt_kp[[0, 4, 1]]
    out["spill_pixel_ratio_true_points"] = float(np.linalg.norm(L - B) / np.linalg.norm(T - B))
    return out


def _fill_volume(row, est, tag, container, h_true):
    """Fill (pp) and volume (relative, mL) errors of one estimate into ``row`` under ``tag``."""
    if est.fill_fraction is None:
        return
    v_true = container.volume(h_true)
    row[f"fill_err_pp_{tag}"] = 100 * (est.fill_fraction - h_true / container.max_height())
    row[f"volume_err_{tag}"] = (est.volume - v_true) / v_true if v_true > 0 else None
    row[f"volume_err_ml_{tag}"] = (est.volume - v_true) * 1e6


def run(root, split, plane_source, thickness=True):
    ds = Dataset(root)
    rows = []
    for frame in ds.frames(split, load_depth=plane_source == "depth"):
        if plane_source == "depth":
            fit = fit_plane_from_depth(frame.depth, frame.camera, options=PlaneOptions(backend="numpy"), rng=0)
            plane = fit.plane if fit.ok else None
        else:
            plane = Plane.from_camera_from_world(frame.camera_from_world)
        for inst in frame.instances:
            c = inst.container
            if c.kind not in ("cylinder", "frustum"):
                continue
            gt_kp = instance_keypoints(frame.camera, inst)
            t0 = time.perf_counter()
            ev = detect_keypoints(frame.rgb, inst.info["bbox_obj"], axis_point=None if plane is None else frame.camera.K @ plane.normal)
            t1 = time.perf_counter()
            est = lift_glass(ev, frame.camera, plane) if plane is not None else None
            tb = time.perf_counter()
            if thickness and est is not None and est.ok:
                est = measured_thickness(frame.rgb, frame.camera, plane, ev, est)
            t2 = time.perf_counter()
            final = refine_with_contact_line(frame.rgb, frame.camera, plane, est) if est is not None and est.ok else est
            t3 = time.perf_counter()
            h_true = inst.truth.height
            men = float(inst.truth.extra.get("meniscus_mm", 0.0)) / 1e3 if h_true > 0 else 0.0
            z_true = min(c.cavity.z0 + h_true + men, c.cavity.z1)
            vp_true = frame.camera.K @ inst.camera_from_container[:3, 2]
            taper = float(c.spec.get("taper_deg", np.nan))
            row = {"scene": frame.scene, "im_id": frame.im_id, "gt_idx": inst.gt_idx, "glass": c.name, "taper_deg_true": taper,
                   "kp_err_px": _kp_err(ev.keypoints, gt_kp),
                   "kp_err_final_px": _kp_err(final.keypoints if final is not None and final.ok else ev.keypoints, gt_kp),
                   "kp_ms": (t1 - t0) * 1e3, "lift_ms": (tb - t1) * 1e3, "thickness_ms": (t2 - tb) * 1e3,
                   "refine_ms": (t3 - t2) * 1e3 if final is not None and final.ok else None,
                   "status": est.status if est else "no_plane", "true_fill": h_true / c.max_height(), "true_h_mm": h_true * 1e3,
                   "true_height_fraction": z_true / c.outer.z1, "image_only": _image_only(ev, gt_kp, vp_true)}
            if est is not None and est.ok:

                row.update({"radius_err": est.radius / c.outer.r1 - 1, "height_err": est.height / c.outer.z1 - 1,
                            # The rim radius and the fill fraction do not see a wrong taper; the
                            # base radius (and so the volume of a low fill) does.
                            "bottom_radius_err": est.bottom_radius / c.outer.r0 - 1,
                            "taper_err_deg": float(np.degrees(est.taper)) - taper,
                            "taper_deg": float(np.degrees(est.taper)), "taper_status": est.quantity_status["taper"],
                            "bottom_err_mm": (est.bottom - c.cavity.z0) * 1e3, "bottom_status": est.quantity_status["bottom"],
                            "wall_err_mm": (est.wall - c.wall_thickness) * 1e3, "wall_status": est.quantity_status["wall"],
                            "level_source": final.diagnostics.get("level_source"), "contact_line": final.diagnostics.get("contact_line")})
                _fill_volume(row, est, "keypoints", c, h_true)
                _fill_volume(row, final, "final", c, h_true)
                if final.diagnostics.get("level_source") == "contact_line":
                    _fill_volume(row, final, "contact_line", c, h_true)
            rows.append(row)
    return rows


def summarise(rows):
    def med(key, absolute=True, scale=1.0, sel=None):
        v = [r[key] for r in rows if r.get(key) is not None and (sel is None or sel(r))]
        return float(np.median(np.abs(v) if absolute else v) * scale) if v else None

    def kp_summary(key):
        kp = np.array([r[key] for r in rows]) if rows else np.zeros((0, 5))
        kp = np.where(kp > 1e5, np.nan, kp)
        per = {n: float(np.nanmedian(kp[:, i])) if len(kp) and np.isfinite(kp[:, i]).any() else None for i, n in enumerate(KEYPOINT_NAMES)}
        return {"median_px": float(np.nanmedian(kp)) if np.isfinite(kp).any() else None,
                "median_px_glass4": float(np.nanmedian(kp[:, :4])) if np.isfinite(kp[:, :4]).any() else None,
                "by_name": per, "glasses_missing_a_keypoint": int(np.isnan(kp).any(axis=1).sum()) if len(kp) else 0}

    def image_only(sel=None):
        out = {}
        for k in ("detected", "true_fluid", "all_true", "spill_pixel_ratio_true_points"):
            e = [100 * (r["image_only"][k] - r["true_height_fraction"]) for r in rows
                 if r["image_only"].get(k) is not None and (sel is None or sel(r))]
            out[k] = {"median_abs_pp": float(np.median(np.abs(e))) if e else None, "n": len(e)}
        return out

    statuses, sources = {}, {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        if r.get("level_source"):
            sources[r["level_source"]] = sources.get(r["level_source"], 0) + 1
    tumbler = lambda r: r["taper_deg_true"] <= TUMBLER_TAPER_DEG  # noqa: E731
    tapered = lambda r: r["taper_deg_true"] > TUMBLER_TAPER_DEG  # noqa: E731
    return {"glasses": len(rows), "statuses": statuses, "level_source": sources,
            "keypoints_detector": kp_summary("kp_err_px"), "keypoints_final": kp_summary("kp_err_final_px"),
            "radius_err_median_pct": med("radius_err", scale=100), "height_err_median_pct": med("height_err", scale=100),
            "bottom_radius_err_median_pct": med("bottom_radius_err", scale=100), "taper_err_median_deg": med("taper_err_deg"),
            "fill_err_median_pp": {t: med(f"fill_err_pp_{t}") for t in ("final", "keypoints", "contact_line")},
            "volume_err_median_pct": {t: med(f"volume_err_{t}", scale=100) for t in ("final", "keypoints", "contact_line")},
            "volume_err_median_ml_final": med("volume_err_ml_final"),
            # The final fill and volume medians are over the lifted glasses with a level; those
            # without one (no liquid line: empty, brimful, hidden) are counted here, not dropped.
            "final_level": {"lifted": sum(1 for r in rows if r.get("radius_err") is not None),
                            "with_level": sum(1 for r in rows if r.get("fill_err_pp_final") is not None),
                            "no_level_true_fills": [round(r["true_fill"], 2) for r in rows
                                                    if r.get("radius_err") is not None and r.get("fill_err_pp_final") is None]},
            "image_only_height_fraction": {"all": image_only(), "tumblers": image_only(tumbler), "tapered": image_only(tapered)},
            **{q: {"fitted": sum(1 for r in rows if r.get(f"{q}_status") == "fitted"),
                   "err_median_mm": {st: med(f"{q}_err_mm", sel=lambda r, st=st, q=q: r.get(f"{q}_status") == st) for st in ("fitted", "assumed")},
                   "err_median_mm_all": med(f"{q}_err_mm")} for q in ("wall", "bottom")},
            "ms_median": {"keypoints": med("kp_ms"), "lift": med("lift_ms"), "thickness": med("thickness_ms"), "refine": med("refine_ms"),
                          "chain": float(np.median([r["kp_ms"] + r["lift_ms"] + r["thickness_ms"] + (r["refine_ms"] or 0.0) for r in rows]))
                          if rows else None}}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--plane", default="extrinsics", choices=("extrinsics", "depth"))
    p.add_argument("--json", help="write per-glass rows and the summary here")
    p.add_argument("--no-thickness", action="store_true", help="keep the assumed wall and bottom (no `measured_thickness`)")
    args = p.parse_args(argv)
    rows = run(args.dataset, args.split, args.plane, thickness=not args.no_thickness)
    summary = summarise(rows)
    print(json.dumps(summary, indent=1))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
