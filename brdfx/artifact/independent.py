"""An artifact's graph against an independent float64 evaluation of what its document says it is.

Replaying the reference pairs only proves that the graph still computes what it computed when the
pairs were recorded; a graph returning -f or NaN with pairs recomputed to match would pass. Here the
graph's outputs, on the reference inputs and on :func:`probe_inputs`, must be finite, >= 0 and equal,
within a tolerance, to a float64 evaluation that does not use onnxruntime:

* ABC kinds and the hybrid: Eq. 3 (Eqs. 8-10), and the hybrid's spectral factor, from the document's
  parameters (:func:`brdfx.artifact.document.float64_model`), within :data:`brdfx.artifact.format.FLOAT64_RTOL`;
* MLP: the network of the document's ``architecture`` (input normalisation, tanh layers, f = s exp(z))
  evaluated in numpy with the weights read from the graph's initialisers ``layers.<2k>.weight``,
  ``layers.<2k>.bias`` and ``output_scale`` (the names :func:`brdfx.fitting.mlp.export_onnx` gives),
  within :data:`MLP_RTOL`.
"""

from __future__ import annotations

import numpy as np

from brdfx.artifact.document import float64_model, reference_arrays
from brdfx.artifact.format import FLOAT64_RTOL
from brdfx.errors import InputError, InvalidArtifactError
from brdfx.model.geometry import inplane_directions

MLP_RTOL = 1e-3
"""float32 onnxruntime vs the float64 network: |f - f64| <= MLP_RTOL |f64| + MLP_ATOL (1/sr)."""
MLP_ATOL = 1e-6
PROBE_ANGLES_DEG = np.array([-80.0, -60.0, -35.0, -10.0, 0.0, 5.0, 20.0, 45.0, 70.0, 85.0])
"""Signed in-plane angles of the probe grid (every theta_i x theta_r pair; grazing mirror pairs excluded)."""


def probe_inputs(artifact) -> dict[str, np.ndarray]:
    """A fixed grid of inputs for the artifact's signature: in-plane pairs (and, for the direction signature,
    a below-the-horizon and an out-of-plane pair) at wavelengths spanning the model's range."""
    ti, tr = (a.reshape(-1) for a in np.meshgrid(PROBE_ANGLES_DEG, PROBE_ANGLES_DEG, indexing="ij"))
    span = artifact.wavelength_range_nm
    wl = np.linspace(span[0], span[1], len(ti)) if span else None
    if artifact.signature == "in-plane":
        return {"theta_i_deg": ti.astype(np.float32), "theta_r_deg": tr.astype(np.float32),
                "wavelength_nm": wl.astype(np.float32)}
    l, v = inplane_directions(ti, tr)
    l = np.vstack([l, [[0.0, 0.6, -0.8]], [[0.48, -0.36, 0.8]]])
    v = np.vstack([v, [[0.0, 0.0, 1.0]], [[-0.6, 0.0, 0.8]]])
    out = {"wi": l.astype(np.float32), "wo": v.astype(np.float32)}
    if wl is not None:
        out["wavelength_nm"] = np.append(wl, [wl[0], wl[-1]]).astype(np.float32)
    return out


def mlp_float64(onnx_model, model: dict, inputs: dict[str, np.ndarray]) -> np.ndarray:
    """f [N, 1] of the document's MLP ``model`` in float64, weights from ``onnx_model``'s initialisers."""
    from onnx import numpy_helper

    source = "the MLP"
    arch = model["architecture"]
    if arch.get("activation") != "tanh" or arch.get("output_activation", "exp") != "exp":
        raise InvalidArtifactError(f"{source}: activation {arch.get('activation')!r} / output "
                                   f"{arch.get('output_activation')!r}: only tanh layers and an exp output are known")
    weights = {t.name: t for t in onnx_model.graph.initializer}

    def weight(name: str, shape: tuple[int, ...]) -> np.ndarray:
        if name not in weights:
            raise InvalidArtifactError(f"{source}: the graph has no initialiser {name!r} for the document's "
                                       f"architecture {arch['layers']}")
        value = numpy_helper.to_array(weights[name]).astype(np.float64)
        if value.shape != shape:
            raise InvalidArtifactError(f"{source}: initialiser {name!r} has shape {list(value.shape)}, the "
                                       f"architecture {arch['layers']} needs {list(shape)}")
        return value

    norm = arch["input_normalisation"]
    x = np.stack([inputs[k].astype(np.float64) for k in ("theta_i_deg", "theta_r_deg", "wavelength_nm")], axis=1)
    with np.errstate(all="ignore"):
        z = (x - np.asarray(norm["offset"], dtype=np.float64)) / np.asarray(norm["scale"], dtype=np.float64)
        layers = arch["layers"]
        for k, (a, b) in enumerate(zip(layers[:-1], layers[1:])):
            z = z @ weight(f"layers.{2 * k}.weight", (b, a)).T + weight(f"layers.{2 * k}.bias", (b,))
            if k < len(layers) - 2:
                z = np.tanh(z)
        return weight("output_scale", ()) * np.exp(z)


def check_independent(model, onnx_model) -> list[str]:
    """Compare a :class:`brdfx.artifact.runtime.Model`'s outputs with the float64 evaluation of its document on
    the reference inputs and the probes; returns the checks passed, InvalidArtifactError otherwise."""
    artifact = model.artifact
    doc, source = artifact.document, str(artifact.path)
    reference = reference_arrays(doc["reference"]["inputs"], source)
    for label, inputs in (("reference pair", reference), ("probe", probe_inputs(artifact))):
        try:
            got = model.evaluate(**inputs).astype(np.float64)
        except InputError as exc:  # the probes do not fit the model's inputs
            raise InvalidArtifactError(f"{source}: the graph cannot be evaluated on the {label}s ({exc})") from None
        bad = ~(np.isfinite(got) & (got >= 0))
        if bad.any():
            row = int(np.argwhere(bad)[0, 0])
            raise InvalidArtifactError(f"{source}: the graph gives f = {got[row].tolist()} at {label} {row} "
                                       f"(a BRDF is finite and >= 0)")
        wide = {k: v.astype(np.float64) for k, v in inputs.items()}
        with np.errstate(all="ignore"):
            if artifact.kind == "mlp":
                expected, what = mlp_float64(onnx_model, doc["model"], wide), "MLP"
                rtol, atol = MLP_RTOL, MLP_ATOL
            else:
                expected, what = float64_model(doc, wide["wi"], wide["wo"], wide.get("wavelength_nm"))
                rtol, atol = FLOAT64_RTOL, 1e-30
            if not np.all(np.isfinite(expected)):
                row = int(np.argwhere(~np.isfinite(expected))[0, 0])
                raise InvalidArtifactError(f"{source}: the document's model gives non-finite f at {label} {row}")
            bad = ~(np.abs(got - expected) <= rtol * np.abs(expected) + atol)
        if bad.any():
            row = int(np.argwhere(bad)[0, 0])
            raise InvalidArtifactError(f"{source}: the graph differs from the float64 {what} model of the document at {label} {row} ({got[row].tolist()} vs "
                                       f"{expected[row].tolist()})")
    return ["float64-model", "probes"]
