"""Latency of the estimator on one core: per stage, per container, per image with 1, 4 and 8 containers, repeated reads.

Images and poses come from a rendered dataset (ground-truth poses); for the 4- and 8-container
figures, catalog containers are stood on the table of each image on a grid in front of the
camera (the image content then is whatever the table shows there: the work per container is
the same, the cost of occlusion handling grows with the count). Also prints ``import geolevel``
time and the peak memory, and writes all as JSON.

    python benchmarks/bench_latency.py data/fixtures --split val --json out/bench_latency.json
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import resource
import subprocess
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from geolevel import catalog  # noqa: E402
from geolevel.dataset import Dataset  # noqa: E402
from geolevel.estimate.api import estimate_levels, prepare_levels, read_level  # noqa: E402

cv2.setNumThreads(1)

#: The estimator's stages, by the function that does each (module, name).
STAGES = {
    "region (projection, occlusion)": ("regions.py", "region"),
    "evidence (rectify, gradients)": ("evidence.py", "evidence"),
    "project hypotheses": ("hypotheses.py", "project_curves"),
    "score edges along curves": ("hypotheses.py", "score_curves"),
    "own rim/bottom edges": ("regions.py", "structure_mask"),
    "liquid envelopes": ("hypotheses.py", "upper_envelopes"),
    "region split": ("hypotheses.py", "region_split_scores"),
    "background check": ("background.py", "background_check"),
    "outside continuation": ("hypotheses.py", "outside_response"),
    "Bezier RANSAC fit": ("api.py", "_bezier"),
    "seen line (refraction)": ("api.py", "_seen_line"),
    "outlines by depth": ("api.py", "outlines_by_depth"),
}


def import_time_s() -> float:
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import geolevel"], check=True)
        times.append(time.perf_counter() - t0)
    base = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        base.append(time.perf_counter() - t0)
    return float(np.median(times) - np.median(base))


def grid_placements(frame, n: int, pool):
    """``n`` catalog containers standing upright on the frame's table, in a grid facing the camera."""
    if frame.camera_from_world is None:
        return None
    world_from_camera = np.linalg.inv(frame.camera_from_world)
    eye = world_from_camera[:3, 3]
    centre = np.mean([(world_from_camera @ i.camera_from_container)[:2, 3] for i in frame.instances], axis=0)
    ahead = centre - eye[:2]
    ahead /= np.linalg.norm(ahead)
    side = np.array([-ahead[1], ahead[0]])
    cols = int(np.ceil(np.sqrt(n)))
    out = []
    for k in range(n):
        c = pool[k % len(pool)]
        r, q = divmod(k, cols)
        xy = centre + side * (q - (cols - 1) / 2) * 0.09 + ahead * (r - 0.5) * 0.09
        T = np.eye(4)
        T[:2, 3] = xy
        out.append((c, frame.camera_from_world @ T))
    return out


def run(frames_placements, repeat: int):
    """Median ms per image and per container over the images."""
    per_image, per_container = [], []
    for frame, placements in frames_placements:
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            estimate_levels(frame.rgb, frame.camera, placements, frame.instances[0].up_in_camera)
            best = min(best, time.perf_counter() - t0)
        per_image.append(best * 1e3)
        per_container.append(best * 1e3 / len(placements))
    return float(np.median(per_image)), float(np.median(per_container))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="val")
    p.add_argument("--limit", type=int, default=12, help="images to time (default 12)")
    p.add_argument("--repeat", type=int, default=3, help="runs per image; the fastest counts (default 3)")
    p.add_argument("--json", default="out/bench_latency.json")
    args = p.parse_args(argv)

    frames = [f for f in Dataset(args.dataset).frames(args.split) if f.instances][: args.limit]
    pool = [catalog.load(n) for n in ("beaker-250ml", "falcon-50ml-tube", "tumbler-cylinder", "t25-flask")]
    out = {"dataset": args.dataset, "images": len(frames), "cpu_threads": 1}
    gt = [(f, [(i.container, i.camera_from_container) for i in f.instances]) for f in frames]
    img_ms, cont_ms = run(gt, args.repeat)
    out["ground_truth_scenes"] = {"ms_per_image": round(img_ms, 1), "ms_per_container": round(cont_ms, 1),
                                  "containers": int(sum(len(p) for _, p in gt))}
    # A fixed camera over the same containers: the geometry prepared once, each frame only read.
    reads = []
    for frame, placements in gt:
        prepared = prepare_levels(frame.camera, placements, frame.instances[0].up_in_camera)
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            for p in prepared:
                read_level(frame.rgb, p)
            best = min(best, time.perf_counter() - t0)
        reads.append(best * 1e3 / len(placements))
    out["prepared_reads"] = {"ms_per_container": round(float(np.median(reads)), 1)}
    for n in (1, 4, 8):
        fp = [(f, grid_placements(f, n, pool)) for f in frames]
        fp = [(f, pl) for f, pl in fp if pl is not None]
        img_ms, cont_ms = run(fp, args.repeat)
        out[f"{n}_containers"] = {"ms_per_image": round(img_ms, 1), "ms_per_container": round(cont_ms, 1)}

    prof = cProfile.Profile()
    prof.enable()
    for frame, placements in gt:
        estimate_levels(frame.rgb, frame.camera, placements, frame.instances[0].up_in_camera)
    prof.disable()
    stats = pstats.Stats(prof).stats
    n_cont = max(1, sum(len(p) for _, p in gt))
    total = sum(v[3] for (file, _, name), v in stats.items() if file.endswith("api.py") and name == "estimate_levels")
    stages = {}
    for label, (file, func) in STAGES.items():
        cum = sum(v[3] for (f, _, name), v in stats.items() if f.endswith(os.sep + file) and name == func)
        stages[label] = round(cum * 1e3 / n_cont, 2)
    out["stages_ms_per_container"] = stages
    out["stages_total_ms_per_container"] = round(total * 1e3 / n_cont, 2)
    out["import_s"] = round(import_time_s(), 3)
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)

    print(f"{args.dataset} [{args.split}], {len(frames)} images, one thread, fastest of {args.repeat}")
    g = out["ground_truth_scenes"]
    print(f"  rendered scenes ({g['containers']} containers): {g['ms_per_image']} ms/image, {g['ms_per_container']} ms/container (median)")
    print(f"  rendered scenes, geometry prepared once (prepare_level), each frame read: "
          f"{out['prepared_reads']['ms_per_container']} ms/container (median)")
    for n in (1, 4, 8):
        r = out[f"{n}_containers"]
        print(f"  {n} container(s) per image: {r['ms_per_image']} ms/image, {r['ms_per_container']} ms/container (median)")
    print(f"  stages, ms per container (cumulative, profiled; total {out['stages_total_ms_per_container']}):")
    for k, v in stages.items():
        print(f"    {k:32s} {v:7.2f}")
    print(f"  import geolevel: {out['import_s'] * 1e3:.0f} ms; peak RSS {out['peak_rss_mb']} MB")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    print(f"written {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
