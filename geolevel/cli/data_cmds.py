"""Dataset subcommands: ``show`` (ground truth overlays) and ``synth`` (render a dataset)."""

from __future__ import annotations

from .common import Progress, size_arg, table


def cmd_synth(args) -> int:
    """Render a dataset of random scenes (needs the `render` extra)."""
    from .. import catalog
    from ..errors import InputError
    from ..synth.render import RenderOptions, render_dataset
    from ..synth.scene import SceneOptions

    if args.scenes < 1:
        raise InputError(f"--scenes must be >= 1, got {args.scenes}")
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    if args.max_containers is not None and args.max_containers < 1:
        raise InputError(f"--max-containers must be >= 1, got {args.max_containers}")
    _refuse_to_overwrite(args)
    names = args.containers or [n for n in catalog.names()]
    containers = {k + 1: catalog.load(n) for k, n in enumerate(sorted(names))}
    kw = {}
    for key in ("lightings", "tables", "backgrounds", "liquids"):
        if getattr(args, key):
            kw[key] = tuple(getattr(args, key))
    if args.max_containers is not None:
        kw["max_containers"] = args.max_containers
    w, h = args.size
    if args.fill_ml:
        return _synth_fill(args, containers, SceneOptions(**kw), RenderOptions(spp=args.spp, depth=not args.no_depth))
    render_dataset(args.out, containers, n_images=args.scenes, seed=args.seed, split=args.split, width=w, height=h,
                   scene_options=SceneOptions(**kw), render_options=RenderOptions(spp=args.spp, depth=not args.no_depth),
                   images_per_scene=args.images_per_scene, first_scene=args.first_scene,
                   progress=Progress("synth"), rgb_ext=".jpg" if args.jpg else ".png")
    return 0


def _refuse_to_overwrite(args) -> None:
    """An error when scene folders to render exist already and ``--force`` is not given.

    Adding scenes to a dataset (``--first-scene``) is a use; replacing rendered ones by accident is not.
    """
    from pathlib import Path

    from ..errors import DatasetError

    if args.force or args.images_per_scene < 1 or args.first_scene < 0:
        return
    per_scene = len(args.fill_ml) if args.fill_ml else args.images_per_scene
    n_images = args.scenes * len(args.fill_ml) if args.fill_ml else args.scenes
    folders = [Path(args.out) / args.split / f"{args.first_scene + i:06d}" for i in range(-(-n_images // per_scene))]
    there = [f for f in folders if f.is_dir() and any(f.iterdir())]
    if there:
        raise DatasetError(f"{there[0]} exists already ({len(there)} of the {len(folders)} scene folders to write): "
                           "pass --force to replace them, or --first-scene to add after them")


def _synth_fill(args, containers, scene_options, render_options) -> int:
    """Fill series: each scene one container at one spot, holding each volume in turn."""
    from ..conventions import ML_PER_M3
    from ..errors import InputError
    from ..synth.render import write_scenes
    from ..synth.scene import fill_series

    if len(containers) != 1:
        raise InputError(f"`--fill-ml` renders one container: give exactly one with `--containers`, got {len(containers)}")
    container = next(iter(containers.values()))
    volumes = [v / ML_PER_M3 for v in args.fill_ml]
    w, h = args.size
    specs = [s for i in range(args.scenes)
             for s in fill_series(args.seed * 100003 + i, container, volumes, width=w, height=h, options=scene_options)]
    write_scenes(args.out, containers, specs, n_images=len(specs), split=args.split, render_options=render_options,
                 images_per_scene=len(volumes), first_scene=args.first_scene, progress=Progress("synth"),
                 rgb_ext=".jpg" if args.jpg else ".png")
    return 0


def cmd_show(args) -> int:
    """Ground truth of a dataset drawn on its images, and each instance's level and volume."""
    from pathlib import Path

    import numpy as np

    from .. import overlay
    from ..dataset import Dataset
    from ..dataset.files import write_rgb
    from ..errors import DatasetError, GeolevelError
    from ..validate import as_points

    ds = Dataset(args.dataset)
    out = Path(args.out)
    rows = [["scene", "im", "gt", "container", "liquid", "level_mm", "volume_ml", "fill_%", "line_px"]]
    splits = [args.split] if args.split else ds.splits()
    for split in splits:
        for frame in ds.frames(split):
            img = frame.rgb
            for inst in frame.instances:
                t = inst.truth
                if t is None:
                    continue
                mask = frame.load_mask("mask_visib", inst.gt_idx)
                if mask is not None:
                    img = overlay.draw_mask_outline(img, mask, overlay.YELLOW)
                pin = t.extra.get("contact_line_pinhole")
                if pin:
                    try:
                        pin = as_points("contact_line_pinhole", pin, 2)
                    except GeolevelError as err:
                        raise DatasetError(f"{frame.root / 'scene_gt_liquid.json'} [{frame.im_id}][{inst.gt_idx}]: {err}") from None
                    img = overlay.draw_polyline(img, pin, overlay.RED)
                line = t.contact_line if t.contact_line is not None else np.zeros((0, 2))
                img = overlay.draw_polyline(img, line, overlay.GREEN)
                up = inst.up_in_container
                vol = inst.container.volume(t.height, up)
                cap = inst.container.capacity(up)
                if len(line):
                    img = overlay.draw_text(img, f"{inst.container.name} {t.height * 1e3:.1f} mm {vol * 1e6:.1f} mL",
                                            line[len(line) // 2] + [-60, -8])
                rows.append([frame.scene, str(frame.im_id), str(inst.gt_idx), inst.container.name, str(t.liquid),
                             f"{t.height * 1e3:.2f}", f"{vol * 1e6:.2f}", f"{100 * vol / cap:.1f}", str(len(line))])
            write_rgb(out / split / frame.scene / f"{frame.im_id:06d}.png", img)
    if len(rows) == 1:
        raise DatasetError(f"{args.dataset}: no annotated containers in split {args.split or ', '.join(splits) or '(none)'}: nothing to show")
    print(table(rows))
    print(f"overlays written under {out}/ (green: contact line as seen through the wall, red: pinhole projection, "
          f"yellow: visible silhouette)")
    for note in ds.notes:
        print(f"note: {note}")
    return 0


def register(sub) -> None:
    """Add the dataset subcommands."""
    s = sub.add_parser("show", help="draw a dataset's ground truth on its images, list levels and volumes")
    s.add_argument("dataset", help="dataset folder")
    s.add_argument("--out", required=True, help="folder for the overlay images")
    s.add_argument("--split", help="only this split")
    s.set_defaults(func=cmd_show)

    s = sub.add_parser("synth", help="render a dataset of liquids in transparent containers (extra: render)")
    s.add_argument("--out", required=True, help="dataset folder to write")
    s.add_argument("--scenes", type=int, required=True, help="number of images; each is a new random arrangement")
    s.add_argument("--seed", type=int, required=True, help="seed of the whole set")
    s.add_argument("--split", default="test", help="split folder (default test)")
    s.add_argument("--size", type=size_arg, default=(1280, 720), help="WIDTHxHEIGHT (default 1280x720)")
    s.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64)")
    s.add_argument("--containers", nargs="+", help="catalog names to draw from (default: all)")
    s.add_argument("--lightings", nargs="+", help="lighting setups to draw from")
    s.add_argument("--tables", nargs="+", help="table textures to draw from")
    s.add_argument("--backgrounds", nargs="+", help="backgrounds to draw from")
    s.add_argument("--liquids", nargs="+", help="liquids to draw from")
    s.add_argument("--max-containers", type=int, help="at most this many containers per image (default 4)")
    s.add_argument("--images-per-scene", type=int, default=10, help="images per BOP scene folder (default 10)")
    s.add_argument("--first-scene", type=int, default=1, help="number of the first scene folder (default 1)")
    s.add_argument("--no-depth", action="store_true", help="do not write depth images")
    s.add_argument("--jpg", action="store_true", help="write rgb as JPEG (quality 95) instead of PNG")
    s.add_argument("--force", action="store_true", help="replace scene folders that exist already")
    s.add_argument("--fill-ml", nargs="+", type=float, metavar="ML",
                   help="render fill series instead: one container (`--containers`, a name or an entry file) standing at "
                        "one spot holding each volume in turn; `--scenes` such series, each its own spot, camera and light")
    s.set_defaults(func=cmd_synth)
