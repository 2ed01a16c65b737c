"""The ``--force`` option every writing command shares (the policy itself: :func:`brdfx.fileio.refuse_existing`)."""

from __future__ import annotations

import argparse


def add_force_option(parser: argparse.ArgumentParser, *aliases: str) -> None:
    """``--force``: replace outputs that exist (only the files the command writes; nothing else is touched)."""
    parser.add_argument("--force", *aliases, dest="force", action="store_true",
                        help="replace outputs that already exist (only the files this command writes)")
