"""brdfx: in-plane goniospectral measurements -> validated, portable material models.

Implements Chitnis, Sole, Chandran, "Simplifying BRDF Acquisition" (2024): ABC fits to in-plane data
(Objective A), spectral MLP software measurements (Objective B), and their exchange as schema-versioned
JSON + ONNX artifacts converted to USD, MaterialX and spectral EXR. Heavy modules load on first use.
"""

from __future__ import annotations

__version__ = "0.1.0"


def load(path):
    """Load an artifact (validated) and return a model that evaluates it through onnxruntime."""
    from brdfx.artifact.runtime import load as _load

    return _load(path)
