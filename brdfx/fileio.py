"""Files: atomic writes (a temporary file or folder beside the target, fsync, then rename) and CSV rows.

Nothing half-written is ever left at the target path, and an existing file or folder there is replaced
only once the new content is complete. :func:`read_csv_rows` is the CSV reader of plan and ``eval``
input files: unreadable files, text that is not UTF-8 and CSV errors (a field over the csv module's
limit) are one-line errors.


The output policy of every ``brdfx`` command that writes (:func:`refuse_existing`, :func:`write_into`):
an output that exists is refused in one line naming ``--force``; with ``force`` exactly the files the
command writes are replaced, each atomically, and nothing else in the output folder is touched.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

from brdfx.errors import InputError


def read_text(path: str | os.PathLike, what: str, *, missing: str = "no such file") -> str:
    """A UTF-8 text file's content (``what`` names it in errors, e.g. "the journal"); one-line InputErrors,
    ``missing`` when it does not exist."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: {missing}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.__class__.__name__})") from None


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


def file_stem(name: str) -> str:
    """The one file-name sanitiser: runs of characters other than ``A-Za-z0-9_.-`` become ``_``, leading and
    trailing dots and underscores go (``blue acrylic`` -> ``blue_acrylic``); never empty."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "material"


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


def refuse_existing(paths: Iterable[str | os.PathLike], *, force: bool) -> None:
    """The output policy: unless ``force``, a one-line error naming ``--force`` for the first of ``paths``
    that exists (file, folder or link)."""
    if force:
        return
    for path in map(Path, paths):
        if path.exists() or path.is_symlink():
            raise InputError(f"{path}: already exists (pass --force to replace it; nothing was written)")


def install(staging: Path, out_dir: Path, entries: list[str], *, force: bool) -> None:
    """Move the top-level ``entries`` of ``staging`` into ``out_dir`` (created if needed), all or nothing.

    Unless ``force``, an entry that exists in ``out_dir`` refuses (:func:`refuse_existing`, nothing moved);
    with it, only those entries are replaced. Other files in ``out_dir`` are never touched.
    """
    refuse_existing((out_dir / e for e in entries), force=force)
    out_dir.mkdir(parents=True, exist_ok=True)
    trash = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=out_dir.parent))
    done: list[str] = []
    try:
        for e in entries:
            target = out_dir / e
            try:
                if target.exists() or target.is_symlink():  # file, folder or link: set aside, any type
                    os.rename(target, trash / e)
                os.replace(staging / e, target)
            except OSError as exc:
                raise InputError(f"{target}: cannot write ({exc.strerror or exc}; nothing was changed)") from None
            done.append(e)
    except InputError:
        for e in reversed(done):  # put the old files back: all or nothing
            _remove(out_dir / e)
        for old in trash.iterdir():
            os.replace(old, out_dir / old.name)
        raise
    finally:
        shutil.rmtree(trash, ignore_errors=True)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def check_outputs(out_dir: str | os.PathLike, names: Iterable[str], *, force: bool) -> None:
    """Before long work: refuse what :func:`write_into` would refuse (an existing ``out_dir/<name>``
    without ``force``, an ``out_dir`` that is a file) or could not create (probed with a temporary
    folder, removed at once)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    refuse_existing((out_dir / n for n in names), force=force)
    ancestor = out_dir.absolute()
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{out_dir}: cannot write ({ancestor} is not a folder)")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".probe", dir=ancestor))
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write ({exc.strerror or exc})") from None


def write_into(out_dir: str | os.PathLike, build: Callable[[Path], T], *, force: bool) -> T:
    """Run ``build(tmp)`` on a temporary folder beside ``out_dir``, then :func:`install` every top-level
    entry it made into ``out_dir``; returns what ``build`` returns. On any failure nothing is changed."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    created = _missing_folders(out_dir.parent)
    tmp = staging_folder(out_dir)
    try:
        result = build(tmp)
        install(tmp, out_dir, sorted(p.name for p in tmp.iterdir()), force=force)
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write ({exc.strerror or exc})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        for folder in created if not out_dir.exists() else ():
            try:
                folder.rmdir()
            except OSError:
                break
    return result


def check_folder_replaceable(target: str | os.PathLike, *, marker: str, what: str) -> None:
    """Refuse (one line) a ``target`` that exists and is not empty or a folder holding ``marker`` (one this
    kind of writer made): never replace what the user did not ask to replace."""
    target = Path(target)
    if target.is_symlink() or (target.exists() and (
            not target.is_dir() or (any(target.iterdir()) and not (target / marker).is_file()))):
        raise InputError(f"{target}: exists and is not {what}; refusing to overwrite it")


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

