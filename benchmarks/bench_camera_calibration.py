"""Camera calibration, board plane and marker pose on Mitsuba renders of a ChArUco board.

Renders N views (default 15) of a 7x5 board of 30 mm squares and a 50 mm ArUco marker on a
table from a known 640x480 camera with distortion, calibrates the camera from them, and prints:
fx, fy, cx, cy relative errors (target: all within 0.5 %), the distortion found, the RMS; the
support plane from the board (normal angle, offset) against the ground-truth table, with the
calibrated camera; the marker-pose translation and rotation errors (through a stored
container_from_marker offset); and the timings. Writes the figures as JSON. Needs the
``render`` extra (mitsuba)::

    python benchmarks/bench_camera_calibration.py [out/bench_camera_calibration.json] [--views 15] [--spp 16] [--fix-k3]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from geolevel import Camera  # noqa: E402
from geolevel.calibrate import CalibrationOptions, calibrate_camera  # noqa: E402
from geolevel.markers import BoardSpec, marker_pose  # noqa: E402
from geolevel.pose.board_plane import plane_from_board  # noqa: E402
from geolevel.synth.board_render import BoardRenderOptions, BoardViewOptions, board_layout, render_board_views  # noqa: E402
from geolevel.transforms import invert, rigid, rotation_about  # noqa: E402

SPEC = BoardSpec(7, 5, 0.03, 0.022, "DICT_5X5_100")
TRUTH = Camera.from_intrinsics(560.0, 560.0, 322.3, 236.8, 640, 480, dist=[-0.12, 0.05, 0.001, -0.0008, 0.0])
MARKER_ID, MARKER_LENGTH = 42, 0.05
#: A container standing beside the marker, turned 30 degrees: the marker's stored offset.
WORLD_FROM_CONTAINER = rigid(rotation_about([0, 0, 1], np.radians(30.0)), [0.2, 0.1, 0.0])


def rotation_error_deg(A, B) -> float:
    R = A[:3, :3].T @ B[:3, :3]
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("json", nargs="?", default="out/bench_camera_calibration.json", help="figures written here")
    p.add_argument("--views", type=int, default=15)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--fix-k3", action="store_true", help="calibrate with k3 = 0 (the truth's)")
    args = p.parse_args(argv)

    layout = board_layout(SPEC, BoardViewOptions(marker_id=MARKER_ID, marker_length=MARKER_LENGTH))
    t0 = time.perf_counter()
    views = render_board_views(layout, TRUTH, args.views, rng=args.seed, options=BoardRenderOptions(spp=args.spp))
    t_render = time.perf_counter() - t0

    t0 = time.perf_counter()
    cal = calibrate_camera(views.images, SPEC, CalibrationOptions(fix_k3=args.fix_k3))
    t_cal = time.perf_counter() - t0
    if not cal.ok:
        print(f"calibration failed: {cal.reason}")
        return 1
    K, Kt = cal.camera.K, TRUTH.K
    rel = {"fx": K[0, 0] / Kt[0, 0] - 1, "fy": K[1, 1] / Kt[1, 1] - 1, "cx": K[0, 2] / Kt[0, 2] - 1, "cy": K[1, 2] / Kt[1, 2] - 1}

    container_from_marker = invert(WORLD_FROM_CONTAINER) @ layout.world_from_marker
    plane_angle, plane_offset, marker_t, marker_r, t_plane, t_marker = [], [], [], [], [], []
    missing = 0
    for k, img in enumerate(views.images):
        t0 = time.perf_counter()
        fit = plane_from_board(img, cal.camera, SPEC, thickness=layout.options.thickness)
        t_plane.append(time.perf_counter() - t0)
        truth = views.table_plane_gt(k)
        if fit.ok:
            plane_angle.append(np.degrees(fit.plane.angle_to(truth)))
            plane_offset.append(abs(fit.plane.offset - truth.offset) * 1e3)
        t0 = time.perf_counter()
        m = marker_pose(img, cal.camera, MARKER_ID, MARKER_LENGTH, container_from_marker, SPEC.dictionary)
        t_marker.append(time.perf_counter() - t0)
        if not m.ok:
            missing += 1
            continue
        gt = views.camera_from_world_gt[k] @ WORLD_FROM_CONTAINER
        marker_t.append(np.linalg.norm(m.camera_from_container[:3, 3] - gt[:3, 3]) * 1e3)
        marker_r.append(rotation_error_deg(m.camera_from_container, gt))

    def stats(v):
        v = np.asarray(v, float)
        return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "max": float(v.max())} if len(v) else {}

    out = {
        "views": args.views, "spp": args.spp, "seed": args.seed, "fix_k3": args.fix_k3, "used": len(cal.images),
        "rejected": [{"name": r.name, "status": r.status, "reason": r.reason} for r in cal.rejected],
        "truth": {"K": Kt.tolist(), "dist": TRUTH.dist.tolist()},
        "calibrated": {"K": K.tolist(), "dist": cal.camera.dist.tolist(), "intrinsics_std": cal.intrinsics_std.tolist()},
        "relative_error_percent": {k: 100 * v for k, v in rel.items()},
        "within_0.5_percent": bool(all(abs(v) < 0.005 for v in rel.values())),
        "rms_px": cal.rms, "per_image_rms_px": [f.rms for f in cal.images],
        "plane_normal_error_deg": stats(plane_angle), "plane_offset_error_mm": stats(plane_offset),
        "marker_translation_error_mm": stats(marker_t), "marker_rotation_error_deg": stats(marker_r), "marker_missing": missing,
        "time_s": {"render_per_view": t_render / args.views, "calibrate": t_cal,
                   "plane_per_image": float(np.median(t_plane)), "marker_pose_per_image": float(np.median(t_marker))},
    }
    print(f"{args.views} views rendered at {args.spp} spp in {t_render:.1f} s; {len(cal.images)} used, {len(cal.rejected)} rejected")
    for r in cal.rejected:
        print(f"  rejected {r.reason}")
    print("relative errors (%): " + ", ".join(f"{k} {100 * v:+.3f}" for k, v in rel.items())
          + f"  -> {'all' if out['within_0.5_percent'] else 'NOT all'} within 0.5 %")
    print(f"fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f} (truth 560, 560, 322.3, 236.8)")
    print(f"dist {np.round(cal.camera.dist, 4).tolist()} (truth {TRUTH.dist.tolist()}); rms {cal.rms:.3f} px, "
          f"per image median {np.median(out['per_image_rms_px']):.3f} px")
    for name in ("plane_normal_error_deg", "plane_offset_error_mm", "marker_translation_error_mm", "marker_rotation_error_deg"):
        s = out[name]
        if s:
            print(f"{name}: median {s['median']:.3f}, p90 {s['p90']:.3f}, max {s['max']:.3f}")
    print(f"marker missing in {missing} views")
    ts = out["time_s"]
    print(f"time: render {ts['render_per_view']:.2f} s/view, calibrate {ts['calibrate']:.2f} s, "
          f"plane {1e3 * ts['plane_per_image']:.1f} ms/image, marker pose {1e3 * ts['marker_pose_per_image']:.1f} ms/image")
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
