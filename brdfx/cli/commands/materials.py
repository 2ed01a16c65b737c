"""``brdfx materials``: the built-in materials, one line each with its source."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sources", action="store_true", help="print each material's source/citation too")
    parser.add_argument("--kind", choices=["all", "simulated", "merl", "loew2012"], default="all",
                        help="only the simulated prints, the merl/* measurements or the loew2012/* published fits "
                             "(default all)")


def run(args: argparse.Namespace) -> int:
    from brdfx.materials import list_materials

    for m in list_materials():
        family = "simulated" if "/" not in m.name else m.name.split("/")[0]
        if args.kind not in ("all", family):
            continue
        print(f"{m.name:36s} {m.description}")
        if args.sources:
            print(f"{'':36s}   source: {m.source}")
    return 0
