"""The support plane from a ChArUco board lying face up on the table.

The board frame's z axis points into the print (`geolevel.markers.board`), so for a board lying
face up the upward normal of `Plane` (against gravity) is the board's -z. The plane returned is
the table's: the board's top surface lowered by the board's thickness.

Examples
--------
>>> from geolevel import Camera
>>> from geolevel.markers import BoardSpec
>>> from geolevel.synth.board_render import board_layout, sample_cameras, warp_views
>>> spec = BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50")
>>> camera = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
>>> layout = board_layout(spec)                                  # 2 mm thick, on the table
>>> camera_from_world = sample_cameras(layout, camera, 1, rng=0)
>>> fit = plane_from_board(warp_views(layout, camera, camera_from_world, rng=0)[0], camera, spec, thickness=0.002)
>>> truth = Plane.from_camera_from_world(camera_from_world[0])
>>> fit.ok, bool(np.degrees(fit.plane.angle_to(truth)) < 0.1), abs(fit.plane.offset - truth.offset) < 5e-4
(True, True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..markers.board import BoardSpec, detect_board
from ..markers.pose import board_pose
from ..validate import as_scalar
from .plane import Plane


@dataclass(frozen=True, eq=False)
class BoardPlaneFit:
    """The table plane from a board, or None with the reason (the protocol of `PlaneFit`).

    Attributes
    ----------
    plane : Plane or None
        The table in the camera frame, normal up.
    status : str
        ``"ok"``, ``"no_board"`` (none, or of another size or dictionary), ``"too_few_corners"``
        or ``"no_pose"``.
    reason : str
        Why there is no plane.
    camera_from_board : (4, 4) float64 array or None
        The board's pose.
    rms : float
        Reprojection RMS (px) of the board's corners; NaN without a pose.
    n_corners : int
        Corners used.
    """

    plane: Plane | None
    status: str
    reason: str = ""
    camera_from_board: np.ndarray | None = None
    rms: float = float("nan")
    n_corners: int = 0

    @property
    def ok(self) -> bool:
        """True if there is a plane."""
        return self.status == "ok"


def plane_from_camera_from_board(camera_from_board, thickness: float = 0.0) -> Plane:
    """The table under a face-up board of ``thickness`` (m), in the camera frame.

    Examples
    --------
    >>> T = np.eye(4); T[:3, 3] = [0, 0.1, 0.5]  # seen face on, from straight above
    >>> p = plane_from_camera_from_board(T, 0.002)
    >>> p.normal.tolist(), round(p.offset, 6)
    ([-0.0, -0.0, -1.0], 0.502)
    """
    from ..transforms import as_rigid

    T = as_rigid("camera_from_board", camera_from_board)
    t = as_scalar("thickness", thickness, nonnegative=True)
    n = -T[:3, 2]
    return Plane(n, -float(n @ T[:3, 3]) + t)


def plane_from_board(image, camera: Camera, spec: BoardSpec, *, thickness: float = 0.0) -> BoardPlaneFit:
    """The support plane (table) from a ChArUco board lying face up on it.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        RGB or gray image of the camera's size.
    camera : Camera
        Its intrinsics and distortion.
    spec : BoardSpec
        The board.
    thickness : float
        The board's thickness (m), from the table to its printed face (default 0: paper).

    Returns
    -------
    BoardPlaneFit
        The plane (normal up, the board's -z), or the reason there is none.

    Examples
    --------
    >>> cam = Camera.from_intrinsics(100, 100, 39.5, 29.5, 80, 60)
    >>> fit = plane_from_board(np.zeros((60, 80), np.uint8), cam, BoardSpec(5, 4, 0.04, 0.03, "DICT_4X4_50"))
    >>> fit.ok, fit.status, fit.reason
    (False, 'no_board', 'no marker found')
    """
    thickness = as_scalar("thickness", thickness, nonnegative=True)
    found = detect_board(image, spec, camera)
    if not found.ok:
        status = "too_few_corners" if found.status == "too_few_corners" else "no_board"
        return BoardPlaneFit(None, status, found.reason, n_corners=found.n_corners)
    pose = board_pose(found, camera)
    if not pose.ok:
        return BoardPlaneFit(None, "no_pose", pose.reason, n_corners=found.n_corners)
    plane = plane_from_camera_from_board(pose.camera_from_board, thickness)
    return BoardPlaneFit(plane, "ok", "", pose.camera_from_board, pose.rms, pose.n_corners)
