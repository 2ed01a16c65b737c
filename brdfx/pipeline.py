"""Measurement -> fitted model -> artifact, for a material name or file, with an on-disk cache.

A built-in material (``gold``, ``merl/<n>``, ...) or a measurement file is fitted on all its samples with
the default Objective A fit: in RGB (Eq. 2) the model chosen by cross-validation, ABC or the hybrid ABC x
exp(g) (:func:`brdfx.fitting.objective_a.fit`, appearance cost); per band, the spectral ABC
(:func:`brdfx.fitting.abc.fit_abc`, appearance cost). A published set (``loew2012/<n>``) is used as it is.
The artifact carries the measurement's provenance unchanged.

The cache lives in :func:`cache_root` (``$BRDFX_CACHE``, else ``platformdirs.user_cache_dir("brdfx")``).
An entry's key covers everything the artifact depends on: the material name, or the SHA-256 of a file's
content; every option (model kind, plan); and :data:`FIT_VERSION`, a hash of the source code and data
that compute it, so a change to the fitting code, a reader or a built-in material never serves an old
fit. A cached artifact is loaded and checked like any other; one that does not load is rebuilt.
Progress and cache events go to the ``brdfx.pipeline`` logger.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import logging
from functools import lru_cache
from pathlib import Path


from brdfx import __version__
from brdfx.artifact.document import Artifact, load_artifact, write_abc_artifact
from brdfx.artifact.format import DOCUMENT_FILE
from brdfx.cache import cache_root, stored
from brdfx.errors import BrdfxError, InputError
from brdfx.fileio import file_stem
from brdfx.fitting.abc import fit_abc
from brdfx.fitting.objective_a import fit as fit_model
from brdfx.materials import SIMULATED, load as load_material, load_parameters
from brdfx.materials.loew2012 import CITATION as LOEW2012_CITATION
from brdfx.measurement.core import Measurement

log = logging.getLogger(__name__)

DEFAULT_PLAN = None
"""Fit every sample of the measurement (the built-in materials are on DS1's pairs)."""

_PACKAGE = Path(__file__).resolve().parent
_FIT_SOURCES = ("model", "measurement", "materials", "fitting/abc.py", "fitting/hybrid.py", "fitting/objective_a.py",
                "artifact", "data", "pipeline.py")


@lru_cache(maxsize=1)
def _fit_version() -> str:
    digest = hashlib.sha256(__version__.encode())
    for part in _FIT_SOURCES:
        root = _PACKAGE / part
        for f in sorted(root.rglob("*") if root.is_dir() else [root]):
            if f.is_file() and f.suffix in (".py", ".csv", ".npz", ".json"):
                digest.update(f.relative_to(_PACKAGE).as_posix().encode() + b"\0" + f.read_bytes())
    return digest.hexdigest()[:16]


FIT_VERSION = _fit_version()
"""Hash of brdfx's version and of the code and data a cached artifact depends on (part of every key)."""


def material_stem(material: str) -> str:
    """A file-name stem for a material argument: ``merl/blue-acrylic`` -> ``blue-acrylic``."""
    base = Path(material).stem if Path(material).suffix else material.rsplit("/", 1)[-1]
    return file_stem(base)


def output_stem(material: str) -> str:
    """The default output name of a material argument, unique across sources: ``merl/gold-metallic-paint``
    -> ``merl_gold-metallic-paint``, ``loew2012/gold-metallic-paint`` -> ``loew2012_gold-metallic-paint``;
    a simulated name or a file -> :func:`material_stem`."""
    if material.startswith(("merl/", "loew2012/")) and not Path(material).exists():
        return file_stem(material.replace("/", "_", 1))
    return material_stem(material)


class MaterialSource:
    """A material argument (built-in name or measurement file) as the cache sees it: its identity (the
    name, or the SHA-256 of the file's content, computed once) and its measurement (read once, on first
    use)."""

    def __init__(self, material: str):
        self.material = material
        path = Path(material)
        self.identity = ({"file_sha256": hashlib.sha256(path.read_bytes()).hexdigest()} if path.is_file()
                         else {"name": material})
        self._measurement: Measurement | None = None

    @property
    def measurement(self) -> Measurement:
        if self._measurement is None:
            self._measurement = load_material(self.material)
        return self._measurement

    @property
    def is_spectral(self) -> bool:
        """Whether the source has spectral data (remembered per file content, so a warm export reads nothing)."""
        if self.material in SIMULATED or not Path(self.material).is_file():
            return self.material in SIMULATED
        key = json.dumps(self.identity, sort_keys=True)
        return memo("spectral-source", key, lambda: {"spectral": self.measurement.is_spectral})["spectral"]

    def cache_key(self, kind: str, plan: str | None) -> str:
        """The cache entry name for ``kind`` fitted on ``plan``: readable stem + hash of everything it depends on."""
        key = json.dumps({**self.identity, "kind": kind, "plan": plan, "fit_version": FIT_VERSION}, sort_keys=True)
        return f"{material_stem(self.material)}-{kind}-{hashlib.sha256(key.encode()).hexdigest()[:20]}"


def is_published(material: str) -> bool:
    return material.startswith("loew2012/")


def names_an_artifact(arg: str) -> bool:
    """True when ``arg`` is an artifact folder rather than a material name or measurement file.

    A folder counts unless it lacks ``artifact.json`` and ``arg`` is also a built-in name (so a folder
    called ``gold`` in the working directory does not hide the built-in material).
    """
    path = Path(arg)
    if not path.is_dir():
        return False
    builtin = arg in SIMULATED or arg.startswith(("merl/", "loew2012/"))
    return (path / DOCUMENT_FILE).exists() or not builtin


def material_artifact(material: str | MaterialSource, *, spectral: bool = False,
                      plan: str | None = DEFAULT_PLAN) -> Artifact:
    """The (cached) artifact of ``material``'s default fit: RGB (kind ``abc`` or ``rgb-hybrid``, as the
    cross-validation chooses) or per band (``spectral-abc``)."""
    source = material if isinstance(material, MaterialSource) else MaterialSource(material)
    kind = "spectral-abc" if spectral else "auto"
    path = cache_root() / "artifacts" / f"{source.cache_key(kind, plan)}.brdfx"
    if path.is_dir():
        cached = _load_cached(path)
        if cached is not None:
            return cached
        log.warning("cached %s does not load; rebuilding it", path)
    _build(source, path, spectral=spectral, plan=plan)
    return load_artifact(path)


def _load_cached(path: Path) -> Artifact | None:
    """A cached artifact, loaded and checked like any other (schema, hashes, metadata); None when it does
    not load (damaged, or written by an older state of brdfx), so it is rebuilt."""
    try:
        return load_artifact(path)
    except (BrdfxError, OSError):
        return None


def _build(source: MaterialSource, path: Path, *, spectral: bool, plan: str | None) -> None:
    material = source.material
    stem = material_stem(material)
    if is_published(material):
        if spectral:
            raise InputError(f"{material}: a published RGB parameter set has no spectral data")
        write_abc_artifact(load_parameters(material), path, name=stem, metrics={},
                           provenance={"source": "published", "citation": LOEW2012_CITATION})
        return
    measurement = source.measurement
    if spectral and not measurement.is_spectral:
        raise InputError(f"{material}: has no spectral data (RGB measurement); a spectral export needs a spectral "
                         f"measurement (gold, gonio, cn, mag, or a spectral file)")
    what = "spectral ABC (per band)" if spectral else "default (ABC or hybrid, RGB by Eq. 2)"
    on = f"the {plan} pairs" if plan else f"all {len(measurement)} samples"
    log.info("fitting the %s model to %s on %s (cached in %s)", what, material, on, path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    if spectral:
        fit = fit_abc(measurement, plan, spectral=True)
        write_abc_artifact(fit.parameters, path, name=stem, metrics=fit.metrics, provenance=measurement.provenance)
    else:
        fit_model(measurement, plan).to_artifact(path, name=stem)


def memo(kind: str, key: str, compute) -> dict:
    """A JSON-able result of ``compute()`` kept by :func:`brdfx.cache.stored`, keyed by ``kind``, ``key`` and the
    code (:func:`_code_version`): preview-lobe fits of an artifact (keyed by its id), which a warm export
    would otherwise recompute."""
    return stored(kind, f"{key}\n{_code_version()}", compute)


@lru_cache(maxsize=1)
def _code_version() -> str:
    """Hash of every source file of brdfx and its converters: derived results (preview-lobe fits) depend
    on code outside the fit."""
    digest = hashlib.sha256(FIT_VERSION.encode())
    for f in sorted(_PACKAGE.rglob("*.py")):
        digest.update(f.read_bytes())
    converters = Path(importlib.util.find_spec("brdfx.converters").submodule_search_locations[0])
    for f in sorted(converters.rglob("*")):
        if f.is_file() and f.suffix in (".py", ".glsl", ".mtlx"):
            digest.update(f.read_bytes())
    return digest.hexdigest()[:16]
