"""``brdfx render NAME|ARTIFACT -o x.png [--size 256]``: a sphere shaded by the material (onnxruntime).

See :mod:`brdfx.render.quick`; ``examples/gallery.py`` renders the README's gallery with it.
"""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="NAME|ARTIFACT",
                        help="built-in material (see 'brdfx materials'), measurement file or artifact folder")
    parser.add_argument("-o", "--output", metavar="PNG", help="output image (default <name>.png)")
    parser.add_argument("--size", type=int, default=256, help="image width and height in pixels (default 256)")


def run(args: argparse.Namespace) -> int:
    from brdfx.pipeline import material_stem
    from brdfx.render.quick import render

    print(render(args.source, args.output or f"{material_stem(args.source)}.png", size=args.size))
    return 0
