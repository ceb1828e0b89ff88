"""The estimator with changed options next to the default, on several datasets at once, pooled.

One rendered set holds about 70 filled containers, and a change to the estimator flips a
handful of low-confidence ones. On one set, that reads as a gain or a loss in MAPE of 0.05 or
more either way. Measured on several sets, a change shows whether it helps everywhere. Each
``--change`` is a list of ``NAME=VALUE`` fields of `EstimatorOptions` (numbers or true/false).
The script prints:

- the figures per set and pooled over all sets (``summarize`` over their instances);
- with ``--flips``, every instance whose status changes or whose error moves by more than 2 mm.

::

    python benchmarks/compare_options.py data/fixtures:val data/heldout:test out/unseen5001 \\
        --change min_points=10 --change region_weight=0.5 height_step=0.0005 --workers 2 --flips
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from geolevel.dataset import Dataset  # noqa: E402
from geolevel.errors import InputError  # noqa: E402
from geolevel.estimate import EstimatorOptions  # noqa: E402
from geolevel.evaluation import evaluate, summarize  # noqa: E402

#: An error that moves by more than this (mm) counts as a flip.
FLIP_MM = 2.0


def parse_change(fields) -> dict:
    """``["min_points=6", "rectify=false"]`` -> ``{"min_points": 6, "rectify": False}``."""
    out = {}
    for f in fields:
        name, sep, text = f.partition("=")
        if not sep or not name:
            raise InputError(f"`--change` takes NAME=VALUE fields, got {f!r}")
        low = text.strip().lower()
        if low in ("true", "false"):
            out[name] = low == "true"
        else:
            try:
                out[name] = int(text)
            except ValueError:
                try:
                    out[name] = float(text)
                except ValueError as e:
                    raise InputError(f"`--change {f}`: {text!r} is not a number or true/false") from e
    try:
        EstimatorOptions(**out)  # a wrong name or value fails here, before any run
    except TypeError as e:
        raise InputError(f"`--change {' '.join(fields)}`: {e}; the names are EstimatorOptions' fields") from e
    return out


def parse_set(spec: str) -> tuple[str, str]:
    """``"root:split"`` (split defaults to test) -> ``(root, split)``."""
    root, sep, split = spec.rpartition(":")
    return (root, split) if sep and root and "/" not in split else (spec, "test")


def _figures(m) -> str:
    e = m["height_abs_err_mm"]
    return (f"{m['estimated']:4d}/{m['filled']:<4d} median {e['median']:5.2f} p95 {e['p95']:6.1f} MAPE {m['mape']:.3f} "
            f"F1@.5 {m['cl']['f1_50']:.3f} mF1 {m['cl']['mf1']:.3f} conf>=.5 {m['confident_n']:3d} worst {m['confident_max_err_mm']:5.1f} "
            f"hidden {m['not_visible']['n']}")


def _err(r):
    return None if r["liquid_h_mm"] is None else r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]


def flips(base, other):
    """Instances (same order) whose status differs or whose height error moves by more than `FLIP_MM`."""
    out = []
    for a, b in zip(base, other):
        ea, eb = _err(a), _err(b)
        if a["status"] != b["status"] or (ea is not None and eb is not None and abs(ea - eb) > FLIP_MM):
            out.append((a, b))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sets", nargs="+", help="dataset folders, each optionally :SPLIT (default test)")
    p.add_argument("--change", nargs="+", action="append", default=[], metavar="NAME=VALUE", help="one set of option changes")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--flips", action="store_true", help="list the instances each change flips")
    p.add_argument("--json", help="write the figures (per set and pooled, per variant) here")
    args = p.parse_args(argv)
    variants = [("default", {})] + [(" ".join(c), parse_change(c)) for c in args.change]
    sets = [parse_set(s) for s in args.sets]
    runs = {}
    for label, change in variants:
        opts = EstimatorOptions(**change)
        runs[label] = {f"{root}:{split}": evaluate(Dataset(root), split, opts, workers=args.workers).instances for root, split in sets}
    report = {}
    for label, per_set in runs.items():
        print(f"== {label}")
        report[label] = {}
        for name, rows in per_set.items():
            m = summarize(rows)
            report[label][name] = m
            print(f"  {name:40s} {_figures(m)}")
        pooled = summarize([r for rows in per_set.values() for r in rows])
        report[label]["pooled"] = pooled
        print(f"  {'pooled':40s} {_figures(pooled)}")
    if args.flips:
        for label, _ in variants[1:]:
            print(f"== flips of {label} (status changed or error moved > {FLIP_MM:g} mm)")
            for name in runs["default"]:
                for a, b in flips(runs["default"][name], runs[label][name]):
                    f = (lambda e: "   -  " if e is None else f"{e:+6.1f}")
                    print(f"  {name} {a['scene']}/{a['im_id']}/{a['gt_idx']} {a['gt']['container'][:16]:16s} "
                          f"true {a['gt']['liquid_h_mm']:6.1f} mm: {a['status']} {f(_err(a))} (conf {a['confidence']:.2f}) -> "
                          f"{b['status']} {f(_err(b))} (conf {b['confidence']:.2f})")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
