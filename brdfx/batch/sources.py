"""What a batch runs over: SOURCE arguments expanded into materials, each with a content key.

A SOURCE is a folder (its measurement files and artifact folders, not recursive; a folder a glob
matches may hold none), a glob
(``scans/*.csv``), a list file (``.txt``/``.lst``: one SOURCE per line, ``#`` comments, paths relative
to the list), an artifact folder, a measurement file, or built-in names, with globs
(``merl/*``, ``loew2012/*-paint``, ``gold``; see ``brdfx materials``).

A material's key is the SHA-256 of what it is made of (a file's bytes, an artifact folder's files, a
built-in name) with the brdfx version, so a renamed copy of a file has the same key (and is done once)
and an edited file has a new one.
"""

from __future__ import annotations

import fnmatch
import glob
import hashlib
from dataclasses import dataclass
from pathlib import Path

from brdfx import __version__
from brdfx.errors import InputError
from brdfx.materials import list_materials
from brdfx.pipeline import material_stem

MEASUREMENT_SUFFIXES = (".meas", ".csv", ".binary")
"""Files of a SOURCE folder that are taken as measurements."""
LIST_SUFFIXES = (".txt", ".lst")
"""A SOURCE file with one of these suffixes lists SOURCEs."""
ARTIFACT_DOCUMENT = "artifact.json"


@dataclass(frozen=True)
class Material:
    """One material of a batch: the source as the tasks take it, a file-safe stem, and its content key."""

    source: str
    stem: str
    content: str  # SHA-256 hex of the material's content and the brdfx version


def _builtin_names() -> list[str]:
    return [m.name for m in list_materials()]


def _is_artifact(path: Path) -> bool:
    return path.is_dir() and (path / ARTIFACT_DOCUMENT).is_file()


def _folder(path: Path) -> list[str]:
    entries = sorted(p for p in path.iterdir() if not p.name.startswith("."))
    return [str(p) for p in entries if _is_artifact(p) or (p.is_file() and p.suffix.lower() in MEASUREMENT_SUFFIXES)]


def _list_file(path: Path, seen: set[Path]) -> list[str]:
    if path.resolve() in seen:
        raise InputError(f"{path}: the list file includes itself")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the list file ({exc})") from None
    out = []
    for line in lines:
        item = line.split("#", 1)[0].strip()
        if item:
            local = path.parent / item  # relative to the list file
            builtin = _builtin_glob(item) or not (local.exists() or glob.has_magic(item))
            out += _expand(item if builtin else str(local), seen | {path.resolve()})
    return out


def _builtin_glob(arg: str) -> bool:
    return arg.split("/", 1)[0] in ("merl", "loew2012") and not Path(arg.split("/", 1)[0]).exists()


def _expand(arg: str, seen: set[Path]) -> list[str]:
    path = Path(arg)
    if _is_artifact(path) or path.is_file() and path.suffix.lower() not in LIST_SUFFIXES:
        return [arg]
    if path.is_file():
        return _list_file(path, seen)
    if path.is_dir():
        found = _folder(path)
        if not found:
            raise InputError(f"{arg}: the folder holds no measurement files ({', '.join(MEASUREMENT_SUFFIXES)}) "
                             f"or artifact folders")
        return found
    names = _builtin_names()
    if glob.has_magic(arg):
        matched = sorted(glob.glob(arg)) if not _builtin_glob(arg) else []
        matched = [m for p in matched for m in (_folder(Path(p)) if Path(p).is_dir() and not _is_artifact(Path(p))
                                                else _expand(p, seen))]
        matched += [n for n in names if fnmatch.fnmatchcase(n, arg)]
        if not matched:
            raise InputError(f"{arg}: matches no file and no built-in material")
        return matched
    if arg in names:
        return [arg]
    raise InputError(f"{arg}: no such file, folder or built-in material (see 'brdfx materials')")


def _content_hash(source: str) -> str:
    digest = hashlib.sha256(f"brdfx {__version__}\n".encode())
    path = Path(source)
    if path.is_dir():
        for part in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(f"{part.relative_to(path).as_posix()}\n".encode())
            digest.update(part.read_bytes())
    elif path.is_file():
        digest.update(path.read_bytes())
    else:
        digest.update(f"built-in {source}".encode())
    return digest.hexdigest()


def expand_sources(sources: str | list[str]) -> list[Material]:
    """The materials named by ``sources`` in order, each once (the same path or name given twice counts
    once; a renamed copy stays, with the same content key); a one-line InputError for a SOURCE that
    names nothing."""
    args = [sources] if isinstance(sources, (str, Path)) else list(sources)
    if not args:
        raise InputError("no SOURCE given (a folder, glob, list file or built-in names such as 'merl/*')")
    found: dict[str, None] = {}
    for arg in args:
        for item in _expand(str(arg), set()):
            key = str(Path(item).resolve()) if Path(item).exists() else item
            found.setdefault(key, None)
    out = []
    for key in found:
        try:
            content = _content_hash(key)
        except OSError as exc:
            raise InputError(f"{key}: cannot read ({exc.strerror or exc})") from None
        out.append(Material(key, material_stem(key), content))
    return out
