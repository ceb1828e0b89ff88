"""Poses on the support plane, and rough first guesses of them (a pose, a position, a box).

A container standing or lying on the table has three unknowns: where it stands on the plane
``(x, y)`` and its turn ``yaw`` about the plane's normal. Its rest orientation (standing,
lying on a face, tilted against something) and the height of its frame above the table follow
from that orientation: the lowest point of its outer solid touches the plane. A `PlanePose`
holds all of it::

    camera_from_container = camera_from_plane @ [Rz(yaw), (x, y, 0)] @ plane_from_rest

``camera_from_plane`` is `plane_frame`: origin the foot of the camera centre on the plane, z
the plane's upward normal, x the camera's x axis laid onto the plane, y = z cross x (away
from the camera). ``plane_from_rest`` turns the container from its own frame into its rest
orientation by the smallest rotation that takes its "up" (the plane normal seen in the
container frame) to +z, and shifts it so that its centre (the middle of the outer solid's
bounding box) is above the origin and its lowest point on the plane. So ``(x, y)`` is the foot
of the container's centre on the table and ``yaw`` turns about the vertical through it.

Examples
--------
>>> import numpy as np
>>> from geolevel.container import cylinder
>>> from geolevel.pose import Plane
>>> beaker = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> table = Plane([0.0, -1.0, 0.0], 0.2)            # 0.2 m below a level camera
>>> p = pose_from_position([0.01, 0.5], table, beaker)
>>> T = p.camera_from_container
>>> (T[:3, 3].round(6) + 0.0).tolist(), (T[:3, 2].round(6) + 0.0).tolist()
([0.01, 0.2, 0.5], [0.0, -1.0, 0.0])
>>> q = pose_on_plane(T, table, beaker)
>>> round(q.x, 6), round(q.y, 6), np.allclose(q.camera_from_container, T)
(0.01, 0.5, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..container import Container
from ..errors import DTypeError, InputError
from ..tolerances import MIN_DEPTH_M, NORM_EPS
from ..transforms import as_rigid, rotation_about, rotation_between
from ..validate import as_instance, as_matrix, as_scalar, choice
from .plane import Plane

#: Rest orientations by name: the container frame's axis that points up when it rests so.
RESTS = ("standing", "lying")

#: Fixed-point steps that move a box-initialised pose until its outline's bottom meets the box's.
_BOX_STEPS = 4

#: A box-initialised pose whose outline is more than this many times taller or shorter than the
#: box does not fit it: the box is of another object or the table is not where the plane says
#: (a box whose foot lies just below the horizon would put the container hundreds of metres away).
#: Loose, or cut by an occluder, a detection box is rarely off by half.
BOX_SIZE_RATIO = 3.0


def _check_plane(plane) -> Plane:
    if not isinstance(plane, Plane):
        raise DTypeError(f"`plane` must be a geolevel.pose.Plane, got {type(plane).__name__}")
    return plane


def _check_container(container) -> Container:
    as_instance("container", container, Container, "geolevel Container")
    return container


def plane_frame(plane: Plane) -> np.ndarray:
    """``camera_from_plane``: the plane's frame, z up, origin below the camera, x along image x.

    Parameters
    ----------
    plane : Plane
        The support plane in the camera frame.

    Returns
    -------
    (4, 4) float64 array
        Rigid transform from the plane frame to the camera frame (m).

    Examples
    --------
    >>> T = plane_frame(Plane([0.0, -1.0, 0.0], 0.3))
    >>> (T[:3, 3] + 0.0).tolist(), (T[:3, 1] + 0.0).tolist()   # 0.3 m below; y looks forward
    ([0.0, 0.3, 0.0], [0.0, 0.0, 1.0])
    """
    n = _check_plane(plane).normal
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(x) < 1e-6:  # camera rolled by 90 degrees: use its optical axis instead
        x = np.array([0.0, 0.0, 1.0]) - n[2] * n
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(n, x), n
    T[:3, 3] = -plane.offset * n
    return T


def _centre_in_container(container: Container) -> np.ndarray:
    v, _ = container.outer_mesh(32)
    return 0.5 * (v.min(axis=0) + v.max(axis=0))


def rest_transform(container: Container, plane_from_container_rotation) -> np.ndarray:
    """``plane_from_rest``: a container's rest orientation with its centre above the origin, resting on z = 0.

    Only the tilt of the rotation counts (its swing); a turn about the plane normal is removed.

    Parameters
    ----------
    container : Container
    plane_from_container_rotation : (3, 3) array
        The container's orientation in the plane frame (any yaw).

    Returns
    -------
    (4, 4) float64 array

    Examples
    --------
    >>> from geolevel.container import box
    >>> flask = box("f", width=0.045, depth=0.022, height=0.059, wall=0.001, bottom=0.001, closed=True)
    >>> R = rotation_about([0, 0, 1], 0.7) @ rotation_about([1, 0, 0], np.pi / 2)   # lying, turned
    >>> T = rest_transform(flask, R)
    >>> (T[:3, 3].round(6) + 0.0).tolist()   # centre above the origin, broad face on the table
    [0.0, 0.0295, 0.011]
    """
    R = as_matrix("plane_from_container_rotation", plane_from_container_rotation, (3, 3))
    up_in_container = R.T @ np.array([0.0, 0.0, 1.0])
    swing = rotation_between(up_in_container, [0.0, 0.0, 1.0])
    c = swing @ _centre_in_container(_check_container(container))
    lowest = container.outer.support(up_in_container)[0]
    T = np.eye(4)
    T[:3, :3] = swing
    T[:3, 3] = [-c[0], -c[1], -lowest]
    return T


def rest_rotation(rest) -> np.ndarray:
    """The ``(3, 3)`` plane_from_container rotation of a named rest orientation, or a given one.

    ``"standing"``: the container's +z axis up. ``"lying"``: its +y axis up (a T-flask on its
    broad face, as the renderer lays it).

    Examples
    --------
    >>> (rest_rotation("lying") @ [0, 1, 0]).round(12) + 0.0
    array([0., 0., 1.])
    """
    if isinstance(rest, str):
        choice("rest", rest, RESTS)
        return np.eye(3) if rest == "standing" else rotation_about([1.0, 0.0, 0.0], np.pi / 2)
    R = as_matrix("rest", rest, (3, 3))
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise InputError("`rest` must be a rotation matrix (orthonormal, det +1) or one of " + str(list(RESTS)))
    return R


@dataclass(frozen=True, eq=False)
class PlanePose:
    """A container pose on the support plane: ``camera_from_plane @ [Rz(yaw), (x, y, 0)] @ plane_from_rest``.

    Attributes
    ----------
    camera_from_plane : (4, 4) float64 array
        The plane frame (`plane_frame`), m.
    plane_from_rest : (4, 4) float64 array
        Rest orientation and lift of the container (`rest_transform`).
    x, y : float
        Foot of the container's centre in the plane frame (m).
    yaw : float
        Turn about the plane normal (rad).
    """

    camera_from_plane: np.ndarray
    plane_from_rest: np.ndarray
    x: float
    y: float
    yaw: float

    def __post_init__(self):
        for name in ("camera_from_plane", "plane_from_rest"):
            T = as_rigid(name, getattr(self, name))
            T.setflags(write=False)
            object.__setattr__(self, name, T)
        for name in ("x", "y", "yaw"):
            object.__setattr__(self, name, as_scalar(name, getattr(self, name)))

    @property
    def params(self) -> np.ndarray:
        """``(3,)`` array ``[x, y, yaw]`` (m, m, rad)."""
        return np.array([self.x, self.y, self.yaw])

    def with_params(self, x: float, y: float, yaw: float) -> PlanePose:
        """The same plane and rest orientation at another ``(x, y, yaw)``."""
        return PlanePose(self.camera_from_plane, self.plane_from_rest, x, y, yaw)

    @property
    def camera_from_container(self) -> np.ndarray:
        """``(4, 4)`` pose of the container frame in the camera frame (m)."""
        return self.camera_from_plane @ plane_motion(self.x, self.y, self.yaw) @ self.plane_from_rest


def plane_motion(x: float, y: float, yaw: float) -> np.ndarray:
    """``[Rz(yaw), (x, y, 0)]``: the motion on the plane, ``(4, 4)``.

    Examples
    --------
    >>> plane_motion(0.1, 0.0, np.pi / 2)[:2, :2].round(12) + 0.0
    array([[ 0., -1.],
           [ 1.,  0.]])
    """
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    T[0, 3], T[1, 3] = x, y
    return T


def pose_on_plane(camera_from_container, plane: Plane, container: Container) -> PlanePose:
    """A rough ``camera_from_container`` set down on the plane: its tilt kept, its height made to rest.

    Parameters
    ----------
    camera_from_container : (4, 4) array
        A rough pose (m), e.g. from a marker or a previous frame.
    plane : Plane
        The support plane in the camera frame.
    container : Container

    Returns
    -------
    PlanePose
        ``(x, y)`` the foot of the pose's container centre, ``yaw`` its turn about the normal.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> table = Plane([0.0, -1.0, 0.0], 0.2)
    >>> T = np.eye(4); T[:3, :3] = rotation_about([1, 0, 0], np.pi / 2); T[:3, 3] = [0, 0.19, 0.5]
    >>> p = pose_on_plane(T, table, c)                     # 1 cm above the table: set down
    >>> round(float(p.camera_from_container[1, 3]), 6), round(p.y, 6)
    (0.2, 0.5)
    """
    T = as_rigid("camera_from_container", camera_from_container)
    _check_plane(plane)
    _check_container(container)
    C = plane_frame(plane)
    plane_from_container = np.linalg.inv(C) @ T
    rest = rest_transform(container, plane_from_container[:3, :3])
    # The turn that remains once the swing is taken out is a rotation about z.
    twist = plane_from_container[:3, :3] @ rest[:3, :3].T
    yaw = float(np.arctan2(twist[1, 0], twist[0, 0]))
    centre = plane_from_container[:3, :3] @ _centre_in_container(container) + plane_from_container[:3, 3]
    return PlanePose(C, rest, float(centre[0]), float(centre[1]), yaw)


def pose_from_position(xy_on_plane, plane: Plane, container: Container, rest="standing", yaw: float = 0.0) -> PlanePose:
    """A pose from a rough position on the plane (a user's click, a marker's foot).

    Parameters
    ----------
    xy_on_plane : (2,) array
        ``(x, y)`` in the plane frame of `plane_frame` (m).
    plane : Plane
    container : Container
    rest : {"standing", "lying"} or (3, 3) array
        Rest orientation (see `rest_rotation`).
    yaw : float
        Turn about the normal (rad).

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> p = pose_from_position([0.0, 0.4], Plane([0.0, -1.0, 0.0], 0.2), c)
    >>> (p.camera_from_container[:3, 3].round(6) + 0.0).tolist()
    [0.0, 0.2, 0.4]
    """
    xy = as_matrix("xy_on_plane", xy_on_plane, (2,))
    rest_t = rest_transform(_check_container(container), rest_rotation(rest))
    return PlanePose(plane_frame(plane), rest_t, float(xy[0]), float(xy[1]), as_scalar("yaw", yaw))


def pixel_on_plane(camera: Camera, plane: Plane, xy_in_image) -> np.ndarray | None:
    """The point of the plane seen at a pixel, ``(3,)`` in the camera frame, or None above the horizon.

    Examples
    --------
    >>> cam = Camera.from_intrinsics(500, 500, 319.5, 239.5, 640, 480)
    >>> pixel_on_plane(cam, Plane([0.0, -1.0, 0.0], 0.2), [319.5, 339.5]).round(6).tolist()
    [0.0, 0.2, 1.0]
    """
    as_instance("camera", camera, Camera, "geolevel Camera")
    _check_plane(plane)
    xy = as_matrix("xy_in_image", xy_in_image, (2,))
    ray = camera.normalized(xy[None, :])[0]
    den = float(ray @ plane.normal)
    if abs(den) < NORM_EPS:
        return None
    t = -plane.offset / den
    if t * ray[2] <= MIN_DEPTH_M:
        return None
    return t * ray


def pose_from_box(box_xywh, camera: Camera, plane: Plane, container: Container, rest="standing", yaw: float = 0.0) -> PlanePose | None:
    """A pose from a detection box ``[x, y, w, h]`` (pixels): its bottom centre is where the container meets the table.

    The box's bottom centre is back-projected onto the plane; the pose is then moved on the
    plane (a few fixed-point steps) until the bottom centre of its projected outline's
    bounding box meets the box's. None when the bottom centre is above the horizon, or when
    the container standing there does not fit the box (`box_fit`: a box of another object, a
    plane that is not the table, a foot just below the horizon hundreds of metres away).

    Parameters
    ----------
    box_xywh : (4,) array
        Left, top, width, height (pixels, conventions of `geolevel.conventions`).
    camera : Camera
    plane : Plane
    container : Container
    rest : {"standing", "lying"} or (3, 3) array
    yaw : float
        Turn about the normal (rad); a round standing container does not care.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> from geolevel.projection import silhouette_polygon
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> table = Plane([0.0, -np.cos(0.4), -np.sin(0.4)], 0.25)
    >>> c = cylinder("c", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    >>> gt = pose_from_position([0.02, 0.6], table, c)
    >>> hull = silhouette_polygon(cam, gt.camera_from_container, c)
    >>> box = [*hull.min(axis=0), *(hull.max(axis=0) - hull.min(axis=0))]
    >>> p = pose_from_box(box, cam, table, c)
    >>> bool(np.hypot(p.x - gt.x, p.y - gt.y) < 1e-3)
    True
    """
    return box_start(box_xywh, camera, plane, container, rest, yaw)[0]


def box_start(box_xywh, camera: Camera, plane: Plane, container: Container, rest="standing",
              yaw: float = 0.0) -> tuple[PlanePose | None, str | None]:
    """`pose_from_box` with its reason: ``(PlanePose, None)`` or ``(None, why there is no pose)``.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> wall = Plane([0.0, -1.0, 0.0], 0.3)   # a "table" seen edge-on at eye height: all above it is sky
    >>> box_start([300, 10, 40, 50], cam, wall, cylinder("c", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003))
    (None, 'its foot is above the horizon, not on the table')
    """
    from ..projection import silhouette_polygon

    b = as_matrix("box_xywh", box_xywh, (4,))
    if not (b[2] > 0 and b[3] > 0):
        raise InputError(f"`box_xywh` must have width and height > 0, got {b.tolist()}")
    target = np.array([b[0] + 0.5 * b[2], b[1] + b[3]])
    foot = pixel_on_plane(camera, plane, target)
    if foot is None:
        return None, "its foot is above the horizon, not on the table"
    C = plane_frame(plane)
    to_plane = np.linalg.inv(C)
    xy = (to_plane[:3, :3] @ foot + to_plane[:3, 3])[:2]
    pose = pose_from_position(xy, plane, container, rest, yaw)
    # The box's bottom is the outline's lowest point, not the centre's foot: walk the pose back.
    for _ in range(_BOX_STEPS):
        hull = silhouette_polygon(camera, pose.camera_from_container, container, segments=32)
        if len(hull) < 3:
            break
        here = pixel_on_plane(camera, plane, np.array([0.5 * (hull[:, 0].min() + hull[:, 0].max()), hull[:, 1].max()]))
        if here is None:
            break
        d = to_plane[:3, :3] @ (foot - here)
        pose = pose.with_params(pose.x + d[0], pose.y + d[1], pose.yaw)
    why = box_fit(b, camera, pose, container)
    return (None, why) if why else (pose, None)


def box_fit(box_xywh, camera: Camera, pose: PlanePose, container: Container) -> str | None:
    """Why a pose does not fit a detection box (its outline `BOX_SIZE_RATIO` times too tall or short, or not seen), or None.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> cam = Camera.from_intrinsics(600, 600, 319.5, 239.5, 640, 480)
    >>> table = Plane([0.0, -np.cos(0.4), -np.sin(0.4)], 0.25)
    >>> c = cylinder("c", outer_radius=0.03, height=0.09, wall=0.002, bottom=0.003)
    >>> p = pose_from_position([0.02, 0.6], table, c)
    >>> box_fit([300, 200, 60, 100], cam, p, c) is None, box_fit([300, 200, 60, 900], cam, p, c)
    (True, 'the container there would look 0.11 times as tall as the box (outline 99 px, box 900 px)')
    """
    from ..projection import silhouette_polygon

    b = as_matrix("box_xywh", box_xywh, (4,))
    if not (b[2] > 0 and b[3] > 0):
        raise InputError(f"`box_xywh` must have width and height > 0, got {b.tolist()}")
    hull = silhouette_polygon(camera, pose.camera_from_container, container, segments=32)
    if len(hull) < 3:
        return "the container there would not be seen"
    tall = float(hull[:, 1].max() - hull[:, 1].min())
    ratio = tall / float(b[3])
    if not 1.0 / BOX_SIZE_RATIO <= ratio <= BOX_SIZE_RATIO:
        return f"the container there would look {ratio:.2g} times as tall as the box (outline {tall:.0f} px, box {b[3]:.0f} px)"
    return None
