"""Closed solids of a container's frame: a frustum of revolution, a box, a triangle mesh.

Each solid answers the questions that liquids and cameras ask, in the container frame (m):

- ``support(up)``: the lowest and highest value of ``dot(up, x)`` over the solid;
- ``volume_below(up, offset)``: volume of ``{x in solid : dot(up, x) <= offset}``;
- ``section(up, offset, n)``: the boundary of the solid's cut by that plane, a closed loop of
  points with the part (SIDE, BOTTOM, TOP) of the solid's boundary each lies on;
- ``intersect(origins, directions)``: where rays enter and leave the solid;
- ``mesh(segments)``: a closed triangle mesh for rendering and export.

The public methods validate ``up``; each has a private twin (``_support``, ``_wall_points``)
on a unit ``up`` already checked by its caller, for the containers' own repeated queries.

`FrustumSolid` (cylinders and tapered cylinders) is exact: volumes are integrals of closed-form
circular-segment areas, sections and ray hits are solved analytically. `BoxSolid` is exact
through its (exact) mesh. `MeshSolid` is exact for the mesh it holds.

Examples
--------
>>> import numpy as np
>>> cyl = FrustumSolid(z0=0.0, z1=0.1, r0=0.02, r1=0.02)
>>> round(cyl.volume_below(np.array([0, 0, 1.0]), 0.05) / (np.pi * 0.02**2 * 0.05), 12)
1.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ShapeError
from ..tolerances import NORM_EPS, RAY_T_MIN_M, UPRIGHT_EPS, VOLUME_ATOL_FRACTION, VOLUME_RTOL
from ..validate import as_direction, as_int, as_points
from . import meshes
from .meshes import BOTTOM, SIDE, TOP


@dataclass(frozen=True)
class RayHits:
    """Where rays meet a solid; rows follow the input rays.

    Attributes
    ----------
    t_near, t_far : (N,) float64 arrays
        Ray parameters (m, directions are unit) where each ray enters and leaves the solid; inf
        where it misses. ``t_near`` may be negative for a ray that starts inside.
    hit : (N,) bool array
        The ray meets the solid at some ``t > RAY_T_MIN_M``.
    t : (N,) float64 array
        First meeting ahead of the origin: ``t_near`` if ahead, else ``t_far``; inf on a miss.
    points : (N, 3) float64 array
        ``origin + t * direction`` (NaN on a miss).
    normals : (N, 3) float64 array
        Outward unit normal of the solid at ``points`` (NaN on a miss).
    parts : (N,) int64 array
        SIDE, BOTTOM or TOP at ``points``; -1 on a miss.
    """

    t_near: np.ndarray
    t_far: np.ndarray
    hit: np.ndarray
    t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    parts: np.ndarray


@dataclass(frozen=True)
class Section:
    """A plane's cut through a solid: its boundary as one closed loop (empty if none).

    Attributes
    ----------
    points : (N, 3) float64 array
        Boundary points, counter-clockwise seen from the plane normal, not repeated at the end.
    parts : (N,) int64 array
        SIDE, BOTTOM or TOP of the solid at each point.
    """

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    parts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def empty(self) -> bool:
        """True when the plane misses the solid."""
        return len(self.points) == 0


def _finish_hits(origins, directions, t_near, t_far, normal_fn) -> RayHits:
    ahead_near = t_near > RAY_T_MIN_M
    t = np.where(ahead_near, t_near, t_far)
    hit = np.isfinite(t) & (t > RAY_T_MIN_M) & (t_far >= t_near)
    t = np.where(hit, t, np.inf)
    pts = np.full_like(origins, np.nan)
    pts[hit] = origins[hit] + t[hit, None] * directions[hit]
    normals = np.full_like(origins, np.nan)
    parts = np.full(len(origins), -1, dtype=np.int64)
    if np.any(hit):
        normals[hit], parts[hit] = normal_fn(pts[hit], hit)
    return RayHits(t_near, t_far, hit, t, pts, normals, parts)


def _check_rays(origins, directions):
    o = as_points("origins", origins, 3)
    d = as_points("directions", directions, 3)
    if len(o) != len(d):
        raise ShapeError(f"`origins` and `directions` must have the same length, got {len(o)} and {len(d)}")
    n = np.linalg.norm(d, axis=1)
    if np.any(n < NORM_EPS):
        raise InputError(f"`directions` must be non-zero, got {int(np.sum(n < NORM_EPS))} zero rows")
    return o, d / n[:, None]


@dataclass(frozen=True)
class FrustumSolid:
    """Solid of revolution about z: radius linear from ``r0`` at ``z0`` to ``r1`` at ``z1``.

    A cylinder has ``r0 == r1``. Both radii are > 0 and ``z1 > z0`` (checked by the container).

    Examples
    --------
    >>> FrustumSolid(0.0, 1.0, 1.0, 2.0).radius_at(0.5)
    1.5
    """

    z0: float
    z1: float
    r0: float
    r1: float

    @property
    def slope(self) -> float:
        """dr/dz of the side."""
        return (self.r1 - self.r0) / (self.z1 - self.z0)

    def radius_at(self, z):
        """Radius at height ``z`` (m), extrapolated linearly outside ``[z0, z1]``."""
        return self.r0 + self.slope * (np.asarray(z, dtype=np.float64) - self.z0) if np.ndim(z) else self.r0 + self.slope * (float(z) - self.z0)

    @property
    def volume(self) -> float:
        """Closed-form volume (m^3)."""
        return self._slab_volume(self.z0, self.z1)

    def _slab_volume(self, za: float, zb: float) -> float:
        ra, rb = self.radius_at(za), self.radius_at(zb)
        return math.pi * (zb - za) * (ra * ra + ra * rb + rb * rb) / 3.0

    def support(self, up) -> tuple[float, float]:
        """``(min, max)`` of ``dot(up, x)`` over the solid.

        Examples
        --------
        >>> FrustumSolid(0.0, 1.0, 1.0, 1.0).support(np.array([1.0, 0, 0]))
        (-1.0, 1.0)
        """
        return self._support(as_direction("up", up))

    def _support(self, u) -> tuple[float, float]:
        """`support` of a unit ``(3,)`` array ``u`` (not checked)."""
        s = math.hypot(u[0], u[1])
        ends = [u[2] * self.z0 - self.r0 * s, u[2] * self.z1 - self.r1 * s]
        tops = [u[2] * self.z0 + self.r0 * s, u[2] * self.z1 + self.r1 * s]
        return float(min(ends)), float(max(tops))

    def volume_below(self, up, offset: float) -> float:
        """Volume (m^3) of the part with ``dot(up, x) <= offset``, exact to ~1e-11 relative.

        Examples
        --------
        >>> cyl = FrustumSolid(0.0, 1.0, 1.0, 1.0)
        >>> round(cyl.volume_below(np.array([1.0, 0, 0]), 0.0) / (np.pi / 2), 12)
        1.0
        """
        u = as_direction("up", up)
        c = float(offset)
        lo, hi = self._support(u)
        if c <= lo:
            return 0.0
        if c >= hi:
            return self.volume
        s = math.hypot(u[0], u[1])
        if s < UPRIGHT_EPS:
            # The plane is perpendicular to the axis: a frustum slab, closed form.
            zc = c / u[2]
            if u[2] > 0:
                return float(self._slab_volume(self.z0, min(max(zc, self.z0), self.z1)))
            return float(self._slab_volume(min(max(zc, self.z0), self.z1), self.z1))
        uz, k, r00 = u[2], self.slope, self.r0 - self.slope * self.z0

        def area(z):
            return _disk_part_area(r00 + k * z, (c - uz * z) / s)

        # Breakpoints where the chord is tangent to the section circle: d(z) = +-r(z). One at an
        # end (up to rounding) would split off an empty interval, on which QUADPACK gives up.
        pts = []
        margin = VOLUME_RTOL * (self.z1 - self.z0)
        for sign in (1.0, -1.0):
            den = uz / s + sign * k
            if abs(den) > NORM_EPS:
                z = (c / s - sign * r00) / den
                if self.z0 + margin < z < self.z1 - margin:
                    pts.append(z)
        from scipy import integrate  # imported on first use: `import geolevel` stays fast

        val, _ = integrate.quad(
            area, self.z0, self.z1, points=sorted(pts) or None, epsrel=VOLUME_RTOL,
            epsabs=VOLUME_ATOL_FRACTION * self.volume, limit=200,
        )
        return float(val)

    def section(self, up, offset: float, n: int = 256) -> Section:
        """Boundary of the cut by the plane ``dot(up, x) = offset``, ``n`` points by arc length.

        Examples
        --------
        >>> sec = FrustumSolid(0.0, 1.0, 1.0, 1.0).section(np.array([0, 0, 1.0]), 0.5, n=4)
        >>> np.linalg.norm(sec.points[:, :2], axis=1).round(12), sec.points[:, 2]
        (array([1., 1., 1., 1.]), array([0.5, 0.5, 0.5, 0.5]))
        """
        u = as_direction("up", up)
        c = float(offset)
        n = as_int("n", n, minimum=3)  # a closed loop
        lo, hi = self._support(u)
        if not lo < c < hi:
            return Section()
        m = max(4 * n, 1024)
        phi = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
        w = u[0] * np.cos(phi) + u[1] * np.sin(phi)
        k, r00 = self.slope, self.r0 - self.slope * self.z0
        den = u[2] + k * w
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (c - r00 * w) / den
        ok = np.isfinite(z) & (z >= self.z0) & (z <= self.z1) & (np.abs(den) > NORM_EPS)
        r = r00 + k * z[ok]
        pts = [np.stack([r * np.cos(phi[ok]), r * np.sin(phi[ok]), z[ok]], axis=1)]
        labs = [np.full(int(ok.sum()), SIDE)]
        for zc, rc, lab in ((self.z0, self.r0, BOTTOM), (self.z1, self.r1, TOP)):
            chord = _cap_chord(u, c, zc, rc, m // 4)
            if chord is not None:
                pts.append(chord)
                labs.append(np.full(len(chord), lab))
        P, L = np.concatenate(pts), np.concatenate(labs)
        if len(P) < 3:
            return Section()
        P, L = _order_on_plane(P, L, u)
        P, L = meshes.resample_loop(P, L, n)
        # Resampled points lie on chords between boundary samples (~1e-7 m inside the wall):
        # move each, within the plane, from the centroid of the (convex) cut onto the boundary.
        g = P.mean(axis=0)
        hits = self.intersect(np.broadcast_to(g, P.shape), P - g)
        P = np.where(hits.hit[:, None], hits.points, P)
        L = np.where(hits.hit, hits.parts, L)
        return Section(P, L)

    def wall_points(self, up, offsets, n: int = 96):
        """Side-wall points of the planes ``dot(up, x) = offsets[j]``, fast and vectorized.

        The side is sampled along ``n`` generators (angles ``2 pi i / n``); on each, the plane
        meets the wall at one height, solved in closed form. Where that height falls outside the
        side (the plane meets the bottom or the top there) the point is NaN.

        Returns
        -------
        points : (J, n, 3) float64 array
        normals : (J, n, 3) float64 array
            Outward unit normals of the side there.

        Examples
        --------
        >>> p, nrm = FrustumSolid(0.0, 1.0, 1.0, 1.0).wall_points(np.array([0, 0, 1.0]), [0.5], n=4)
        >>> p[0, :, 2], nrm[0, 0] + 0.0
        (array([0.5, 0.5, 0.5, 0.5]), array([1., 0., 0.]))
        """
        return self._wall_points(as_direction("up", up), offsets, n)

    def _wall_points(self, u, offsets, n: int = 96):
        """`wall_points` for a unit ``(3,)`` array ``u`` (not checked)."""
        c = np.asarray(offsets, dtype=np.float64).reshape(-1, 1)
        phi = 2 * np.pi * np.arange(n) / n
        cp, sp = np.cos(phi), np.sin(phi)
        w = u[0] * cp + u[1] * sp
        k, r00 = self.slope, self.r0 - self.slope * self.z0
        den = u[2] + k * w
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (c - r00 * w) / den
        z = np.where((z >= self.z0) & (z <= self.z1) & (np.abs(den) > NORM_EPS), z, np.nan)
        r = r00 + k * z
        pts = np.empty(z.shape + (3,))
        np.multiply(r, cp, out=pts[..., 0])
        np.multiply(r, sp, out=pts[..., 1])
        pts[..., 2] = z
        nrm = np.empty_like(pts)
        nrm[...] = np.stack([cp, sp, np.full(n, -k)], axis=-1) / math.sqrt(1 + k * k)
        return pts, nrm

    def intersect(self, origins, directions) -> RayHits:
        """Entry and exit of rays ``(N, 3)`` (container frame, m) through the solid.

        Examples
        --------
        >>> h = FrustumSolid(0.0, 1.0, 1.0, 1.0).intersect([[-5.0, 0, 0.5]], [[1.0, 0, 0]])
        >>> h.t_near, h.t_far, h.normals.round(12) + 0.0
        (array([4.]), array([6.]), array([[-1.,  0.,  0.]]))
        """
        o, d = _check_rays(origins, directions)
        k, r00 = self.slope, self.r0 - self.slope * self.z0
        # Side: x^2 + y^2 = (r00 + k z)^2 with r >= 0, z in [z0, z1].
        A = d[:, 0] ** 2 + d[:, 1] ** 2 - (k * d[:, 2]) ** 2
        B = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1] - (r00 + k * o[:, 2]) * k * d[:, 2])
        C = o[:, 0] ** 2 + o[:, 1] ** 2 - (r00 + k * o[:, 2]) ** 2
        cands = []
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = B * B - 4 * A * C
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            lin = np.abs(A) < NORM_EPS
            for sgn in (-1.0, 1.0):
                # Numerically stable roots; the linear case when A ~ 0.
                t = np.where(lin, -C / B, (-B + sgn * sq) / (2 * A))
                z = o[:, 2] + t * d[:, 2]
                ok = np.isfinite(t) & (z >= self.z0) & (z <= self.z1) & (r00 + k * z >= 0)
                cands.append(np.where(ok, t, np.nan))
            for zc, rc in ((self.z0, self.r0), (self.z1, self.r1)):
                t = (zc - o[:, 2]) / d[:, 2]
                p = o + t[:, None] * d
                ok = np.isfinite(t) & (p[:, 0] ** 2 + p[:, 1] ** 2 <= rc * rc)
                cands.append(np.where(ok, t, np.nan))
        T = np.stack(cands, axis=1)
        anyhit = np.any(np.isfinite(T), axis=1)
        with np.errstate(invalid="ignore"):
            t_near = np.where(anyhit, np.nanmin(np.where(anyhit[:, None], T, 0.0), axis=1), np.inf)
            t_far = np.where(anyhit, np.nanmax(np.where(anyhit[:, None], T, 0.0), axis=1), np.inf)
        return _finish_hits(o, d, t_near, t_far, self._normal_at)

    def _part_at(self, p):
        scale = max(self.z1 - self.z0, self.r0, self.r1)
        tol = 1e-9 * scale
        parts = np.full(len(p), SIDE, dtype=np.int64)
        rr = np.hypot(p[:, 0], p[:, 1])
        on_side = np.abs(rr - self.radius_at(p[:, 2])) < tol
        parts[(np.abs(p[:, 2] - self.z0) < tol) & ~on_side] = BOTTOM
        parts[(np.abs(p[:, 2] - self.z1) < tol) & ~on_side] = TOP
        return parts

    def _normal_at(self, p, hit=None):
        parts = self._part_at(p)
        n = np.zeros_like(p)
        rr = np.maximum(np.hypot(p[:, 0], p[:, 1]), NORM_EPS)
        n[:, 0], n[:, 1], n[:, 2] = p[:, 0] / rr, p[:, 1] / rr, -self.slope
        # On the axis (a cap's centre, set below) a cylinder's side normal is (0, 0, 0): no 0/0.
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), NORM_EPS)
        n[parts == BOTTOM] = [0.0, 0.0, -1.0]
        n[parts == TOP] = [0.0, 0.0, 1.0]
        return n, parts

    def mesh(self, segments: int = 128):
        """Closed outward mesh ``(vertices, faces)`` with ``segments`` around the axis."""
        return meshes.lathe([(0.0, self.z0), (self.r0, self.z0), (self.r1, self.z1), (0.0, self.z1)], segments)


def _disk_part_area(r, d):
    """Area of the part ``x <= d`` of a disk of radius ``r`` centred at ``x = 0``.

    A thin segment (``d`` near ``-r``) is ``r^2 (phi - sin phi) / 2`` with ``phi`` its central
    angle, summed as a series: the textbook ``r^2 acos(-d/r) + d sqrt(r^2 - d^2)`` cancels to
    noise there (and even goes negative), which QUADPACK reports as roundoff.

    Examples
    --------
    >>> round(_disk_part_area(1.0, 0.0) / (np.pi / 2), 15), _disk_part_area(1.0, -1.0)
    (1.0, 0.0)
    """
    if d >= r:
        return math.pi * r * r
    if d <= -r:
        return 0.0
    if d > 0.0:
        return math.pi * r * r - _disk_part_area(r, -d)
    phi = 4.0 * math.asin(math.sqrt((r + d) / (2.0 * r)))  # in (0, pi]
    if phi > 1.0:
        return 0.5 * r * r * (phi - math.sin(phi))
    # phi - sin(phi) = phi^3/3! - phi^5/5! + ...; eight terms reach 1e-17 for phi <= 1.
    term, total, p2 = phi**3 / 6.0, 0.0, phi * phi
    for j in range(8):
        total += term
        term *= -p2 / ((2 * j + 4) * (2 * j + 5))
    return 0.5 * r * r * total


def _cap_chord(u, c, zc, rc, m):
    """Points of the line ``dot(u, x) = c`` inside the disk of radius rc at height zc."""
    s = math.hypot(u[0], u[1])
    if s < UPRIGHT_EPS:
        return None
    e = np.array([u[0], u[1]]) / s
    d = (c - u[2] * zc) / s  # signed distance of the chord from the axis, along e
    if abs(d) >= rc:
        return None
    half = math.sqrt(rc * rc - d * d)
    t = np.linspace(-half, half, m)
    perp = np.array([-e[1], e[0]])
    xy = d * e[None, :] + t[:, None] * perp[None, :]
    return np.column_stack([xy, np.full(m, zc)])


def _order_on_plane(P, L, u):
    """Order boundary points of a convex planar region counter-clockwise about ``u``."""
    a = np.cross(u, [1.0, 0, 0]) if abs(u[0]) < 0.9 else np.cross(u, [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    q = P - P.mean(axis=0)
    ang = np.arctan2(q @ b, q @ a)
    order = np.argsort(ang, kind="stable")
    return P[order], L[order]


@dataclass(frozen=True)
class MeshSolid:
    """A closed triangle mesh (container frame, m) as a solid; exact for the mesh it holds.

    Examples
    --------
    >>> v, f = meshes.box(0.5, 0.5, 0.0, 1.0)
    >>> MeshSolid(v, f).volume
    1.0
    """

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray = None

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=np.float64)
        f = np.asarray(self.faces, dtype=np.int64)
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        lab = meshes.face_labels(v, f) if self.labels is None else np.asarray(self.labels, dtype=np.int64)
        object.__setattr__(self, "labels", lab)

    @property
    def volume(self) -> float:
        """Volume (m^3) of the closed mesh."""
        up = np.array([0.0, 0.0, 1.0])
        return meshes.volume_below(self.vertices, self.faces, up, float(self.vertices[:, 2].max()) + 1.0)

    def support(self, up) -> tuple[float, float]:
        """``(min, max)`` of ``dot(up, x)`` over the mesh vertices."""
        return self._support(as_direction("up", up))

    def _support(self, u) -> tuple[float, float]:
        """`support` of a unit ``(3,)`` array ``u`` (not checked)."""
        h = self.vertices @ u
        return float(h.min()), float(h.max())

    def volume_below(self, up, offset: float) -> float:
        """Exact volume (m^3) of the mesh part with ``dot(up, x) <= offset``."""
        u = as_direction("up", up)
        lo, hi = self._support(u)
        if offset <= lo:
            return 0.0
        return meshes.volume_below(self.vertices, self.faces, u, min(float(offset), hi + 1.0))

    def section(self, up, offset: float, n: int = 256) -> Section:
        """The longest closed loop of the plane's cut, ``n`` points by arc length."""
        u = as_direction("up", up)
        n = as_int("n", n, minimum=3)  # a closed loop
        loops = meshes.plane_section(self.vertices, self.faces, u, float(offset), self.labels)
        if not loops:
            return Section()
        P, L = meshes.resample_loop(loops[0][0], loops[0][1], n)
        return Section(P, L)

    def intersect(self, origins, directions) -> RayHits:
        """Nearest two crossings of each ray with the mesh surface (Moller-Trumbore, exact)."""
        o, d = _check_rays(origins, directions)
        tri = self.vertices[self.faces]
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        fn = np.cross(e1, e2)
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), NORM_EPS)
        t_near = np.full(len(o), np.inf)
        t_far = np.full(len(o), np.inf)
        face_near = np.full(len(o), -1)
        face_far = np.full(len(o), -1)
        for i in range(len(o)):
            p = np.cross(d[i], e2)
            det = np.einsum("ij,ij->i", e1, p)
            ok = np.abs(det) > 1e-18
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            s = o[i] - tri[:, 0]
            uu = np.einsum("ij,ij->i", s, p) * inv
            q = np.cross(s, e1)
            vv = (q @ d[i]) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
            good = ok & (uu >= 0) & (vv >= 0) & (uu + vv <= 1)
            idx = np.nonzero(good)[0]
            if len(idx) == 0:
                continue
            order = idx[np.argsort(t[idx])]
            ts = t[order]
            # A ray through an edge or a vertex crosses every face sharing it at the same t:
            # count each entry and each exit there once, or entry and exit would coincide.
            enters = fn[order] @ d[i] < 0
            keep = np.ones(len(order), dtype=bool)
            for flag in (True, False):
                sel = np.nonzero(enters == flag)[0]
                keep[sel[1:]] = np.diff(ts[sel]) > RAY_T_MIN_M
            order, ts = order[keep], ts[keep]
            # A ray starting inside first leaves (t < 0 crossing behind); report bracketing pair.
            ahead = ts > RAY_T_MIN_M
            if not np.any(ahead):
                continue
            j = int(np.argmax(ahead))
            entering = np.dot(fn[order[j]], d[i]) < 0
            if entering:
                t_near[i], face_near[i] = ts[j], order[j]
                if j + 1 < len(ts):
                    t_far[i], face_far[i] = ts[j + 1], order[j + 1]
            else:
                t_near[i] = ts[j - 1] if j > 0 else -np.inf
                t_far[i], face_far[i] = ts[j], order[j]
        first_face = np.where(t_near > RAY_T_MIN_M, face_near, face_far)

        def normal_fn(_pts, hit):
            return fn[first_face[hit]], self.labels[first_face[hit]]

        return _finish_hits(o, d, t_near, t_far, normal_fn)

    def mesh(self, segments: int = 128):
        """The mesh ``(vertices, faces)`` itself (``segments`` is ignored)."""
        return self.vertices, self.faces


@dataclass(frozen=True)
class BoxSolid(MeshSolid):
    """Axis-aligned box ``[-hx, hx] x [-hy, hy] x [z0, z1]``; exact through its 12-face mesh.

    Examples
    --------
    >>> b = BoxSolid.make(0.5, 0.25, 0.0, 1.0)
    >>> b.volume, b.half_x
    (0.5, 0.5)
    """

    half_x: float = 0.0
    half_y: float = 0.0
    z0: float = 0.0
    z1: float = 0.0

    @classmethod
    def make(cls, half_x: float, half_y: float, z0: float, z1: float, opening: bool = True) -> BoxSolid:
        """A box solid from its half extents and z range; without ``opening`` its top is wall."""
        v, f = meshes.box(half_x, half_y, z0, z1)
        labels = meshes.face_labels(v, f)
        if not opening:
            labels[labels == TOP] = SIDE
        return cls(v, f, labels, float(half_x), float(half_y), float(z0), float(z1))

    def wall_points(self, up, offsets, n: int = 96):
        """Wall points of the planes ``dot(up, x) = offsets[j]``, along generators parallel to
        the box axis most aligned with up, evenly spaced around the box; NaN off the wall.

        Returns ``(points (J, n, 3), normals (J, n, 3))`` as `FrustumSolid.wall_points`.

        Examples
        --------
        >>> b = BoxSolid.make(1.0, 1.0, 0.0, 1.0)
        >>> p, _ = b.wall_points(np.array([0, 0, 1.0]), [0.25], n=8)
        >>> p[0, :, 2]
        array([0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25])
        """
        return self._wall_points(as_direction("up", up), offsets, n)

    def _wall_points(self, u, offsets, n: int = 96):
        """`wall_points` for a unit ``(3,)`` array ``u`` (not checked)."""
        c = np.asarray(offsets, dtype=np.float64).reshape(-1, 1)
        lo = np.array([-self.half_x, -self.half_y, self.z0])
        hi = np.array([self.half_x, self.half_y, self.z1])
        a = int(np.argmax(np.abs(u)))
        b_, c_ = [k for k in range(3) if k != a]
        # Perimeter of the cross-section in axes (b_, c_), counter-clockwise, n points.
        sb, sc = hi[b_] - lo[b_], hi[c_] - lo[c_]
        per = 2 * (sb + sc)
        t = (np.arange(n) + 0.5) / n * per
        pb = np.empty(n)
        pc = np.empty(n)
        nb = np.zeros(n)
        nc = np.zeros(n)
        e1, e2, e3 = sb, sb + sc, 2 * sb + sc
        m = t < e1
        pb[m], pc[m], nc[m] = lo[b_] + t[m], lo[c_], -1
        m = (t >= e1) & (t < e2)
        pb[m], pc[m], nb[m] = hi[b_], lo[c_] + (t[m] - e1), 1
        m = (t >= e2) & (t < e3)
        pb[m], pc[m], nc[m] = hi[b_] - (t[m] - e2), hi[c_], 1
        m = t >= e3
        pb[m], pc[m], nb[m] = lo[b_], hi[c_] - (t[m] - e3), -1
        with np.errstate(divide="ignore", invalid="ignore"):
            xa = (c - u[b_] * pb - u[c_] * pc) / u[a]
        xa = np.where((xa >= lo[a]) & (xa <= hi[a]), xa, np.nan)
        pts = np.empty(xa.shape + (3,))
        pts[..., a], pts[..., b_], pts[..., c_] = xa, pb, pc
        pts[np.isnan(xa)] = np.nan
        nrm = np.zeros((n, 3))
        nrm[:, b_], nrm[:, c_] = nb, nc
        on_opening = np.zeros(n, dtype=bool)
        if np.any(self.labels == TOP) and c_ == 2:
            on_opening = nc > 0  # generators on the open top face
        pts[:, on_opening] = np.nan
        return pts, np.broadcast_to(nrm, pts.shape).copy()

    def intersect(self, origins, directions) -> RayHits:
        """Slab-method entry and exit of rays through the box (exact)."""
        o, d = _check_rays(origins, directions)
        lo = np.array([-self.half_x, -self.half_y, self.z0])
        hi = np.array([self.half_x, self.half_y, self.z1])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - o) / d
            t2 = (hi - o) / d
        tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
        # Rays parallel to a slab: inside it -> unbounded, outside -> an empty interval (miss).
        # Set after min/max, which would otherwise turn the empty (inf, -inf) into (-inf, inf).
        par = d == 0
        inside = (o >= lo) & (o <= hi)
        tmin = np.where(par, np.where(inside, -np.inf, np.inf), tmin)
        tmax = np.where(par, np.where(inside, np.inf, -np.inf), tmax)
        t_near, t_far = tmin.max(axis=1), tmax.min(axis=1)
        miss = t_far < t_near
        t_near = np.where(miss, np.inf, t_near)
        t_far = np.where(miss, np.inf, t_far)

        def normal_fn(p, hit=None):
            rel = np.stack([(p - lo), (hi - p)], axis=1)  # distance to each face (N, 2, 3)
            flat = rel.reshape(len(p), 6)
            k = np.argmin(flat, axis=1)
            n = np.zeros_like(p)
            axis, side = k % 3, k // 3
            n[np.arange(len(p)), axis] = np.where(side == 0, -1.0, 1.0)
            parts = np.full(len(p), SIDE, dtype=np.int64)
            parts[(axis == 2) & (side == 0)] = BOTTOM
            parts[(axis == 2) & (side == 1)] = TOP if np.any(self.labels == TOP) else SIDE
            return n, parts

        return _finish_hits(o, d, t_near, t_far, normal_fn)
