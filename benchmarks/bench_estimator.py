"""Accuracy and speed of the level estimator on a dataset, with ground-truth poses.

Prints the figures the estimator issue names (height error median / p95, MAPE, contact-line
F1@0.5 and mF1, the worst error among confident estimates, latency per container on one core,
peak memory) and writes them as JSON. Figures for reports come from the held-out split only
(see data/README.md); the fixtures are for development.

    python benchmarks/bench_estimator.py data/fixtures --split val --json out/bench_fixtures.json
    python benchmarks/bench_estimator.py data/heldout --split test --json out/bench_heldout.json
    python benchmarks/bench_estimator.py data/heldout --split test --ablate --workers 2

``--ablate`` also runs the estimator with each part switched off in turn (the DTLD paper's
ablation table: colour rectification, sub-step refinement, refraction, meniscus, region split,
both halves, the container's own edges, the background check) and prints the same figures for
each (accuracy only: latency is timed on the full estimator).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

# One core, as on an embedded device: BLAS and OpenCV threads off before they load.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from geolevel.dataset import Dataset  # noqa: E402
from geolevel.estimate import EstimatorOptions  # noqa: E402
from geolevel.evaluation import evaluate, scored_records  # noqa: E402

cv2.setNumThreads(1)


def import_time_s() -> float:
    """Wall time of ``import geolevel`` in a fresh interpreter (median of 3)."""
    times = []
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", "import time; t = time.perf_counter(); import geolevel; "
                              "print(time.perf_counter() - t)"], capture_output=True, text=True, check=True)
        times.append(float(out.stdout.strip()))
    return float(np.median(times))


def breakdown(metrics_rows, key):
    """Median |height error| (mm) and count per value of a ground-truth field."""
    groups = {}
    for r in scored_records(metrics_rows):
        if r["status"] != "ok" or r["gt"]["liquid_h_mm"] <= 0:
            continue
        groups.setdefault(str(r["gt"].get(key)), []).append(abs(r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]))
    return {k: {"median_mm": float(np.median(v)), "n": len(v)} for k, v in sorted(groups.items())}


#: The estimator's parts, each as the options that switch it off.
ABLATIONS = {
    "colour rectification": {"rectify": False},
    "sub-step refinement": {"subpixel": False},
    "refraction": {"refraction": False},
    "meniscus": {"meniscus": False},
    "region split": {"region_weight": 0.0},
    "both halves": {"both_halves": False},
    "own rim/bottom edges ignored": {"structure_px": 0.0},
    "background check": {"background_px": 0},
}


def _row(m):
    e = m["height_abs_err_mm"]
    return {"median_mm": e["median"], "p95_mm": e["p95"], "mape": m["mape"], "f1_50": m["cl"]["f1_50"], "mf1": m["cl"]["mf1"],
            "estimated": m["estimated"], "confident_n": m["confident_n"], "confident_max_err_mm": m["confident_max_err_mm"]}


def ablation(args, full_metrics) -> dict:
    """Figures with each part of the estimator switched off, next to the full estimator's."""
    rows = {"full estimator": _row(full_metrics)}
    for label, change in ABLATIONS.items():
        if args.limit is not None:
            run = evaluate(Dataset(args.dataset), args.split, EstimatorOptions(**change), limit=args.limit)
        else:
            run = evaluate(Dataset(args.dataset), args.split, EstimatorOptions(**change), workers=args.workers)
        rows["without " + label] = _row(run.metrics)
    print(f"{'ablation':38s} {'median':>7s} {'p95':>6s} {'MAPE':>6s} {'F1@.5':>6s} {'mF1':>6s} {'est':>4s} {'conf':>4s} {'worst':>6s}")
    for label, r in rows.items():
        print(f"{label:38s} {r['median_mm']:7.2f} {r['p95_mm']:6.1f} {r['mape']:6.3f} {r['f1_50']:6.3f} {r['mf1']:6.3f} "
              f"{r['estimated']:4d} {r['confident_n']:4d} {r['confident_max_err_mm']:6.1f}")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--json", help="write the figures here")
    p.add_argument("--limit", type=int, help="only the first N images")
    p.add_argument("--ablate", action="store_true", help="also each part switched off in turn")
    p.add_argument("--workers", type=int, default=1, help="processes for the ablation runs (default 1)")
    args = p.parse_args(argv)

    t0 = time.perf_counter()
    run = evaluate(Dataset(args.dataset), args.split, EstimatorOptions(), limit=args.limit)
    wall = time.perf_counter() - t0
    m = run.metrics
    ms = np.array([r["ms_per_container"] for r in run.instances])
    out = {
        "dataset": str(args.dataset), "split": args.split, "metrics": m,
        "by_container": breakdown(run.instances, "container"), "by_liquid": breakdown(run.instances, "liquid"),
        "by_lighting": breakdown(run.instances, "lighting"),
        "latency_ms_per_container": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95))},
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "import_geolevel_s": import_time_s(), "wall_s": wall,
    }
    e = m["height_abs_err_mm"]
    print(f"{args.dataset} [{args.split}]: {m['instances']} instances, {m['filled']} filled and scored, {m['estimated']} estimated, "
          f"{m['not_visible']['n']} filled with a hidden interface (not scored), statuses {m['statuses']}")
    print(f"height |error| mm: median {e['median']:.2f}  p95 {e['p95']:.2f}  max {e['max']:.2f}  (n={e['n']})")
    print(f"MAPE {m['mape']:.3f} (misses count 100 %), {m['mape_answered']:.3f} over answered")
    print(f"contact line: F1@0.5 {m['cl']['f1_50']:.3f}  F1@0.75 {m['cl']['f1_75']:.3f}  mF1 {m['cl']['mf1']:.3f}  "
          f"mean CL-IoU {m['cl']['mean_iou']:.3f}  (dtld mode F1@0.5 {m['cl_dtld_mode']['f1_50']:.3f})")
    print(f"confidence >= 0.5: {m['confident_n']} estimates, worst |error| {m['confident_max_err_mm']:.2f} mm")
    print(f"latency per container (one core): median {out['latency_ms_per_container']['median']:.1f} ms, "
          f"p95 {out['latency_ms_per_container']['p95']:.1f} ms; peak RSS {out['peak_rss_mb']:.0f} MB; "
          f"import geolevel {out['import_geolevel_s'] * 1e3:.0f} ms")
    for key in ("by_container", "by_liquid", "by_lighting"):
        print(key + ": " + ", ".join(f"{k} {v['median_mm']:.2f} mm (n={v['n']})" for k, v in out[key].items()))
    if args.ablate:
        out["ablation"] = ablation(args, m)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
