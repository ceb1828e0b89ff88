"""Where ``geolevel estimate`` takes poses and the support plane from (``--pose``, ``--plane``).

``--pose`` per container, one of:

- ``FILE.json``: a pose file (`geolevel.pose_file`);
- ``fit:X,Y,W,H`` or ``fit:X,Y,W,H:lying``: refine the pose on the support plane from a box
  (pixels) around the container (needs ``--plane``); ``fit`` or ``fit:lying`` alone takes the
  box from ``--detector`` (an ONNX YOLO model, `geolevel.detect`): its best detection of the
  class named like the container;
- ``marker:ID:LENGTH_MM`` or ``marker:ID:LENGTH_MM:OFFSET.json``: an ArUco marker of that id
  and side fixed on the container or its rack; the offset file holds
  ``{"container_from_marker": [16 floats, row-major, mm]}`` (default: the marker at the
  container frame's origin).

``--plane``: ``depth`` (with ``--depth``), ``board`` (a ChArUco board lying on the table, with
``--board`` and its sizes) or a plane file (`geolevel.pose.plane_file`).

Up (gravity's opposite) is chosen per container: ``--up`` if given, else the support plane's
normal (with ``--plane``), else the ``up_in_camera`` of the container's own pose file, else
the container's own axis (upright). The plane comes first: it is measured in this image (a
level table's normal is up), while a pose file's up was written with the pose, and one pose
file's up is not lent to another container.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DatasetError, GeolevelError, InputError


@dataclass(frozen=True)
class PoseSpec:
    """One parsed ``--pose``: ``kind`` is "file", "fit" or "marker"."""

    kind: str
    path: Path | None = None
    box: tuple | None = None
    rest: str = "standing"
    marker_id: int | None = None
    marker_mm: float | None = None
    offset_path: Path | None = None


def parse_pose(text: str) -> PoseSpec:
    """A ``--pose`` argument as a `PoseSpec`.

    Examples
    --------
    >>> parse_pose("fit:100,80,60,120:lying").box, parse_pose("fit:100,80,60,120:lying").rest
    ((100.0, 80.0, 60.0, 120.0), 'lying')
    >>> parse_pose("marker:7:40").marker_id
    7
    >>> parse_pose("fit:1,2,3")
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `--pose` 'fit:1,2,3': the box must be X,Y,W,H (4 numbers, pixels)
    """
    if text in ("fit", "fit:standing", "fit:lying"):
        return PoseSpec("fit", box=None, rest=text[4:] or "standing")
    if text.startswith("fit:"):
        parts = text[4:].split(":")
        try:
            box = tuple(float(v) for v in parts[0].split(","))
        except ValueError:
            box = ()
        if len(box) != 4 or not (box[2] > 0 and box[3] > 0):
            raise InputError(f"`--pose` {text!r}: the box must be X,Y,W,H (4 numbers, pixels)")
        rest = parts[1] if len(parts) > 1 else "standing"
        if rest not in ("standing", "lying") or len(parts) > 2:
            raise InputError(f"`--pose` {text!r}: after the box only `:standing` or `:lying` may follow")
        return PoseSpec("fit", box=box, rest=rest)
    if text.startswith("marker:"):
        parts = text[7:].split(":", 2)
        try:
            mid, mm = int(parts[0]), float(parts[1])
        except (ValueError, IndexError):
            raise InputError(f"`--pose` {text!r}: must be marker:ID:LENGTH_MM[:OFFSET.json]") from None
        if mid < 0 or not mm > 0:
            raise InputError(f"`--pose` {text!r}: the id must be >= 0 and the length > 0")
        return PoseSpec("marker", marker_id=mid, marker_mm=mm, offset_path=Path(parts[2]) if len(parts) > 2 else None)
    return PoseSpec("file", path=Path(text))


def input_file(path, what: str) -> Path:
    """``path`` as a file to read, or an error naming it when it is a folder (its absence is the reader's to report).

    Examples
    --------
    >>> input_file("/", "pose file")
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: pose file / is a folder, not a file
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path} is a folder, not a file")
    return path


def load_offset(path) -> np.ndarray:
    """``container_from_marker`` (4, 4, m) from an offset file."""
    from ..conventions import MM_PER_M
    from ..jsonfile import read_json
    from ..transforms import as_rigid

    data = read_json(input_file(path, "marker offset file"), what="marker offset file")
    if not isinstance(data, dict) or set(data) != {"container_from_marker"}:
        raise DatasetError(f"{path}: must be an object with only `container_from_marker` (16 floats, mm)")
    try:
        T = np.asarray(data["container_from_marker"], dtype=np.float64).reshape(4, 4).copy()
        T[:3, 3] /= MM_PER_M
        return as_rigid("container_from_marker", T)
    except (GeolevelError, ValueError, TypeError) as err:
        raise DatasetError(f"{path}: {err}") from err


def support_plane(args, image, camera):
    """The `Plane` that ``--plane`` asks for, or None without ``--plane``; a failure raises with the reason."""
    from ..conventions import mm_to_m
    from ..validate import as_scalar

    if args.plane is None:
        return None
    if args.plane == "depth":
        from ..dataset.files import read_depth_raw
        from ..pose.plane import fit_plane_from_depth

        if not args.depth:
            raise InputError("`--plane depth` needs `--depth D.png` (16-bit, `--depth-scale` mm per unit)")
        # Checked here: a zero, negative or NaN scale would turn every reading into "no depth".
        scale = as_scalar("--depth-scale", args.depth_scale, positive=True)
        raw = read_depth_raw(args.depth).astype(np.float64)
        if raw.shape != (camera.height, camera.width):
            raise InputError(f"`--depth` {args.depth} is {raw.shape[1]}x{raw.shape[0]}, the camera's image is "
                             f"{camera.width}x{camera.height}")
        fit = fit_plane_from_depth(mm_to_m(raw * scale), camera, rng=0)
    elif args.plane == "board":
        from ..markers import BoardSpec
        from ..pose.board_plane import plane_from_board

        if not (getattr(args, "board", None) and getattr(args, "board_square_mm", None) and getattr(args, "board_marker_mm", None)):
            raise InputError("`--plane board` needs `--board XxY --board-square-mm S --board-marker-mm M`")
        spec = BoardSpec(args.board[0], args.board[1], mm_to_m(args.board_square_mm), mm_to_m(args.board_marker_mm),
                         args.board_dictionary)
        fit = plane_from_board(image, camera, spec)
    else:
        from ..pose.plane_file import load_plane

        return load_plane(input_file(args.plane, "plane file"))
    if not fit.ok:
        raise InputError(f"`--plane {args.plane}`: no support plane ({fit.status}: {fit.reason})")
    return fit.plane


def _detected_boxes(detector, image, containers, indices, out) -> dict:
    """Boxes of the best detection per container (class named like it), each detection used once."""
    if detector is None:
        raise InputError("`--pose fit` without a box takes it from a detector: give `--detector MODEL.onnx --detector-classes ...`")
    dets = sorted(detector.detect(image), key=lambda d: -d.score)
    used, boxes = set(), {}
    for k, c in zip(indices, containers):
        pick = next((j for j, d in enumerate(dets) if j not in used and d.class_name == c.name), None)
        if pick is None:
            seen = sorted({d.class_name for d in dets})
            out[k] = (None, None, f"the detector found no {c.name!r} (it found {seen if seen else 'nothing'})")
            boxes[k] = None
            continue
        used.add(pick)
        boxes[k] = tuple(float(v) for v in dets[pick].box)
    return boxes


def make_detector(args):
    """The `OnnxYoloDetector` of ``--detector``, or None."""
    if not getattr(args, "detector", None):
        return None
    from ..detect import OnnxYoloDetector

    if not args.detector_classes:
        raise InputError("`--detector` needs `--detector-classes NAME ...`: the model's class names, in its order")
    return OnnxYoloDetector(args.detector, list(args.detector_classes))


def resolve_poses(specs, containers, image, camera, plane, dictionary: str, detector=None):
    """Per container ``(camera_from_container or None, up_in_camera or None, reason)`` for its spec.

    ``up_in_camera`` is the support plane's normal when there is a plane, else that of the
    container's pose file (None when it has none, or for a marker: the container's own axis).
    """
    from ..conventions import mm_to_m
    from ..pose.chain import poses_from_boxes
    from ..pose_file import load_pose

    out: list = [None] * len(specs)
    fit_idx = [k for k, s in enumerate(specs) if s.kind == "fit"]
    if fit_idx and plane is None:
        raise InputError("`--pose fit:...` refines the pose on the support plane: give `--plane depth|board|FILE`")
    for k, s in enumerate(specs):
        if s.kind == "file":
            T, up = load_pose(input_file(s.path, "pose file"))
            out[k] = (T, up if plane is None else plane.normal, "")
        elif s.kind == "marker":
            from ..markers.pose import marker_pose

            offset = load_offset(s.offset_path) if s.offset_path else None
            m = marker_pose(image, camera, s.marker_id, mm_to_m(s.marker_mm), offset, dictionary)
            out[k] = (m.camera_from_container, None if plane is None else plane.normal, "" if m.camera_from_container is not None
                      else f"marker {s.marker_id}: {m.status}: {m.reason}")
    need_box = [k for k in fit_idx if specs[k].box is None]
    boxes = {k: specs[k].box for k in fit_idx}
    if need_box:
        boxes.update(_detected_boxes(detector, image, [containers[k] for k in need_box], need_box, out))
        fit_idx = [k for k in fit_idx if boxes.get(k) is not None]
    if fit_idx:
        fits = poses_from_boxes(image, camera, [containers[k] for k in fit_idx], plane, [boxes[k] for k in fit_idx],
                                [specs[k].rest for k in fit_idx])
        for k, f in zip(fit_idx, fits):
            out[k] = (f.camera_from_container, plane.normal, "" if f.ok else f"pose refinement: {f.status}: {f.reason}")
    return out
