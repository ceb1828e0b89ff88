"""Estimation subcommands: ``estimate`` (one image) and ``demo`` (the main job on a dataset)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..jsonfile import json_text
from .common import table, write_text


def _result_dict(container, est) -> dict:
    return {
        "container": container.name,
        "status": est.status,
        "reason": est.reason,
        "liquid_h_mm": None if est.height is None else est.height * 1e3,
        "volume_ml": est.volume_ml,
        "fill_fraction": est.fill_fraction,
        "confidence": est.confidence,
        "contact_line": est.contact_line.tolist(),
        "bezier": None if est.bezier is None else est.bezier.tolist(),
        "liquid_h_bezier_mm": None if est.height_from_bezier is None else est.height_from_bezier * 1e3,
        "curve_agreement_px": est.curve_agreement_px,
        # What the confidence rests on (the second peak, region split, background check...).
        "diagnostics": {k: (v if isinstance(v, (bool, str)) or v is None else float(v)) for k, v in (est.diagnostics or {}).items()},
    }


def draw_estimates(image, containers, estimates):
    """The image with each estimate's contact line, level and volume drawn on it."""
    from .. import overlay

    img = image
    for c, est in zip(containers, estimates):
        if est.ok and len(est.contact_line):
            img = overlay.draw_polyline(img, est.contact_line, overlay.GREEN, thickness=2)
            mid = est.contact_line[len(est.contact_line) // 2]
            img = overlay.draw_text(img, f"{c.name}: {est.height * 1e3:.1f} mm, {est.volume_ml:.1f} mL ({est.confidence:.2f})",
                                    mid + [-80, -10])
    return img


def cmd_estimate(args) -> int:
    """Levels of the given containers in one image, as JSON, and an overlay."""
    from .. import catalog
    from ..camera import load_camera
    from ..dataset.files import image_output_path, output_path, read_rgb, write_rgb
    from ..errors import InputError
    from ..estimate import estimate_level
    from ..estimate.api import outlines_by_depth
    from ..estimate.result import NO_POSE, failure
    from .pose_args import make_detector, parse_pose, resolve_poses, support_plane

    if len(args.container) != len(args.pose):
        raise InputError(f"give one --pose per --container: got {len(args.container)} containers and {len(args.pose)} poses")
    if args.json:  # the outputs before the run, not after it
        output_path(args.json)
    if args.overlay:
        image_output_path(args.overlay)
    camera = load_camera(args.camera)
    image = read_rgb(args.image)
    if image.shape[:2] != (camera.height, camera.width):
        raise InputError(f"`image` {args.image} is {image.shape[1]}x{image.shape[0]}, the camera's is {camera.width}x{camera.height}")
    containers = [catalog.load(name) for name in args.container]
    specs = [parse_pose(p) for p in args.pose]
    plane = support_plane(args, image, camera)
    resolved = resolve_poses(specs, containers, image, camera, plane, args.marker_dictionary, make_detector(args))
    posed = [k for k, (T, _, _) in enumerate(resolved) if T is not None]
    ests = [failure(NO_POSE, resolved[k][2]) for k in range(len(containers))]
    # Each container's own up (`--up`, else `resolve_poses`'), nearer ones hiding farther ones.
    for k, (occ, far) in zip(posed, outlines_by_depth(camera, [(containers[k], resolved[k][0]) for k in posed])):
        up = np.asarray(args.up, dtype=float) if args.up else resolved[k][1]
        ests[k] = estimate_level(image, camera, containers[k], resolved[k][0], up, occluders=occ, behind=far)
    out = {"image": str(args.image), "results": [
        {**_result_dict(c, e), "camera_from_container_mm": None if r[0] is None else _pose_mm(r[0])}
        for c, e, r in zip(containers, ests, resolved)]}
    if plane is not None:
        out["plane"] = {"normal": plane.normal.tolist(), "offset_mm": plane.offset * 1e3}
    text = json_text(out)
    if args.json:
        write_text(args.json, text)
    else:
        print(text)
    if args.overlay:
        write_rgb(args.overlay, draw_estimates(image, containers, ests))
    for c, e in zip(containers, ests):
        msg = f"{c.name}: {e.height * 1e3:.2f} mm, {e.volume_ml:.2f} mL, confidence {e.confidence:.2f}" if e.ok else f"{c.name}: no estimate ({e.status}: {e.reason})"
        print(msg, file=__import__("sys").stderr)
    return 0


def _pose_mm(T) -> list:
    M = np.asarray(T, dtype=np.float64).copy()
    M[:3, 3] *= 1e3
    return [float(v) for v in M.reshape(16)]


def cmd_demo(args) -> int:
    """The main job on a dataset with ground-truth poses: levels, volumes, errors, overlays."""
    import time

    from ..dataset import Dataset
    from ..dataset.files import write_rgb
    from ..estimate import estimate_levels

    ds = Dataset(args.dataset)
    out = Path(args.out)
    rows = [["scene", "im", "container", "liquid", "true_mm", "est_mm", "err_mm", "est_ml", "conf", "status"]]
    errs, rel, times, statuses = [], [], [], {}
    results = []
    for split in ([args.split] if args.split else ds.splits()):
        for frame in ds.frames(split):
            pl = [(i.container, i.camera_from_container) for i in frame.instances]
            t0 = time.perf_counter()
            ests = estimate_levels(frame.rgb, frame.camera, pl, frame.up_in_camera)
            times.append((time.perf_counter() - t0) / max(1, len(pl)))
            write_rgb(out / split / frame.scene / f"{frame.im_id:06d}.png", draw_estimates(frame.rgb, [c for c, _ in pl], ests))
            for inst, e in zip(frame.instances, ests):
                gt = inst.truth.height if inst.truth is not None else None
                statuses[e.status] = statuses.get(e.status, 0) + 1
                err = None if (e.height is None or gt is None) else (e.height - gt) * 1e3
                if err is not None and gt > 0:
                    errs.append(abs(err))
                    rel.append(abs(err) / (gt * 1e3))
                rows.append([frame.scene, str(frame.im_id), inst.container.name, str(inst.truth.liquid if inst.truth else "-"),
                             "-" if gt is None else f"{gt * 1e3:.2f}", "-" if e.height is None else f"{e.height * 1e3:.2f}",
                             "-" if err is None else f"{err:+.2f}", "-" if e.volume_ml is None else f"{e.volume_ml:.1f}",
                             f"{e.confidence:.2f}", e.status])
                results.append({"split": split, "scene": frame.scene, "im_id": frame.im_id, "gt_idx": inst.gt_idx,
                                "true_h_mm": None if gt is None else gt * 1e3, **_result_dict(inst.container, e)})
    n = len(rows) - 1
    if n == 0:
        raise DatasetError(f"{args.dataset}: no containers in split {args.split or ', '.join(ds.splits()) or '(none)'}: "
                           "nothing to estimate (scene folders hold scene_gt.json and rgb/)")
    print(table(rows))
    summary = {"instances": n, "statuses": statuses, "median_abs_err_mm": float(np.median(errs)) if errs else None,
               "p95_abs_err_mm": float(np.percentile(errs, 95)) if errs else None,
               "mape": float(np.mean(rel)) if rel else None, "median_ms_per_container": float(np.median(times) * 1e3) if times else None}
    print(f"\n{n} containers: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())))
    if errs:
        print(f"level error on filled containers with an estimate: median {summary['median_abs_err_mm']:.2f} mm, "
              f"p95 {summary['p95_abs_err_mm']:.2f} mm, MAPE {summary['mape']:.3f}")
    print(f"overlays and results.json written under {out}/")
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json_text({"summary": summary, "results": results}) + "\n")
    return 0


def cmd_eval(args) -> int:
    """Estimate every annotated instance of a split and score it; JSON results and a report."""
    from ..dataset import Dataset
    from ..dataset.files import output_path
    from ..evaluation import evaluate
    from ..report import markdown_report
    from .common import Progress

    for path in (args.json, args.report):  # before the run, not after it
        if path:
            output_path(path)
    run = evaluate(Dataset(args.dataset), args.split, progress=Progress("eval"), workers=args.workers, pose=args.pose)
    if not run.instances:
        raise DatasetError(f"{args.dataset}: no annotated containers in split {args.split!r}: nothing to score")
    results = {"dataset": str(args.dataset), "split": args.split, "pose_source": args.pose,
               "instances": run.instances, "metrics": run.metrics}
    if args.json:
        write_text(args.json, json_text(results))
    plots = {}
    if args.report:
        from ..dataset.files import write_rgb
        from ..report_plots import error_plots

        rep = output_path(args.report)  # checked before the plots are written beside it
        for name, img in error_plots(run.instances).items():
            write_rgb(rep.with_name(f"{rep.stem}_{name}.png"), img)
            plots[name] = f"{rep.stem}_{name}.png"
    report = markdown_report(results, str(args.dataset), args.split, plots=plots)
    if args.report:
        write_text(rep, report)
    print(report)
    return 0


def _squares(text):
    from .calibrate_cmds import squares_arg

    return squares_arg(text)


def register(sub) -> None:
    """Add the estimation subcommands."""
    s = sub.add_parser("estimate", help="liquid level and volume of posed containers in one image")
    s.add_argument("image", help="RGB image file")
    s.add_argument("--camera", required=True, help="camera file (JSON)")
    s.add_argument("--container", required=True, action="append", help="catalog name or entry file; repeat per container")
    s.add_argument("--pose", required=True, action="append",
                   help="per --container: a pose file (JSON, mm), fit:X,Y,W,H[:lying] (refine on the support plane from a box "
                        "around it, needs --plane) or marker:ID:LENGTH_MM[:OFFSET.json] (an ArUco marker on it)")
    s.add_argument("--up", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="up in the camera frame (default, per container: the support plane's normal, else its pose file's "
                        "up_in_camera, else its own axis)")
    s.add_argument("--plane", help="support plane: depth (needs --depth), board (needs --board...) or a plane file (JSON)")
    s.add_argument("--depth", help="16-bit depth image of the same camera, for --plane depth")
    s.add_argument("--depth-scale", type=float, default=1.0, help="depth units in mm (default 1)")
    s.add_argument("--board", type=_squares, metavar="XxY", help="ChArUco board lying on the table, for --plane board")
    s.add_argument("--board-square-mm", type=float, help="its square side, mm")
    s.add_argument("--board-marker-mm", type=float, help="its marker side, mm")
    s.add_argument("--board-dictionary", default="DICT_5X5_100", help="its ArUco dictionary (default DICT_5X5_100)")
    s.add_argument("--marker-dictionary", default="DICT_5X5_100", help="dictionary of the markers of marker: poses")
    s.add_argument("--detector", help="ONNX YOLO model (v5/v8 outputs) whose boxes start `--pose fit` without a box (extra: onnx)")
    s.add_argument("--detector-classes", nargs="+", metavar="NAME", help="its class names in order, named like the containers")
    s.add_argument("--json", help="write results here (default: stdout)")
    s.add_argument("--overlay", help="write the image with the contact lines drawn")
    s.set_defaults(func=cmd_estimate)

    s = sub.add_parser("eval", help="score the estimator on a dataset with the DTLD metrics")
    s.add_argument("dataset", help="dataset folder")
    s.add_argument("--split", default="test", help="split (default test)")
    s.add_argument("--pose", default="gt", choices=["gt", "estimated"],
                   help="gt, or estimated: support plane from depth, ground-truth boxes as the detector, pose refinement")
    s.add_argument("--json", help="per-instance results and metrics (dataset-format schema)")
    s.add_argument("--report", help="Markdown report")
    s.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    s.set_defaults(func=cmd_eval)

    s = sub.add_parser("demo", help="the main job on a dataset: levels and volumes with ground-truth poses, errors, overlays")
    s.add_argument("dataset", help="dataset folder (the bundled one: data/fixtures)")
    s.add_argument("--out", required=True, help="folder for overlays and results.json")
    s.add_argument("--split", help="only this split")
    s.set_defaults(func=cmd_demo)
