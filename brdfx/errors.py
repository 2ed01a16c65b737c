"""The exceptions brdfx raises for problems with what it is given; each message is one line.

The library only raises them; the command line (:mod:`brdfx.cli.exit_codes`) maps each type to its exit
code, so library users catch them like any Python error (:class:`InputError` is a ``ValueError``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


class BrdfxError(Exception):
    """Base of every error brdfx reports as one line (a problem with the input, not a bug)."""


class InputError(BrdfxError, ValueError):
    """Unusable input: a missing or malformed file, an unknown name, a bad option value."""


class InvalidArtifactError(BrdfxError):
    """A readable artifact that fails a check of ``brdfx validate`` (schema, hash, graph, replay)."""


class GraphRunError(InvalidArtifactError):
    """onnxruntime cannot evaluate an artifact's graph, or the graph returns the wrong shape."""


class DeviceError(BrdfxError):
    """An instrument that cannot be opened, or that fails or answers garbage during a run."""


class RunInterrupted(BrdfxError):
    """An acquisition run stopped before its last reading; its journal holds every reading taken.

    ``cause`` is the error that stopped it, or ``None`` when the user interrupted it (Ctrl-C).
    """

    def __init__(self, message: str, done: int, total: int, cause: BrdfxError | None = None):
        super().__init__(message)
        self.done, self.total, self.cause = done, total, cause


@contextmanager
def naming(source: str | None) -> Iterator[None]:
    """Inside, an error whose message does not start with ``source`` (the file the user gave) is re-raised,
    same type, as ``"<source>: <message>"``, so a problem found after reading a file names the file.
    ``None`` (e.g. a built-in material, already named in the message) changes nothing."""
    try:
        yield
    except (InputError, InvalidArtifactError, DeviceError) as exc:
        if source is None or str(exc).startswith(f"{source}:"):
            raise
        raise type(exc)(f"{source}: {exc}") from None


@contextmanager
def as_invalid_artifact() -> Iterator[None]:
    """Inside an artifact that exists, unusable content means an invalid artifact: an :class:`InputError`
    raised by a shared reader is raised again as :class:`InvalidArtifactError` with the same message."""
    try:
        yield
    except InputError as exc:
        raise InvalidArtifactError(str(exc)) from None
