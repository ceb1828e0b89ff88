"""geolevel next to other ways of reading the level, on the same instances with the same metrics.

Rows: the geolevel estimator; the classical strongest-near-horizontal-edge reference and the
same edges with a free cubic Bezier (no level-plane constraint); the
ground-truth contact line turned into a level by the DTLD method (the method's own floor); and,
when given, a TCLD prediction file. All with ground-truth poses.

    python benchmarks/compare_baselines.py data/fixtures --split val [--tcld predictions.json]
"""

from __future__ import annotations

import argparse
import sys

from geolevel.baselines.edge import edge_lines
from geolevel.baselines.tcld import read_predictions
from geolevel.dataset import Dataset
from geolevel.evaluation import evaluate, score_lines
from geolevel.fitting import CubicBezierModel


def row(name, m):
    e, cl = m["height_abs_err_mm"], m["cl"]
    return (f"| {name} | {m['estimated']}/{m['filled']} | {e['median']:.2f} | {e['p95']:.1f} | {m['mape']:.3f} | "
            f"{cl['mean_iou']:.3f} | {cl['f1_50']:.3f} | {cl['f1_75']:.3f} | {cl['mf1']:.3f} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--tcld", help="a TCLD prediction file for this dataset and split")
    p.add_argument("--spill", help="a SPILL keypoint prediction file (geolevel.baselines.spill) for this dataset and split")
    args = p.parse_args(argv)
    ds = Dataset(args.dataset)
    rows = [("geolevel", evaluate(ds, args.split).metrics),
            ("strongest near-horizontal edge", score_lines(ds, args.split, edge_lines(ds, args.split)).metrics),
            ("no geometric constraint (free Bezier on those edges)",
             score_lines(ds, args.split, edge_lines(ds, args.split, CubicBezierModel)).metrics)]
    gt = {}
    for frame in ds.frames(args.split, load_images=False):
        for inst in frame.instances:
            if inst.truth is not None and inst.truth.contact_line is not None:
                gt[(frame.scene, frame.im_id, inst.gt_idx)] = inst.truth.contact_line
    rows.append(("ground-truth line, DTLD level method", score_lines(ds, args.split, gt, meniscus_top=True).metrics))
    if args.tcld:
        rows.append(("TCLD predictions", score_lines(ds, args.split, read_predictions(args.tcld, ds, args.split)).metrics))
    print(f"{args.dataset} [{args.split}], ground-truth poses; misses count in every metric; "
          f"{rows[0][1]['not_visible']['n']} filled instances whose interface is hidden are not scored")
    print("| system | estimated | median abs err mm | p95 mm | MAPE | mean CL-IoU | F1@0.5 | F1@0.75 | mF1 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, m in rows:
        print(row(name, m))
    if args.spill:
        from geolevel.baselines.spill import read_spill_predictions, score_spill

        sp = score_spill(ds, args.split, read_spill_predictions(args.spill, ds, args.split))
        kp, h = sp["keypoint_px"]["all"], sp["height_abs_err_mm"]
        print(f"\nSPILL keypoints on {sp['n']} upright round containers ({sp['missing']} without a prediction, "
              f"{sp['not_applicable']} other containers): keypoint error median {kp.get('median', float('nan')):.2f} px; "
              f"level from the fluid keypoint median {h.get('median', float('nan')):.2f} mm, MAPE {sp['mape']:.3f}; "
              f"SPILL's pixel fill ratio off by {sp['fill_ratio_abs_err'].get('median', float('nan')):.3f} (median)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
