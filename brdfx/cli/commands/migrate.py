"""``brdfx migrate OLD -o NEW``: rewrite an artifact of an older schema version as a current one."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("old", help="artifact directory written by an older brdfx")
    parser.add_argument("-o", "--output", required=True, help="the new artifact directory (<name>.brdfx)")


def run(args: argparse.Namespace) -> int:
    from brdfx.artifact.format import SCHEMA_VERSION
    from brdfx.artifact.document import migrate_artifact

    out = migrate_artifact(args.old, args.output)
    print(f"wrote {out} (schema {SCHEMA_VERSION})")
    return 0
