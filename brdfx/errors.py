"""The one exception type that reaches the user: a one-line message and an exit code."""

from __future__ import annotations

from contextlib import contextmanager


class BrdfxError(Exception):
    """A problem with the user's input (file, device, name), reported as one line.

    ``exit_code`` is 2 for unusable input; ``brdfx validate`` uses 1 for a readable but invalid artifact.
    """

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


@contextmanager
def naming(source: str | None):
    """Inside, a :class:`BrdfxError` that does not start with ``source`` (the file the user gave) is
    re-raised as ``"<source>: <message>"``, so a problem found after reading a file names the file.
    ``None`` (e.g. a built-in material, already named in the message) changes nothing."""
    try:
        yield
    except BrdfxError as exc:
        if source is None or str(exc).startswith(f"{source}:"):
            raise
        raise BrdfxError(f"{source}: {exc}", exc.exit_code) from None
