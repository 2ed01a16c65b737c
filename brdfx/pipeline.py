"""The artifacts ``brdfx export`` and ``brdfx render`` make from a material name, cached on disk.

A built-in material (``gold``, ``merl/<n>``, ...) or a measurement file is fitted with the ABC model
(:func:`brdfx.fitting.abc.fit_abc`, Eq. 4 on all its samples; RGB by Eq. 2, or per band for the spectral ABC);
a published set (``loew2012/<n>``) is used as it is. The resulting artifact
(:func:`brdfx.artifact.document.write_abc_artifact`) is kept under ``$BRDFX_CACHE`` (default
``~/.cache/brdfx``) in ``artifacts/<key>.brdfx``, keyed by material, model kind, plan and brdfx version
(and the content hash of a file), so a second export skips the fit. A cached artifact is loaded and
checked like any other (:func:`brdfx.artifact.document.load_artifact`); one that does not load is rebuilt. The
measurement's provenance is carried into the artifact unchanged.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from pathlib import Path

from brdfx.errors import BrdfxError, InputError

DEFAULT_PLAN = None
"""Fit every sample of the measurement (the built-in materials are on DS1's pairs)."""


def cache_root() -> Path:
    """``$BRDFX_CACHE`` or ``~/.cache/brdfx``."""
    return Path(os.environ.get("BRDFX_CACHE") or Path.home() / ".cache" / "brdfx")


def material_stem(material: str) -> str:
    """A file-name stem for a material argument: ``merl/blue-acrylic`` -> ``blue-acrylic``."""
    base = Path(material).stem if Path(material).suffix else material.rsplit("/", 1)[-1]
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", base).strip("._") or "material"


def _key(material: str, kind: str, plan: str | None) -> str:
    from brdfx import __version__

    parts = [material_stem(material), kind, plan or "all", f"brdfx{__version__}"]
    path = Path(material)
    if path.is_file():
        parts.append(hashlib.sha256(path.read_bytes()).hexdigest()[:16])
    elif "/" in material:
        parts.insert(0, material.split("/", 1)[0])
    return "-".join(parts)


def is_published(material: str) -> bool:
    return material.startswith("loew2012/")


def names_an_artifact(arg: str) -> bool:
    """True when ``arg`` is an artifact folder rather than a material name or measurement file.

    A folder counts unless it lacks ``artifact.json`` and ``arg`` is also a built-in name (so a folder
    called ``gold`` in the working directory does not hide the built-in material).
    """
    from brdfx.artifact.format import DOCUMENT_FILE
    from brdfx.materials import SIMULATED

    path = Path(arg)
    if not path.is_dir():
        return False
    builtin = arg in SIMULATED or arg.startswith(("merl/", "loew2012/"))
    return (path / DOCUMENT_FILE).exists() or not builtin


def material_artifact(material: str, *, spectral: bool = False, plan: str | None = DEFAULT_PLAN):
    """The (cached) ABC artifact of ``material``: RGB (kind ``abc``) or per band (``spectral-abc``)."""
    from brdfx.artifact.document import load_artifact

    kind = "spectral-abc" if spectral else "abc"
    path = cache_root() / "artifacts" / f"{_key(material, kind, plan)}.brdfx"
    if path.is_dir():
        cached = _load_cached(path)
        if cached is not None:
            return cached
        print(f"brdfx: cached {path} does not load; rebuilding it", file=sys.stderr)
    _build(material, path, spectral=spectral, plan=plan)
    return load_artifact(path)


def _load_cached(path: Path):
    """A cached artifact, loaded and checked like any other (schema, hashes, metadata); None when it does
    not load (damaged, or written by an older state of brdfx), so it is rebuilt."""
    from brdfx.artifact.document import load_artifact

    try:
        return load_artifact(path)
    except (BrdfxError, OSError):
        return None


def _build(material: str, path: Path, *, spectral: bool, plan: str | None) -> None:
    from brdfx.artifact.document import write_abc_artifact
    from brdfx.materials import load as load_material, load_parameters

    stem = material_stem(material)
    if is_published(material):
        if spectral:
            raise InputError(f"{material}: a published RGB parameter set has no spectral data")
        from brdfx.materials.loew2012 import CITATION

        params = load_parameters(material)
        write_abc_artifact(params, path, name=stem, metrics={},
                           provenance={"source": "published", "citation": CITATION})
        return
    from brdfx.fitting.abc import fit_abc

    measurement = load_material(material)
    if spectral and not measurement.is_spectral:
        raise InputError(f"{material}: has no spectral data (RGB measurement); a spectral export needs a spectral "
                         f"measurement (gold, gonio, cn, mag, or a spectral file)")
    what = "spectral ABC (per band)" if spectral else "ABC (RGB, Eq. 2)"
    on = f"the {plan} pairs" if plan else f"all {len(measurement)} samples"
    print(f"brdfx: fitting the {what} model to {material} on {on} (cached in {path.parent})", file=sys.stderr)
    fit = fit_abc(measurement, plan, spectral=spectral)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_abc_artifact(fit.parameters, path, name=stem, metrics=fit.metrics, provenance=measurement.provenance)


def memo(kind: str, key: str, compute) -> dict:
    """A JSON-able result of ``compute()`` kept under ``derived/`` (keyed by ``kind``, ``key``, brdfx version).

    Used for what a warm export would otherwise recompute or import heavy libraries for: preview-lobe
    fits of an artifact (keyed by its id) and the Eq. 2 matrix of a wavelength grid.
    """
    import json

    from brdfx import __version__
    from brdfx.fileio import atomic_write_text

    digest = hashlib.sha256(f"{kind}\n{key}\n{__version__}".encode()).hexdigest()[:24]
    path = cache_root() / "derived" / f"{kind}-{digest}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(value))
    except (OSError, BrdfxError):
        pass  # an unwritable cache only costs time
    return value


def srgb_matrix(wavelengths_nm) -> "np.ndarray":
    """[L, 3] with linear sRGB = f @ M for spectra f on ``wavelengths_nm`` (cached).

    Eq. 2 followed by XYZ -> sRGB is linear in f, so M is :func:`brdfx.model.colour.spectral_to_linear_srgb`
    of the unit spectra; caching it spares a warm export the import of colour-science.
    """
    import numpy as np

    from brdfx.model.colour import spectral_to_linear_srgb

    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    key = ",".join(repr(float(w)) for w in wl)
    value = memo("srgb-A", key, lambda: {"matrix": spectral_to_linear_srgb(np.eye(len(wl)), wl).tolist()})
    return np.asarray(value["matrix"], dtype=np.float64)
