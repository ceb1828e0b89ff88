"""Triangle meshes of container solids, and exact plane operations on closed meshes.

Pure functions on ``(V, 3)`` vertex and ``(F, 3)`` face arrays (metres, container frame):
building lathe and box meshes, the volume of a closed mesh below a plane (exact for the mesh),
and the section of a mesh by a plane chained into closed loops.

Examples
--------
>>> import numpy as np
>>> v, f = lathe([(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.0)], segments=256)
>>> round(volume_below(v, f, np.array([0, 0, 1.0]), 1.0) / np.pi, 3)  # half a cylinder r=1, h=2
1.0
"""

from __future__ import annotations

import numpy as np

from ..tolerances import MESH_WELD_M, NORM_EPS
from ..validate import as_int

#: Face labels: which part of a solid's boundary a face (or a section point) lies on.
SIDE, BOTTOM, TOP = 0, 1, 2


def lathe(profile_rz, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed mesh of revolution about z from a profile of ``(r, z)`` points.

    The profile runs from a point on the axis (r = 0) to another point on the axis, with the
    solid to its left when r is drawn to the right and z up (so faces point outward).

    Returns
    -------
    vertices : (V, 3) float64 array
    faces : (F, 3) int64 array, outward (counter-clockwise seen from outside)

    Raises
    ------
    DTypeError, InputError
        ``segments`` not an integer >= 3 (fewer segments enclose no volume).

    Examples
    --------
    >>> v, f = lathe([(0, 0), (1, 0), (1, 1), (0, 1)], segments=8)
    >>> v.shape, f.shape
    ((18, 3), (32, 3))
    """
    segments = as_int("segments", segments, minimum=3)
    prof = np.asarray(profile_rz, dtype=np.float64)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    c, s = np.cos(phi), np.sin(phi)
    verts, rings = [], []
    for r, z in prof:
        start = len(verts)
        if r <= 0.0:
            verts.append((0.0, 0.0, z))
            rings.append(np.full(segments, start))
        else:
            verts.extend(zip(r * c, r * s, np.full(segments, z)))
            rings.append(start + np.arange(segments))
    faces = []
    nxt = np.roll(np.arange(segments), -1)
    for a, b in zip(rings[:-1], rings[1:]):
        # Quad (a_j, a_j+1, b_j+1, b_j), split in two; drop triangles degenerate on the axis.
        t1 = np.stack([a, a[nxt], b[nxt]], axis=1)
        t2 = np.stack([a, b[nxt], b], axis=1)
        for t in (t1, t2):
            keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
            faces.append(t[keep])
    return np.asarray(verts, dtype=np.float64), np.concatenate(faces).astype(np.int64)


def box(half_x: float, half_y: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed axis-aligned box mesh ``[-hx, hx] x [-hy, hy] x [z0, z1]``, outward faces.

    Examples
    --------
    >>> v, f = box(1, 1, 0, 1)
    >>> v.shape, f.shape
    ((8, 3), (12, 3))
    """
    x, y = half_x, half_y
    v = np.array(
        [[-x, -y, z0], [x, -y, z0], [x, y, z0], [-x, y, z0], [-x, -y, z1], [x, -y, z1], [x, y, z1], [-x, y, z1]],
        dtype=np.float64,
    )
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    return v, np.asarray(f, dtype=np.int64)


def open_box_shell(outer_half, inner_half, z_bottom_inner: float, height: float):
    """Closed mesh of a box-shaped wall: an outer box minus an inner box open at ``z = height``.

    Parameters
    ----------
    outer_half, inner_half : (2,) floats
        Half extents in x and y of the outer box and of the cavity.

    Examples
    --------
    >>> v, f = open_box_shell((1, 1), (0.9, 0.9), 0.1, 1.0)
    >>> v.shape, f.shape
    ((16, 3), (28, 3))
    """
    vo, fo = box(outer_half[0], outer_half[1], 0.0, height)
    vi, fi = box(inner_half[0], inner_half[1], z_bottom_inner, height)
    # Drop both top faces (indices 2, 3 of `box`), flip the cavity, join the rims with a ring.
    fo = np.delete(fo, [2, 3], axis=0)
    fi = np.delete(fi, [2, 3], axis=0)[:, ::-1] + 8
    ring = []
    top_o, top_i = [4, 5, 6, 7], [12, 13, 14, 15]
    for k in range(4):
        a, b = top_o[k], top_o[(k + 1) % 4]
        c, d = top_i[(k + 1) % 4], top_i[k]
        ring += [(a, b, c), (a, c, d)]
    return np.vstack([vo, vi]), np.vstack([fo, fi, np.asarray(ring)]).astype(np.int64)


def face_labels(vertices: np.ndarray, faces: np.ndarray, atol: float = 1e-9) -> np.ndarray:
    """``(F,)`` labels SIDE / BOTTOM / TOP: flat faces at the lowest / highest z facing down / up.

    Examples
    --------
    >>> v, f = box(1, 1, 0, 1)
    >>> face_labels(v, f).tolist()
    [1, 1, 2, 2, 0, 0, 0, 0, 0, 0, 0, 0]
    """
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nz = n[:, 2] / np.maximum(np.linalg.norm(n, axis=1), NORM_EPS)
    zmin, zmax = vertices[:, 2].min(), vertices[:, 2].max()
    labels = np.full(len(faces), SIDE, dtype=np.int64)
    flat_low = np.all(np.abs(tri[:, :, 2] - zmin) < atol, axis=1)
    flat_high = np.all(np.abs(tri[:, :, 2] - zmax) < atol, axis=1)
    labels[flat_low & (nz < -0.5)] = BOTTOM
    labels[flat_high & (nz > 0.5)] = TOP
    return labels


def _clip_polygons(tri: np.ndarray, dist: np.ndarray):
    """Clip triangles to ``dist <= 0``; yields (points, count) per triangle as padded arrays."""
    # Sutherland-Hodgman for one plane on all triangles at once: the result has <= 4 vertices.
    n = len(tri)
    out = np.zeros((n, 4, 3))
    count = np.zeros(n, dtype=np.int64)
    for k in range(3):
        a, b = tri[:, k], tri[:, (k + 1) % 3]
        da, db = dist[:, k], dist[:, (k + 1) % 3]
        a_in = da <= 0
        idx = np.nonzero(a_in)[0]
        out[idx, count[idx]] = a[idx]
        count[idx] += 1
        cross = (da <= 0) != (db <= 0)
        idx = np.nonzero(cross)[0]
        t = da[idx] / (da[idx] - db[idx])
        out[idx, count[idx]] = a[idx] + t[:, None] * (b[idx] - a[idx])
        count[idx] += 1
    return out, count


def volume_below(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float) -> float:
    """Exact volume of a closed mesh's part with ``dot(normal, x) <= offset``.

    Each face is clipped to the half-space and its signed tetrahedron volume is taken with apex on
    the plane, so the (unbuilt) cap contributes nothing: the sum is exactly the volume of the mesh
    solid below the plane. ``normal`` is a unit vector.

    Examples
    --------
    >>> v, f = box(0.5, 0.5, 0.0, 1.0)
    >>> volume_below(v, f, np.array([0.0, 0.0, 1.0]), 0.25)
    0.25
    """
    tri = vertices[faces]
    apex = normal * offset
    dist = tri @ normal - offset
    below = np.all(dist <= 0, axis=1)
    above = np.all(dist > 0, axis=1)
    full = tri[below] - apex
    vol = np.einsum("ij,ij->i", full[:, 0], np.cross(full[:, 1], full[:, 2])).sum()
    cut = ~(below | above)
    if np.any(cut):
        poly, count = _clip_polygons(tri[cut], dist[cut])
        p = poly - apex
        for j in (1, 2):  # fan (0, j, j+1) over the <= 4 clipped vertices
            ok = count > j + 1
            vol += np.einsum("ij,ij->i", p[ok, 0], np.cross(p[ok, j], p[ok, j + 1])).sum()
    return float(vol) / 6.0


def plane_section(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float, labels=None):
    """The section of a closed mesh by the plane ``dot(normal, x) = offset``, as closed loops.

    Returns
    -------
    list of (points (N, 3) float64, labels (N,) int64)
        One entry per closed loop, longest first; each point is the start of a segment that lies
        on a face with the given label (SIDE when ``labels`` is None).

    Examples
    --------
    >>> v, f = box(1.0, 1.0, 0.0, 1.0)
    >>> loops = plane_section(v, f, np.array([0.0, 0.0, 1.0]), 0.5)
    >>> len(loops), len(loops[0][0])
    (1, 8)
    """
    tri = vertices[faces]
    dist = tri @ normal - offset
    lab = np.zeros(len(faces), dtype=np.int64) if labels is None else np.asarray(labels)
    # Triangles with a strict sign change; vertices exactly on the plane are nudged to the
    # positive side so that every crossing triangle yields exactly one segment.
    d = np.where(dist == 0.0, np.finfo(float).tiny, dist)
    neg = d < 0
    crossing = np.nonzero(neg.any(axis=1) & (~neg).any(axis=1))[0]
    segs = np.zeros((len(crossing), 2, 3))
    for i, fi in enumerate(crossing):
        pts = []
        for k in range(3):
            a, b = k, (k + 1) % 3
            if neg[fi, a] != neg[fi, b]:
                t = d[fi, a] / (d[fi, a] - d[fi, b])
                pts.append(tri[fi, a] + t * (tri[fi, b] - tri[fi, a]))
        # Orient each segment consistently: (face normal x plane normal) direction.
        n = np.cross(tri[fi, 1] - tri[fi, 0], tri[fi, 2] - tri[fi, 0])
        direction = np.cross(normal, n)
        if np.dot(pts[1] - pts[0], direction) < 0:
            pts = pts[::-1]
        segs[i] = pts
    seg_lab = lab[crossing]
    return _chain(segs, seg_lab)


def _chain(segs: np.ndarray, seg_lab: np.ndarray):
    if len(segs) == 0:
        return []
    key = lambda p: tuple(np.round(p / MESH_WELD_M).astype(np.int64))  # noqa: E731
    start = {}
    for i, s in enumerate(segs):
        start.setdefault(key(s[0]), []).append(i)
    used = np.zeros(len(segs), dtype=bool)
    loops = []
    for i0 in range(len(segs)):
        if used[i0]:
            continue
        pts, labs, i = [], [], i0
        while i is not None and not used[i]:
            used[i] = True
            pts.append(segs[i, 0])
            labs.append(seg_lab[i])
            nxt = [j for j in start.get(key(segs[i, 1]), []) if not used[j]]
            i = nxt[0] if nxt else None
        if len(pts) >= 3:
            loops.append((np.asarray(pts), np.asarray(labs, dtype=np.int64)))
    loops.sort(key=lambda lp: -_loop_length(lp[0]))
    return loops


def _loop_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(np.vstack([points, points[:1]]), axis=0), axis=1).sum())


def resample_loop(points: np.ndarray, labels: np.ndarray, n: int):
    """Resample a closed loop to ``n`` points evenly spaced by arc length, labels carried along.

    Examples
    --------
    >>> sq = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> p, lab = resample_loop(sq, np.zeros(4, int), 8)
    >>> p[1]
    array([0.5, 0. , 0. ])
    """
    closed = np.vstack([points, points[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.linspace(0.0, cum[-1], n, endpoint=False)
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[idx]) / np.maximum(seg[idx], NORM_EPS)
    out = closed[idx] + t[:, None] * (closed[idx + 1] - closed[idx])
    return out, labels[idx]


def clip_below(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float):
    """Closed mesh of the part of a closed convex-section mesh with ``dot(normal, x) <= offset``.

    Faces are clipped to the half-space; each section loop is closed by a fan around its
    centroid, which is exact for loops that are star-shaped about their centroid (every convex
    cavity; most real containers).

    Examples
    --------
    >>> v, f = box(0.5, 0.5, 0.0, 1.0)
    >>> v2, f2 = clip_below(v, f, np.array([0.0, 0.0, 1.0]), 0.5)
    >>> round(volume_below(v2, f2, np.array([0.0, 0.0, 1.0]), 10.0), 12)
    0.5
    """
    tri = vertices[faces]
    dist = tri @ normal - offset
    poly, count = _clip_polygons(tri, dist)
    out = []
    for j in (1, 2):
        ok = count > j + 1
        out.append(np.stack([poly[ok, 0], poly[ok, j], poly[ok, j + 1]], axis=1))
    for pts, _ in plane_section(vertices, faces, normal, offset):
        c = pts.mean(axis=0)
        nxt = np.roll(pts, -1, axis=0)
        # Section loops run counter-clockwise about +normal; the cap faces +normal.
        out.append(np.stack([np.broadcast_to(c, pts.shape), pts, nxt], axis=1))
    tris = np.concatenate(out) if out else np.zeros((0, 3, 3))
    flat = tris.reshape(-1, 3)
    keys = np.round(flat / MESH_WELD_M).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    new_faces = inverse.reshape(-1, 3)
    good = (new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2]) & (new_faces[:, 0] != new_faces[:, 2])
    return flat[first], new_faces[good].astype(np.int64)
