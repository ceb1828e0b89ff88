"""Containers from CAD meshes: unit, closedness checks, placement, and the cavity of an outer shell.

A CAD file (STL, OBJ, PLY) holds a triangle mesh in some length unit and some frame. This module
reads it into metres (`load_mesh`), refuses meshes that are not closed solids with outward faces
(`check_solid`), and moves it into the container frame of `geolevel.conventions` (origin at the
centre of the outer bottom, +z along the axis toward the opening; `to_container_frame`).

When only the outer envelope of an open-top container is known (its closed outer solid, flat
across the opening), `derive_cavity` shrinks it by a wall thickness: the cavity is the set of
points of the outer solid farther than ``wall`` from its side and bottom surface (or farther than
``wall`` from the side and above the plane ``bottom`` over the lowest point), cut open at the
plane of the top. The distance is sampled on a voxel grid (exact distances to a dense sampling
of the surface, in a band found with ``scipy.ndimage.distance_transform_edt``) and the cavity
surface is its level set by ``skimage.measure.marching_cubes``. `container_from_cad` puts these
together, and `write_mesh_files` writes the two meshes as a catalog mesh entry expects (mm).

Examples
--------
>>> import trimesh
>>> shell = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=96)
>>> v, f = to_container_frame(shell.vertices, shell.faces)
>>> float(v[:, 2].min()), float(v[:, 2].max())
(0.0, 0.08)
>>> vi, fi = derive_cavity(v, f, wall=0.002, bottom=0.004, pitch=0.0015)
>>> exact = 3.14159265 * 0.028**2 * 0.076
>>> bool(abs(trimesh.Trimesh(vi, fi).volume / exact - 1) < 0.002)
True
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..conventions import MM_PER_M
from ..errors import GeometryError, InputError, MissingFileError
from ..tolerances import FLAT_TOL_FRACTION, HORIZONTAL_NZ, MESH_WELD_M, RAY_T_MIN_M
from ..validate import as_scalar, choice
from .model import Container
from .spec import _check_size, _extra, _name, from_mesh

#: Metres per unit of a CAD file.
UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254}

#: Axis names of a CAD file that may point toward the opening.
AXES = ("x", "y", "z", "-x", "-y", "-z")

#: Default number of voxels along the longest side of the outer mesh: at 100 voxels a 70 x 100 mm
#: beaker with a 2 mm wall has its cavity volume within 0.02 % of the exact one in about 1 s.
DEFAULT_VOXELS = 100

#: ... and at least this many across the shortest side: a 17 mm tube at 100 voxels along its 120 mm
#: (1.2 mm voxels, more than its 0.9 mm wall) is 0.14 % short; 30 across give 0.1 % in 1 s.
DEFAULT_VOXELS_ACROSS = 30

#: Most voxels `derive_cavity` accepts: ~30 bytes each in memory, about 1 GB at this count.
MAX_VOXELS = 30_000_000

#: Grid values closer to the level than this fraction of the pitch are moved off it, so that
#: marching cubes never puts two vertices within trimesh's merge tolerance (1e-8) of each other.
LEVEL_GAP_FRACTION = 1e-3

_ROTATIONS = {
    "z": np.eye(3),
    "-z": np.diag([1.0, -1.0, -1.0]),
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "-y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),
    "-x": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
}


def unit_scale(unit) -> float:
    """Metres per ``unit`` (``"mm"``, ``"cm"``, ``"m"`` or ``"in"``).

    Examples
    --------
    >>> unit_scale("in")
    0.0254
    >>> unit_scale("mmm")
    Traceback (most recent call last):
    ...
    geolevel.errors.InputError: `unit` must be one of ['cm', 'in', 'm', 'mm'], got 'mmm'
    """
    return UNITS[choice("unit", unit, UNITS)]


def check_solid(vertices, faces, source: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """A mesh's vertices and faces if it is a closed, consistently wound solid with outward faces.

    Duplicate vertices are merged first (STL files repeat every vertex per face).

    Parameters
    ----------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    source : str
        What the mesh is (its file), for the messages.

    Returns
    -------
    vertices : (V', 3) float64 array
    faces : (F', 3) int64 array

    Raises
    ------
    GeometryError
        No faces, not watertight (the message counts the open edges), inconsistent winding, or
        inside out (negative volume).

    Examples
    --------
    >>> import trimesh
    >>> m = trimesh.creation.box()
    >>> check_solid(m.vertices, m.faces[2:], "box.stl")
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: box.stl: the mesh is not watertight (closed): 4 open edges; close it before use
    >>> check_solid(m.vertices, m.faces[:, ::-1], "box.stl")
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: box.stl: the mesh is inside out (volume -1 in file units^3 after scaling); flip its faces
    """
    import trimesh

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise GeometryError(f"{source}: the mesh must have (V, 3) vertices and at least one (F, 3) face, got {v.shape} and {f.shape}")
    if not np.all(np.isfinite(v)):
        raise GeometryError(f"{source}: the mesh has {int(np.sum(~np.isfinite(v)))} non-finite vertex coordinates")
    m = trimesh.Trimesh(v, f, process=True)
    if not m.is_watertight:
        edges = m.edges_sorted
        _, counts = np.unique(edges, axis=0, return_counts=True)
        n_open = int(np.sum(counts == 1))
        what = f"{n_open} open edges" if n_open else f"{int(np.sum(counts > 2))} edges shared by more than two faces"
        raise GeometryError(f"{source}: the mesh is not watertight (closed): {what}; close it before use")
    if not m.is_winding_consistent:
        raise GeometryError(f"{source}: the mesh's faces are not consistently wound (some point in, some out)")
    if not m.volume > 0:
        raise GeometryError(f"{source}: the mesh is inside out (volume {m.volume:.3g} in file units^3 after scaling); flip its faces")
    return np.array(m.vertices, dtype=np.float64), np.array(m.faces, dtype=np.int64)


def load_mesh(path, unit) -> tuple[np.ndarray, np.ndarray]:
    """Read a closed mesh file (STL, OBJ, PLY...) in ``unit`` into metres, checked by `check_solid`.

    Parameters
    ----------
    path : str or Path
        The mesh file.
    unit : str
        Its length unit: ``"mm"``, ``"cm"``, ``"m"`` or ``"in"``.

    Returns
    -------
    vertices : (V, 3) float64 array
        Metres, in the file's frame.
    faces : (F, 3) int64 array

    Raises
    ------
    InputError
        An unknown unit.
    MissingFileError
        No such file.
    GeometryError
        An unreadable file, or a mesh that is not a closed solid (the message names the file).

    Examples
    --------
    >>> import tempfile, trimesh
    >>> path = Path(tempfile.mkdtemp()) / "cube.stl"
    >>> _ = trimesh.creation.box(extents=(10, 10, 10)).export(path)
    >>> v, f = load_mesh(path, "mm")
    >>> float(np.ptp(v[:, 0])), f.shape
    (0.01, (12, 3))
    """
    import trimesh

    scale = unit_scale(unit)
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"mesh file {path} does not exist")
    try:
        m = trimesh.load(path, force="mesh", process=True)
    except Exception as err:  # trimesh raises many types for unreadable files
        raise GeometryError(f"{path}: cannot read the mesh: {err}") from err
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise GeometryError(f"{path}: the file holds no triangle faces")
    return check_solid(np.asarray(m.vertices) * scale, np.asarray(m.faces), str(path))


def container_from_mesh_frame(vertices, axis: str = "z") -> np.ndarray:
    """The ``(4, 4)`` transform ``container_from_mesh`` that places an outer mesh in the container frame.

    The mesh's ``axis`` (toward the opening) becomes +z; then the mesh is shifted so that its
    lowest point is at z = 0 and the centre of its bounding box in x and y is on the z axis
    (the axis of a solid of revolution; for other shapes, the middle of the footprint).

    Examples
    --------
    >>> T = container_from_mesh_frame(np.array([[0.0, 1, 2], [1, 3, 4]]), axis="y")
    >>> T[:3, 3].tolist()
    [-0.5, 3.0, -1.0]
    """
    R = _ROTATIONS[choice("axis", axis, AXES)]
    v = np.asarray(vertices, dtype=np.float64) @ R.T
    lo, hi = v.min(axis=0), v.max(axis=0)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]]
    return T


def to_container_frame(vertices, faces, axis: str = "z", container_from_mesh=None) -> tuple[np.ndarray, np.ndarray]:
    """A mesh moved into the container frame (by `container_from_mesh_frame` of itself, or a given one).

    Pass the outer mesh's transform as ``container_from_mesh`` to move its inner mesh with it.

    Examples
    --------
    >>> import trimesh
    >>> m = trimesh.creation.box(extents=(2, 2, 4))
    >>> v, f = to_container_frame(m.vertices, m.faces, axis="-z")
    >>> v.min(axis=0).tolist(), v.max(axis=0).tolist()
    ([-1.0, -1.0, 0.0], [1.0, 1.0, 4.0])
    """
    v = np.asarray(vertices, dtype=np.float64)
    T = container_from_mesh_frame(v, axis) if container_from_mesh is None else np.asarray(container_from_mesh, dtype=np.float64)
    return v @ T[:3, :3].T + T[:3, 3], np.array(faces, dtype=np.int64)


def derive_cavity(outer_vertices, outer_faces, wall, bottom=None, *, pitch=None, source: str = "outer mesh"):
    """The cavity of an open-top container from its closed outer solid and its wall thickness.

    The outer mesh is in the container frame (see `to_container_frame`), closed across the
    opening by flat faces at its highest z. The cavity holds the points of the outer solid whose
    distance to its surface, the opening's faces excepted, is more than ``wall``; with a
    ``bottom``, the distance is to the side only and the cavity starts ``bottom`` above the lowest
    point. It is open at the top: its flat top lies in the plane of the outer's opening.

    Parameters
    ----------
    outer_vertices : (V, 3) float array
        Metres, container frame.
    outer_faces : (F, 3) int array
        Outward faces of a closed mesh.
    wall : float
        Side-wall thickness (m), measured normal to the wall.
    bottom : float, optional
        Base thickness (m), measured up from the outer's lowest point. Default: ``wall``, measured
        normal to the surface everywhere (right for round bottoms).
    pitch : float, optional
        Voxel size (m). Default: the longest side of the mesh's bounding box / `DEFAULT_VOXELS`,
        or the shortest / `DEFAULT_VOXELS_ACROSS` if smaller.
        The error of the cavity's surface is a small fraction of the pitch (the distances at the
        voxels are exact to ~pitch^2 / wall); halving it costs about 8x the time.
    source : str
        What the outer mesh is (its file), for the messages.

    Returns
    -------
    vertices : (V, 3) float64 array
        The cavity's closed mesh (m, container frame).
    faces : (F, 3) int64 array
        Outward faces.

    Raises
    ------
    GeometryError
        A non-positive ``wall`` or ``bottom``, ``bottom`` not below the top, an outer mesh with no
        flat top (no opening), or a wall so thick that no cavity is left.
    InputError
        A pitch that makes more than `MAX_VOXELS` voxels.

    Examples
    --------
    >>> import trimesh
    >>> cube = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    >>> v, f = to_container_frame(cube.vertices, cube.faces)
    >>> vi, fi = derive_cavity(v, f, 0.002, pitch=0.001)
    >>> round(float(trimesh.Trimesh(vi, fi).volume) / (0.046 * 0.046 * 0.048), 2)
    1.0
    >>> derive_cavity(v, f, 0.03, pitch=0.002)
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: outer mesh: `wall` (30 mm) leaves no cavity: no point of the outer solid is farther than about 26 mm from its side and bottom
    """
    from scipy import ndimage, spatial
    from skimage import measure

    v = np.asarray(outer_vertices, dtype=np.float64)
    f = np.asarray(outer_faces, dtype=np.int64)
    w = _length(source, "wall", wall)
    b = None if bottom is None else _length(source, "bottom", bottom)
    lo, hi = v.min(axis=0), v.max(axis=0)
    z_lo, z_hi = float(lo[2]), float(hi[2])
    if b is not None and b >= z_hi - z_lo:
        raise GeometryError(f"{source}: `bottom` ({b * MM_PER_M:g} mm) must be less than the mesh's height ({(z_hi - z_lo) * MM_PER_M:g} mm)")
    if pitch is None:
        h = min(float(np.max(hi - lo)) / DEFAULT_VOXELS, float(np.min(hi - lo)) / DEFAULT_VOXELS_ACROSS)
    else:
        h = _length(source, "pitch", pitch)

    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nz = n[:, 2] / np.maximum(np.linalg.norm(n, axis=1), np.finfo(float).tiny)
    flat = FLAT_TOL_FRACTION * h
    top = np.all(np.abs(tri[:, :, 2] - z_hi) < flat, axis=1) & (nz > HORIZONTAL_NZ)
    if not np.any(top):
        raise GeometryError(
            f"{source}: the mesh has no flat top at its highest z ({z_hi * MM_PER_M:g} mm), so no opening to leave open; "
            "give the inner mesh instead, or close the outer mesh across its opening"
        )
    base = np.zeros(len(f), dtype=bool)
    if b is not None:
        base = np.all(np.abs(tri[:, :, 2] - z_lo) < flat, axis=1) & (nz < -HORIZONTAL_NZ)

    # The distance is to the outer surface with its top (and, with `bottom`, its base) faces
    # replaced by prisms going on beyond the grid: the opening is no wall, nor is the base then.
    reach = w + 6 * h
    below = reach if np.any(base) else 2 * h
    # Grid shifted by an irrational fraction of the pitch, so that no voxel centre lies on a face.
    shift = (math.sqrt(2.0) - 1.0) / 2.0 * h
    margin = [(2 * h, 2 * h), (2 * h, 2 * h), (below, reach)]
    axes = [lo[d] - margin[d][0] + shift + h * np.arange(int(math.ceil((hi[d] - lo[d] + sum(margin[d])) / h)) + 1) for d in range(3)]
    shape = tuple(len(a) for a in axes)
    if math.prod(shape) > MAX_VOXELS:
        raise InputError(f"{source}: `pitch` {h * MM_PER_M:g} mm makes {math.prod(shape)} voxels, more than {MAX_VOXELS}; use a coarser pitch")
    z = axes[2]
    inside = _inside_mask(tri, *axes)
    k_top = int(np.searchsorted(z, z_hi)) - 1
    inside[:, :, k_top + 1:] = inside[:, :, k_top:k_top + 1]
    walls = [tri[~top & ~base], _prism(tri[top], z_hi, z[-1])]
    if np.any(base):
        k_bot = int(np.searchsorted(z, z_lo))
        inside[:, :, :k_bot] = inside[:, :, k_bot:k_bot + 1]
        walls.append(_prism(tri[base], z_lo, z[0]))

    # Exact distances in a band around the level set; elsewhere the sign suffices. The distance
    # to the nearest voxel on the other side bounds the one to the surface: d <= edt <= d + sqrt(3) h.
    edt_in = ndimage.distance_transform_edt(inside, sampling=h)
    edt_out = ndimage.distance_transform_edt(~inside, sampling=h)
    band = np.where(inside, (edt_in >= w - 2 * h) & (edt_in <= w + 4 * h), edt_out <= 2 * h)
    ii, jj, kk = np.nonzero(band)
    points = np.stack([axes[0][ii], axes[1][jj], axes[2][kk]], axis=1)
    tree = spatial.cKDTree(_surface_samples(np.concatenate(walls), h / 2))
    d, _ = tree.query(points, distance_upper_bound=w + 6 * h)
    signed = np.where(inside[band], d, -d)  # negative outside
    field = np.where(inside, np.where(edt_in > w, 10.0 * h, -h), -h - w)  # beyond the band: the sign
    field[band] = np.clip(signed - w, -10.0 * h, 10.0 * h)
    in_solid = inside & ((z >= z_lo) & (z <= z_hi))[None, None, :]
    deepest = float(np.max(edt_in[in_solid], initial=0.0))  # at voxel centres, within a voxel
    field = np.minimum(field, (z_hi - z)[None, None, :])  # the plane of the opening cuts it open
    if b is not None:
        field = np.minimum(field, (z - (z_lo + b))[None, None, :])
    field[[0, -1]] = -h
    field[:, [0, -1]] = -h
    field[:, :, [0, -1]] = -h
    if not np.any(field > 0):
        raise GeometryError(
            f"{source}: `wall` ({w * MM_PER_M:g} mm) leaves no cavity: no point of the outer solid is farther than "
            f"about {deepest * MM_PER_M:.2g} mm from its side{'' if b is not None else ' and bottom'}"
        )
    gap = LEVEL_GAP_FRACTION * h
    field = np.where(np.abs(field) < gap, gap, field)
    index, faces, _, _ = measure.marching_cubes(field, 0.0)
    # skimage returns float32 positions: put the two grid-line coordinates of each vertex back
    # on their grid lines, and the vertices of the cut planes back on the planes, in float64.
    index = index.astype(np.float64)
    on_line = np.abs(index - np.round(index)) < 1e-3
    index[on_line] = np.round(index[on_line])
    verts = np.stack([axes[d][0] + h * index[:, d] for d in range(3)], axis=1)
    for plane in (z_hi,) if b is None else (z_hi, z_lo + b):
        verts[np.abs(verts[:, 2] - plane) < gap, 2] = plane
    faces = faces.astype(np.int64)
    if _signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1]
    return check_solid(verts, faces, f"cavity derived from {source}")


def container_from_cad(name, outer_path, unit="mm", *, inner_path=None, wall=None, bottom=None, axis="z", pitch=None, extra=None) -> Container:
    """A mesh container from a CAD file of its outer solid and either its inner mesh or its wall.

    Parameters
    ----------
    name : str
    outer_path : str or Path
        Closed outer solid (STL/OBJ/PLY...), flat across the opening when ``wall`` is given.
    unit : str
        Length unit of the files: ``"mm"``, ``"cm"``, ``"m"`` or ``"in"``.
    inner_path : str or Path, optional
        Closed cavity mesh in the same unit and frame as the outer one.
    wall, bottom : float, optional
        Wall and base thickness (m) to derive the cavity with (`derive_cavity`) when there is no
        inner mesh.
    axis : str
        Axis of the files that points toward the opening: ``"z"`` (default), ``"y"``, ``"-x"``...
    pitch : float, optional
        Voxel size (m) of `derive_cavity`.
    extra : dict, optional
        Other entry fields (``material``, ``capacity_ml``, ``description``...).

    Raises
    ------
    InputError
        Both or neither of ``inner_path`` and ``wall``; ``bottom`` without ``wall``; a bad ``name``.
    DTypeError
        An ``extra`` that is not a dict.
    GeometryError
        A mesh larger than `~geolevel.container.spec.MAX_DIMENSION_M` along an axis once read in
        ``unit`` (a file in mm read as m?), and the errors of `load_mesh`, `derive_cavity` and
        `~geolevel.container.spec.from_mesh`. ``name``, ``extra`` and the sizes are checked before
        the cavity is derived.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> path = Path(tempfile.mkdtemp()) / "jar.stl"
    >>> _ = trimesh.creation.cylinder(radius=30, height=60, sections=64).export(path)
    >>> jar = container_from_cad("jar", path, "mm", wall=0.002, bottom=0.003, pitch=0.002)
    >>> jar.kind, round(jar.height, 6), round(jar.max_height(), 4)
    ('mesh', 0.06, 0.057)
    >>> container_from_cad("jar", path, "m", wall=0.002)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: 'jar': the outer mesh (.../jar.stl) is 60 m along x, more than 3 m: the file was read in `unit` 'm': is it in a smaller unit?
    """
    name = _name(name)
    extra = _extra(name, extra, "mesh")
    if (inner_path is None) == (wall is None):
        raise InputError("give exactly one of `inner_path` (a cavity mesh) and `wall` (to derive the cavity)")
    if bottom is not None and wall is None:
        raise InputError("`bottom` derives the cavity with `wall`; it cannot go with `inner_path`")
    in_unit = f"the file was read in `unit` {unit!r}: is it in a smaller unit?"
    vo, fo = load_mesh(outer_path, unit)
    _check_size(name, "outer", vo, fo, str(outer_path), in_unit)  # before the cavity is derived
    T = container_from_mesh_frame(vo, axis)
    vo, fo = to_container_frame(vo, fo, container_from_mesh=T)
    if inner_path is not None:
        vi, fi = load_mesh(inner_path, unit)
        _check_size(name, "inner", vi, fi, str(inner_path), in_unit)
        vi, fi = to_container_frame(vi, fi, container_from_mesh=T)
        source = f"{outer_path}, {inner_path}"
        c = from_mesh(name, vo, fo, vi, fi, extra=extra, source=source)
        w = side_wall_thickness(c)
        if w is None or "wall" in c.spec:
            return c
        # The side wall measured between the two meshes (a wall given in ``extra`` wins): the
        # estimator moves the contact line seen through it (`Container.wall_thickness`).
        return replace(c, spec={**c.spec, "wall": round(w * MM_PER_M, 3)})
    else:
        vi, fi = derive_cavity(vo, fo, wall, bottom, pitch=pitch, source=str(outer_path))
        # The wall the cavity was derived with: the estimator moves the contact line seen
        # through it (`Container.wall_thickness`), as for a parametric entry.
        extra = {"wall": round(float(wall) * MM_PER_M, 6), **extra}
    return from_mesh(name, vo, fo, vi, fi, extra=extra, source=str(outer_path),
                     _inner=f"the cavity derived with `wall` {float(wall) * MM_PER_M:g} mm",
                     _hint="a `wall` thin for the voxels of `pitch`? give a finer `pitch`")


#: Cavity faces of the side wall whose outward normal is within this of horizontal count in
#: `side_wall_thickness` (|normal z| below it); at most `_WALL_SAMPLES` of them, strided.
_SIDE_NORMAL_Z, _WALL_SAMPLES = 0.5, 64


def side_wall_thickness(container: Container) -> float | None:
    """Median side-wall thickness (m) of a mesh container, from its cavity out along the normals; None if not measurable.

    A parametric container gives its own (`Container.wall_thickness`).

    The centres of the cavity's side faces (normals within 30 degrees of horizontal, up to 64 of
    them) are followed along their outward normal to the outer surface.

    Examples
    --------
    >>> from geolevel.container import cylinder, from_mesh
    >>> ref = cylinder("b", outer_radius=0.035, height=0.095, wall=0.002, bottom=0.003)
    >>> vo, fo = ref.outer_mesh(128)
    >>> vi, fi = ref.cavity_mesh(128)
    >>> round(side_wall_thickness(from_mesh("b", vo, fo, vi, fi)) * 1e3, 2)   # mm
    2.0
    """
    import trimesh

    if container.kind != "mesh":
        return container.wall_thickness
    cav = container.cavity
    m = trimesh.Trimesh(cav.vertices, cav.faces, process=False)
    n, centre = m.face_normals, m.triangles_center
    side = np.flatnonzero(np.abs(n[:, 2]) < _SIDE_NORMAL_Z)
    if len(side) < 3:
        return None
    side = side[np.unique(np.linspace(0, len(side) - 1, min(len(side), _WALL_SAMPLES)).round().astype(np.int64))]
    hits = container.intersect_outer(centre[side] + RAY_T_MIN_M * n[side], n[side])
    t = hits.t_far[hits.hit & np.isfinite(hits.t_far) & (hits.t_near <= 0)]
    return float(np.median(t)) if len(t) >= 3 else None


def write_mesh_files(container: Container, folder) -> dict:
    """Write a mesh container's meshes (mm) into ``folder``; returns its catalog entry.

    The files are ``<name>.outer.ply`` and ``<name>.inner.ply`` (binary PLY, float64 vertices,
    so that the volumes read back are the ones written), named relative to ``folder`` in the
    entry's ``outer`` and ``inner``.

    Raises
    ------
    GeometryError
        A container that is not a mesh container.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> from geolevel.container import from_spec
    >>> ball = trimesh.creation.icosphere(radius=0.05)
    >>> c = from_mesh("ball", ball.vertices + 0.05, ball.faces, ball.vertices * 0.9 + 0.05, ball.faces)
    >>> folder = tempfile.mkdtemp()
    >>> entry = write_mesh_files(c, folder)
    >>> entry["outer"], entry["inner"]
    ('ball.outer.ply', 'ball.inner.ply')
    >>> from_spec(entry, base_dir=folder).capacity() == c.capacity()
    True
    """
    if container.kind != "mesh":
        raise GeometryError(f"{container.name!r}: only a mesh container has mesh files, got kind {container.kind!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    entry = dict(container.spec)
    for key, solid in (("outer", container.outer), ("inner", container.cavity)):
        file_name = f"{container.name}.{key}.ply"
        write_ply(folder / file_name, np.asarray(solid.vertices) * MM_PER_M, solid.faces)
        entry[key] = file_name
    return entry


def write_ply(path, vertices, faces) -> Path:
    """Write a triangle mesh as binary little-endian PLY with float64 vertices; returns the path.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> m = trimesh.creation.box()
    >>> p = write_ply(Path(tempfile.mkdtemp()) / "box.ply", m.vertices / 3, m.faces)
    >>> bool(np.all(trimesh.load(p).vertices == m.vertices / 3))
    True
    """
    v = np.ascontiguousarray(vertices, dtype="<f8")
    f = np.asarray(faces, dtype=np.int64)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise InputError(f"`faces` must index the {len(v)} vertices, got indices in [{f.min()}, {f.max()}]")
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment geolevel container mesh, mm\n"
        f"element vertex {len(v)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rows = np.zeros(len(f), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    rows["n"] = 3
    rows["idx"] = f
    path = Path(path)
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(v.tobytes())
        out.write(rows.tobytes())
    return path


def _length(source, key, value) -> float:
    try:
        x = as_scalar(key, value)
    except (InputError, TypeError) as err:
        raise GeometryError(f"{source}: {err}") from None
    if not x > 0:
        raise GeometryError(f"{source}: `{key}` must be > 0, got {x * MM_PER_M:g} mm")
    return x


def _signed_volume(v, f) -> float:
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum()) / 6.0


def _inside_mask(tri, x, y, z) -> np.ndarray:
    """``(len(x), len(y), len(z))`` bool: voxel centres inside a closed mesh, by vertical rays.

    Each face crossed by the vertical line of a column adds +1 (facing down: the line enters)
    or -1 (facing up: it leaves) above its crossing height; the running sum is the winding number.
    """
    h = x[1] - x[0]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    keep = area2 != 0  # vertical faces cross no vertical line
    tri, area2 = tri[keep], area2[keep]
    lo, hi = tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1)
    i0 = np.ceil((lo[:, 0] - x[0]) / h).astype(np.int64)
    i1 = np.floor((hi[:, 0] - x[0]) / h).astype(np.int64)
    j0 = np.ceil((lo[:, 1] - y[0]) / h).astype(np.int64)
    j1 = np.floor((hi[:, 1] - y[0]) / h).astype(np.int64)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = ni * nj
    acc = np.zeros((len(x), len(y), len(z) + 1), dtype=np.int32)
    # Columns under each face's bounding box, in chunks to bound the memory.
    starts = np.concatenate([[0], np.cumsum(count)])
    chunk = 2_000_000
    t_first = 0
    while t_first < len(tri):
        t_last = int(np.searchsorted(starts, starts[t_first] + chunk, side="right")) - 1
        t_last = max(t_last, t_first + 1)
        sel = np.arange(t_first, min(t_last, len(tri)))
        cnt = count[sel]
        t = np.repeat(sel, cnt)
        k = np.arange(int(cnt.sum())) - np.repeat(starts[sel] - starts[sel[0]], cnt)
        ii = i0[t] + k // nj[t]
        jj = j0[t] + k % nj[t]
        px, py = x[ii], y[jj]
        T = tri[t]
        w0 = (T[:, 2, 0] - T[:, 1, 0]) * (py - T[:, 1, 1]) - (T[:, 2, 1] - T[:, 1, 1]) * (px - T[:, 1, 0])
        w1 = (T[:, 0, 0] - T[:, 2, 0]) * (py - T[:, 2, 1]) - (T[:, 0, 1] - T[:, 2, 1]) * (px - T[:, 2, 0])
        w2 = (T[:, 1, 0] - T[:, 0, 0]) * (py - T[:, 0, 1]) - (T[:, 1, 1] - T[:, 0, 1]) * (px - T[:, 0, 0])
        s = area2[t]
        hit = ((w0 >= 0) & (w1 >= 0) & (w2 >= 0)) | ((w0 <= 0) & (w1 <= 0) & (w2 <= 0))
        zc = (w0 * T[:, 0, 2] + w1 * T[:, 1, 2] + w2 * T[:, 2, 2])[hit] / s[hit]
        kz = np.searchsorted(z, zc)
        np.add.at(acc, (ii[hit], jj[hit], kz), np.where(s[hit] < 0, 1, -1).astype(np.int32))
        t_first = int(sel[-1]) + 1
    return np.cumsum(acc, axis=2)[:, :, :-1] > 0


def _prism(tri, z_from, z_to) -> np.ndarray:
    """Side faces of the prism swept from the boundary loop(s) of flat faces at ``z_from`` to ``z_to``."""
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    keys = np.round(edges / MESH_WELD_M).astype(np.int64).reshape(len(edges), 6)
    keys = np.where(_lex_less(keys[:, :3], keys[:, 3:])[:, None], keys, np.concatenate([keys[:, 3:], keys[:, :3]], axis=1))
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    rim = edges[counts[inverse.reshape(-1)] == 1]
    a, b = rim[:, 0], rim[:, 1]
    a2, b2 = a.copy(), b.copy()
    a2[:, 2] = b2[:, 2] = z_to
    a[:, 2] = b[:, 2] = z_from
    return np.concatenate([np.stack([a, b, b2], axis=1), np.stack([a, b2, a2], axis=1)])


def _lex_less(p, q) -> np.ndarray:
    """Row-wise lexicographic ``p < q`` of integer rows."""
    diff = p != q
    first = np.argmax(diff, axis=1)
    r = np.arange(len(p))
    return diff.any(axis=1) & (p[r, first] < q[r, first])


def _surface_samples(tri, spacing) -> np.ndarray:
    """Points on triangles no farther than ~``spacing`` from any point of them: a lattice per face.

    The lattice runs along the longest and the shortest edge of each face from their common
    vertex, so that slivers (the long side faces of CAD cylinders) get few points.
    """
    e = np.stack([np.linalg.norm(tri[:, (k + 2) % 3] - tri[:, (k + 1) % 3], axis=1) for k in range(3)], axis=1)
    corner = np.argsort(e, axis=1)[:, 1]  # opposite the middle edge: between the longest and shortest
    r = np.arange(len(tri))
    p0 = tri[r, corner]
    ea = tri[r, (corner + 1) % 3] - p0
    eb = tri[r, (corner + 2) % 3] - p0
    na = np.maximum(np.ceil(np.linalg.norm(ea, axis=1) / spacing), 1).astype(np.int64)
    nb = np.maximum(np.ceil(np.linalg.norm(eb, axis=1) / spacing), 1).astype(np.int64)
    cnt = (na + 1) * (nb + 1)
    t = np.repeat(r, cnt)
    k = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    ua = (k // (nb[t] + 1)) / na[t]
    ub = (k % (nb[t] + 1)) / nb[t]
    ok = ua + ub <= 1.0 + 1e-12
    t, ua, ub = t[ok], ua[ok], ub[ok]
    return p0[t] + ua[:, None] * ea[t] + ub[:, None] * eb[t]


__all__ = [
    "AXES", "DEFAULT_VOXELS", "DEFAULT_VOXELS_ACROSS", "UNITS", "check_solid", "container_from_cad", "container_from_mesh_frame",
    "derive_cavity", "load_mesh", "to_container_frame", "unit_scale", "write_mesh_files", "write_ply",
]
