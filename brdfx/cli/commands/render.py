"""``brdfx render NAME|FILE|ARTIFACT -o x.png``: the material rendered by Mitsuba 3 (the brdfx plugin), or by
the quick onnxruntime sphere (``--renderer quick``, also used when Mitsuba is not installed).

See :mod:`brdfx.mitsuba.scene` (scenes, exposure, outputs), :mod:`brdfx.mitsuba.compare` (``--compare``)
and :mod:`brdfx.render.quick` (the quick sphere).
"""

from __future__ import annotations

import argparse
import importlib.util

from brdfx.cli.outputs import add_force_option


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="NAME|FILE|ARTIFACT",
                        help="built-in material (see 'brdfx materials'), measurement file or artifact folder")
    parser.add_argument("-o", "--output", metavar="IMAGE",
                        help="output .png or .jpg (a linear .exr is written beside it); default <name>.png")
    parser.add_argument("--size", type=int, default=256, help="image width and height in pixels (default 256)")
    parser.add_argument("--spp", type=int, default=64, help="samples per pixel (Mitsuba; default 64)")
    parser.add_argument("--variant", help="Mitsuba variant (default llvm_ad_spectral for spectral artifacts, "
                                          "else llvm_ad_rgb)")
    parser.add_argument("--scene", choices=["preview", "sphere"], default="preview",
                        help="preview: sphere on a plane under sun and sky; sphere: orthographic sphere under "
                             "uniform white light (shows the directional albedo)")
    parser.add_argument("--backend", choices=["native", "onnx"],
                        help="Mitsuba plugin backend (default native for ABC artifacts)")
    parser.add_argument("--renderer", choices=["mitsuba", "quick"],
                        help="mitsuba (default when installed) or quick (onnxruntime sphere, PNG only)")
    parser.add_argument("--compare", action="store_true",
                        help="side-by-side figure: DS1-DS4 fits (Figs. 12/17), or for merl/<name> the reference, "
                             "the DS1 fit and Löw et al.'s fit (Fig. 5), each with its Eq. 5 error")
    add_force_option(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from brdfx.errors import InputError
    from brdfx.fileio import refuse_existing
    from brdfx.pipeline import output_stem

    installed = importlib.util.find_spec("mitsuba") is not None
    renderer = args.renderer or ("mitsuba" if installed else "quick")
    if renderer == "mitsuba" and not installed:
        raise InputError("Mitsuba 3 is not installed (pip install 'brdfx[render]'); or use --renderer quick")
    suffix = "-compare.png" if args.compare else ".png"
    out = args.output or f"{output_stem(args.source)}{suffix}"
    beside = [] if renderer == "quick" or args.compare else [Path(out).with_suffix(".exr")]
    refuse_existing([out, *beside], force=args.force)
    if renderer == "quick":
        if args.compare:
            raise InputError("--compare needs Mitsuba (pip install 'brdfx[render]')")
        if not str(out).lower().endswith(".png"):
            raise InputError(f"{out}: --renderer quick writes PNG only")
        from brdfx.render.quick import render

        print(render(args.source, out, size=args.size))
        return 0
    if args.compare:
        from brdfx.mitsuba.compare import compare

        print(compare(args.source, out, spp=args.spp, size=args.size, variant=args.variant, scene=args.scene))
        return 0
    from brdfx.mitsuba.scene import render

    for path in render(args.source, out, spp=args.spp, size=args.size, variant=args.variant, scene=args.scene,
                       backend=args.backend):
        print(path)
    return 0
