"""``brdfx validate PATH...``: check artifacts (and ``.meas`` measurements); exit 0 valid, 1 invalid, 2 unusable."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="artifact directories (<name>.brdfx; a file inside one stands for it), .meas files, or "
                             "JSON documents on their own (an artifact.json's schema only, e.g. schemas/examples/)")
    parser.add_argument("--format", choices=["text", "json"], default="text", help="report format (default text)")


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from brdfx.artifact.validate import artifact_root, validate_path
    from brdfx.cli.exit_codes import STATUS_CODES

    paths = list(dict.fromkeys(str(artifact_root(p)) for p in args.paths))
    reports = [validate_path(p) for p in paths]
    if args.format == "json":
        documents = [dict(r.to_dict(), exit_code=STATUS_CODES[r.status]) for r in reports]
        print(json.dumps({"valid": all(r.ok for r in reports), "reports": documents}, indent=1))
    else:
        for r in reports:
            if r.ok:
                print(f"valid    {r.path} ({r.kind}; {', '.join(r.checks)}; {r.seconds:.2f} s)")
            else:
                label = f"{r.status:8}"
                where = "" if r.error.startswith(r.path) else f"{r.path}: "
                print(f"{label} {where}{r.error}", file=sys.stderr)
    return max(STATUS_CODES[r.status] for r in reports)
