"""geolevel next to the learned baseline (a CMU-Liquid-style ONNX segmenter), same instances, same metrics.

Both with ground-truth poses, on one core (onnxruntime, OpenCV and BLAS limited to 1 thread).
geolevel is scored by `evaluate`; the learned baseline's lines (`OnnxLiquidSegmenter`, see
`geolevel.baselines.learned`) by `score_lines`, which levels them by the DTLD method; its target
was the ground-truth contact line, which is the top of the meniscus, so the wall's expected
rise is taken off (``meniscus_top=True``) as for the ground-truth line in compare_baselines.py.
Latency: both systems run on each frame in turn, timed per frame (wall clock and this
thread's CPU time, which other processes on a shared machine do not inflate), divided by the
frame's containers. Rows "unseen" keep the instances whose lighting or background the
baseline's training data (its card, ``liquid_seg.json``) did not have.

    python benchmarks/compare_learned.py data/fixtures --split val
    python benchmarks/compare_learned.py data/heldout --split test --json out/compare_learned_heldout.json
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads its BLAS: one core

import argparse  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from geolevel.baselines.learned import OnnxLiquidSegmenter  # noqa: E402
from geolevel.dataset import Dataset  # noqa: E402
from geolevel.estimate import estimate_levels  # noqa: E402
from geolevel.evaluation import evaluate, score_lines, summarize  # noqa: E402

MODEL = Path(__file__).resolve().parents[1] / "baselines" / "learned" / "liquid_seg.onnx"


def trained_conditions(card) -> dict:
    """Lightings and backgrounds of the baseline's training data, read from its recipe."""
    recipe = card.get("data", {}).get("recipe", "")
    out = {}
    for key in ("lightings", "backgrounds"):
        m = re.search(rf"--{key}((?:\s+[a-z]+)+)", recipe)
        out[key] = set(m.group(1).split()) if m else set()
    return out


def run_both(ds, split, seg):
    """Per frame: geolevel then the segmenter, timed; the segmenter's lines; ms per container."""
    lines, times, conditions = {}, {"geolevel": [], "learned": []}, {}
    for frame in ds.frames(split):
        insts = list(frame.instances)
        if not insts:
            continue
        placements = [(i.container, i.camera_from_container) for i in insts]
        for name in ("geolevel", "learned"):
            t0, c0 = time.perf_counter(), time.thread_time()
            if name == "geolevel":
                estimate_levels(frame.rgb, frame.camera, placements, frame.up_in_camera)
            else:
                got = seg.lines(frame.rgb, frame.camera, placements)
            dt, dc = time.perf_counter() - t0, time.thread_time() - c0
            times[name].append((1e3 * dt / len(insts), 1e3 * dc / len(insts), len(insts)))
        meta = frame.extra.get("geolevel_scene", {})
        for inst, line in zip(insts, got):
            if inst.truth is not None:
                key = (frame.scene, frame.im_id, inst.gt_idx)
                lines[key] = line if len(line) >= 4 else None
                conditions[key] = (meta.get("lighting"), meta.get("background"))
    return lines, times, conditions


def latency(rows):
    wall = np.array([r[0] for r in rows])
    cpu = np.array([r[1] for r in rows])
    n = np.array([r[2] for r in rows])
    return {"median_wall_ms": float(np.median(wall)), "median_cpu_ms": float(np.median(cpu)),
            "mean_wall_ms": float(np.sum(wall * n) / n.sum()), "mean_cpu_ms": float(np.sum(cpu * n) / n.sum()),
            "frames": len(rows), "containers": int(n.sum())}


def row(name, m, lat=None):
    e, cl = m["height_abs_err_mm"], m["cl"]
    t = f" {lat['median_cpu_ms']:.1f} | {lat['median_wall_ms']:.1f} |" if lat else " | |"
    return (f"| {name} | {m['estimated']}/{m['filled']} | {e['median']:.2f} | {m['mape']:.3f} | {cl['mean_iou']:.3f} | "
            f"{cl['f1_50']:.3f} | {cl['mf1']:.3f} |{t}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--model", default=str(MODEL), help="the ONNX file (its card: the same name, .json)")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    ds = Dataset(args.dataset)
    card_path = Path(args.model).with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.is_file() else {}
    seg = OnnxLiquidSegmenter(args.model, threads=1, **({"margin": card["crop_margin"]} if "crop_margin" in card else {}))

    geo = evaluate(ds, args.split)
    lines, times, conditions = run_both(ds, args.split, seg)
    learned = score_lines(ds, args.split, lines, meniscus_top=True)
    lat = {k: latency(v) for k, v in times.items()}

    seen = trained_conditions(card)
    unseen_keys = {k for k, (light, bg) in conditions.items() if light not in seen["lightings"] or bg not in seen["backgrounds"]}

    def subset(run):
        return [r for r in run.instances if (r["scene"], r["im_id"], r["gt_idx"]) in unseen_keys]

    rows = [("geolevel", geo.metrics, lat["geolevel"]), (f"learned baseline ({Path(args.model).name})", learned.metrics, lat["learned"])]
    if unseen_keys and len(unseen_keys) < len(conditions):
        rows += [("geolevel, unseen lighting or background", summarize(subset(geo)), None),
                 ("learned, unseen lighting or background", summarize(subset(learned)), None)]
    print(f"{args.dataset} [{args.split}], ground-truth poses, one core; misses count in every metric; "
          f"{geo.metrics['not_visible']['n']} filled instances whose interface is hidden are not scored")
    print(f"baseline trained on lightings {sorted(seen['lightings'])}, backgrounds {sorted(seen['backgrounds'])}; "
          f"{len(unseen_keys)}/{len(conditions)} instances here have a lighting or background it did not see")
    print("| system | estimated | median abs err mm | MAPE | mean CL-IoU | F1@0.5 | mF1 | CPU ms/container | wall ms/container |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, m, t in rows:
        print(row(name, m, t))
    ratio = lat["learned"]["median_cpu_ms"] / lat["geolevel"]["median_cpu_ms"]
    print(f"per container (medians over frames), CPU time: learned {lat['learned']['median_cpu_ms']:.1f} ms, "
          f"geolevel {lat['geolevel']['median_cpu_ms']:.1f} ms: geolevel is {ratio:.2f}x the baseline's speed "
          f"(means: {lat['learned']['mean_cpu_ms']:.1f} vs {lat['geolevel']['mean_cpu_ms']:.1f} ms)")
    if args.json:
        out = {"dataset": args.dataset, "split": args.split, "model": args.model, "latency": lat,
               "geolevel": geo.metrics, "learned": learned.metrics,
               "unseen": {"n": len(unseen_keys), "geolevel": summarize(subset(geo)) if unseen_keys else None,
                          "learned": summarize(subset(learned)) if unseen_keys else None}}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
