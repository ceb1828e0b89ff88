"""Fill calibration on rendered images: a deliberately wrong entry, calibrated on a few images.

The images show a container whose true geometry is the dataset's; the entry handed to the
calibration is that geometry with offsets added (``--perturb``). Calibrate on ``--calibrate-on``
images of the first scene (volumes spread over the series), then measure the volume error
with the wrong and the calibrated entry on every other image, through the estimator.

    geolevel synth --out out/fillcal_beaker --split val --scenes 2 --seed 71 --size 640x480 --spp 32 \\
        --containers beaker-250ml --fill-ml 30 60 100 140 180 220
    python benchmarks/bench_fill_calibration.py out/fillcal_beaker --split val --container beaker-250ml \\
        --perturb bottom=3 wall=1.5 --json out/bench_fill_beaker.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from geolevel import catalog
from geolevel.calibrate.fill import FillCalibrationOptions, calibrate_fill
from geolevel.calibrate.fill_inputs import images_from_dataset
from geolevel.container.spec import from_spec
from geolevel.conventions import ML_PER_M3
from geolevel.dataset import Dataset
from geolevel.estimate.api import estimate_levels


def perturbed(container, offsets_mm: dict):
    spec = dict(container.spec)
    for key, dv in offsets_mm.items():
        if key == "scale":
            for k in ("outer_radius", "bottom_outer_radius", "top_outer_radius", "width", "depth", "height", "wall", "bottom"):
                if k in spec:
                    spec[k] = float(spec[k]) * dv
        else:
            spec[key] = float(spec[key]) + dv
    spec["name"] = container.name
    return from_spec(spec, source="perturbed entry")


def volume_errors(container, items):
    """Relative volume error per image (estimate with ``container``), NaN where there is none."""
    out = []
    for it in items:
        est = estimate_levels(it.image, it.camera, [(container, it.camera_from_container), *it.placements], it.up_in_camera)[0]
        out.append(np.nan if not est.ok or it.volume == 0 else (est.volume - it.volume) / it.volume)
    return np.array(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="val")
    p.add_argument("--container", required=True, help="catalog name of the rendered container (its true geometry)")
    p.add_argument("--perturb", nargs="+", default=["bottom=3", "wall=1.5"], help="KEY=MM offsets (scale=FACTOR)")
    p.add_argument("--calibrate-on", type=int, default=3)
    p.add_argument("--json", default="out/bench_fill.json")
    args = p.parse_args(argv)

    truth = catalog.load(args.container)
    offsets = {k: float(v) for k, v in (s.split("=") for s in args.perturb)}
    wrong = perturbed(truth, offsets)
    ds = Dataset(args.dataset)
    items = images_from_dataset(ds, args.split, truth.name)
    first = items[0].name.split("/")[1]
    series = sorted((i for i in items if i.name.split("/")[1] == first), key=lambda i: i.volume)
    pick = {series[int(round(k))].name for k in np.linspace(0, len(series) - 1, args.calibrate_on)}
    calib = [i for i in items if i.name in pick]
    rest = [i for i in items if i.name not in pick]

    t0 = time.perf_counter()
    cal = calibrate_fill(wrong, calib, FillCalibrationOptions())
    t_cal = time.perf_counter() - t0
    before = volume_errors(wrong, rest)
    after = volume_errors(cal.container, rest)
    exact = volume_errors(truth, rest)

    def stats(a):
        a = np.abs(a[np.isfinite(a)]) * 100
        return {"median_pct": round(float(np.median(a)), 2), "max_pct": round(float(a.max()), 2), "n": int(a.size)}

    dims = [k for k in ("outer_radius", "bottom_outer_radius", "top_outer_radius", "width", "depth", "height", "wall", "bottom")
            if k in truth.spec]
    out = {
        "dataset": args.dataset, "container": truth.name, "perturb_mm": offsets,
        "calibrated_on": sorted(pick), "evaluated_on": len(rest),
        "calibration": cal.summary(), "calibration_s": round(t_cal, 2),
        "entry": {k: {"true": truth.spec[k], "wrong": wrong.spec[k], "calibrated": cal.container.spec[k]} for k in dims},
        "volume_error_wrong_entry": stats(before), "volume_error_calibrated": stats(after),
        "volume_error_true_entry": stats(exact),
        "per_image": [{"image": it.name, "volume_ml": round(it.volume * ML_PER_M3, 2),
                       "err_wrong_pct": round(float(b) * 100, 2), "err_calibrated_pct": round(float(a) * 100, 2),
                       "err_true_pct": round(float(e) * 100, 2)} for it, b, a, e in zip(rest, before, after, exact)],
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    print(f"{truth.name}: entry off by {offsets}; calibrated on {len(calib)} images, evaluated on {len(rest)} ({t_cal:.1f} s)")
    for k, v in out["entry"].items():
        print(f"  {k:20s} true {v['true']:8.3f}  wrong {v['wrong']:8.3f}  calibrated {v['calibrated']:8.3f} mm")
    s = cal.summary()
    print(f"  fit: {s['solver_status']}, rounds {s['rounds']}, identifiable {s['identifiable']}, sigma {s['sigma']} {cal.reason}")
    print(f"  |volume error| wrong entry {out['volume_error_wrong_entry']}")
    print(f"  |volume error| calibrated  {out['volume_error_calibrated']}   (target: <= 2 %)")
    print(f"  |volume error| true entry  {out['volume_error_true_entry']}   (the estimator's own floor)")
    print(f"written {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
