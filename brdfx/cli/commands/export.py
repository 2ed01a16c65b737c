"""``brdfx export NAME|ARTIFACT --format usd|mtlx|exr|artifact|all``: files renderers read.

A material name (gold, gonio, cn, mag, merl/<n>, loew2012/<n>) or measurement file is fitted once (or,
for loew2012/*, taken as published) and cached (:mod:`brdfx.pipeline`); an artifact folder is
converted as it is. The converters are in :mod:`brdfx.converters`. Prints one line per file written.
"""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="NAME|ARTIFACT",
                        help="built-in material (see 'brdfx materials'), measurement file or artifact folder")
    parser.add_argument("--format", "-f", action="append", required=True, metavar="FORMAT",
                        help="usd, mtlx, exr, artifact or all (comma-separated or repeated)")
    parser.add_argument("-o", "--output", metavar="DIR", help="output folder (default out/<name>)")
    parser.add_argument("--force", action="store_true", help="overwrite files that already exist in DIR")
    parser.add_argument("--usdz", action="store_true", help="also package the USD stage as .usdz")
    parser.add_argument("--preview-scene", action="store_true",
                        help="add a preview sphere, lights and a camera to the USD stage")


def run(args: argparse.Namespace) -> int:
    import sys

    from brdfx.converters import export

    written = export(args.source, args.format, args.output, force=args.force, usdz=args.usdz,
                     preview_scene=args.preview_scene, report=lambda line: print(line, file=sys.stderr))
    for path in written:
        print(path)
    return 0
