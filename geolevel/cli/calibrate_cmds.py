"""Calibration subcommands: ``board`` (print a ChArUco board) and ``calibrate camera``.

``calibrate`` is a group: each of its jobs registers a sub-subcommand in `register` below
(``calibrate camera`` here; more can be added the same way). Lengths are mm on the command line.
"""

from __future__ import annotations

import argparse
import json
import sys

from .common import int_pair, table, write_text


def squares_arg(text: str) -> tuple[int, int]:
    """``"7x5"`` -> ``(7, 5)``: squares along x and y of a board."""
    x, y = int_pair(text, "squares must be XxY, e.g. 7x5")
    if x < 2 or y < 2:
        raise argparse.ArgumentTypeError(f"a board needs at least 2x2 squares, got {text!r}")
    return x, y


def _board_args(p, squares_flag: str) -> None:
    p.add_argument(squares_flag, dest="squares", type=squares_arg, required=True, metavar="XxY",
                   help="squares along x (rows) and y, e.g. 7x5")
    p.add_argument("--square-mm", type=float, required=True, help="side of a square, mm (measure the print)")
    p.add_argument("--marker-mm", type=float, required=True, help="side of a marker, mm")
    p.add_argument("--dictionary", default="DICT_5X5_100", help="ArUco dictionary (default DICT_5X5_100)")
    p.add_argument("--legacy-pattern", action="store_true", help="board of OpenCV < 4.6 or calib.io (even rows only)")


def _spec(args):
    from ..conventions import mm_to_m
    from ..markers import BoardSpec

    return BoardSpec(args.squares[0], args.squares[1], mm_to_m(args.square_mm), mm_to_m(args.marker_mm), args.dictionary,
                     legacy_pattern=args.legacy_pattern)


def cmd_board(args) -> int:
    """Write a printable board image (PNG with its dpi recorded, to print at 100 %)."""
    from pathlib import Path

    import cv2

    from ..conventions import mm_to_m
    from ..dataset.files import output_path
    from ..errors import DatasetError
    from ..markers import board_image

    spec = _spec(args)
    img = board_image(spec, dpi=args.dpi, margin=mm_to_m(args.margin_mm))
    out = Path(args.out)
    if not cv2.haveImageWriter(str(out)):
        raise DatasetError(f"{out}: no image format for the extension {out.suffix!r}; use .png or .jpg")
    output_path(out)
    if out.suffix.lower() == ".png":
        ok, data = cv2.imencode(".png", img)
        if not ok:
            raise DatasetError(f"{out}: could not encode the image")
        out.write_bytes(_png_with_dpi(data.tobytes(), args.dpi))
    elif not cv2.imwrite(str(out), img):
        raise DatasetError(f"{out}: could not write image")
    square_px = round(args.square_mm / 25.4 * args.dpi)
    print(f"{out}: {spec.describe()}, squares {args.square_mm:g} mm, markers {args.marker_mm:g} mm, "
          f"{img.shape[1]}x{img.shape[0]} px at {args.dpi:g} dpi ({square_px} px per square; print at 100 %, then measure a square)")
    return 0


def _png_with_dpi(png: bytes, dpi: float) -> bytes:
    """The PNG with a pHYs chunk (pixels per metre) after its header, so printers keep the scale."""
    import struct
    import zlib

    ppm = int(round(dpi / 0.0254))
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    end_of_ihdr = 8 + 4 + 4 + 13 + 4
    return png[:end_of_ihdr] + chunk + png[end_of_ihdr:]


def cmd_calibrate_camera(args) -> int:
    """Calibrate a camera from board images; write the camera file, print per-image errors."""
    from ..calibrate import CalibrationOptions, calibrate_camera
    from ..camera import save_camera

    spec = _spec(args)
    options = CalibrationOptions(min_images=args.min_images, max_blur=args.max_blur, max_image_rms=args.max_image_rms,
                                 fix_k3=args.fix_k3)
    cal = calibrate_camera(args.images, spec, options)
    rows = [["image", "corners", "blur_px", "rms_px", "status"]]
    used = {f.name: f for f in cal.images}
    rejected = {r.name: r for r in cal.rejected}
    for name in (str(p) for p in args.images):
        if name in used:
            f = used[name]
            rows.append([name, str(f.n_corners), f"{f.blur:.2f}", f"{f.rms:.3f}", "used"])
        elif name in rejected:
            rows.append([name, "-", "-", "-", rejected[name].status])
    print(table(rows))
    for r in cal.rejected:
        print(f"rejected {r.reason}")
    report = {"status": cal.status, "reason": cal.reason, "rms_px": cal.rms,
              "images": [{"name": f.name, "rms_px": f.rms, "corners": f.n_corners, "blur_px": f.blur} for f in cal.images],
              "rejected": [{"name": r.name, "status": r.status, "reason": r.reason} for r in cal.rejected]}
    if not cal.ok:
        print(f"geolevel calibrate camera: {cal.reason}", file=sys.stderr)
        if args.json:
            _write_json(args.json, report)
        return 1
    cam = cal.camera
    save_camera(args.out, cam)
    k = cam.K
    print(f"{args.out}: {cam.width}x{cam.height}, fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f} px, "
          f"dist [{', '.join(f'{v:.5f}' for v in cam.dist)}], rms {cal.rms:.3f} px over {len(cal.images)} images")
    if args.json:
        report["camera"] = cam.to_dict()
        report["intrinsics_std"] = dict(zip(["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"], cal.intrinsics_std.tolist()))
        _write_json(args.json, report)
    return 0


def _write_json(path, data) -> None:
    write_text(path, json.dumps(data, indent=2))


def _register_calibrate_camera(group) -> None:
    s = group.add_parser("camera", help="intrinsics and distortion from ChArUco board images")
    s.add_argument("images", nargs="+", help="board images of one camera, all of one size")
    _board_args(s, "--board")
    s.add_argument("--out", required=True, help="camera file to write (JSON)")
    s.add_argument("--json", help="also write the per-image report as JSON here")
    s.add_argument("--min-images", type=int, default=4, help="fewest usable images (default 4)")
    s.add_argument("--max-blur", type=float, default=1.5, help="largest edge blur at the corners, px (default 1.5)")
    s.add_argument("--max-image-rms", type=float, default=1.0, help="largest reprojection RMS of an image, px (default 1)")
    s.add_argument("--fix-k3", action="store_true", help="keep k3 = 0 (few images, little distortion)")
    s.set_defaults(func=cmd_calibrate_camera)


def register(sub) -> None:
    """Add ``board`` and the ``calibrate`` group."""
    s = sub.add_parser("board", help="write a printable ChArUco board image")
    s.add_argument("--out", required=True, help="image file to write (PNG keeps the dpi)")
    _board_args(s, "--squares")
    s.add_argument("--dpi", type=float, default=300.0, help="print resolution (default 300)")
    s.add_argument("--margin-mm", type=float, default=10.0, help="white margin around the squares, mm (default 10)")
    s.set_defaults(func=cmd_board)

    calibrate = sub.add_parser("calibrate", help="calibrate a camera from board images, or a container entry from images of known volumes")
    group = calibrate.add_subparsers(dest="calibrate_command", required=True)
    _register_calibrate_camera(group)
    from .fill_cmds import register_calibrate_fill

    register_calibrate_fill(group)
