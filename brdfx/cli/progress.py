"""Progress reporting for the command line: the library calls back, the CLI draws.

A bar is drawn only when stderr is a terminal; in a log (stderr redirected) a long job writes nothing
per step, so logs hold no carriage-return spam.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def progress_bar(desc: str, unit: str) -> Iterator[Callable[[int, int], None]]:
    """A ``callback(done, total, note=None)`` that moves a tqdm bar on stderr (``note`` beside it); the
    bar is removed at the end."""
    if not sys.stderr.isatty():
        yield lambda done, total, note=None: None
        return
    from tqdm import tqdm

    bar = tqdm(unit=unit, desc=desc, file=sys.stderr, dynamic_ncols=True, leave=False)

    def update(done: int, total: int, note: str | None = None) -> None:
        bar.total = total
        bar.n = done
        if note is not None:
            bar.set_postfix_str(note, refresh=False)
        bar.refresh()
    try:
        yield update
    finally:
        bar.close()


def progress_lines(prefix: str = "") -> Callable[[str], None]:
    """A ``callback(line)`` that prints each progress line on stderr at once."""
    return lambda line: print(f"{prefix}{line}", file=sys.stderr, flush=True)
