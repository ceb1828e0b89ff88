"""The pose chain without ground truth: support plane, a box per container, refinement on the plane.

What a lab device runs when nothing tells it where the containers are: the table from the
depth image, each container's box (from a detector, a marker or the user) as the initial
guess of its position, and the model-based refinement of x, y and yaw on the table
(`geolevel.pose.refine`). Each container gets a `PoseRefinement`, ``ok`` or with the reason.

The refinement fits x, y and yaw of a container standing or lying on the table. A round
container leaning on something (tilted by some degrees) can still fit the standing model well
enough to pass, with its pose 10-30 mm off and so a wrong level. The chain therefore also fits
each round standing container tilted (`RefineOptions.tilt_probe_deg`) from 12 directions, also
when its standing fit is too weakly supported to count. When the tilted fit is clearly better
supported, the tilt is searched in its direction in `TILT_STEP_DEG` steps (up to
`RefineOptions.max_tilt_deg`) and the best supported tilted pose is the result (its tilt is
`PoseRefinement.tilt`); a coarse one: on rendered scenes the tilt comes within about 2-3
degrees and the position within 0.2-3 mm (one of 11 newly posed containers on four rendered
sets was 19 mm off). It is refused instead, with the reason, when

- two directions more than the probe's tilt apart fit about equally well (``"ambiguous"``);
- neither tilt one step beside the best fits (``"tilted"``): a real tilt fits its neighbours;
- it leans along the line of sight, within `ALONG_SIGHT_DEG` (``"tilted"``): foreshortened, a
  tilt toward or away from the camera looks like a standing container a little nearer or
  farther, which is how the upright containers that fitted "tilted" on rendered scenes leaned;
- the search is off, ``max_tilt_deg=0`` (``"tilted"``).

Likewise a box (a T-flask) fitted from several yaw starts: when a distinct pose (one whose
outline overlaps the best one's by less than `SAME_OUTLINE_IOU`: another place or another turn
that is not a symmetry of the shape) is supported nearly as well as the best
(`RefineOptions.support_margin`), the image does not tell them apart and the status is
``"ambiguous"``.

Examples
--------
>>> import cv2
>>> from geolevel import Camera
>>> from geolevel.container import cylinder
>>> from geolevel.pose import Plane, pose_from_position
>>> from geolevel.projection import silhouette_polygon
>>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> table = Plane([0.0, -np.cos(0.5), -np.sin(0.5)], 0.25)
>>> c = cylinder("b", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
>>> truth = pose_from_position([0.0, 0.45], table, c)
>>> hull = silhouette_polygon(cam, truth.camera_from_container, c)
>>> image = np.full((480, 640, 3), 80, np.uint8)
>>> _ = cv2.fillPoly(image, [np.round(16 * hull).astype(np.int32)], (200, 190, 180), lineType=cv2.LINE_AA, shift=4)
>>> x0, y0 = hull.min(axis=0); x1, y1 = hull.max(axis=0)
>>> [fit] = poses_from_boxes(image, cam, [c], table, [[x0 - 6, y0 + 4, x1 - x0 + 9, y1 - y0 - 2]])
>>> fit.status, bool(np.linalg.norm(fit.camera_from_container[:3, 3] - truth.camera_from_container[:3, 3]) < 2e-3)
('ok', True)
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..transforms import as_rigid, rotation_about
from ..validate import as_items, as_options
from .initial import box_start, pose_from_box
from .refine import (
    WEAK_EVIDENCE,
    PoseRefinement,
    RefineOptions,
    _check_scene,
    outline_in_front,
    refine_pose,
    refine_poses,
    search_evidence,
)

#: Status of a container that fits clearly better tilted but whose tilt is not fitted (see the module docstring).
TILTED = "tilted"
#: Status of a box whose outline two distinct poses fit about equally well.
AMBIGUOUS = "ambiguous"
#: Two fits are the same pose for the image when their outlines overlap this much (IoU).
SAME_OUTLINE_IOU = 0.9


def poses_from_boxes(image, camera, containers, plane, boxes, rests=None, options: RefineOptions | None = None) -> list:
    """Poses of containers standing (or lying) on ``plane``, each initialised from its box.

    Parameters
    ----------
    image : (H, W, 3) array
    camera : Camera
    containers : sequence of Container
    plane : Plane
        The support plane in the camera frame.
    boxes : sequence of [x, y, w, h], or (N, 4) array
        One box (pixels) per container, e.g. a detector's.
    rests : sequence of str or (3, 3) arrays, optional
        How each container rests on the table: ``"standing"`` (default) or ``"lying"``, one
        per container (a list, also for one).
    options : RefineOptions

    Returns
    -------
    list of PoseRefinement
        In the order of ``containers``; "no_start" when a box's foot is above the horizon,
        a tilted pose when a round standing container fits clearly better tilted (`TILTED`, no
        pose, when that tilt cannot be fitted), `AMBIGUOUS` when two distinct poses of a box or
        two tilt directions fit about equally well (see the module docstring).

    Raises
    ------
    DTypeError, InputError, ShapeError
        Wrong argument types (a lone string or box where a sequence is due), an image of
        another size than the camera's, not one box and rest per container, a malformed box.
    """
    _check_scene(image, camera, plane, options)
    containers = as_items("containers", containers, "Containers")
    boxes = as_items("boxes", boxes, "[x, y, w, h] boxes", array_ndim=(2,))
    rests = ["standing"] * len(containers) if rests is None else as_items("rests", rests, '"standing", "lying" or (3, 3) rotations', array_ndim=(1, 3))
    if not (len(boxes) == len(rests) == len(containers)):
        raise InputError(f"`boxes` and `rests` must have one entry per container ({len(containers)}), "
                         f"got {len(boxes)} and {len(rests)}")
    out: list = [None] * len(containers)
    turns = list(YAW_STARTS)
    # A box says nothing about yaw: containers whose yaw the image determines start from each
    # of `YAW_STARTS`, the position walked for that yaw's outline; the best supported fit wins.
    starts = {}
    for k, (c, box, rest) in enumerate(zip(containers, boxes, rests)):
        first, why = box_start(box, camera, plane, c, rest=rest)
        if first is not None and _round_upright(c, first):
            starts[k] = [first] * len(turns)
            continue
        # A box fits a long container at some yaws only (a lying tube seen side-on): each yaw
        # that fits starts a fit, the others take the first that does.
        by_yaw = [first] + [pose_from_box(box, camera, plane, c, rest=rest, yaw=t) for t in turns[1:]]
        fitting = [p for p in by_yaw if p is not None]
        if not fitting:
            out[k] = PoseRefinement("no_start", f"box {np.round(box, 1).tolist()} gives no pose at any of {len(turns)} yaws: {why}")
            continue
        starts[k] = [p if p is not None else fitting[0] for p in by_yaw]
    todo = sorted(starts)
    if not todo:
        return out
    chosen = [containers[k] for k in todo]
    n_turns = 1 if all(starts[k][0] is starts[k][-1] for k in todo) else len(turns)
    best = [None] * len(todo)
    # One edge map for all starts: they search about the same regions of the same image.
    evidence = search_evidence(image, camera, chosen * n_turns, plane, [starts[k][j] for j in range(n_turns) for k in todo], options)
    every = [[] for _ in todo]
    for j in range(n_turns):
        fits = refine_poses(image, camera, chosen, plane, [starts[k][j] for k in todo], options, evidence=evidence)
        for i, fit in enumerate(fits):
            every[i].append(fit)
            if best[i] is None or _better(fit, best[i]):
                best[i] = fit
    opt = as_options("options", options, RefineOptions)
    for i, (k, fit) in enumerate(zip(todo, best)):
        out[k] = _ambiguity_check(camera, containers[k], fit, every[i], opt) if n_turns > 1 else fit
    if opt.tilt_probe_deg > 0:
        # The tilted fits, like the standing ones, do not use what nearer containers hide.
        placed = {k: (out[k].camera_from_container if out[k].ok else starts[k][0].camera_from_container) for k in todo}
        dist = {k: float(np.linalg.norm(T[:3, 3])) for k, T in placed.items()}
        for k in todo:
            # A standing fit that is poorly supported (weak evidence) may be a tilted container too.
            if (isinstance(rests[k], str) and rests[k] == "standing" and _round_upright(containers[k], starts[k][0])
                    and (out[k].ok or out[k].status == WEAK_EVIDENCE)):
                nearer = [outline_in_front(camera, containers[j], placed[j]) for j in todo if j != k and dist[j] < dist[k]]
                out[k] = _tilt_check(image, camera, containers[k], plane, boxes[k], out[k], opt, [o for o in nearer if o is not None])
    return out


def _ambiguity_check(camera, container, best: PoseRefinement, fits, opt: RefineOptions) -> PoseRefinement:
    """``best``, or an `AMBIGUOUS` refusal when a distinct pose among ``fits`` is supported nearly as well."""
    if not best.ok:
        return best
    for fit in sorted((f for f in fits if f.ok and f is not best), key=lambda f: -f.support):
        iou = _outline_iou(camera, container, fit.camera_from_container, best.camera_from_container)
        if iou >= SAME_OUTLINE_IOU:
            continue  # the same pose for the image, reached from another start (or a symmetry)
        if fit.support > best.support - opt.support_margin:
            dt, ang = pose_errors(fit.camera_from_container, best.camera_from_container, container)
            return PoseRefinement(AMBIGUOUS, f"two distinct poses fit the outline about equally well (support {best.support:+.0%} "
                                             f"and {fit.support:+.0%}; {dt * 1e3:.0f} mm and {np.degrees(ang):.0f} degrees apart, "
                                             f"outlines overlapping {iou:.0%}): the image does not tell them apart",
                                  support=best.support, inlier_fraction=best.inlier_fraction)
        break
    return best


def _outline_iou(camera, container, camera_from_a, camera_from_b) -> float:
    """Intersection over union of two poses' image outlines (a 1-px raster, vertices at 1/4 px)."""
    import cv2

    from ..projection import silhouette_polygon

    pa, pb = silhouette_polygon(camera, camera_from_a, container), silhouette_polygon(camera, camera_from_b, container)
    if len(pa) < 3 or len(pb) < 3:
        return 0.0
    lo = np.floor(np.minimum(pa.min(axis=0), pb.min(axis=0))) - 1
    hi = np.ceil(np.maximum(pa.max(axis=0), pb.max(axis=0))) + 1
    w, h = (hi - lo).astype(int) + 1

    def fill(p):
        m = np.zeros((h, w), np.uint8)
        cv2.fillPoly(m, [np.round((p - lo) * 4).astype(np.int32)], 1, shift=2)
        return m.astype(bool)

    a, b = fill(pa), fill(pb)
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 0.0


#: Tilt directions of the probe (rad about the normal): 30 degrees apart, within the
#: refinement's +-15 degree yaw search of any direction; a tilt is not the same turned by 180.
TILT_STARTS = tuple(np.radians(np.arange(0.0, 360.0, 30.0)))
#: Step (degrees) of the tilt search: a coarse pass every two steps from one step up, then the
#: steps beside the best.
TILT_STEP_DEG = 2.0
#: A tilt whose direction on the table is within this (degrees) of the line of sight is not
#: fitted: foreshortened, it is not told from a standing container nearer or farther.
ALONG_SIGHT_DEG = 10.0


def _tilt_check(image, camera, container, plane, box, upright: PoseRefinement, opt: RefineOptions, occluders=()) -> PoseRefinement:
    """``upright``, or the container fitted tilted when a tilted outline is clearly better supported.

    The probe fits the container tilted by ``tilt_probe_deg`` from `TILT_STARTS`; when its best
    fit beats ``upright`` by ``support_margin``, the tilt is searched (`TILT_STEP_DEG`, up to
    ``max_tilt_deg``) in the probe's direction, each tilt's (x, y, yaw) refined, and the best
    supported ok fit is the pose; the refusals are the module docstring's.
    """
    def starts_at(deg, yaws):
        rest = rotation_about([1.0, 0.0, 0.0], np.radians(deg))
        return [p for p in (pose_from_box(box, camera, plane, container, rest=rest, yaw=t) for t in yaws) if p is not None]

    def fitted(starts, evidence):
        # One by one: in one call they would hide each other.
        fits = (refine_pose(None, camera, container, plane, s, opt, evidence=evidence, occluders=occluders) if evidence is not None
                else refine_pose(image, camera, container, plane, s, opt, occluders=occluders) for s in starts)
        return [f for f in fits if f.ok]

    def best_of(starts, evidence):
        return max(fitted(starts, evidence), key=lambda f: f.support, default=None)

    def refuse(status, reason):
        return PoseRefinement(status, reason, support=upright.support, inlier_fraction=upright.inlier_fraction)

    starts = starts_at(opt.tilt_probe_deg, TILT_STARTS)
    if not starts:
        return upright
    probes = fitted(starts, search_evidence(image, camera, [container] * len(starts), plane, starts, opt))
    probe = max(probes, key=lambda f: f.support, default=None)
    if probe is None or probe.support <= upright.support + opt.support_margin:
        return upright
    # Tilted another way (toward the camera or away, to either side) and nearly as well supported:
    # the image does not tell which way it leans. Outlines are no test here: leaning toward the
    # camera and away from it give about the same one.
    for other in probes:
        apart = pose_errors(other.camera_from_container, probe.camera_from_container, container)[1]
        if apart > np.radians(opt.tilt_probe_deg) and other.support > probe.support - opt.support_margin:
            return refuse(AMBIGUOUS, f"the outline fits a container tilted by about {opt.tilt_probe_deg:g} degrees better than a "
                                     f"standing one, but tilted two ways {np.degrees(apart):.0f} degrees apart about equally well "
                                     f"(support {probe.support:+.0%} and {other.support:+.0%}): the image does not tell which way it leans")
    if opt.max_tilt_deg <= 0:
        return refuse(TILTED, f"the outline fits a container tilted by about {opt.tilt_probe_deg:g} degrees better than a "
                              f"standing one (support {probe.support:+.0%} vs {upright.support:+.0%}); the tilt search is "
                              "off (`max_tilt_deg` 0): give a tilted one its pose from a marker or a pose file")
    # The search keeps the probe's direction; each tilt starts from the box again (a tilt moves the foot).
    fits = {float(opt.tilt_probe_deg): probe}

    def at(deg):
        if deg not in fits and TILT_STEP_DEG / 2 <= deg <= opt.max_tilt_deg:
            ss = starts_at(deg, [probe.yaw])
            fits[deg] = best_of(ss, search_evidence(image, camera, [container], plane, ss, opt)) if ss else None
        return fits.get(deg)

    for deg in np.arange(TILT_STEP_DEG, opt.max_tilt_deg + 1e-9, 2 * TILT_STEP_DEG):
        at(float(deg))

    def chosen():
        return max(((d, f) for d, f in fits.items() if f is not None), key=lambda t: t[1].support)

    deg = chosen()[0]
    for d in (deg - TILT_STEP_DEG, deg + TILT_STEP_DEG):
        at(float(d))
    deg, best = chosen()
    lead = (f"the outline fits a container tilted by about {deg:g} degrees better than a standing one (support "
            f"{best.support:+.0%} vs {upright.support:+.0%}), but")
    tail = "; give a tilted one its pose from a marker or a pose file"
    # A real tilt fits its neighbours too: a tilt whose neighbours do not fit is one lucky outline.
    if all(fits.get(d) is None for d in (deg - TILT_STEP_DEG, deg + TILT_STEP_DEG)):
        return refuse(TILTED, f"{lead} the tilts {TILT_STEP_DEG:g} degrees beside it do not fit{tail}")
    # Leaning toward or away from the camera is foreshortened: it looks like standing a little
    # nearer or farther, and the image does not tell the tilt from the distance.
    n = plane.normal
    axis, sight = best.camera_from_container[:3, 2], best.camera_from_container[:3, 3]
    lean, ahead = axis - (axis @ n) * n, sight - (sight @ n) * n
    off_sight = np.degrees(np.arccos(min(1.0, abs(lean @ ahead) / max(np.linalg.norm(lean) * np.linalg.norm(ahead), 1e-12))))
    if off_sight < ALONG_SIGHT_DEG:
        return refuse(TILTED, f"{lead} it leans along the line of sight ({off_sight:.0f} degrees off it), where a tilt "
                              f"looks like standing nearer or farther{tail}")
    return best


#: Yaw starts (rad) for containers whose yaw matters: 30 degrees apart, so one is within the
#: refinement's +-15 degree grid of any yaw (a box is the same turned by 180 degrees).
YAW_STARTS = tuple(np.radians(np.arange(0.0, 180.0, 30.0)))


def _round_upright(container, pose) -> bool:
    if container.kind not in ("cylinder", "frustum"):
        return False
    axis = pose.camera_from_container[:3, 2]
    return bool(abs(axis @ pose.camera_from_plane[:3, 2]) > np.cos(np.radians(2.0)))


def _better(a, b) -> bool:
    """Whether refinement ``a`` beats ``b``: ok first, then the better supported."""
    if a.ok != b.ok:
        return a.ok
    return a.support > b.support


def pose_errors(camera_from_container, camera_from_container_gt, container) -> tuple[float, float]:
    """``(translation error m, rotation error rad)`` of a pose against the truth, up to the shape's symmetries.

    A round container is the same turned about its own axis, so only its axis direction counts
    for the rotation; a box is the same turned half a turn about its axis, and a closed box
    (both ends alike) also turned end over end about its centre.

    Examples
    --------
    >>> from geolevel.container import box
    >>> flask = box("f", width=0.06, depth=0.03, height=0.1, wall=0.001, bottom=0.001, closed=True)
    >>> flip = np.diag([1.0, -1.0, -1.0, 1.0]); flip[2, 3] = 0.1     # end over end about the centre
    >>> [round(v, 9) for v in pose_errors(np.eye(4) @ flip, np.eye(4), flask)]
    [0.0, 0.0]
    """
    T = as_rigid("camera_from_container", camera_from_container)
    G = as_rigid("camera_from_container_gt", camera_from_container_gt)
    if container.kind in ("cylinder", "frustum"):
        return float(np.linalg.norm(T[:3, 3] - G[:3, 3])), float(np.arccos(np.clip(T[:3, 2] @ G[:3, 2], -1.0, 1.0)))
    flips = [np.diag([1.0, 1.0, 1.0]), np.diag([-1.0, -1.0, 1.0])]
    if container.kind == "box" and bool(container.spec.get("closed", False)):
        flips += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    centre = np.array([0.0, 0.0, 0.5 * container.height])
    best = (np.inf, np.inf)
    for F in flips:
        S = np.eye(4)
        S[:3, :3] = F
        S[:3, 3] = centre - F @ centre              # the turn about the centre, in the container frame
        TS = T @ S
        R = TS[:3, :3].T @ G[:3, :3]
        ang = float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
        dt = float(np.linalg.norm(TS[:3, 3] - G[:3, 3]))
        if (ang, dt) < best[::-1]:
            best = (dt, ang)
    return best
