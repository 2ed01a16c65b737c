"""Exit codes of the ``brdfx`` command, assigned here and nowhere else.

0 success · 1 ``brdfx validate`` found an artifact or measurement readable but invalid · 2 unusable input
(a file, name, option or device; an invalid artifact given to any other command, which cannot use it) ·
3 an internal error (a bug) · 130 interrupted by the user.
"""

from __future__ import annotations

from brdfx.errors import BrdfxError, RunInterrupted

OK, INVALID, UNUSABLE, INTERNAL, INTERRUPTED = 0, 1, 2, 3, 130

STATUS_CODES = {"valid": OK, "invalid": INVALID, "unusable": UNUSABLE}
"""``brdfx validate``: the exit code of each report status (:class:`brdfx.artifact.validate.Report`)."""


def exit_code(exc: BaseException) -> int:
    """The exit code for an exception that ends a command."""
    if isinstance(exc, RunInterrupted):
        return INTERRUPTED if exc.cause is None else exit_code(exc.cause)
    if isinstance(exc, KeyboardInterrupt):
        return INTERRUPTED
    if isinstance(exc, BrdfxError):
        return UNUSABLE
    return INTERNAL
