"""``brdfx migrate OLD -o NEW``: rewrite an artifact of an older schema version as a current one."""

from __future__ import annotations

import argparse

from brdfx.cli.outputs import add_force_option


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("old", help="artifact directory written by an older brdfx")
    parser.add_argument("-o", "--output", required=True, help="the new artifact directory (<name>.brdfx)")
    add_force_option(parser)


def run(args: argparse.Namespace) -> int:
    from brdfx.artifact.format import SCHEMA_VERSION
    from brdfx.artifact.document import migrate_artifact
    from brdfx.fileio import refuse_existing

    refuse_existing([args.output], force=args.force)
    out = migrate_artifact(args.old, args.output)
    print(f"wrote {out} (schema {SCHEMA_VERSION})")
    return 0
