"""``geolevel glasses``: size, pose and fill of unknown glasses in one image (mm, mL at this boundary).

Without ``--plane`` only the image is used: per glass the keypoints and the fill of the outer
height by the cross-ratio (`geolevel.glasses.image_fill`, a cylinder assumed), no size.
"""

from __future__ import annotations

import sys

import numpy as np

from ..jsonfile import json_text
from .common import write_text


def glass_dict(est, bbox) -> dict:
    """One glass's JSON object: lengths in mm, volumes in mL, the pose row-major (mm)."""
    from ..glasses.model import KEYPOINT_NAMES

    T = None
    if est.camera_from_container is not None:
        M = est.camera_from_container.copy()
        M[:3, 3] *= 1e3
        T = [float(v) for v in M.reshape(16)]
    mm = lambda v: None if v is None else float(v) * 1e3  # noqa: E731
    kp = est.keypoints if est.ok else est.observed_keypoints
    return {
        "status": est.status, "reason": est.reason, "confidence": float(est.confidence),
        "radius_mm": mm(est.radius), "height_mm": mm(est.height),
        "taper_deg": None if est.taper is None else float(np.degrees(est.taper)),
        "wall_mm": mm(est.wall) if est.ok else None, "bottom_mm": mm(est.bottom) if est.ok else None,
        "liquid_h_mm": mm(est.liquid_height), "fill_fraction": est.fill_fraction,
        "volume_ml": None if est.volume is None else est.volume * 1e6,
        "volume_std_ml": None if est.std.get("volume") is None else est.std["volume"] * 1e6,
        "free_volume_75_ml": None if est.free_volume(0.75) is None else est.free_volume(0.75) * 1e6,
        "pour_target_mm": None if est.pour_target is None else [float(v) * 1e3 for v in est.pour_target],
        "camera_from_container": T,
        "keypoints": {n: (None if not np.all(np.isfinite(p)) else [float(p[0]), float(p[1])]) for n, p in zip(KEYPOINT_NAMES, kp)},
        "bbox": [float(v) for v in bbox],
        "quantity_status": dict(est.quantity_status), "quantity_reason": dict(est.quantity_reason),
        "std": {k: float(v) for k, v in est.std.items()},
        "level_source": est.diagnostics.get("level_source"),
        # The contact line's own confidence in the level it read (None when the level is not its).
        "level_confidence": est.diagnostics["contact_line"]["confidence"] if est.diagnostics.get("level_source") == "contact_line" else None,
    }


def image_only_dict(ev, bbox) -> dict:
    """One glass's JSON object without a plane: keypoints and the cross-ratio height fraction."""
    from ..glasses.image_fill import image_height_fraction
    from ..glasses.model import KEYPOINT_NAMES

    return {
        "status": "image_only" if ev.has_keypoint[[0, 1, 2, 3]].all() else "no_glass",
        "keypoints": {n: (None if not np.all(np.isfinite(p)) else [float(p[0]), float(p[1])]) for n, p in zip(KEYPOINT_NAMES, ev.keypoints)},
        "height_fraction_outer": image_height_fraction(ev),
        "assumption": "a cylinder: the side lines meet at the vertical vanishing point; fraction of the outer height up to the "
                      "liquid line seen (bottom thickness and meniscus not removed)",
        "bbox": [float(v) for v in bbox],
    }


def _write_results(args, results) -> None:
    """The JSON of the glasses found: to ``--json``, else to stdout."""
    text = json_text({"image": str(args.image), "glasses": results})
    if args.json:
        write_text(args.json, text)
    else:
        print(text)


def cmd_glasses(args) -> int:
    """Glasses in one image: keypoints in each box, lifted on the support plane; JSON and an overlay."""
    from .. import overlay
    from ..camera import load_camera
    from ..dataset.files import read_rgb, write_rgb
    from ..errors import InputError
    from ..glasses.pipeline import estimate_glass

    camera = load_camera(args.camera)
    image = read_rgb(args.image)
    if image.shape[:2] != (camera.height, camera.width):
        raise InputError(f"the image {args.image} is {image.shape[1]}x{image.shape[0]}, the camera {args.camera} is "
                         f"{camera.width}x{camera.height}")
    if not args.box:
        raise InputError("give each glass's region with --box X Y W H (a detector can supply them: geolevel.detect)")
    from ..dataset.files import image_output_path, output_path

    # The outputs before the work and before anything is printed, not after.
    if args.json:
        output_path(args.json)
    if args.overlay:
        image_output_path(args.overlay)
    from .pose_args import support_plane

    plane = support_plane(args, image, camera)
    model = None
    if args.keypoint_model:
        from ..glasses.onnx_keypoints import OnnxKeypointModel

        model = OnnxKeypointModel(args.keypoint_model)
    results, marks = [], []
    if plane is None:
        from ..glasses.keypoints import detect_keypoints

        for box in args.box:
            ev = model.predict(image, box) if model is not None else detect_keypoints(image, box)
            res = image_only_dict(ev, box)
            results.append(res)
            frac = res["height_fraction_outer"]
            marks.append((box, ev.keypoints, res["status"] == "image_only",
                          f"fill {100 * frac:.0f} % of the height" if frac is not None else res["status"]))
    else:
        for box in args.box:
            est = estimate_glass(image, camera, plane, box, keypoint_model=model)
            results.append(glass_dict(est, box))
            label = f"r {est.radius * 1e3:.0f} h {est.height * 1e3:.0f} mm {est.volume * 1e6:.0f} mL" if est.ok and est.volume is not None else est.status
            marks.append((box, est.keypoints if est.ok else est.observed_keypoints, est.ok, label))
    _write_results(args, results)
    if args.overlay:
        img = image
        for (x, y, w, h), kp, ok, label in marks:
            img = overlay.draw_polyline(img, np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h], [x, y]], float),
                                        overlay.GREEN if ok else (255, 0, 0), thickness=1)
            for p in kp[np.all(np.isfinite(kp), axis=1)]:
                img = overlay.draw_polyline(img, np.array([p - [3, 0], p + [3, 0]]), overlay.GREEN, thickness=2)
            img = overlay.draw_text(img, label, np.array([x, max(10.0, y - 6)]))
        write_rgb(args.overlay, img)
    if plane is None:
        return 0
    for r in results:
        print(f"glass {r['bbox']}: {r['status']}" + (f" r {r['radius_mm']:.1f} mm h {r['height_mm']:.1f} mm" if r["status"] == "ok" else f" ({r['reason']})"),
              file=sys.stderr)
    return 0


def register(sub) -> None:
    """Add ``glasses``."""
    s = sub.add_parser("glasses", help="size, pose and fill of unknown glasses (SPILL's job, classical)")
    s.add_argument("image", help="RGB image file")
    s.add_argument("--camera", required=True, help="camera file (JSON)")
    s.add_argument("--plane",
                   help="'depth' (fit to --depth) or a plane file {normal, offset_mm} (camera frame; geolevel.pose.plane_file); "
                        "without it: keypoints and the image-only fill of the outer height (a cylinder assumed)")
    s.add_argument("--depth", help="16-bit depth PNG (for --plane depth)")
    s.add_argument("--depth-scale", type=float, default=1.0, help="mm per depth unit (default 1)")
    s.add_argument("--box", type=float, nargs=4, action="append", metavar=("X", "Y", "W", "H"), help="a glass's region; repeat per glass")
    s.add_argument("--keypoint-model", help="an ONNX keypoint network with SPILL's contract (geolevel.glasses.onnx_keypoints; "
                                            "the onnx extra); default: the classical detector")
    s.add_argument("--json", help="write results here (default: stdout)")
    s.add_argument("--overlay", help="write the image with boxes, keypoints and sizes drawn")
    s.set_defaults(func=cmd_glasses)
