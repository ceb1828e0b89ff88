"""``geolevel calibrate fill``: correct a container's entry from images of known volumes."""

from __future__ import annotations

from pathlib import Path

from ..jsonfile import json_text
from .common import table, write_text


def cmd_calibrate_fill(args) -> int:
    """Fit the entry's uncertain parameters to images of known volumes; save the updated entry."""
    from .. import catalog
    from ..calibrate.fill import FillCalibrationOptions, calibrate_fill
    from ..calibrate.fill_inputs import images_from_dataset, images_from_samples_file
    from ..container.spec import to_spec
    from ..conventions import ML_PER_M3
    from ..dataset import Dataset
    from ..errors import CatalogError, InputError

    entry = catalog.load(args.container)
    # Where the entry goes is checked before the fit, not after it.
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise CatalogError(f"--out {args.out} is a file: give the catalog folder to write the entry in")
    if args.rename:
        catalog.check_entry_name(args.rename)
    if (args.samples is None) == (args.dataset is None):
        raise InputError("give the images either as `--samples FILE` or as `--dataset DIR` (one of the two)")
    if args.samples is not None:
        images = images_from_samples_file(args.samples)
    else:
        images = images_from_dataset(Dataset(args.dataset), args.split, args.name or entry.name)
    opt = FillCalibrationOptions(parameters=tuple(args.params), volume_sigma=args.volume_sigma / 100.0)
    cal = calibrate_fill(entry, images, opt)
    s = cal.summary()
    if not cal.ok:
        print(f"calibration failed: {cal.reason}")
        return 1
    rows = [["image", "known_ml", "error_before_ml", "error_after_ml"]]
    for smp, b, a in zip(cal.samples, cal.volume_error_before, cal.volume_error_after):
        rows.append([smp.name, f"{smp.volume * ML_PER_M3:.2f}", f"{b * ML_PER_M3:+.2f}", f"{a * ML_PER_M3:+.2f}"])
    print(table(rows))
    for name, why in cal.rejected:
        print(f"rejected {name}: {why}")
    print(f"fit: {s['solver_status']} after {s['rounds']} round(s); bottom {s['bottom_offset_mm']:+.3f} mm, "
          f"wall {s['wall_offset_mm']:+.3f} mm, scale {s['scale']:.5f}; sigma {s['sigma']}")
    if cal.reason:
        print(f"note: {cal.reason}")
    spec = to_spec(cal.container)
    if args.rename:
        spec["name"] = args.rename
    path = catalog.save(spec, args.out)
    print(f"entry written: {path}")
    if args.json:
        write_text(args.json, json_text({**s, "entry": str(path)}))
    return 0


def register_calibrate_fill(group) -> None:
    """Add ``fill`` to the ``calibrate`` subcommands."""
    s = group.add_parser("fill", help="correct a container entry from images of known volumes (pipetted or weighed)")
    s.add_argument("container", help="catalog name or entry file to correct")
    s.add_argument("--samples", help="samples file: images, poses and known volumes (see geolevel.calibrate.fill_inputs)")
    s.add_argument("--dataset", help="or a dataset folder whose ground truth gives poses and volumes")
    s.add_argument("--split", default="val", help="the dataset's split (default val)")
    s.add_argument("--name", help="the container's name in the dataset (default: the entry's)")
    s.add_argument("--params", nargs="+", default=["bottom", "wall", "scale"], choices=["bottom", "wall", "scale"],
                   help="parameters to fit (default: all three; the ones the images do not determine are held)")
    s.add_argument("--volume-sigma", type=float, default=1.0, help="uncertainty of the known volumes, %% (default 1)")
    s.add_argument("--out", help="catalog folder to write the entry to (default: the user catalog)")
    s.add_argument("--rename", help="save the calibrated entry under this name")
    s.add_argument("--json", help="write the figures here")
    s.set_defaults(func=cmd_calibrate_fill)
