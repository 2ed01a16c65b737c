"""brdfx's on-disk cache of derived results: ``$BRDFX_CACHE``, else the platform's user cache folder.

:func:`stored` keeps a JSON-able result under ``derived/``, keyed by a kind, a key and the brdfx version;
the fit cache (:mod:`brdfx.pipeline`) lives under the same root. A missing, damaged or unwritable entry
only costs the time to compute it again.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import platformdirs

from brdfx import __version__
from brdfx.errors import BrdfxError
from brdfx.fileio import atomic_write_text
from brdfx.model.appearance import spectral_lab_weights as compute_spectral_lab_weights
from brdfx.model.colour import Matrices, eq2_matrices as compute_eq2_matrices, srgb_matrix as compute_srgb_matrix


def cache_root() -> Path:
    """``$BRDFX_CACHE``, else the platform's user cache folder for brdfx."""
    return Path(os.environ.get("BRDFX_CACHE") or platformdirs.user_cache_dir("brdfx"))


def stored(kind: str, key: str, compute: Callable[[], dict]) -> dict:
    """``compute()`` (a JSON-able dict), kept in ``derived/<kind>-<hash of kind, key, version>.json``."""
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


def eq2_matrices(wavelengths_nm, illuminant: str = "A") -> Matrices:
    """:func:`brdfx.model.colour.eq2_matrices`, computed with colour-science once per grid and illuminant and
    read back from the cache after that (JSON keeps every float64 bit)."""
    wl = [float(x) for x in np.asarray(wavelengths_nm, dtype=np.float64).reshape(-1)]

    def compute() -> dict:
        W, M = compute_eq2_matrices(wl, illuminant)
        return {"weights": W.tolist(), "xyz_to_srgb": M.tolist()}

    value = stored("eq2-matrices", f"{illuminant}\n{','.join(map(repr, wl))}", compute)
    return np.asarray(value["weights"], dtype=np.float64), np.asarray(value["xyz_to_srgb"], dtype=np.float64)


def srgb_matrix(wavelengths_nm, illuminant: str = "A") -> np.ndarray:
    """:func:`brdfx.model.colour.srgb_matrix` ([C, 3], linear sRGB = f @ S) from the cached :func:`eq2_matrices`."""
    return compute_srgb_matrix(wavelengths_nm, illuminant, matrices=eq2_matrices(wavelengths_nm, illuminant))


def spectral_lab_weights(wavelengths_nm) -> np.ndarray:
    """:func:`brdfx.model.appearance.spectral_lab_weights` (D65, CIE 1964 10°), kept like :func:`eq2_matrices`."""
    wl = [float(x) for x in np.asarray(wavelengths_nm, dtype=np.float64).reshape(-1)]
    value = stored("lab-weights-d65-10", ",".join(map(repr, wl)),
                   lambda: {"weights": compute_spectral_lab_weights(wl).tolist()})
    return np.asarray(value["weights"], dtype=np.float64)
