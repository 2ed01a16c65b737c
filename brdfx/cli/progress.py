"""Progress reporting for the command line: the library calls back, the CLI draws.

A bar is drawn only when stderr is a terminal; in a log (stderr redirected) a long job writes nothing
per step, so logs hold no carriage-return spam.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


class _Silent:
    """The progress of a job whose stderr is a log: no bar; lines still go out."""

    def __call__(self, done: int, total: int, note: str | None = None) -> None:
        pass

    def write(self, line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


class _Bar(_Silent):
    def __init__(self, desc: str, unit: str):
        from tqdm import tqdm

        self.bar = tqdm(unit=unit, desc=desc, file=sys.stderr, dynamic_ncols=True, leave=False)

    def __call__(self, done: int, total: int, note: str | None = None) -> None:
        self.bar.total = total
        self.bar.n = done
        if note is not None:
            self.bar.set_postfix_str(note, refresh=False)
        self.bar.refresh()

    def write(self, line: str) -> None:
        self.bar.write(line, file=sys.stderr)

    def close(self) -> None:
        self.bar.close()


@contextmanager
def progress_bar(desc: str, unit: str) -> Iterator[_Silent]:
    """A ``callback(done, total, note=None)`` that moves a tqdm bar on stderr (``note`` beside it), with
    ``callback.write(line)`` for a line above the bar; the bar is removed at the end."""
    progress = _Bar(desc, unit) if sys.stderr.isatty() else _Silent()
    try:
        yield progress
    finally:
        progress.close()


def progress_lines(prefix: str = "") -> Callable[[str], None]:
    """A ``callback(line)`` that prints each progress line on stderr at once."""
    return lambda line: print(f"{prefix}{line}", file=sys.stderr, flush=True)
