"""The ``brdfx`` command: a thin shell over the library.

Each subcommand lives in ``brdfx/cli/commands/<name>.py`` with ``configure(parser)`` and ``run(args) -> int``
and is imported only when it runs, so ``brdfx --help`` stays fast (no numpy-heavy, torch, USD,
OpenImageIO or dask imports). A :class:`~brdfx.errors.BrdfxError` becomes one line on stderr and the exit code
that :mod:`brdfx.cli.exit_codes` assigns to its type.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

COMMANDS: dict[str, str] = {
    "materials": "list the built-in materials (simulated prints, merl/*, loew2012/*)",
    "plan": "show a sampling plan's angle pairs (DS1-DS4 or a plan file), or design one",
    "fit": "fit the ABC model (Eq. 3, cost Eq. 4) to in-plane data",
    "study": "reproduce the Objective A studies (ablation over DS1-DS4; DS1 fits vs published fits; acquisition)",
    "train": "train the spectral MLP (Objective B, loss Eq. 6)",
    "measure": "write a software measurement from an artifact on a plan",
    "export": "export a material or artifact (artifact, usd, mtlx, exr, all)",
    "validate": "validate artifacts (schema, ONNX checks, hash, reference replay)",
    "batch": "run fit, train, export or validate over a catalogue on Dask (local cores or a cluster)",
    "eval": "evaluate an artifact at given directions or angles",
    "migrate": "migrate an artifact written by an older schema version",
    "render": "render a material or artifact with Mitsuba 3 (or the quick sphere) to PNG/JPEG + EXR",
    "info": "show an artifact's or measurement's provenance and summary",
    "acquire": "take a measurement run with a USB instrument",
    "devices": "list the instruments found on USB",
}


def _version() -> str:
    from brdfx import __version__

    return __version__


def _top_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="brdfx",
        description="In-plane goniospectral measurements -> validated ABC and spectral MLP material models "
                    "(Chitnis, Sole, Chandran 2024), exported to ONNX, USD, MaterialX and spectral EXR.",
        epilog="Run 'brdfx COMMAND --help' for a command's options.")
    parser.add_argument("--version", action="version", version=f"brdfx {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


@contextmanager
def _log_to_stderr(command: str) -> Iterator[None]:
    """While a command runs, the library's log records (``brdfx.*`` loggers: fits run, formats skipped)
    are ``brdfx CMD: message`` lines on stderr (warnings get ``warning:``); the logger is restored after."""
    import logging

    class Line(logging.Formatter):
        def format(self, record: logging.LogRecord) -> str:
            level = "warning: " if record.levelno >= logging.WARNING else ""
            return f"brdfx {command}: {level}{record.getMessage()}"

    class Stderr(logging.StreamHandler):  # sys.stderr as it is at each record (tests swap it)
        stream = property(lambda self: sys.stderr, lambda self, value: None)

    handler = Stderr()
    handler.setFormatter(Line())
    logger = logging.getLogger("brdfx")
    saved = logger.handlers[:], logger.level, logger.propagate
    logger.handlers[:], logger.propagate = [handler], False
    logger.setLevel(logging.INFO)  # setLevel, not .level =: it clears the loggers' cached levels
    try:
        yield
    finally:
        logger.handlers[:], logger.propagate = saved[0], saved[2]
        logger.setLevel(saved[1])


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``brdfx`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-") or argv[0] not in COMMANDS:
        parser = _top_parser()
        if argv and not argv[0].startswith("-"):
            parser.error(f"unknown command {argv[0]!r} (choose from {', '.join(COMMANDS)})")
        parser.parse_args(argv)
        parser.print_help()
        return 0 if argv else 2
    name = argv[0]
    from brdfx.cli.exit_codes import INTERRUPTED, exit_code
    from brdfx.errors import BrdfxError

    try:
        module = importlib.import_module(f"brdfx.cli.commands.{name}")
        parser = argparse.ArgumentParser(prog=f"brdfx {name}", description=COMMANDS[name])
        module.configure(parser)
        args = parser.parse_args(argv[1:])
        with _log_to_stderr(name):
            return int(module.run(args) or 0)
    except BrdfxError as exc:
        print(f"brdfx {name}: {'' if exit_code(exc) == INTERRUPTED else 'error: '}{exc}", file=sys.stderr)
        return exit_code(exc)
    except KeyboardInterrupt:
        print(f"brdfx {name}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:
        return 0
    except Exception as exc:  # a bug, not bad input: one line, the traceback on request
        if os.environ.get("BRDFX_DEBUG"):
            raise
        print(f"brdfx {name}: internal error: {exc.__class__.__name__}: {exc} "
              f"(set BRDFX_DEBUG=1 for the traceback)", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
