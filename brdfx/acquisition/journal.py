"""The acquisition journal: every reading on disk the moment it arrives, so a run can resume.

``<output>.journal`` is JSON lines, append-only. The first line is the header (format, device serial,
plan and its pairs, settings, instrument provenance); then one record per reading -- ``dark``,
``white``, and ``sample`` records carrying their plan index -- each written and flushed to the
operating system before the next reading starts (so it survives the process dying: a disconnect, a
Ctrl-C, a crash) and fsync'd to the disk by a background thread (group commit: one fsync covers every
record written before it started), so the disk's sync latency overlaps the next reading instead of
adding to it; closing the journal waits for the last fsync. An ``end`` record closes a completed run. A line cut short by a crash
(no trailing newline) is ignored and overwritten on resume; anything else that does not parse is an
error, never silently dropped.
"""

from __future__ import annotations

import json
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from brdfx.documents import check_schema
from brdfx.errors import InputError
from brdfx.fileio import read_text
from brdfx.jsonio import parse_json

FORMAT = "brdfx-acquisition-journal"
VERSION = 1


@dataclass
class JournalState:
    """What a journal holds: its header and the readings recorded so far."""

    header: dict
    dark: dict | None = None
    white: dict | None = None
    samples: list[dict] = field(default_factory=list)
    complete: bool = False
    finished: str | None = None  # the end record's time
    end: dict | None = None      # the end record


def journal_path(output: str | os.PathLike) -> Path:
    return Path(f"{output}.journal")


def read_journal(path: str | os.PathLike) -> JournalState:
    """Parse a journal; a one-line InputError if it is not one or is inconsistent.

    Each line goes through :func:`brdfx.jsonio.parse_json` and ``schemas/journal-record.schema.json``
    (its long arrays cut to one element); every element of ``pixels`` and ``bands`` is then checked in
    numpy (finite; bands as many as the header's wavelengths), sample indices against the plan's pairs.
    """
    path = Path(path)
    text = read_text(path, "the journal", missing="no journal to resume (start the run without --resume)")
    lines = text.split("\n")
    if lines and lines[-1] != "":
        lines = lines[:-1]  # a record cut short by a crash: never acknowledged, taken again
    records = []
    for lineno, line in enumerate(lines, start=1):
        if line:
            records.append((lineno, parse_json(line, f"{path}: line {lineno} (the journal is damaged)")))
    first = records[0][1] if records else None
    if not isinstance(first, dict) or first.get("type") != "header" or first.get("format") != FORMAT:
        raise InputError(f"{path}: not a brdfx acquisition journal")
    if first.get("version") != VERSION:
        raise InputError(f"{path}: journal version {str(first.get('version'))[:20]} (this brdfx reads {VERSION})")
    for lineno, rec in records:
        _check_record(rec, f"{path}: line {lineno}")
    state = JournalState(header=first)
    bands = len(first["wavelengths_nm"])
    readings = first["design"]["budget"] if "design" in first else len(first["pairs"])  # adaptive: the budget
    for lineno, rec in records[1:]:
        kind = rec["type"]
        if kind in ("dark", "white", "sample") and len(rec["bands"]) != bands:
            raise InputError(f"{path}: line {lineno}: {len(rec['bands'])} bands, the header's grid has {bands} "
                             f"(the journal is damaged)")
        if kind in ("dark", "white") and getattr(state, kind) is None:
            setattr(state, kind, rec)
        elif kind == "sample" and rec["index"] == len(state.samples) < readings:
            state.samples.append(rec)
        elif kind == "end" and not state.complete:
            state.complete, state.finished, state.end = True, rec["time"], rec
        else:
            raise InputError(f"{path}: record {lineno} ({kind!r}) is out of order (the journal is damaged)")
    return state


def _check_record(record: object, source: str) -> None:
    """One journal record against its schema (long arrays cut to one element for it) and in numpy."""
    if not isinstance(record, dict):
        raise InputError(f"{source}: a JSON {type(record).__name__}, not a journal record (the journal is damaged)")
    view = {k: v[:1] if k in _LONG_ARRAYS and isinstance(v, list) else v for k, v in record.items()}
    check_schema(view, "journal-record", source)
    for key in _LONG_ARRAYS:
        if key in record:
            try:
                values = np.asarray(record[key], dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                values = np.array([np.nan])
            shape_ok = (values.ndim == 2 and values.shape[1] == 2 or values.size == 0) if key == "pairs" else values.ndim == 1
            if not shape_ok or not np.all(np.abs(values) <= (90.0 if key == "pairs" else 1e300)):
                raise InputError(f"{source}: {key} must be " + ("[theta_i, theta_r] pairs within ±90°" if key == "pairs"
                                 else "a list of finite numbers") + " (the journal is damaged)")


_LONG_ARRAYS = ("pixels", "bands", "pairs", "wavelengths_nm", "pixel_wavelengths_nm")


class Journal:
    """An open journal: :meth:`append` writes and flushes, a background thread fsyncs."""

    def __init__(self, path: str | os.PathLike, header: dict | None = None):
        """Start a new journal with ``header`` (replacing any file there), or reopen one for appending."""
        self.path = Path(path)
        try:
            if header is None:
                self._truncate_partial_line()
            self._fh = self.path.open("w" if header is not None else "a", encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write the journal ({exc.strerror or exc})") from None
        self._written = self._synced = 0
        self._error: OSError | None = None
        self._wake = threading.Condition()
        self._closing = False
        self._syncer = threading.Thread(target=self._sync_loop, name="brdfx-journal-fsync", daemon=True)
        self._syncer.start()
        if header is not None:
            self.append({"type": "header", "format": FORMAT, "version": VERSION, **header})

    def _sync_loop(self) -> None:
        while True:
            with self._wake:
                while self._synced == self._written and not self._closing:
                    self._wake.wait()
                if self._synced == self._written and self._closing:
                    return
                target = self._written
            try:
                os.fsync(self._fh.fileno())
            except OSError as exc:
                self._error = exc
            with self._wake:
                self._synced = target
                self._wake.notify_all()

    def _truncate_partial_line(self) -> None:
        data = self.path.read_bytes()
        keep = data.rfind(b"\n") + 1
        if keep != len(data):
            with self.path.open("r+b") as fh:
                fh.truncate(keep)

    def append(self, record: dict) -> None:
        """Write and flush one record; its fsync follows in the background."""
        if self._error is not None:
            raise InputError(f"{self.path}: cannot sync the journal ({self._error.strerror or self._error})")
        try:
            self._fh.write(json.dumps(record, separators=(",", ":")) + "\n")
            self._fh.flush()
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write the journal ({exc.strerror or exc})") from None
        with self._wake:
            self._written += 1
            self._wake.notify_all()

    def close(self) -> None:
        """Wait for the last fsync, then close."""
        with self._wake:
            self._closing = True
            self._wake.notify_all()
        self._syncer.join()
        self._fh.close()
