"""The classical reference: the strongest near-horizontal edge inside the container's outline.

No level model, no curve shape: per image column inside the container (from its pose), the row
of the strongest vertical gradient of the rectified image; a RANSAC line through those points
is the contact line. Its level comes from the DTLD method like any other system's line.

Examples
--------
>>> from geolevel import Camera
>>> from geolevel.container import cylinder
>>> from geolevel.transforms import invert, look_at
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> T = invert(look_at([0, -0.4, 0.05], [0, 0, 0.05]))
>>> img = np.full((480, 640, 3), 120, np.uint8); img[250:] = 40
>>> line = strongest_edge_line(img, cam, c, T)
>>> bool(np.all(np.abs(line[:, 1] - 249.5) < 1.0))
True
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..container import Container
from ..errors import DTypeError
from ..estimate.evidence import evidence
from ..estimate.regions import region
from ..fitting import CubicBezierModel, LineModel, ransac
from ..transforms import as_rigid
from ..validate import as_camera_image, as_instance, as_items, as_points, as_scalar

#: RANSAC inlier distance (px) of the edge points.
EDGE_INLIER_PX = 2.0


def strongest_edge_line(image, camera, container, camera_from_container, occluders=(), margin_px: float = 4.0,
                        model_class=LineModel) -> np.ndarray:
    """``(N, 2)`` points of the strongest near-horizontal edge line in the container (empty if none).

    ``model_class`` is the curve fit by RANSAC through the per-column edge points: `LineModel`
    (the classical reference) or `CubicBezierModel` (a free-form curve: the estimator's Bezier
    without its level-plane constraint, the "no geometric constraint" ablation).

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        uint8, uint16 or float in [0, 1], of ``camera``'s size.
    camera : Camera
    container : Container
    camera_from_container : (4, 4) float64 array
        The container's pose, rigid.
    occluders : sequence of (M, 2) float64 arrays
        Image outlines of nearer containers, whose pixels are not searched.
    margin_px : float
        Pixels (>= 0) kept off the container's outline.
    model_class : LineModel or CubicBezierModel

    Raises
    ------
    DTypeError, ShapeError, InputError
        An argument of the wrong type or shape, a non-finite image, an image not of the camera's
        size, a negative ``margin_px``.

    Examples
    --------
    >>> from geolevel import Camera
    >>> from geolevel.container import cylinder
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> c = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> strongest_edge_line(np.zeros((48, 64, 3), np.uint8), cam, c, np.eye(4))
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `image` is 64x48, the camera is 640x480
    """
    as_instance("camera", camera, Camera, "geolevel Camera")
    as_instance("container", container, Container, "geolevel Container")
    img = as_camera_image("image", image, camera)
    camera_from_container = as_rigid("camera_from_container", camera_from_container)
    occluders = [as_points(f"occluders[{i}]", o, 2)
                 for i, o in enumerate(as_items("occluders", occluders, "(M, 2) outline arrays", array_ndim=(3,)))]
    margin_px = as_scalar("margin_px", margin_px, nonnegative=True)
    if not (isinstance(model_class, type) and issubclass(model_class, (LineModel, CubicBezierModel))):
        raise DTypeError(f"`model_class` must be LineModel or CubicBezierModel, got {model_class!r}")
    reg = region(camera, camera_from_container, container, occluders, margin_px=margin_px)
    if reg is None or reg.usable.sum() < 50:
        return np.zeros((0, 2))
    ev = evidence(img, reg.box, reg.mask)
    # |d/dy| of the rectified channels: near-horizontal edges only.
    gy2 = np.where(reg.usable, ev.jyy - 0.5 * np.abs(ev.jxy), -np.inf)
    cols = np.flatnonzero(reg.usable.any(axis=0))
    if len(cols) < 4:
        return np.zeros((0, 2))
    rows = np.argmax(gy2[:, cols], axis=0)
    strength = gy2[rows, cols]
    keep = np.isfinite(strength) & (strength > np.median(strength[np.isfinite(strength)]) * 0.5)
    pts = np.stack([cols[keep], rows[keep]], axis=1).astype(np.float64) + ev.origin
    if len(pts) < 4:
        return np.zeros((0, 2))
    min_samples = 2 if model_class is LineModel else 4
    model, inliers = ransac(pts, model_class, min_samples=min_samples, residual_threshold=EDGE_INLIER_PX, max_trials=50, rng=0)
    if not model:
        return np.zeros((0, 2))
    if isinstance(model, CubicBezierModel):
        return model.points(50)
    p = pts[inliers]
    p = p[np.argsort(p[:, 0])]
    # Project the inliers onto the line: a straight contact line across the container.
    nrm, off = model.normal, model.offset
    return p - (p @ nrm - off)[:, None] * nrm[None, :]


def edge_lines(dataset, split: str, model_class=LineModel) -> dict:
    """`strongest_edge_line` for every instance of a split (ground-truth poses, nearer containers hiding farther ones).

    Returns
    -------
    dict of (scene, im_id, gt_idx) to (N, 2) array or None
        In the form `geolevel.evaluation.score_lines` scores; None where fewer than 4 points were found.

    Examples
    --------
    >>> from geolevel.dataset import Dataset
    >>> lines = edge_lines(Dataset("data/calibration/beaker-250ml"), "val")
    >>> len(lines), sum(v is not None for v in lines.values())
    (12, 12)
    """
    from ..estimate.api import outlines_by_depth

    lines = {}
    for frame in dataset.frames(split):
        placements = [(i.container, i.camera_from_container) for i in frame.instances]
        for inst, (occ, _) in zip(frame.instances, outlines_by_depth(frame.camera, placements)):
            line = strongest_edge_line(frame.rgb, frame.camera, inst.container, inst.camera_from_container, occ,
                                       model_class=model_class)
            lines[(frame.scene, frame.im_id, inst.gt_idx)] = line if len(line) >= 4 else None
    return lines
