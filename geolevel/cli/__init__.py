"""The ``geolevel`` command line: one subcommand per job, file units (mm, mL) at this boundary.

Examples
--------
>>> main(["containers", "--kind", "frustum"])            # doctest: +NORMALIZE_WHITESPACE
name         kind     material  capacity_ml  brim_ml  dimensions_mm
tapered-cup  frustum  glass     473.0        487.3    r 30.0->43.0 h 146.0 wall 3.0 bottom 14.0
0
"""

from __future__ import annotations

import argparse
import sys

from ..errors import GeolevelError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from . import calibrate_cmds, catalog_cmds, data_cmds, estimate_cmds, glasses_cmds

    p = argparse.ArgumentParser(prog="geolevel", description="Liquid levels through transparent containers.")
    sub = p.add_subparsers(dest="command", required=True)
    for module in (catalog_cmds, estimate_cmds, data_cmds, calibrate_cmds, glasses_cmds):
        module.register(sub)
    return p


def main(argv=None) -> int:
    """Run the command line; returns the exit code (2 for a user error, with its message)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GeolevelError as err:
        print(f"geolevel {args.command}: error: {err}", file=sys.stderr)
        return 2
