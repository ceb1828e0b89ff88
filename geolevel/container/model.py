"""The container: an outer solid and an inner cavity, and what a liquid plane does in it.

A `Container` lives in its own frame (origin at the centre of the outer bottom, +z along the
axis toward the opening, metres; see `geolevel.conventions`). "Up" is gravity's opposite
expressed in that frame: ``(0, 0, 1)`` for a container standing upright, anything else for a
tilted or lying one. The liquid surface stays level: it is the plane perpendicular to up at
``height`` above the cavity's lowest point along up.

Examples
--------
>>> import numpy as np
>>> from geolevel.container import cylinder
>>> beaker = cylinder("beaker", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
>>> round(beaker.volume(0.04) * 1e6, 3)  # mL below 40 mm
136.848
>>> round(beaker.height_for_volume(136.848e-6), 6)
0.04
>>> tilted = [np.sin(0.3), 0.0, np.cos(0.3)]
>>> round(beaker.volume(beaker.height_for_volume(1e-4, up=tilted), up=tilted) * 1e6, 9)
100.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..errors import DTypeError, GeometryError, InputError
from ..tolerances import HEIGHT_XTOL_M
from ..transforms import apply, as_rigid
from ..validate import as_direction, as_int, as_points, as_scalar
from . import meshes
from .meshes import TOP
from .solids import FrustumSolid, MeshSolid, RayHits, Section

UPRIGHT = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class ContactCurve:
    """Where the liquid surface meets the cavity: a closed loop in the container frame.

    Attributes
    ----------
    points_in_container : (N, 3) float64 array
        Loop points (m), evenly spaced by arc length, counter-clockwise seen from above.
    parts : (N,) int64 array
        SIDE (the wall), BOTTOM or TOP (the opening) of the cavity at each point.
    height : float
        Liquid height (m) above the cavity's lowest point along up.
    up_in_container : (3,) float64 array
        Unit up direction.
    offset : float
        The plane is ``dot(up_in_container, x) = offset``.
    """

    points_in_container: np.ndarray
    parts: np.ndarray
    height: float
    up_in_container: np.ndarray
    offset: float

    @property
    def empty(self) -> bool:
        """True when there is no liquid surface (height 0, or the plane misses the cavity)."""
        return len(self.points_in_container) == 0

    @property
    def on_wall(self) -> np.ndarray:
        """``(N,)`` bool: the point lies on the side wall (not the bottom, not the opening)."""
        return self.parts == meshes.SIDE


@dataclass(frozen=True, eq=False)
class Container:
    """A transparent container: outer solid, inner cavity, and the spec it was built from.

    Build one with `geolevel.container.cylinder`, `frustum`, `box`, `from_mesh`, from a
    ``containers.json``/catalog entry with `geolevel.container.from_spec`, or by name with
    `geolevel.catalog.load`.

    Attributes
    ----------
    name : str
    kind : str
        ``"cylinder"``, ``"frustum"``, ``"box"`` or ``"mesh"``: the dataset-format kind.
    outer, cavity : FrustumSolid, BoxSolid or MeshSolid
        The outer solid and the inner cavity, closed at the opening (part TOP).
    spec : mapping
        The entry it was built from, in file units (mm), for writing it back.
    model_from_container : (4, 4) float64 array
        Placement of the container frame in a BOP model frame (m).
    """

    name: str
    kind: str
    outer: object
    cavity: object
    spec: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    model_from_container: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        T = as_rigid("model_from_container", self.model_from_container)
        T.setflags(write=False)
        object.__setattr__(self, "model_from_container", T)
        object.__setattr__(self, "spec", MappingProxyType(dict(self.spec)))
        # Meshes depend only on the (immutable) solids: built once per segment count.
        object.__setattr__(self, "_meshes", {})

    @property
    def material(self) -> str | None:
        """Wall material from the spec (``"glass"``, ``"polystyrene"``...), if given."""
        return self.spec.get("material")

    @property
    def nominal_capacity_ml(self) -> float | None:
        """The maker's nominal capacity (mL) from the spec, if given."""
        v = self.spec.get("capacity_ml")
        return None if v is None else float(v)

    @property
    def height(self) -> float:
        """Outer height (m) along the container's axis."""
        return self.outer.support(np.array(UPRIGHT))[1]

    def inner_bottom(self, up=UPRIGHT) -> float:
        """``dot(up, x)`` at the cavity's lowest point: where liquid height 0 is."""
        return self._inner_bottom(as_direction("up", up))

    # The public methods check ``up`` once and pass the unit vector on to these twins.
    def _inner_bottom(self, u) -> float:
        """`inner_bottom` of a unit ``(3,)`` array ``u`` (not checked)."""
        return float(self.cavity._support(u)[0])

    def _max_height(self, u) -> float:
        """`max_height` of a unit ``(3,)`` array ``u`` (not checked)."""
        return float(max(0.0, _opening_min(self.cavity, u) - self._inner_bottom(u)))

    def max_height(self, up=UPRIGHT) -> float:
        """Highest liquid height (m) before the liquid reaches the opening's lowest point.

        Examples
        --------
        >>> from geolevel.container import cylinder
        >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> round(c.max_height(), 12)
        0.098
        """
        return self._max_height(as_direction("up", up))

    def liquid_plane(self, height, up=UPRIGHT) -> tuple[np.ndarray, float]:
        """The liquid surface ``dot(n, x) = offset`` in the container frame: ``(n, offset)``."""
        u = as_direction("up", up)
        h = as_scalar("height", height, nonnegative=True)
        return u, float(self._inner_bottom(u) + h)

    def _check_height(self, height, u) -> float:
        h = as_scalar("height", height, nonnegative=True)
        hmax = self._max_height(u)
        if h > hmax * (1 + 1e-12) + HEIGHT_XTOL_M:
            raise InputError(
                f"`height` {h * 1e3:.3f} mm is above the opening of {self.name!r} "
                f"({hmax * 1e3:.3f} mm for this up): the liquid would spill"
            )
        return h

    def volume(self, height, up=UPRIGHT) -> float:
        """Liquid volume (m^3) below a level surface at ``height`` (m) above the inner bottom.

        Exact for cylinders, frustums and boxes, exact for the mesh of a mesh container.

        Raises
        ------
        InputError
            ``height`` negative, not finite, or above the opening (the liquid would spill).

        Examples
        --------
        >>> from geolevel.container import box
        >>> flask = box("f", width=0.1, depth=0.04, height=0.15, wall=0.001, bottom=0.001, closed=True)
        >>> round(flask.volume(0.01, up=[0, 1, 0]) * 1e6, 3)  # lying flat on its broad side
        145.04
        """
        u = as_direction("up", up)
        h = self._check_height(height, u)
        return float(self.cavity.volume_below(u, self._inner_bottom(u) + h))

    def capacity(self, up=UPRIGHT) -> float:
        """Volume (m^3) at `max_height`: the brimful volume for this up."""
        u = as_direction("up", up)
        return self.volume(self._max_height(u), u)

    def height_for_volume(self, volume, up=UPRIGHT) -> float:
        """Liquid height (m) that holds ``volume`` (m^3): the inverse of `volume`, to 1 nm.

        Raises
        ------
        InputError
            ``volume`` negative, not finite, or more than the container holds for this up.
        """
        u = as_direction("up", up)
        v = as_scalar("volume", volume, nonnegative=True)
        hmax = self._max_height(u)
        vmax = self.volume(hmax, u)
        if v > vmax * (1 + 1e-12):
            raise InputError(
                f"`volume` {v * 1e6:.3f} mL is more than {self.name!r} holds for this up ({vmax * 1e6:.3f} mL)"
            )
        if v == 0.0:
            return 0.0
        if v >= vmax:
            return hmax
        from scipy import optimize  # imported on first use: `import geolevel` stays fast

        base = self._inner_bottom(u)
        return float(
            optimize.brentq(lambda h: self.cavity.volume_below(u, base + h) - v, 0.0, hmax, xtol=HEIGHT_XTOL_M, rtol=4 * np.finfo(float).eps)
        )

    def contact_curve(self, height, up=UPRIGHT, n: int = 256) -> ContactCurve:
        """The liquid surface's boundary in the cavity at ``height``: a closed loop of ``n`` points.

        Empty at height 0 (no surface) and wherever the plane misses the cavity. At the brim of
        an upright container the plane is the opening's own: the loop is the rim's inner edge
        (the limit from below, cut `HEIGHT_XTOL_M` under it).

        Examples
        --------
        >>> from geolevel.container import cylinder
        >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> cc = c.contact_curve(0.05, n=8)
        >>> np.allclose(np.linalg.norm(cc.points_in_container[:, :2], axis=1), 0.019)
        True
        >>> bool(cc.on_wall.all())
        True
        """
        u = as_direction("up", up)
        h = self._check_height(height, u)
        n = as_int("n", n, minimum=3)  # a closed loop
        offset = self._inner_bottom(u) + h
        sec: Section = self.cavity.section(u, offset, n) if h > 0 else Section()
        if h > 0 and len(sec.points) == 0 and h >= self._max_height(u) - HEIGHT_XTOL_M:
            # The plane of an upright brim holds the opening itself: no crossing with the wall.
            sec = self.cavity.section(u, offset - HEIGHT_XTOL_M, n)
        return ContactCurve(sec.points, sec.parts, h, u, offset)

    @property
    def is_open(self) -> bool:
        """The cavity has an opening (a beaker, a tube without its cap); False for a sealed flask or mesh.

        Examples
        --------
        >>> from geolevel.container import box, cylinder
        >>> cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002).is_open
        True
        >>> box("f", width=0.06, depth=0.03, height=0.09, wall=0.002, bottom=0.002, closed=True).is_open
        False
        """
        c = self.cavity
        return isinstance(c, FrustumSolid) or bool(np.any(c.labels == TOP))

    @property
    def wall_thickness(self) -> float | None:
        """Side-wall thickness (m): a parametric container's, or a mesh container's whose entry gives it (a cavity derived from the wall); None for other meshes."""
        w = self.spec.get("wall")
        return None if w is None else float(w) / 1000.0

    def wall_points(self, heights, up=UPRIGHT, n: int = 96):
        """Inner-wall points where level surfaces at ``heights`` (m) meet the side, vectorized.

        ``n`` generators around the wall; NaN where a surface meets the bottom or the opening
        instead. Mesh containers have no generators: their points come from exact sections, and
        their normals are the sections' outward normals in the level plane.

        Returns
        -------
        points : (J, n, 3) float64 array (m, container frame)
        normals : (J, n, 3) float64 array
            Unit normals of the inner wall pointing out of the cavity (into the wall).

        Examples
        --------
        >>> from geolevel.container import cylinder
        >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> p, nrm = c.wall_points([0.01, 0.05], n=8)
        >>> p.shape, round(float(p[1, 0, 2]), 12)
        ((2, 8, 3), 0.052)
        """
        u = as_direction("up", up)
        hs = _heights(heights)
        n = as_int("n", n, minimum=3)  # generators around a closed wall (and a mesh section's loop)
        return self._wall_points(hs, u, n)

    def _wall_points(self, hs, u, n: int = 96):
        """`wall_points` at ``(J,)`` float64 heights ``hs`` for a unit ``(3,)`` array ``u`` (not checked)."""
        offsets = self._inner_bottom(u) + hs
        if hasattr(self.cavity, "_wall_points"):
            return self.cavity._wall_points(u, offsets, n)
        pts = np.full((len(hs), n, 3), np.nan)
        nrm = np.full((len(hs), n, 3), np.nan)
        for j, off in enumerate(offsets):
            sec = self.cavity.section(u, off, n)
            if not sec.empty:
                pts[j] = sec.points
                # The loop runs counter-clockwise seen from up: tangent x up points out of the
                # cavity, in the level plane (the wall's slope is not in it).
                t = np.roll(sec.points, -1, axis=0) - np.roll(sec.points, 1, axis=0)
                out = np.cross(t, u)
                nrm[j] = out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)
        return pts, nrm

    def heights_of(self, points_in_container, up=UPRIGHT) -> np.ndarray:
        """Heights (m) of points above the cavity's lowest point along up, ``(N,)``.

        Examples
        --------
        >>> from geolevel.container import cylinder
        >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> c.heights_of(np.array([[0.0, 0.0, 0.012]])).round(12)
        array([0.01])
        """
        u = as_direction("up", up)
        P = as_points("points_in_container", points_in_container, 3)
        return P @ u - self._inner_bottom(u)

    def intersect_inner(self, origins_in_container, directions_in_container) -> RayHits:
        """Rays (container frame) against the inner cavity surface (wall, bottom, opening)."""
        return self.cavity.intersect(origins_in_container, directions_in_container)

    def intersect_outer(self, origins_in_container, directions_in_container) -> RayHits:
        """Rays (container frame) against the outer surface."""
        return self.outer.intersect(origins_in_container, directions_in_container)

    def holds_camera(self, camera_from_container) -> bool:
        """Whether the camera of a rigid ``camera_from_container`` sits inside the outer solid.

        No real view does: such a pose is almost always metres taken for mm, or the reverse.

        Examples
        --------
        >>> from geolevel.container import cylinder
        >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> inside, ahead = np.eye(4), np.eye(4)
        >>> inside[2, 3], ahead[2, 3] = -0.05, 0.5   # the camera 5 cm up the axis; half a metre below the base
        >>> c.holds_camera(inside), c.holds_camera(ahead)
        (True, False)
        """
        T = np.asarray(camera_from_container, dtype=np.float64)
        centre = -T[:3, :3].T @ T[:3, 3]   # the camera's centre in the container frame
        hits = self.intersect_outer(centre[None, :], np.array([[0.0, 0.0, 1.0]]))
        return bool(hits.hit[0] and hits.t_near[0] <= 0 <= hits.t_far[0])

    def volume_table(self, heights, up=UPRIGHT) -> np.ndarray:
        """Volumes (m^3) at each of ``heights`` (m): the height-to-volume table.

        Examples
        --------
        >>> from geolevel.container import cylinder
        >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
        >>> (c.volume_table([0.0, 0.01]) * 1e6).round(4)  # mL
        array([ 0.    , 11.3411])
        """
        hs = np.asarray(heights, dtype=np.float64).reshape(-1)
        return np.array([self.volume(h, up) for h in hs])

    def _mesh(self, which: str, solid, segments: int):
        segments = _segments(segments)
        key = (which, segments)
        if key not in self._meshes:
            v, f = solid.mesh(segments)
            v, f = np.array(v, dtype=np.float64), np.array(f, dtype=np.int64)
            v.setflags(write=False)
            f.setflags(write=False)
            self._meshes[key] = (v, f)
        return self._meshes[key]

    def outer_mesh(self, segments: int = 128):
        """Closed outer mesh ``(vertices, faces)`` (m, container frame; read-only, cached)."""
        return self._mesh("outer", self.outer, segments)

    def cavity_mesh(self, segments: int = 128):
        """Closed cavity mesh ``(vertices, faces)``, closed across the opening (read-only, cached)."""
        return self._mesh("cavity", self.cavity, segments)

    def wall_mesh(self, segments: int = 128):
        """Closed mesh of the wall material (outer solid minus cavity), outward faces.

        Raises
        ------
        GeometryError
            For mesh containers, whose wall is their outer mesh minus their inner mesh and has no
            boolean here: render those from `outer_mesh` and `cavity_mesh`.
        """
        segments = _segments(segments)
        o, c = self.outer, self.cavity
        if isinstance(o, FrustumSolid):
            prof = [(0.0, o.z0), (o.r0, o.z0), (o.r1, o.z1), (c.r1, c.z1), (c.r0, c.z0), (0.0, c.z0)]
            return meshes.lathe(prof, segments)
        if self.kind == "box":
            if self.spec.get("closed"):
                vo, fo = o.mesh()
                vc, fc = c.mesh()
                # Two nested closed shells, the inner one reversed: a valid closed wall solid.
                return np.vstack([vo, vc]), np.vstack([fo, fc[:, ::-1] + len(vo)])
            return meshes.open_box_shell((o.half_x, o.half_y), (c.half_x, c.half_y), c.z0, o.z1)
        raise GeometryError(f"{self.name!r}: a mesh container has no wall mesh; use outer_mesh and cavity_mesh")

    def liquid_mesh(self, height, up=UPRIGHT, segments: int = 128):
        """Closed mesh of the liquid body at ``height`` (cavity below the level surface)."""
        u = as_direction("up", up)
        h = self._check_height(height, u)
        v, f = self.cavity.mesh(_segments(segments))
        return meshes.clip_below(v, f, u, self._inner_bottom(u) + h)

    def to_model(self, points_in_container) -> np.ndarray:
        """Points from the container frame to the BOP model frame (m)."""
        return apply(self.model_from_container, points_in_container)


def _segments(segments) -> int:
    """``segments`` around the axis of a mesh of revolution: an int >= 3 (fewer enclose no volume)."""
    return as_int("segments", segments, minimum=3)


def _heights(heights) -> np.ndarray:
    """``heights`` (m; a number or an array of any shape) as a flat finite float64 array."""
    if isinstance(heights, (str, bytes)) or heights is None:
        raise DTypeError(f"`heights` must be a number or an array of numbers (m), got {type(heights).__name__} {heights!r}")
    try:
        hs = np.asarray(heights, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise DTypeError(f"`heights` must be a number or an array of numbers (m), got {type(heights).__name__}") from None
    if not np.all(np.isfinite(hs)):
        raise InputError(f"`heights` must be finite, got {int(np.sum(~np.isfinite(hs)))} non-finite values")
    return hs


def _opening_min(cavity, u) -> float:
    """Lowest ``dot(u, x)`` over the cavity's opening (its TOP part)."""
    if isinstance(cavity, FrustumSolid):
        return u[2] * cavity.z1 - cavity.r1 * float(np.hypot(u[0], u[1]))
    if isinstance(cavity, MeshSolid):
        top = cavity.faces[cavity.labels == TOP]
        if len(top) == 0:  # a closed vessel: the liquid can fill it entirely
            return cavity._support(u)[1]
        return float((cavity.vertices[np.unique(top)] @ u).min())
    raise GeometryError(f"unknown cavity type {type(cavity).__name__}")


def check_placements(placements) -> list:
    """``placements`` as a list of ``(Container, rigid (4, 4) camera_from_container)``, or an error naming the bad one.

    Examples
    --------
    >>> from geolevel.container import cylinder
    >>> len(check_placements([(cylinder("c", outer_radius=0.03, height=0.1, wall=0.002, bottom=0.003), np.eye(4))]))
    1
    >>> check_placements([("beaker-250ml", np.eye(4))])
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `placements[0][0]` must be a geolevel Container, got str
    """
    if placements is None or isinstance(placements, (str, bytes)) or not hasattr(placements, "__iter__"):
        raise DTypeError(f"`placements` must be a sequence of (Container, camera_from_container) pairs, got {type(placements).__name__}")
    items = []
    for i, p in enumerate(placements):
        if not (isinstance(p, (tuple, list)) and len(p) == 2):
            raise DTypeError(f"`placements[{i}]` must be a (Container, camera_from_container) pair, got {type(p).__name__}"
                             + (f" of {len(p)}" if isinstance(p, (tuple, list)) else ""))
        if not isinstance(p[0], Container):
            raise DTypeError(f"`placements[{i}][0]` must be a geolevel Container, got {type(p[0]).__name__}")
        items.append((p[0], as_rigid(f"placements[{i}]", p[1])))
    return items
