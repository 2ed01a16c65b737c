"""Files: atomic writes (a temporary file or folder beside the target, fsync, then rename) and CSV rows.

Nothing half-written is ever left at the target path, and an existing file or folder there is replaced
only once the new content is complete. :func:`read_csv_rows` is the CSV reader of plan and ``eval``
input files: unreadable files, text that is not UTF-8 and CSV errors (a field over the csv module's
limit) are one-line errors.
"""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from brdfx.errors import InputError


def read_csv_rows(path: str | os.PathLike, what: str) -> list[list[str]]:
    """The rows of a UTF-8 CSV file (``what`` names it in errors, e.g. "plan"); one-line InputErrors."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            try:
                return list(reader)
            except csv.Error as exc:
                raise InputError(f"{path}: line {reader.line_num}: unreadable {what} CSV ({exc})") from None
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: the {what} file is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at "
                         f"offset {exc.start})") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; a one-line BrdfxError if the folder is not writable."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except FileNotFoundError:
        raise InputError(f"{path}: the folder {folder} does not exist") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions of a new file
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


T = TypeVar("T")


def check_folder_replaceable(target: str | os.PathLike, *, marker: str, what: str) -> None:
    """Refuse (one line) a ``target`` that exists and is not empty or a folder holding ``marker`` (one this
    kind of writer made): never replace what the user did not ask to replace."""
    target = Path(target)
    if target.is_symlink() or (target.exists() and (
            not target.is_dir() or (any(target.iterdir()) and not (target / marker).is_file()))):
        raise InputError(f"{target}: exists and is not {what}; refusing to overwrite it")


def check_folder_writable(target: str | os.PathLike, *, marker: str, what: str) -> None:
    """Before long work: refuse a ``target`` that :func:`write_folder` would refuse or could not create.

    Probes the nearest existing ancestor with a temporary folder (removed at once), so nothing is left
    behind and a bad ``-o`` is reported in a second, not after the work.
    """
    target = Path(target)
    check_folder_replaceable(target, marker=marker, what=what)
    ancestor = target.absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{target}: cannot write ({ancestor} is not a folder)")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".probe", dir=ancestor))
    except OSError as exc:
        raise InputError(f"{target}: cannot write ({exc.strerror or exc})") from None


def staging_folder(target: str | os.PathLike) -> Path:
    """A new private temporary folder beside ``target`` (same file system, so a rename moves it in)."""
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    except OSError as exc:
        raise InputError(f"{target}: cannot write ({exc.strerror or exc})") from None


def write_folder(target: str | os.PathLike, build: Callable[[Path], T], *, marker: str, what: str) -> T:
    """Run ``build(tmp)`` on a temporary folder beside ``target``, then rename it into place; returns
    what ``build`` returns.

    An existing ``target`` (see :func:`check_folder_replaceable`) is swapped out only once the new folder
    is complete; on any failure the temporary folder is removed and ``target`` is left as it was.
    """
    target = Path(target)
    check_folder_replaceable(target, marker=marker, what=what)
    parent = target.parent
    created = _missing_folders(parent)
    tmp = staging_folder(target)
    try:
        result = build(tmp)
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=parent))
            os.rename(target, old / "previous")
            try:
                os.rename(tmp, target)
            except OSError:
                os.rename(old / "previous", target)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, target)
    except OSError as exc:
        _remove_staging(tmp, created)
        raise InputError(f"{target}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        _remove_staging(tmp, created)
        raise
    return result


def _missing_folders(folder: Path) -> list[Path]:
    """``folder`` and its ancestors that do not exist yet, deepest first."""
    missing, p = [], folder.absolute()
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    return missing


def _remove_staging(tmp: Path, created: list[Path]) -> None:
    """After a failed write: the temporary folder and the (still empty) parent folders made for it."""
    shutil.rmtree(tmp, ignore_errors=True)
    for folder in created:
        try:
            folder.rmdir()
        except OSError:
            break

