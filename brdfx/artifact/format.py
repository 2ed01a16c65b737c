"""The artifact exchange format's constants: files, kinds, opset, signatures and precision contract.

Shared by the writer (:mod:`brdfx.artifact.document`), the graph builders (:mod:`brdfx.artifact.onnx_abc`)
and every reader, so none of them imports another for a constant.
"""

from __future__ import annotations

import numpy as np

from brdfx.errors import InputError
from brdfx.model.geometry import inplane_directions

OPSET = 18
IR_VERSION = 8
SCHEMA_VERSION = "1.0.0"
DOCUMENT_FILE = "artifact.json"
MODEL_FILE = "model.onnx"
KINDS = ("abc", "spectral-abc", "mlp", "hybrid", "rgb-hybrid")
FLOAT64_KINDS = ("abc", "spectral-abc", "hybrid", "rgb-hybrid")
"""Kinds with a float64 reference model that the graph must match (``check_against_float64``)."""
SPECTRAL_DIRECTION_KINDS = ("spectral-abc", "hybrid")
"""Spectral kinds with the direction signature (wi, wo, wavelength_nm)."""
RGB_KINDS = ("abc", "rgb-hybrid")
"""RGB kinds with the direction signature (wi, wo -> f [N, 3])."""
HYBRID_KINDS = ("hybrid", "rgb-hybrid")
"""Kinds whose model is an ABC times exp(g) (:mod:`brdfx.model.hybrid`): parameters ``abc`` and g's."""
MAX_DOCUMENT_BYTES = 4 * 1024 * 1024
MAX_MODEL_BYTES = 512 * 1024 * 1024
REPLAY_RTOL = 1e-4
"""Replay tolerance: |f - f_ref| <= REPLAY_RTOL |f_ref| + REPLAY_ATOL (1/sr), the precision contract."""
REPLAY_ATOL = 1e-6
FLOAT64_RTOL = 1e-4
"""At write time an ABC graph must match the float64 model to this relative tolerance."""
METADATA_PREFIX = "brdfx."

SIGNATURES = {
    "direction": "inputs wi, wo float32 [N,3] (unit vectors, shading frame, z = normal, wi toward the light; "
                 "+ wavelength_nm float32 [N] for spectral models); output f float32 [N,C] in 1/sr, 0 below the horizon",
    "in-plane": "inputs theta_i_deg, theta_r_deg, wavelength_nm float32 [N] (signed in-plane angles, mirror at "
                "theta_r = theta_i); output f float32 [N,1] in 1/sr",
}


def signature_spec(signature: str, n_channels: int, spectral: bool) -> dict:
    """The JSON description of a signature: input/output names, dtypes and shapes."""
    def tensor(name, shape):
        return {"name": name, "dtype": "float32", "shape": shape}

    if signature == "direction":
        inputs = [tensor("wi", ["N", 3]), tensor("wo", ["N", 3])]
        if spectral:
            inputs.append(tensor("wavelength_nm", ["N"]))
        return {"name": "direction", "inputs": inputs, "outputs": [tensor("f", ["N", n_channels])],
                "frame": "local shading frame, z = normal; wi toward the light, wo toward the viewer"}
    if signature == "in-plane":
        return {"name": "in-plane",
                "inputs": [tensor("theta_i_deg", ["N"]), tensor("theta_r_deg", ["N"]), tensor("wavelength_nm", ["N"])],
                "outputs": [tensor("f", ["N", 1])],
                "frame": "signed in-plane angles in degrees, l = (-sin ti, 0, cos ti), v = (sin tr, 0, cos tr)"}
    raise InputError(f"unknown signature {signature!r} (known: {', '.join(SIGNATURES)})")


def default_reference_inputs(signature: str, wavelengths_nm: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """A small set of inputs that exercise a model: normal, specular, off-specular, grazing, below the horizon."""
    ti = np.array([0.0, 15.0, 30.0, 30.0, 45.0, -60.0, 60.0, 75.0, 89.0, 30.0])
    tr = np.array([0.0, 15.0, 30.0, 36.0, 25.0, -50.0, 0.0, 75.0, 89.0, -95.0])
    if signature == "in-plane":
        lo, hi = (400.0, 700.0) if wavelengths_nm is None else (float(wavelengths_nm[0]), float(wavelengths_nm[-1]))
        wl = np.linspace(lo, hi, len(ti))
        keep = np.abs(tr) <= 90
        return {"theta_i_deg": ti[keep].astype(np.float32), "theta_r_deg": tr[keep].astype(np.float32),
                "wavelength_nm": wl[keep].astype(np.float32)}
    l, v = inplane_directions(ti, tr)
    # an out-of-plane pair and a pair 1e-6 rad off the mirror direction
    l = np.vstack([l, [[0.3, -0.4, np.sqrt(0.75)]], inplane_directions([40.0], [40.0])[0]])
    tilt = np.radians(40.0) + 1e-6
    v = np.vstack([v, [[-0.2, 0.5, np.sqrt(0.71)]], [[np.sin(tilt), 0.0, np.cos(tilt)]]])
    out = {"wi": l.astype(np.float32), "wo": v.astype(np.float32)}
    if wavelengths_nm is not None:
        out["wavelength_nm"] = np.linspace(float(wavelengths_nm[0]), float(wavelengths_nm[-1]),
                                           len(l)).astype(np.float32)
    return out


def schema_name(kind: str) -> str:
    return f"{kind}-artifact"
