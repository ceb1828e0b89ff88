"""The glasses chain for one image: keypoints in each glass's box, then lifting on the plane.

Examples
--------
>>> import numpy as np
>>> from geolevel import Camera
>>> from geolevel.pose import Plane
>>> cam = Camera.from_intrinsics(300, 300, 79.5, 59.5, 160, 120)
>>> est = estimate_glass(np.full((120, 160, 3), 90, np.uint8), cam, Plane([0, -1, 0], 0.2), [40, 20, 60, 80])
>>> est.status
'no_glass'
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..camera import Camera
from ..errors import DTypeError, InputError
from ..pose.plane import Plane
from ..validate import as_bool, as_camera_image, as_instance, as_options
from . import result as R
from .evidence import GlassEvidence
from .keypoints import KeypointOptions, detect_keypoints, is_stemmed
from .lifting import WEAK_LIQUID_CONFIDENCE, LiftOptions, lift_glass
from .result import GlassEstimate, failure
from .thickness import BottomOptions, WallOptions, measure_bottom, measure_wall, with_thickness

#: Level hypotheses kept this far (m) below the lifted rim: the lifted height is ~1.5 % off (1-2 mm)
#: and the rim's own edges are 1-3 mm thick, so the estimator's 1.5 mm default lets the rim win.
REFINE_TOP_MARGIN = 4e-3
#: Contact-line confidence below which the level counts as weak (its wrong reads on renders sit there).
WEAK_CONTACT_LINE_CONFIDENCE = 0.15


def refine_with_contact_line(image, camera: Camera, plane: Plane, est: GlassEstimate, options=None,
                             keep_keypoint_level: bool = False) -> GlassEstimate:
    """The estimate with its liquid level from `geolevel.estimate.estimate_level` on the lifted glass.

    The lifted glass becomes a frustum `Container` (`GlassEstimate.to_container`, with the
    assumed wall and bottom); the contact-line estimator searches its level with the glass's
    pose. When it has one, the liquid height, volume and fill are its, the contact height is
    that level plus the meniscus it models, and the ``fluid_level`` keypoint becomes the
    projection of that contact line's front point (`geolevel.glasses.model.spill_keypoints`).
    ``options`` are the estimator's (`geolevel.estimate.options.EstimatorOptions`); by default its
    own with `REFINE_TOP_MARGIN` and without the Bezier fit (``bezier=None``: the level alone). The liquid's status is `WEAK` below
    `WEAK_CONTACT_LINE_CONFIDENCE`, and the glass's confidence follows its liquid's status
    (`relevel_confidence`). When that estimator has no level to give (an empty or a
    brimful glass, or no clear line), the liquid is `NOT_SEEN` with its reason and the fluid
    keypoint's level goes to ``diagnostics["keypoint_liquid_height"]``; with
    ``keep_keypoint_level`` (keypoints from a model one trusts) that level is kept as `WEAK`
    instead. Either way ``diagnostics["level_source"] == "keypoints"`` and the estimator's status
    and reason are in ``diagnostics["contact_line"]``. The bottom
    thickness is the estimate's (assumed, or measured by `geolevel.glasses.thickness`; ``quantity_status["bottom"]``).

    Examples
    --------
    >>> from geolevel.glasses.result import failure
    >>> cam = Camera.from_intrinsics(300, 300, 79.5, 59.5, 160, 120)
    >>> refine_with_contact_line(None, cam, Plane([0, -1, 0], 0.2), failure("no_glass", "none")).status
    'no_glass'
    """
    from ..estimate import estimate_level
    from ..estimate.hypotheses import seen_offset
    from ..estimate.options import EstimatorOptions
    from .model import spill_keypoints

    if not est.ok:
        return est
    t0 = time.perf_counter()
    container = est.to_container()
    # Only the level is used here: the free-form Bezier fit (a second estimate) is skipped.
    opt = options if options is not None else EstimatorOptions(top_margin=REFINE_TOP_MARGIN, bezier=None)
    lv = estimate_level(image, camera, container, est.camera_from_container, up_in_camera=plane.normal, options=opt)
    diag = dict(est.diagnostics)
    diag["contact_line"] = {"status": lv.status, "reason": lv.reason, "confidence": lv.confidence}
    diag["refine_ms"] = (time.perf_counter() - t0) * 1e3
    if not lv.ok:
        diag["level_source"] = "keypoints"
        if est.quantity_status.get("liquid") == R.NOT_SEEN:
            return replace(est, diagnostics=diag)
        # The fluid keypoint alone is a single image point that the estimator reading the whole
        # line did not confirm: on rendered glasses the classical one is most often another edge
        # (an empty glass's base, the rim), so the level is not reported on its word.
        qs, qr = dict(est.quantity_status), dict(est.quantity_reason)
        why = f"the contact-line estimator found no level ({lv.status}: {lv.reason})"
        if keep_keypoint_level:
            conf = relevel_confidence(est.confidence, est.quantity_status.get("liquid"), R.WEAK)
            qs["liquid"] = R.WEAK
            qr["liquid"] = f"fluid keypoint only: {why}"
            return replace(est, confidence=conf, quantity_status=qs, quantity_reason=qr, diagnostics=diag)
        diag["keypoint_liquid_height"] = est.liquid_height
        qs["liquid"] = R.NOT_SEEN
        qr["liquid"] = f"no liquid line: {why}; empty, brimful or hidden"
        kp = est.keypoints.copy()
        kp[4] = np.nan
        std = {k: v for k, v in est.std.items() if k not in ("contact_height", "volume")}
        conf = relevel_confidence(est.confidence, est.quantity_status.get("liquid"), R.NOT_SEEN)
        return replace(est, confidence=conf, liquid_height=None, volume=None, fill_fraction=None, contact_height=None, keypoints=kp,
                       std=std, quantity_status=qs, quantity_reason=qr, diagnostics=diag)
    diag["level_source"] = "contact_line"
    diag["keypoint_liquid_height"] = est.liquid_height
    diag["keypoint_fluid_level"] = [float(v) for v in est.keypoints[4]]
    z_contact = est.bottom + float(lv.height) + seen_offset(container, opt)
    kp = est.keypoints.copy()
    kp[4] = spill_keypoints(camera, est.camera_from_container, est.bottom_radius, est.radius, est.height, min(z_contact, est.height),
                            est.wall)[4]
    qs, qr = dict(est.quantity_status), dict(est.quantity_reason)
    qs["liquid"] = R.FITTED if lv.confidence >= WEAK_CONTACT_LINE_CONFIDENCE else R.WEAK
    how = "measured" if est.quantity_status.get("bottom") == R.FITTED else "assumed"
    qr["liquid"] = f"contact-line estimator on the lifted glass (confidence {lv.confidence:.2f}); bottom {est.bottom * 1e3:.3g} mm {how}"
    conf = relevel_confidence(est.confidence, est.quantity_status.get("liquid"), qs["liquid"])
    # The volume's std from the geometry and the bottom's; the contact line's own error
    # has no per-reading estimate (its confidence says how sure it is), so it is not in it.
    std = {k: v for k, v in est.std.items() if k != "contact_height"}
    std["volume"] = R.volume_std(est.radius, est.height, est.taper, est.wall, est.bottom, float(lv.height), est.std,
                                 est.diagnostics.get("correlation", {}), est.std.get("bottom", 0.0), 0.0)
    return replace(est, confidence=conf, liquid_height=lv.height, volume=lv.volume, fill_fraction=lv.fill_fraction, contact_height=z_contact,
                   keypoints=kp, std=std, quantity_status=qs, quantity_reason=qr, diagnostics=diag)


def measured_thickness(image, camera: Camera, plane: Plane, evidence: GlassEvidence, est: GlassEstimate,
                       lift_options: LiftOptions | None = None, wall_options: WallOptions | None = None,
                       bottom_options: BottomOptions | None = None) -> GlassEstimate:
    """The lifted glass ``est`` with its wall, then its bottom (which uses the wall), measured where the image shows them.

    `geolevel.glasses.thickness.measure_wall` first; a measured wall is lifted again from the
    same ``evidence`` (`lift_glass` with that wall: the outline's fit is the same, the contact
    height is solved against the measured inner radius), then
    `~geolevel.glasses.thickness.measure_bottom`, both put in by
    `~geolevel.glasses.thickness.with_thickness`. What is not seen stays assumed.

    Examples
    --------
    >>> from geolevel.glasses.result import failure
    >>> cam = Camera.from_intrinsics(300, 300, 79.5, 59.5, 160, 120)
    >>> no = failure("no_glass", "none")
    >>> measured_thickness(np.zeros((120, 160, 3), np.uint8), cam, Plane([0, -1, 0], 0.2), GlassEvidence(no.keypoints), no).status
    'no_glass'
    """
    if not est.ok:
        return est
    wall = measure_wall(image, camera, est, wall_options)
    if wall.fitted:
        opt = as_options("lift_options", lift_options, LiftOptions)
        try:
            again = lift_glass(evidence, camera, plane, replace(opt, wall=wall.value))
            why = again.reason
        except InputError as err:  # a wall the options refuse
            again, why = None, str(err)
        if again is not None and again.ok:
            est = replace(again, diagnostics={**again.diagnostics, "lift_ms": est.diagnostics.get("lift_ms")})
        else:
            wall = replace(wall, status=R.ASSUMED, value=None, std=None,
                           reason=f"{wall.value * 1e3:.2f} mm seen, not applied: the glass does not lift with it ({why})")
    est = with_thickness(est, wall=wall)
    return with_thickness(est, bottom=measure_bottom(image, camera, est, bottom_options))


def relevel_confidence(confidence: float, old_liquid: str | None, new_liquid: str) -> float:
    """A glass's confidence once its level is replaced: the lift's, with the new level's liquid factor.

    `lift_glass` multiplies a glass's confidence by `WEAK_LIQUID_CONFIDENCE` when its liquid
    is `WEAK`; a level read anew (by the contact line) takes that factor off or puts it on, so
    that a glass whose reported level is weak never keeps the confidence of a sure one.

    Examples
    --------
    >>> round(relevel_confidence(0.9, R.FITTED, R.WEAK), 3)
    0.63
    >>> round(relevel_confidence(0.63, R.WEAK, R.FITTED), 3)
    0.9
    >>> relevel_confidence(0.9, R.NOT_SEEN, R.FITTED)
    0.9
    """
    base = confidence / WEAK_LIQUID_CONFIDENCE if old_liquid == R.WEAK else confidence
    return min(1.0, base * (WEAK_LIQUID_CONFIDENCE if new_liquid == R.WEAK else 1.0))


def estimate_glass(image, camera: Camera, plane: Plane, bbox, *, keypoint_model=None, keypoint_options: KeypointOptions | None = None,
                   lift_options: LiftOptions | None = None, read_thickness: bool = True, wall_options: WallOptions | None = None,
                   bottom_options: BottomOptions | None = None, refine_level: bool = True) -> GlassEstimate:
    """Size, pose and fill of the glass in ``bbox`` (``[x, y, w, h]``, pixels).

    Parameters
    ----------
    image : (H, W, 3) array
    camera : Camera
    plane : Plane
        Support plane in the camera frame.
    bbox : (4,) array
    keypoint_model : object with ``predict(image, bbox) -> GlassEvidence``, optional
        E.g. `geolevel.glasses.onnx_keypoints.OnnxKeypointModel`; default: `detect_keypoints`.
    keypoint_options, lift_options : optional
    read_thickness : bool
        Measure the wall and the bottom thickness from the image (`geolevel.glasses.thickness`,
        default True) instead of keeping `LiftOptions.wall` and `LiftOptions.bottom`; where an
        edge is not seen its assumption stays, and ``diagnostics["wall"]`` / ``["bottom"]`` say why.
    wall_options, bottom_options : WallOptions, BottomOptions, optional
    refine_level : bool
        Re-estimate the liquid height with the contact-line estimator
        (`geolevel.estimate.estimate_level`) on the lifted glass as a `Container` (default True);
        its result replaces the keypoint-based height and the ``fluid_level`` keypoint when it
        is ok, and ``diagnostics["level_source"]`` says which was kept.

    Returns
    -------
    GlassEstimate
        Also `NO_GLASS` (no glass-like outline in the box) and `STEMMED`; the timings
        (``keypoints_ms``, ``lift_ms``, ``thickness_ms``, ``refine_ms``) are in ``diagnostics``.
    """
    as_instance("camera", camera, Camera, "geolevel Camera")
    if not isinstance(plane, Plane):
        raise DTypeError(f"`plane` must be a geolevel Plane (geolevel.pose.Plane), got {type(plane).__name__}")
    if keypoint_model is not None and not callable(getattr(keypoint_model, "predict", None)):
        raise DTypeError(f"`keypoint_model` must have a predict(image, bbox) method, got {type(keypoint_model).__name__}")
    as_bool("refine_level", refine_level)
    as_bool("read_thickness", read_thickness)
    wall_options = as_options("wall_options", wall_options, WallOptions)
    bottom_options = as_options("bottom_options", bottom_options, BottomOptions)
    # The lift unprojects the keypoints with this camera: another image size puts every ray off.
    img = as_camera_image("image", image, camera)
    t0 = time.perf_counter()
    # The glass stands on the plane: its axis's vanishing point is the plane normal's.
    ev = keypoint_model.predict(image, bbox) if keypoint_model is not None else \
        detect_keypoints(image, bbox, keypoint_options, axis_point=camera.K @ plane.normal)
    t1 = time.perf_counter()
    if not isinstance(ev, GlassEvidence):
        raise DTypeError(f"`keypoint_model.predict` must return a GlassEvidence, got {type(ev).__name__}")
    if is_stemmed(ev):
        return failure(R.STEMMED, "the side lines converge into a stem: a stemmed glass is not a tapered cylinder")
    if not ev.has_keypoint[[0, 2, 3]].all():
        return failure(R.NO_GLASS, "no glass-like outline (two straight sides and a rim) in the region", ev.keypoints)
    est = lift_glass(ev, camera, plane, lift_options)
    if est.ok and read_thickness:
        tb = time.perf_counter()
        est = measured_thickness(img, camera, plane, ev, est, lift_options, wall_options, bottom_options)
        est.diagnostics["thickness_ms"] = (time.perf_counter() - tb) * 1e3
    if est.ok and refine_level:
        est = refine_with_contact_line(image, camera, plane, est, keep_keypoint_level=keypoint_model is not None)
    elif est.ok:
        est.diagnostics["level_source"] = "keypoints"
    est.diagnostics["keypoints_ms"] = (t1 - t0) * 1e3
    est.diagnostics["bbox"] = [float(v) for v in ev.bbox] if ev.bbox is not None else [float(v) for v in bbox]
    return est
