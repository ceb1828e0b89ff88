"""Catalog subcommands: ``containers`` (list), ``volume`` (height-to-volume table), ``container new``."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..physics import WALL_IOR
from .common import table


def _dims(spec: dict) -> str:
    k = spec["kind"]
    if k == "cylinder":
        return f"r {spec['outer_radius']:.1f} h {spec['height']:.1f} wall {spec['wall']:.1f} bottom {spec['bottom']:.1f}"
    if k == "frustum":
        return (f"r {spec['bottom_outer_radius']:.1f}->{spec['top_outer_radius']:.1f} h {spec['height']:.1f} "
                f"wall {spec['wall']:.1f} bottom {spec['bottom']:.1f}")
    if k == "box":
        closed = " closed" if spec.get("closed") else ""
        return f"{spec['width']:.1f} x {spec['depth']:.1f} x {spec['height']:.1f} wall {spec['wall']:.1f} bottom {spec['bottom']:.1f}{closed}"
    return f"outer {spec.get('outer')} inner {spec.get('inner')}"


def cmd_containers(args) -> int:
    """List the catalog: name, kind, material, nominal and brimful capacity, dimensions."""
    from .. import catalog

    rows = [["name", "kind", "material", "capacity_ml", "brim_ml", "dimensions_mm"]]
    out = []
    for e in catalog.entries():
        if args.kind and e.spec.get("kind") != args.kind:
            continue
        c = e.container()
        nominal = c.nominal_capacity_ml
        brim = c.capacity() * 1e6
        rows.append([e.name, c.kind, str(c.material or "-"), "-" if nominal is None else f"{nominal:.1f}", f"{brim:.1f}", _dims(e.spec)])
        out.append({"name": e.name, "origin": e.origin, "path": str(e.path), "kind": c.kind, "material": c.material,
                    "capacity_ml": nominal, "brim_ml": brim, "spec": e.spec})
    print(json.dumps(out, indent=2) if args.json else table(rows))
    return 0


#: Most rows of the `volume` table: a finer table than 0.01 % steps is not read by anyone.
MAX_VOLUME_STEPS = 10000


def cmd_volume(args) -> int:
    """Height-to-volume table of one container (upright, or for a given up in its frame)."""
    import numpy as np

    from .. import catalog
    from ..errors import InputError

    if not 1 <= args.steps <= MAX_VOLUME_STEPS:
        raise InputError(f"--steps must be 1 to {MAX_VOLUME_STEPS}, got {args.steps}")
    c = catalog.load(args.container)
    up = tuple(args.up) if args.up else (0.0, 0.0, 1.0)
    hmax = c.max_height(up)
    cap = c.capacity(up)
    if not cap > 0:
        raise InputError(f"--up {' '.join(f'{v:g}' for v in up)}: held that way, {c.name} holds no liquid (its opening reaches "
                         "down to its lowest point)")
    heights = np.linspace(0.0, hmax, args.steps + 1)
    rows = [["height_mm", "volume_ml", "fill_%"]]
    for h in heights:
        v = c.volume(h, up)
        rows.append([f"{h * 1e3:.2f}", f"{v * 1e6:.2f}", f"{100 * v / cap:.1f}"])
    print(f"{c.name}: {c.kind}, brimful {cap * 1e6:.1f} mL at {hmax * 1e3:.1f} mm")
    print(table(rows))
    return 0


#: Dimension options (mm) of `container new` per parametric kind, in the order of the entry.
_KIND_DIMS = {
    "cylinder": ("outer_radius", "height", "wall", "bottom"),
    "frustum": ("bottom_outer_radius", "top_outer_radius", "height", "wall", "bottom"),
    "box": ("width", "depth", "height", "wall", "bottom"),
}


def _new_container(args):
    """The new container and its entry (mesh files not yet written) from the parsed options."""
    from ..container import from_spec
    from ..errors import InputError

    extra = {}
    if args.material is not None:
        extra["material"] = args.material
    if args.capacity_ml is not None:
        if not (math.isfinite(args.capacity_ml) and args.capacity_ml > 0):
            raise InputError(f"`--capacity-ml` must be a finite volume > 0, got {args.capacity_ml:g}")
        extra["capacity_ml"] = args.capacity_ml
    if args.description is not None:
        extra["description"] = args.description
    if (args.kind is None) == (args.mesh is None):
        raise InputError("give exactly one of `--kind` (dimensions in mm) and `--mesh` (a CAD file)")
    if args.kind is not None:
        for flag in ("inner_mesh", "unit", "axis", "pitch_mm"):
            if getattr(args, flag) is not None:
                raise InputError(f"`--{flag.replace('_', '-')}` goes with `--mesh`, not with `--kind`")
        dims = _KIND_DIMS[args.kind]
        missing = [f"--{k.replace('_', '-')}" for k in dims if getattr(args, k) is None]
        if missing:
            raise InputError(f"a {args.kind} needs {', '.join(missing)} (mm)")
        others = [f"--{k.replace('_', '-')}" for k in {k for d in _KIND_DIMS.values() for k in d} - set(dims) if getattr(args, k) is not None]
        if others:
            raise InputError(f"a {args.kind} has no {', '.join(sorted(others))}")
        if args.closed and args.kind != "box":
            raise InputError("`--closed` is for a box (a T-flask body)")
        spec = {"name": args.name, "kind": args.kind, **{k: getattr(args, k) for k in dims}}
        if args.closed:
            spec["closed"] = True
        spec.update(extra)
        return from_spec(spec, source="container new"), spec
    from ..container.cad import container_from_cad

    for k in ("outer_radius", "bottom_outer_radius", "top_outer_radius", "width", "depth", "height"):
        if getattr(args, k) is not None:
            raise InputError(f"`--{k.replace('_', '-')}` goes with `--kind`; a mesh has its own dimensions")
    if args.closed:
        raise InputError("`--closed` is for a box (`--kind box`); a mesh's cavity says whether it is closed")
    if args.unit is None:
        raise InputError("`--mesh` needs `--unit` (mm, cm, m or in): a mesh file does not say its unit")
    mm = 1.0 / 1000.0
    c = container_from_cad(
        args.name, args.mesh, args.unit, inner_path=args.inner_mesh,
        wall=None if args.wall is None else args.wall * mm, bottom=None if args.bottom is None else args.bottom * mm,
        axis=args.axis or "z", pitch=None if args.pitch_mm is None else args.pitch_mm * mm, extra=extra,
    )
    return c, None


def cmd_container_new(args) -> int:
    """Add a container to a catalog folder from dimensions or a CAD mesh, with table and preview."""
    from .. import catalog
    from ..container import volume_table_entry
    from ..container.preview import preview_image, write_png
    from ..errors import CatalogError

    folder = Path(args.out) if args.out else catalog.user_dir()
    if folder.exists() and not folder.is_dir():
        raise CatalogError(f"--out {folder} is a file: give the catalog folder to write the entry in")
    path = folder / f"{catalog.check_entry_name(args.name)}.json"
    if path.exists() and not args.force:
        raise CatalogError(f"{path} already exists; pass --force to replace it")
    if args.preview is not None:
        if not str(args.preview).lower().endswith(".png"):
            raise CatalogError(f"`--preview` must be a .png file, got {args.preview!r}")
        from ..dataset.files import output_path

        output_path(args.preview)  # before the entry is written, not after
    c, spec = _new_container(args)
    new_files = [p for p in (folder / f"{c.name}.outer.ply", folder / f"{c.name}.inner.ply") if not p.exists()]
    done = False
    try:
        if spec is None:
            from ..container.cad import write_mesh_files

            spec = write_mesh_files(c, folder)
        spec = {**spec, "volume_table": volume_table_entry(c, args.step_mm)}
        path = catalog.save(spec, folder, overwrite=args.force)
        done = True
    finally:
        if not done:  # no half-written entry: remove the mesh files this call created
            for p in new_files:
                p.unlink(missing_ok=True)
    h_mm, cap_ml = c.max_height() * 1e3, c.capacity() * 1e6
    print(f"wrote {path}")
    if spec["kind"] == "mesh":
        print(f"meshes: {folder / spec['outer']}, {folder / spec['inner']}")
    print(f"{c.name}: {c.kind}, brimful {cap_ml:.1f} mL at {h_mm:.1f} mm; table of {len(spec['volume_table']['height_mm'])} rows every {args.step_mm:g} mm")
    if args.preview is not None:
        print(f"preview: {write_png(args.preview, preview_image(c))}")
    bundled = catalog.bundled_path(c.name)
    if bundled is not None and path.resolve() != bundled.resolve():
        print(f"warning: {c.name!r} shadows the bundled entry {bundled}" + ("" if folder == catalog.user_dir() else " when this folder is the user catalog"))
    return 0


def register(sub) -> None:
    """Add the catalog subcommands."""
    s = sub.add_parser("containers", help="list the container catalog")
    s.add_argument("--kind", choices=["cylinder", "frustum", "box", "mesh"], help="only this kind")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.set_defaults(func=cmd_containers)

    s = sub.add_parser("volume", help="height-to-volume table of a container")
    s.add_argument("container", help="catalog name or entry file (.json)")
    s.add_argument("--steps", type=int, default=10, help="rows of the table minus one (default 10)")
    s.add_argument("--up", type=float, nargs=3, metavar=("X", "Y", "Z"), help="up in the container frame (default 0 0 1)")
    s.set_defaults(func=cmd_volume)

    s = sub.add_parser("container", help="manage catalog containers")
    csub = s.add_subparsers(dest="container_command", required=True)
    n = csub.add_parser(
        "new", help="add a container from dimensions (mm) or a CAD mesh",
        description="Write a catalog entry NAME.json (with its height-to-volume table) from dimensions in mm "
                    "(--kind) or from a closed CAD mesh (--mesh, --unit) with an inner mesh or a wall thickness.",
    )
    n.add_argument("name", help="entry name (the file is NAME.json)")
    n.add_argument("--kind", choices=sorted(_KIND_DIMS), help="parametric kind, with its dimensions in mm")
    for key, text in (
        ("outer_radius", "cylinder outer radius"), ("bottom_outer_radius", "frustum outer radius at the bottom"),
        ("top_outer_radius", "frustum outer radius at the top"), ("width", "box width (x)"), ("depth", "box depth (y, thin side)"),
        ("height", "outer height"), ("wall", "side-wall thickness (also for --mesh)"), ("bottom", "base thickness (also for --mesh; default: --wall)"),
    ):
        n.add_argument(f"--{key.replace('_', '-')}", dest=key, type=float, metavar="MM", help=f"{text} (mm)")
    n.add_argument("--closed", action="store_true", help="a closed box (T-flask body)")
    n.add_argument("--mesh", help="closed outer mesh file (STL, OBJ, PLY...)")
    n.add_argument("--unit", help="length unit of the mesh files: mm, cm, m or in")
    n.add_argument("--inner-mesh", help="closed cavity mesh, same unit and frame as --mesh")
    n.add_argument("--axis", help="axis of the mesh toward the opening: x, y, z (default), -x, -y, -z")
    n.add_argument("--pitch-mm", type=float, help="voxel size (mm) of the cavity derived from --wall (default: automatic)")
    n.add_argument("--material", choices=sorted(WALL_IOR), help="wall material")
    n.add_argument("--capacity-ml", type=float, help="the maker's nominal capacity (mL)")
    n.add_argument("--description", help="one sentence: what it is and how it is used")
    n.add_argument("--out", help="catalog folder to write to (default: the user catalog)")
    n.add_argument("--preview", help="also write a preview image (.png) of the profile with fill marks")
    n.add_argument("--step-mm", type=float, default=1.0, help="height step (mm) of the volume table (default 1)")
    n.add_argument("--force", action="store_true", help="replace an existing entry")
    n.set_defaults(func=cmd_container_new)
