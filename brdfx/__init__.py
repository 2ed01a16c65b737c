"""brdfx: in-plane goniospectral measurements -> validated, portable material models.

Implements Chitnis, Sole, Chandran, "Simplifying BRDF Acquisition" (2024): ABC fits to in-plane data
(Objective A, Eqs. 3-5), spectral MLP software measurements (Objective B, Eq. 6), and their exchange as
schema-versioned JSON + ONNX artifacts converted to USD, MaterialX and spectral EXR.

The public API is the names in ``__all__``. Each loads its module on first use, so ``import brdfx`` (and
the ``brdfx`` command's start-up) does not import torch, USD or OpenImageIO.

>>> import brdfx
>>> m = brdfx.materials.load("gold")
>>> m
Measurement('gold', 909 samples, 31 bands 400-700 nm, 1/sr)
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_API: dict[str, tuple[str, str | None]] = {
    "read_measurement": ("brdfx.measurement.readers", "read_measurement"),
    "Measurement": ("brdfx.measurement.core", "Measurement"),
    "materials": ("brdfx.materials", None),
    "fit": ("brdfx.fitting.objective_a", "fit"),
    "InplaneFit": ("brdfx.fitting.objective_a", "InplaneFit"),
    "fit_abc": ("brdfx.fitting.abc", "fit_abc"),
    "FitResult": ("brdfx.fitting.abc", "FitResult"),
    "train_mlp": ("brdfx.fitting.mlp", "train_mlp"),
    "MLPResult": ("brdfx.fitting.mlp", "MLPResult"),
    "ABCParameters": ("brdfx.model.abc", "ABCParameters"),
    "export": ("brdfx.converters", "export"),
    "load": ("brdfx.artifact.runtime", "load"),
    "validate": ("brdfx.artifact.validate", "validate_path"),
    "BrdfxError": ("brdfx.errors", "BrdfxError"),
    "InputError": ("brdfx.errors", "InputError"),
    "InvalidArtifactError": ("brdfx.errors", "InvalidArtifactError"),
    "DeviceError": ("brdfx.errors", "DeviceError"),
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    """Import an API name's module on first use (PEP 562)."""
    try:
        module, attribute = _API[name]
    except KeyError:
        raise AttributeError(f"module 'brdfx' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    value = value if attribute is None else getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
