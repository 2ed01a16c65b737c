"""Converters: a brdfx artifact -> the files a renderer reads, one module per format behind one dispatcher.

``FORMATS`` maps a format name to its module; a module exposes ``REQUIRES`` (formats it points at, which
are written first, so every reference resolves) and ``write(job, staging, refs) -> Written``: it reads the
names earlier formats published in ``refs`` (read-only) and returns the files it wrote and the names it
publishes. No converter changes the job or another's output. A new format is one new module and one line
here.

* ``artifact``: the ABC artifact directory (JSON + ONNX, :mod:`brdfx.artifact.document`) and, when there is one,
  the spectral artifact.
* ``mtlx``: MaterialX, a custom ``ND_abc_bsdf`` node (GLSL implementation, nodegraph fallback) and a
  fitted OpenPBR fallback.
* ``exr``: spectral OpenEXR tables (Fichet et al., JCGT 2021 layout): in-plane and isotropic.
* ``usd``: a UsdShade material with a fitted UsdPreviewSurface and the MaterialX network.

:func:`export` writes into a temporary folder beside the target and moves the finished files in; it
never replaces an existing file unless ``force`` is set (nothing is written when it refuses).
"""

from __future__ import annotations

import importlib
import os
import logging
import shutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from types import MappingProxyType
from pathlib import Path

from brdfx.artifact.document import Artifact
from brdfx.errors import InputError
from brdfx.fileio import install, staging_folder

FORMATS: dict[str, str] = {
    "artifact": "brdfx.converters.artifact",
    "mtlx": "brdfx.converters.mtlx",
    "exr": "brdfx.converters.exr",
    "usd": "brdfx.converters.usd",
}
"""Format name -> converter module (the order of ``all`` in listings; writing order follows REQUIRES)."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Written:
    """What one converter wrote: every file (relative to the staging folder) and the names it publishes
    for later formats to point at (e.g. ``onnx`` -> ``gold.brdfx/model.onnx``)."""

    files: list[str]
    refs: dict[str, str] = field(default_factory=dict)


ALL = "all"
NEEDS_ABC = ("mtlx", "usd")
"""Formats built from ABC parameters (an MLP artifact alone cannot give them)."""


def converter(name: str):
    """The converter module of format ``name``."""
    if name not in FORMATS:
        raise InputError(f"unknown format {name!r} (choose from {', '.join([*FORMATS, ALL])})")
    return importlib.import_module(FORMATS[name])


def parse_formats(values: Iterable[str]) -> list[str]:
    """Format names from ``--format`` values (comma-separated or repeated); ``all`` stays ``all``."""
    names = [n.strip() for v in values for n in str(v).split(",") if n.strip()]
    if not names:
        raise InputError("no format given (choose from " + ", ".join([*FORMATS, ALL]) + ")")
    for n in names:
        if n != ALL:
            converter(n)
    return names


def plan_formats(requested: list[str], job) -> list[str]:
    """The formats to write, requirements included, each after the formats it requires.

    ``all`` means every format the source supports (EXR only with a spectral model, MaterialX and USD only
    with an ABC model; skips are logged as warnings); a format asked for by name that the source cannot
    supply is an error.
    """
    def supported(n: str) -> bool:
        return (n != "exr" or job.spectral is not None) and (n not in NEEDS_ABC or job.has_abc)

    wanted: set[str] = set()
    if ALL in requested:
        wanted.update(n for n in FORMATS if supported(n))
        skipped = [n for n in FORMATS if not supported(n)]
        if skipped:
            log.warning("%s supports no %s export; skipping", job.name, ", ".join(skipped))
    wanted.update(n for n in requested if n != ALL)
    if "exr" in wanted:
        job.require_spectral()
    for n in wanted & set(NEEDS_ABC):
        job.rgb_parameters(n)  # a one-line error before anything is written
    todo = list(wanted)
    while todo:
        for req in converter(todo.pop()).REQUIRES:
            if req not in wanted and (req != "exr" or job.spectral is not None):
                wanted.add(req)
                todo.append(req)
    return _in_dependency_order([n for n in FORMATS if n in wanted])


def _in_dependency_order(names: list[str]) -> list[str]:
    """``names`` with every format after the ones it requires (depth-first; REQUIRES has no cycles)."""
    ordered: list[str] = []

    def place(n: str) -> None:
        if n in ordered or n not in names:
            return
        for req in converter(n).REQUIRES:
            place(req)
        ordered.append(n)
    for n in names:
        place(n)
    return ordered


def _listing(root: Path, name: str) -> list[str]:
    p = root / name
    if p.is_dir():
        return sorted(str(f.relative_to(root)) for f in p.rglob("*") if f.is_file())
    return [name]


def export(source: Artifact | str | os.PathLike, formats: Iterable[str], out_dir: str | os.PathLike | None = None,
           force: bool = False, *, report: Callable[[str], None] | None = None, **options) -> list[Path]:
    """Export an artifact, a material name, a measurement file or an artifact directory.

    Parameters
    ----------
    source : Artifact, str or path
        What to convert; a material or measurement is fitted with the ABC model (Eq. 3, cost Eq. 4) first.
    formats : iterable of str
        Format names (``artifact``, ``mtlx``, ``exr``, ``usd``, or ``all``); required formats are added.
    out_dir : path, optional
        The output folder (default ``out/<name>``); an existing file is replaced only with ``force``.
    report : callable, optional
        Receives one line per fallback (the fitted surface, the closed-form nodegraph lobe) with its errors.
    **options
        ``usdz`` (also package the stage as ``.usdz``), ``preview_scene`` (a sphere, lights and a camera).

    Returns
    -------
    list of Path
        Every file written.
    """
    from .source import resolve

    requested = parse_formats(formats)
    source = source.path if isinstance(source, Artifact) else source
    job = resolve(str(source), options, require_spectral="exr" in requested)
    todo = plan_formats(requested, job)
    if out_dir is None:  # out/<name>, with the source as a prefix for merl/ and loew2012/ names
        from brdfx.pipeline import names_an_artifact, output_stem

        out_dir = Path("out") / (job.stem if names_an_artifact(str(source)) else output_stem(str(source)))
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    staging = staging_folder(out_dir)
    try:
        entries: list[str] = []
        refs: dict[str, str] = {}
        for name in todo:
            written = converter(name).write(job, staging, MappingProxyType(dict(refs)))
            entries += [e for e in written.files if e not in entries]
            refs.update(written.refs)
        top = list(dict.fromkeys(e.split("/", 1)[0] for e in entries))
        written = [f for e in top for f in _listing(staging, e)]
        install(staging, out_dir, top, force=force)
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write ({exc.strerror or exc})") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if report is not None:
        for fit in job.fits.values():
            report(fit.summary())
    return [out_dir / f for f in written]
