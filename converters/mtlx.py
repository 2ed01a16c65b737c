"""MaterialX (``.mtlx``): the ABC model as a custom ``ND_abc_bsdf`` node, plus an OpenPBR fallback.

The written document holds, self-contained:

* the ``ND_abc_bsdf`` nodedef, its ``genglsl`` implementation (``mx_abc_bsdf.glsl``, written beside the
  document and found relative to it) and the ``NG_abc_bsdf`` nodegraph every other target (OSL, MDL,
  MSL, ...) falls back to (all from ``converters/mtlx/abc_bsdf_defs.mtlx``);
* ``M_<name>_abc``: a ``surfacematerial`` whose ``surface`` shader scatters with an ``abc_bsdf`` node
  carrying the artifact's ABC parameters (Eq. 3; the convention constant k as an input);
* ``M_<name>_openpbr``: an ``open_pbr_surface`` fallback matched to the ABC model's directional albedo
  and lobe shape (:mod:`brdfx.converters.lobe_fit`; its albedo and Eq. 5 errors in the doc string).

The materials carry ``brdfx_artifact`` / ``brdfx_artifact_id`` attributes naming the ONNX artifact by a
relative path, and ``brdfx_provenance``: the measurement's provenance (JSON), unchanged.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from brdfx.model.abc import CONVENTIONS, ABCParameters

from .lobe_fit import LobeFit, SurfaceFit, fit_surface, openpbr_inputs

DEFS_FILE = "abc_bsdf_defs.mtlx"
GLSL_FILE = "mx_abc_bsdf.glsl"
REQUIRES = ("artifact",)


def defs_path() -> Path:
    """The packaged ``ND_abc_bsdf`` definitions (nodedef, genglsl implementation, nodegraph)."""
    return Path(str(resources.files("brdfx.converters").joinpath(f"mtlx/{DEFS_FILE}")))


def glsl_source() -> str:
    """The genglsl implementation of ``ND_abc_bsdf``."""
    return resources.files("brdfx.converters").joinpath(f"glsl/{GLSL_FILE}").read_text(encoding="utf-8")


def nodegraph_lobe(params: ABCParameters) -> LobeFit:
    """What ``NG_abc_bsdf`` (the fallback for non-GLSL targets) renders, as a preview lobe with its error.

    alpha = sqrt(2 (2^(1/C) - 1) / B) / sqrt(sqrt(2) - 1) clamped to [0.001, 1] (the ABC lobe's
    half-maximum width), tint = 4 pi alpha^2 k A (its peak height), a Fresnel of index eta and a
    Lambertian kd: the ``open_pbr`` preview model with roughness sqrt(alpha).
    """
    from brdfx.model.geometry import inplane_directions
    from brdfx.model.metrics import glossy_rrmse_by_incidence, relative_rmse

    from .lobe_fit import FIT_RANGE_DEG, FIT_STEP_DEG, evaluate_preview

    theta_half = np.sqrt(2.0 * (2.0 ** (1.0 / params.C) - 1.0) / params.B)
    alpha = float(np.clip(theta_half / np.sqrt(np.sqrt(2.0) - 1.0), 0.001, 1.0))
    tint = 4.0 * np.pi * alpha ** 2 * CONVENTIONS[params.convention] * params.A
    lobe = LobeFit("open_pbr", params.kd, tint, float(np.sqrt(alpha)), float(params.eta), 0.0, 0.0)
    a = np.arange(-FIT_RANGE_DEG, FIT_RANGE_DEG + FIT_STEP_DEG / 2, FIT_STEP_DEG)
    ti, tr = (x.reshape(-1) for x in np.meshgrid(a, a, indexing="ij"))
    l, v = inplane_directions(ti, tr)
    from brdfx.model.abc import evaluate

    ref, pred = evaluate(params, l, v), evaluate_preview(lobe, l, v)
    return LobeFit("nodegraph", params.kd, tint, lobe.roughness, lobe.ior,
                   float(glossy_rrmse_by_incidence(ti, tr, pred, ref)["overall"]), relative_rmse(pred, ref))


def _set_input(node, name: str, value) -> None:
    """Set a float or color3 input with 9 significant digits (MaterialX's own formatting keeps 6, which
    would round published fits such as B = 3.04e6)."""
    values = np.atleast_1d(np.asarray(value, dtype=np.float64))
    node.addInput(name, "float" if len(values) == 1 else "color3").setValueString(
        ", ".join(f"{x:.9g}" for x in values))


def material_document(params: ABCParameters, name: str, *, artifact_ref: str | None = None,
                      artifact_id: str | None = None, provenance: dict | None = None,
                      surface_fit: SurfaceFit | None = None):
    """A MaterialX document with the ABC material and its fitted OpenPBR fallback; (doc, fit)."""
    import json

    import MaterialX as mx

    stem = mx.createValidName(name)
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(defs_path()))
    fit = surface_fit or fit_surface(params)

    abc = doc.addNode("abc_bsdf", f"abc_{stem}", "BSDF")
    for key, value in (("kd", params.kd), ("A", params.A), ("B", params.B), ("C", params.C),
                       ("eta", params.eta), ("k", CONVENTIONS[params.convention])):
        _set_input(abc, key, value)
    surface = doc.addNode("surface", f"SR_{stem}_abc", "surfaceshader")
    surface.setConnectedNode("bsdf", abc)
    m_abc = doc.addMaterialNode(f"M_{stem}_abc", surface)

    pbr = doc.addNode("open_pbr_surface", f"SR_{stem}_openpbr", "surfaceshader")
    for key, value in openpbr_inputs(fit).items():
        _set_input(pbr, key, value)
    m_pbr = doc.addMaterialNode(f"M_{stem}_openpbr", pbr)
    m_pbr.setDocString(fit.summary())
    ng = nodegraph_lobe(params)
    m_abc.setDocString(f"ABC BRDF (Eq. 3, {params.convention} convention) of {name}; exact in genglsl, other "
                       f"targets use NG_abc_bsdf: relative RMSE (Eq. 5) {ng.rrmse_glossy:.3f} glossy, "
                       f"{ng.rrmse_all:.3f} over -60..60 deg")
    for m in (m_abc, m_pbr):
        if artifact_ref:
            m.setAttribute("brdfx_artifact", artifact_ref)
        if artifact_id:
            m.setAttribute("brdfx_artifact_id", artifact_id)
        if provenance is not None:
            m.setAttribute("brdfx_provenance", json.dumps(provenance, sort_keys=True))
    return doc, fit


def write(job, staging: Path) -> list[str]:
    """Write ``<stem>.mtlx`` and ``mx_abc_bsdf.glsl`` into ``staging``; returns their relative names."""
    import MaterialX as mx

    params = job.rgb_parameters("MaterialX")
    artifact_ref = job.files.get("onnx") or job.files.get("spectral_onnx")
    doc, _ = material_document(params, job.stem, artifact_ref=artifact_ref, artifact_id=job.artifact_id,
                               provenance=job.provenance, surface_fit=job.surface_fit())
    job.fits["nodegraph"] = nodegraph_lobe(params)
    mtlx_name = f"{job.stem}.mtlx"
    (staging / mtlx_name).write_text(mx.writeToXmlString(doc), encoding="utf-8")
    (staging / GLSL_FILE).write_text(glsl_source(), encoding="utf-8")
    job.files["mtlx"] = mtlx_name
    return [mtlx_name, GLSL_FILE]
