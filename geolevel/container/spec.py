"""Build containers from dimensions or meshes, and from/to ``containers.json`` entries (mm).

An entry is a JSON object of the dataset format (`../shared/docs/dataset-format.md`)::

    {"kind": "cylinder", "name": "beaker-250ml", "outer_radius": 35, "height": 95,
     "wall": 1.5, "bottom": 2, "material": "glass", "capacity_ml": 250}

Lengths in entries are millimetres; the builders below take metres. Other fields (``source``,
``description``...) are kept and written back unchanged, but for two that are checked:
``capacity_ml`` (the maker's nominal capacity, a number > 0) and ``closed`` (true for a closed
box, see `box`; no other kind has it).

An entry may carry its upright height-to-volume table (`volume_table_entry`)::

    "volume_table": {"height_mm": [0.0, 10.0, ...], "volume_ml": [0.0, 31.4, ...]}

The table is derived data, written for people and other tools to read: the geometry stays the
truth. `from_spec` checks it strictly (exactly those two keys, equal-length lists of finite
numbers, heights increasing from 0 up to the brim, volumes non-decreasing) and checks that it
agrees with the geometry within `VOLUME_TABLE_RTOL` at up to `VOLUME_TABLE_CHECKED_ROWS` rows, so a
table left stale by an edit of the dimensions is an error, not a silent disagreement. A measured
calibration that differs from the geometry does not belong in this key.

The cavity is the outer shape shrunk by ``wall`` at the sides, measured normal to the wall
(a tapered wall of thickness w moves the radius by ``w / cos(taper)``), and by ``bottom`` at the
base. The cavity is open at the top of the outer shape.

Examples
--------
>>> c = from_spec({"kind": "frustum", "name": "cup", "bottom_outer_radius": 30,
...                "top_outer_radius": 45, "height": 150, "wall": 3, "bottom": 8})
>>> round(c.capacity() * 1e6, 1)
550.4
>>> to_spec(c)["top_outer_radius"]
45.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..conventions import ML_PER_M3, MM_PER_M
from ..errors import DTypeError, GeometryError, InputError, MissingFileError, ShapeError
from ..tolerances import MIN_VOLUME_M3, RIGID_ATOL, VOLUME_TABLE_RTOL
from ..transforms import as_rigid
from ..validate import as_array, as_bool, as_points, as_scalar
from .model import UPRIGHT, Container
from .solids import BoxSolid, FrustumSolid, MeshSolid

#: Catalog key of an entry's upright height-to-volume table.
VOLUME_TABLE_KEY = "volume_table"

#: Rows of a stored table compared with the geometry (evenly spaced, first and last included):
#: a mesh volume takes ~10 ms, and a stale table is wrong at nearly every row.
VOLUME_TABLE_CHECKED_ROWS = 11

#: Most rows of a table: 0.01 mm steps over a 1 m tall container.
VOLUME_TABLE_MAX_ROWS = 100_001

#: Required fields (mm) per kind, in the order of the dataset format.
FIELDS = {
    "cylinder": ("outer_radius", "height", "wall", "bottom"),
    "frustum": ("bottom_outer_radius", "top_outer_radius", "height", "wall", "bottom"),
    "box": ("width", "depth", "height", "wall", "bottom"),
    "mesh": ("outer", "inner"),
}


#: Largest dimension (m) of a container, parametric or mesh: a 200 L drum is 0.9 m tall; a length
#: in mm passed as metres (35 for a 35 mm radius) is ten times over it.
MAX_DIMENSION_M = 3.0

#: Least volume of a mesh container's glass (outer minus cavity) as a fraction of the outer
#: volume: a 1 mm steel wall is 0.8 % of a 200 L drum; a cavity that is the outer mesh is 0.
MIN_WALL_VOLUME_FRACTION = 1e-3


def _name(name) -> str:
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"`name` must be a non-empty string, got {name!r}")
    return name


def _extra(name, extra, kind) -> dict:
    """A copy of ``extra`` (the entry's other fields; None is none), which must be a mapping.

    Its ``capacity_ml``, if given (not None), must be a number > 0; ``closed`` is for a box only.
    """
    if extra is None:
        return {}
    if not isinstance(extra, Mapping):
        raise DTypeError(f"`extra` must be a dict of the entry's other fields, or None, got {type(extra).__name__} {extra!r}")
    extra = dict(extra)
    if extra.get("capacity_ml") is not None:
        _positive(repr(name), "capacity_ml", extra["capacity_ml"])
    closed = extra.get("closed", False)
    if kind != "box" and (not isinstance(closed, (bool, np.bool_)) or closed):
        whose = "a mesh's cavity says whether it is closed" if kind == "mesh" else f"a {kind} is open at the top"
        raise GeometryError(f"{name!r}: `closed` is for a box (a T-flask body); {whose}, got `closed` {closed!r}")
    return extra


def _default_placement(height_m: float) -> np.ndarray:
    # BOP models are centred on their bounding box: the container frame sits half a height below.
    T = np.eye(4)
    T[2, 3] = -height_m / 2.0
    return T


def cylinder(name, *, outer_radius, height, wall, bottom, extra=None) -> Container:
    """A cylinder (m): tubes, beakers, bottles, tumblers, the G-Rex.

    Raises
    ------
    GeometryError
        A non-positive dimension, ``wall >= outer_radius`` or ``bottom >= height``.

    Examples
    --------
    >>> cylinder("x", outer_radius=0.01, height=0.05, wall=0.01, bottom=0.001)
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: 'x': `wall` (10 mm) must be less than `outer_radius` (10 mm)
    """
    return frustum(
        name, bottom_outer_radius=outer_radius, top_outer_radius=outer_radius, height=height,
        wall=wall, bottom=bottom, extra=extra, _kind="cylinder",
    )


def frustum(name, *, bottom_outer_radius, top_outer_radius, height, wall, bottom, extra=None, _kind="frustum") -> Container:
    """A tapered cylinder (m): glasses, cups, tapered beakers.

    Examples
    --------
    >>> c = frustum("cup", bottom_outer_radius=0.03, top_outer_radius=0.04, height=0.1, wall=0.002, bottom=0.005)
    >>> round(c.cavity.r1, 6)
    0.03799
    """
    name = _name(name)
    extra = _extra(name, extra, _kind)
    dims = {}
    fields = ("outer_radius", "height", "wall", "bottom") if _kind == "cylinder" else FIELDS["frustum"]
    vals = {"outer_radius": bottom_outer_radius, "bottom_outer_radius": bottom_outer_radius,
            "top_outer_radius": top_outer_radius, "height": height, "wall": wall, "bottom": bottom}
    for key in fields:
        dims[key] = _metres(repr(name), key, vals[key])
    R0, R1, H = float(bottom_outer_radius), float(top_outer_radius), dims["height"]
    w, b = dims["wall"], dims["bottom"]
    if b >= H:
        raise GeometryError(f"{name!r}: `bottom` ({b * MM_PER_M:g} mm) must be less than `height` ({H * MM_PER_M:g} mm)")
    slope = (R1 - R0) / H
    dr = w * math.sqrt(1.0 + slope * slope)  # = w / cos(taper): wall measured normal to itself
    r_at_b = R0 + slope * b
    for label, r_out, r_in in (("bottom", r_at_b, r_at_b - dr), ("top", R1, R1 - dr)):
        if r_in <= 0:
            key = "outer_radius" if _kind == "cylinder" else f"{label}_outer_radius"
            raise GeometryError(
                f"{name!r}: `wall` ({w * MM_PER_M:g} mm) must be less than `{key}` ({r_out * MM_PER_M:g} mm)"
            )
    outer = FrustumSolid(0.0, H, R0, R1)
    cavity = FrustumSolid(b, H, r_at_b - dr, R1 - dr)
    spec = _spec_from(name, _kind, dims, extra)
    return Container(name, _kind, outer, cavity, spec, _placement(name, extra, H))


def box(name, *, width, depth, height, wall, bottom, closed=False, extra=None) -> Container:
    """A box (m): cell-culture flask bodies; x along the width, y the thin side.

    An open box (the default) has its opening at ``z = height``. A ``closed`` box (a T-flask:
    its neck is small and is ignored) has a top wall of thickness ``wall`` and no opening, so it
    holds liquid lying flat as well as standing.

    Raises
    ------
    GeometryError
        A non-positive dimension, ``2 * wall`` not less than ``width`` or ``depth``, ``bottom``
        (closed: ``bottom + wall``) not less than ``height``.
    DTypeError
        A ``closed`` that is not a bool.

    Examples
    --------
    >>> f = box("t25", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015)
    >>> round(f.capacity() * 1e6, 2)
    115.21
    >>> box("t25", width=0.06, depth=0.025, height=0.09, wall=0.0012, bottom=0.0015, closed="no")
    Traceback (most recent call last):
    ...
    geolevel.errors.DTypeError: `closed` must be a bool, got 'no'
    """
    name = _name(name)
    closed = as_bool("closed", closed)
    extra = _extra(name, extra, "box")
    if extra.get("closed", closed) != closed:
        raise GeometryError(f"{name!r}: `extra` says `closed` {extra['closed']!r} but `closed` is {closed}")
    dims = {k: _metres(repr(name), k, v) for k, v in zip(FIELDS["box"], (width, depth, height, wall, bottom))}
    W, D, H, w, b = (dims[k] for k in FIELDS["box"])
    for key, size in (("width", W), ("depth", D)):
        if 2 * w >= size:
            raise GeometryError(f"{name!r}: 2 x `wall` ({2 * w * MM_PER_M:g} mm) must be less than `{key}` ({size * MM_PER_M:g} mm)")
    if b >= H:
        raise GeometryError(f"{name!r}: `bottom` ({b * MM_PER_M:g} mm) must be less than `height` ({H * MM_PER_M:g} mm)")
    if closed and b + w >= H:
        raise GeometryError(f"{name!r}: `bottom` + `wall` ({(b + w) * MM_PER_M:g} mm) must be less than `height` ({H * MM_PER_M:g} mm)")
    outer = BoxSolid.make(W / 2, D / 2, 0.0, H)
    cavity = BoxSolid.make(W / 2 - w, D / 2 - w, b, H - w if closed else H, opening=not closed)
    if closed:
        extra["closed"] = True
    return Container(name, "box", outer, cavity, _spec_from(name, "box", dims, extra), _placement(name, extra, H))


def from_mesh(name, outer_vertices, outer_faces, inner_vertices, inner_faces, *, extra=None, source="mesh",
              _inner="the inner mesh", _hint="is the cavity offset, or scaled too much?") -> Container:
    """A container from closed outer and inner (cavity) meshes in metres, container frame.

    Raises
    ------
    GeometryError
        A mesh that is not watertight, inside out, or larger than `MAX_DIMENSION_M` along an
        axis (vertices in mm, not m?); a cavity that sticks out of the outer mesh (its bounds, or
        through its wall at one of up to 400 sampled cavity vertices, named), or that leaves less
        than `MIN_WALL_VOLUME_FRACTION` of the outer volume to the glass (the inner mesh is the
        outer one?); faces that index no vertex.
    ShapeError, DTypeError, InputError
        Vertices not a finite ``(V, 3)`` array, faces not an ``(F, 3)`` integer array.

    Examples
    --------
    >>> import trimesh
    >>> ball = trimesh.creation.icosphere(radius=0.05)
    >>> round(from_mesh("ball", ball.vertices, ball.faces, ball.vertices * 0.9, ball.faces).capacity() * 1e6, 1)
    378.4
    >>> from_mesh("ball", ball.vertices, ball.faces, ball.vertices, ball.faces)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: 'ball': the inner mesh (mesh) leaves no glass: ... is it the outer mesh?
    >>> from_mesh("ball", ball.vertices * 100, ball.faces, ball.vertices * 90, ball.faces)
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: 'ball': the outer mesh (mesh) is 10 m along x, more than 3 m: vertices are metres in the library (mm only in files)
    """
    name = _name(name)
    extra = _extra(name, extra, "mesh")
    import trimesh

    solids, meshes_ = [], []
    for label, v, f in (("outer", outer_vertices, outer_faces), ("inner", inner_vertices, inner_faces)):
        v = as_points(f"{label}_vertices", v, 3)
        f = _faces(name, label, f, len(v), source)
        m = trimesh.Trimesh(v, f, process=True)
        _check_size(name, label, m.vertices, m.faces, source, "vertices are metres in the library (mm only in files)")
        if not m.is_watertight:
            raise GeometryError(f"{name!r}: the {label} mesh ({source}) is not watertight (closed); close it before use")
        if not m.is_winding_consistent or m.volume <= 0:
            raise GeometryError(f"{name!r}: the {label} mesh ({source}) is inside out or has inconsistent winding")
        solids.append(MeshSolid(m.vertices, m.faces))
        meshes_.append(m)
    outer, cavity = solids
    # Size first: at a thousandth of its scale every other check's tolerances misfire.
    if cavity.volume < MIN_VOLUME_M3:
        raise GeometryError(f"{name!r}: the cavity ({source}) holds {cavity.volume * ML_PER_M3:.3g} mL, under the "
                            f"{MIN_VOLUME_M3 * 1e9:g} uL of a 1536-well plate's well: vertices are metres in the library "
                            "(is the file in a larger unit than it was read in?)")
    lo_o, hi_o = outer.vertices.min(axis=0), outer.vertices.max(axis=0)
    lo_c, hi_c = cavity.vertices.min(axis=0), cavity.vertices.max(axis=0)
    tol = 1e-6
    if np.any(lo_c < lo_o - tol) or np.any(hi_c > hi_o + tol):
        raise GeometryError(f"{name!r}: {_inner} ({source}) extends outside the outer mesh's bounds ({_hint})")
    poke = _outside_point(outer, cavity, meshes_[1].vertex_normals)  # the cavity's normals only
    if poke is not None:
        raise GeometryError(f"{name!r}: {_inner} ({source}) pokes through the outer mesh near "
                            f"({poke[0] * MM_PER_M:.1f}, {poke[1] * MM_PER_M:.1f}, {poke[2] * MM_PER_M:.1f}) mm: "
                            f"the wall would have a hole there ({_hint})")
    glass = outer.volume - cavity.volume
    if not glass > MIN_WALL_VOLUME_FRACTION * outer.volume:
        raise GeometryError(f"{name!r}: {_inner} ({source}) leaves no glass: the outer minus the cavity volume is "
                            f"{glass * ML_PER_M3:.3g} mL of the outer's {outer.volume * ML_PER_M3:.4g} mL, less than "
                            f"{MIN_WALL_VOLUME_FRACTION:.1%} of it; is it the outer mesh?")
    spec = dict(extra)
    spec.update({"kind": "mesh", "name": name})
    return Container(name, "mesh", outer, cavity, spec, _placement(name, extra, float(hi_o[2])))


#: Cavity vertices tested against the outer mesh in `from_mesh` (evenly strided), one ray each:
#: at most `_POKE_SAMPLES`, fewer for a large outer mesh (`_POKE_BUDGET` ray-face tests in all,
#: about 0.2 s; at least `_POKE_MIN_SAMPLES`).
_POKE_SAMPLES, _POKE_MIN_SAMPLES, _POKE_BUDGET = 400, 16, 1_000_000
#: How far (a fraction of the container's size) a tested vertex is moved into the cavity, off
#: the surfaces it shares with the outer mesh (the opening's rim).
_POKE_NUDGE = 1e-6
#: The test rays' direction, oblique: along an axis they would run in the faces of boxes and lathes.
_POKE_DIRECTION = np.array([0.5773, 0.5774, 0.5774]) / np.linalg.norm([0.5773, 0.5774, 0.5774])


def _outside_point(outer: MeshSolid, cavity: MeshSolid, cavity_normals: np.ndarray):
    """A cavity vertex (m) that lies outside the outer solid, or None.

    Each tested vertex is moved a hair into the cavity (against its outward normal), off the
    surfaces it may share with the outer mesh (the opening's rim); a ray from there must first
    leave the outer solid. Sampled vertices only: a hole between them (a cavity face crossing a
    groove of the outer wall, a bulge of a few vertices) is not found.
    """
    v = cavity.vertices
    n = int(np.clip(_POKE_BUDGET // max(1, len(outer.faces)), _POKE_MIN_SAMPLES, _POKE_SAMPLES))
    idx = np.unique(np.linspace(0, len(v) - 1, min(len(v), n)).round().astype(np.int64))
    size = float(np.max(outer.vertices.max(axis=0) - outer.vertices.min(axis=0)))
    p = v[idx] - _POKE_NUDGE * size * cavity_normals[idx]
    hits = outer.intersect(p, np.broadcast_to(_POKE_DIRECTION, p.shape))
    inside = hits.hit & (hits.t_near <= 0) & (hits.t_far > 0)
    return None if np.all(inside) else v[idx][int(np.argmin(inside))]


def _check_size(name, label, vertices, faces, source: str, unit: str) -> None:
    """Refuse a mesh longer than `MAX_DIMENSION_M` along an axis: read in the wrong ``unit`` (said in the message)."""
    v = np.asarray(vertices)[np.unique(np.asarray(faces))]
    if len(v) == 0:
        return
    size = v.max(axis=0) - v.min(axis=0)
    k = int(np.argmax(size))
    if size[k] > MAX_DIMENSION_M:
        raise GeometryError(f"{name!r}: the {label} mesh ({source}) is {size[k]:.3g} m along {'xyz'[k]}, more than "
                            f"{MAX_DIMENSION_M:g} m: {unit}")


def _faces(name, label, faces, n_vertices: int, source: str) -> np.ndarray:
    """``faces`` as an ``(F, 3)`` int64 array whose entries index the ``n_vertices`` vertices."""
    key = f"`{label}_faces`"
    arr = as_array(f"{label}_faces", faces, "an (F, 3) integer array")
    if arr.size == 0 and arr.ndim in (1, 2):
        arr = arr.reshape(0, 3)  # [] is float64 to numpy; no faces is "not watertight" below
    # Floats holding whole numbers (a text file read as floats) index as before; 1.5 would truncate.
    integral = arr.dtype.kind in "iu" or (arr.dtype.kind == "f" and bool(np.all(np.isfinite(arr) & (arr == np.round(arr)))))
    if not integral:
        raise DTypeError(f"{key} must be an (F, 3) integer array, got dtype {arr.dtype}"
                         + (" with non-integral values" if arr.dtype.kind == "f" else ""))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ShapeError(f"{key} must be an (F, 3) integer array, got shape {arr.shape}")
    bad = (arr < 0) | (arr >= n_vertices)
    if np.any(bad):
        i = int(np.argmax(bad.any(axis=1)))
        raise GeometryError(f"{name!r}: {key} ({source}) must index the {n_vertices} {label} vertices (0 to "
                            f"{n_vertices - 1}), got face {i} {arr[i].tolist()}")
    return arr.astype(np.int64)


def from_spec(entry: dict, *, base_dir=None, source: str = "container entry") -> Container:
    """A container from a ``containers.json``/catalog entry (mm); ``source`` names it in errors.

    Mesh entries name PLY/STL/OBJ files (mm) relative to ``base_dir``.

    Examples
    --------
    >>> from_spec({"kind": "sphere", "name": "s"})
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: container entry: unknown `kind` 'sphere'; expected one of ['box', 'cylinder', 'frustum', 'mesh']
    """
    if not isinstance(entry, dict):
        raise GeometryError(f"{source}: a container entry must be a JSON object, got {type(entry).__name__}")
    kind = entry.get("kind")
    if not isinstance(kind, str) or kind not in FIELDS:
        raise GeometryError(f"{source}: unknown `kind` {kind!r}; expected one of {sorted(FIELDS)}")
    missing = [k for k in FIELDS[kind] + ("name",) if k not in entry]
    if missing:
        raise GeometryError(f"{source}: {kind} entry is missing {missing}")
    extra = {k: v for k, v in entry.items() if k not in FIELDS[kind] and k not in ("kind", "name")}
    name = entry["name"]
    try:
        container = _build(kind, name, entry, base_dir, extra, source)
        if container.capacity() < MIN_VOLUME_M3:
            raise GeometryError(f"{source}: {name!r} holds {container.capacity() * 1e6:.3g} mL, under the "
                                f"{MIN_VOLUME_M3 * 1e9:g} uL of a 1536-well plate's well: the dimensions here are mm "
                                "(outer_radius 40 for 40 mm)")
        if VOLUME_TABLE_KEY in entry:
            check_volume_table(container, entry[VOLUME_TABLE_KEY], source=f"{source}: {name!r}")
        return container
    except GeometryError as err:
        msg = str(err)
        raise GeometryError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def _build(kind, name, entry, base_dir, extra, source) -> Container:
    if kind == "mesh":
        return _mesh_from_files(name, entry, base_dir, extra, source)
    mm = {k: _positive(f"{source}: {name!r}", k, entry[k]) for k in FIELDS[kind]}
    m = {k: v / MM_PER_M for k, v in mm.items()}
    if kind == "cylinder":
        return cylinder(name, extra=extra, **m)
    if kind == "frustum":
        return frustum(name, extra=extra, **m)
    closed = extra.pop("closed", False)
    if not isinstance(closed, bool):
        raise GeometryError(f"{source}: {name!r}: `closed` must be true or false, got {closed!r}")
    return box(name, closed=closed, extra=extra, **m)


def to_spec(container: Container) -> dict:
    """The ``containers.json`` entry (mm) of a container, other fields kept.

    Examples
    --------
    >>> to_spec(cylinder("t", outer_radius=0.01, height=0.05, wall=0.001, bottom=0.001))["kind"]
    'cylinder'
    """
    return dict(container.spec)


def height_volume_table(container: Container, step_mm=1.0) -> np.ndarray:
    """Rows ``(height mm, volume mL)`` of an upright container from 0 to the brim every ``step_mm``.

    The last row is at the brim (`Container.max_height`) even when it is not a multiple of the
    step. Heights are above the inner bottom (`geolevel.conventions`).

    Parameters
    ----------
    container : Container
    step_mm : float
        Height step (mm), > 0.

    Returns
    -------
    (N, 2) float64 array
        Height (mm) and liquid volume (mL) per row, N >= 2.

    Raises
    ------
    InputError
        A non-positive step, or one that makes more than `VOLUME_TABLE_MAX_ROWS` rows.

    Examples
    --------
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> height_volume_table(c, 40.0).round(3)
    array([[  0.   ,   0.   ],
           [ 40.   ,  45.365],
           [ 80.   ,  90.729],
           [ 98.   , 111.143]])
    """
    step = as_scalar("step_mm", step_mm, positive=True)
    top_mm = container.max_height(UPRIGHT) * MM_PER_M
    n_steps = math.ceil(top_mm / step * (1 - 1e-12))
    if n_steps + 1 > VOLUME_TABLE_MAX_ROWS:
        raise InputError(f"`step_mm` {step:g} makes {n_steps + 1} rows over {top_mm:g} mm, more than {VOLUME_TABLE_MAX_ROWS}")
    heights_mm = np.append(step * np.arange(n_steps), top_mm)
    volumes_ml = container.volume_table(heights_mm / MM_PER_M, UPRIGHT) * ML_PER_M3
    return np.stack([heights_mm, volumes_ml], axis=1)


def volume_table_entry(container: Container, step_mm=1.0) -> dict:
    """The ``volume_table`` value of a catalog entry: `height_volume_table` as two lists, 6 decimals.

    Examples
    --------
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> volume_table_entry(c, 50.0)
    {'height_mm': [0.0, 50.0, 98.0], 'volume_ml': [0.0, 56.705747, 111.143265]}
    >>> spec = {**to_spec(c), "volume_table": volume_table_entry(c, 50.0)}
    >>> from_spec(spec).capacity() == c.capacity()
    True
    """
    rows = height_volume_table(container, step_mm)
    return {"height_mm": [round(float(v), 6) for v in rows[:, 0]], "volume_ml": [round(float(v), 6) for v in rows[:, 1]]}


def check_volume_table(container: Container, table, source: str = "volume_table") -> None:
    """Check a stored ``volume_table`` against its format and against the container's geometry.

    Raises
    ------
    GeometryError
        Keys other than ``height_mm`` and ``volume_ml``, lists of unequal length or of fewer
        than 2 values, non-finite values, heights not increasing from 0 or above the brim,
        volumes decreasing, or volumes more than `VOLUME_TABLE_RTOL` of the capacity off the
        geometry's. The message names ``source`` and the first bad row.

    Examples
    --------
    >>> c = cylinder("c", outer_radius=0.02, height=0.1, wall=0.001, bottom=0.002)
    >>> check_volume_table(c, {"height_mm": [0, 50], "volume_ml": [0, 56.705747]})
    >>> check_volume_table(c, {"height_mm": [0, 50], "volume_ml": [0, 60.0]}, "c.json")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    geolevel.errors.GeometryError: c.json: `volume_table` row 1 (50 mm) says 60 mL but the geometry holds 56.7057 mL; regenerate the table ...
    """
    key = f"`{VOLUME_TABLE_KEY}`"
    if not isinstance(table, dict) or set(table) != {"height_mm", "volume_ml"}:
        got = sorted(table) if isinstance(table, dict) else type(table).__name__
        raise GeometryError(f"{source}: {key} must be an object with exactly `height_mm` and `volume_ml`, got {got}")
    cols = {}
    for col in ("height_mm", "volume_ml"):
        values = table[col]
        if not isinstance(values, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values):
            raise GeometryError(f"{source}: {key} `{col}` must be a list of numbers")
        arr = np.asarray(values, dtype=np.float64)
        if not np.all(np.isfinite(arr)):
            raise GeometryError(f"{source}: {key} `{col}` must be finite")
        cols[col] = arr
    hs, vs = cols["height_mm"], cols["volume_ml"]
    if len(hs) != len(vs) or len(hs) < 2:
        raise GeometryError(f"{source}: {key} `height_mm` and `volume_ml` must have the same length >= 2, got {len(hs)} and {len(vs)}")
    if hs[0] != 0 or np.any(np.diff(hs) <= 0):
        raise GeometryError(f"{source}: {key} `height_mm` must start at 0 and increase, got {hs[:3].tolist()}...")
    if np.any(np.diff(vs) < 0):
        i = int(np.argmax(np.diff(vs) < 0)) + 1
        raise GeometryError(f"{source}: {key} `volume_ml` must not decrease, got {vs[i - 1]:g} then {vs[i]:g} at row {i}")
    top_mm = container.max_height(UPRIGHT) * MM_PER_M
    tol_mm = 1e-6 * max(1.0, top_mm)  # the brim, written to 6 decimals
    if hs[-1] > top_mm + tol_mm:
        raise GeometryError(f"{source}: {key} goes up to {hs[-1]:g} mm, above the brim of {container.name!r} ({top_mm:g} mm)")
    capacity_ml = container.capacity(UPRIGHT) * ML_PER_M3
    rows = np.unique(np.linspace(0, len(hs) - 1, min(len(hs), VOLUME_TABLE_CHECKED_ROWS)).round().astype(np.int64))
    geometry_ml = container.volume_table(np.minimum(hs[rows], top_mm) / MM_PER_M, UPRIGHT) * ML_PER_M3
    off = np.abs(geometry_ml - vs[rows]) > VOLUME_TABLE_RTOL * capacity_ml + 1e-6
    if np.any(off):
        j = int(np.argmax(off))
        raise GeometryError(
            f"{source}: {key} row {rows[j]} ({hs[rows[j]]:g} mm) says {vs[rows[j]]:g} mL but the geometry holds "
            f"{geometry_ml[j]:g} mL; regenerate the table (geolevel container new --force)"
        )


def _positive(name, key, value) -> float:
    try:
        v = as_scalar(key, value)
    except (InputError, TypeError) as err:
        raise GeometryError(f"{name}: {err}") from None
    if not v > 0:
        raise GeometryError(f"{name}: `{key}` must be > 0, got {v:g}")
    return v


def _metres(name, key, value) -> float:
    """`_positive`, and at most `MAX_DIMENSION_M`: the dimensions of the m-valued constructors."""
    v = _positive(name, key, value)
    if v > MAX_DIMENSION_M:
        raise GeometryError(f"{name}: `{key}` must be at most {MAX_DIMENSION_M:g} m, got {v:g} m: dimensions are metres "
                            "in the library (mm only in entry files)")
    return v


def _spec_from(name, kind, dims_m, extra) -> dict:
    spec = {"kind": kind, "name": name}
    spec.update({k: float(round(v * MM_PER_M, 9)) for k, v in dims_m.items()})
    for k, v in (extra or {}).items():
        spec.setdefault(k, v)
    return spec


def _placement(name, extra, height_m) -> np.ndarray:
    """``model_from_container`` (m) from ``extra``'s 16 numbers (row-major 4x4, mm), or the default."""
    raw = extra.get("model_from_container")
    if raw is None:
        return _default_placement(height_m)
    what = f"{name!r}: `model_from_container` must be 16 numbers (a row-major 4x4 rigid transform, mm)"
    if isinstance(raw, (str, bytes, Mapping)):
        raise GeometryError(f"{what}, got {type(raw).__name__} {raw!r}")
    try:
        arr = np.asarray(raw)
    except (TypeError, ValueError):
        raise GeometryError(f"{what}, got {type(raw).__name__}") from None
    if arr.dtype.kind not in "iuf" or arr.shape not in ((16,), (4, 4)):
        got = f"shape {arr.shape}" if arr.dtype.kind in "iuf" else f"{arr.size} values of dtype {arr.dtype}"
        raise GeometryError(f"{what}, got {got}")
    T = arr.astype(np.float64).reshape(4, 4).copy()
    T[:3, 3] /= MM_PER_M
    if not np.all(np.isfinite(T)):
        raise GeometryError(f"{what}, got non-finite values {arr.reshape(16).tolist()}")
    if np.abs(T[3] - [0, 0, 0, 1]).max() > RIGID_ATOL:
        raise GeometryError(f"{name!r}: `model_from_container` must end with row [0, 0, 0, 1], got {T[3].tolist()}")
    try:
        return as_rigid("model_from_container", T)
    except InputError as err:
        raise GeometryError(f"{name!r}: {err}") from None


def _mesh_from_files(name, entry, base_dir, extra, source) -> Container:
    import trimesh

    base = Path(base_dir) if base_dir is not None else Path(".")
    loaded = []
    for key in ("outer", "inner"):
        if not isinstance(entry[key], str) or not entry[key].strip():
            raise GeometryError(f"{source}: {name!r}: `{key}` must be a non-empty string (a mesh file path), got {entry[key]!r}")
        path = base / entry[key]
        if not path.is_file():
            raise MissingFileError(f"{source}: {name!r}: `{key}` mesh file {path} does not exist")
        try:
            m = trimesh.load(path, force="mesh", process=True)
        except Exception as err:  # trimesh raises many types for unreadable files
            raise GeometryError(f"{source}: {name!r}: cannot read `{key}` mesh {path}: {err}") from err
        loaded.append((np.asarray(m.vertices) / MM_PER_M, np.asarray(m.faces)))
        _check_size(name, key, *loaded[-1], entry[key],
                    "the mesh files of an entry are read as mm: is the file in a smaller unit?")
    (vo, fo), (vi, fi) = loaded
    spec_extra = dict(extra)
    spec_extra.update({"outer": entry["outer"], "inner": entry["inner"]})
    return from_mesh(name, vo, fo, vi, fi, extra=spec_extra, source=f"{source}: {entry['outer']}, {entry['inner']}")
