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
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from brdfx.model.abc import CONVENTIONS, ABCParameters
from brdfx.converters import Written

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


def _expm1_ratio(a: float) -> float:
    """(e^a - 1) / a, by its series where the nodegraph switches to it (|a| <= 1e-3)."""
    return 1.0 + 0.5 * a * (1.0 + a / 3.0) if abs(a) <= 1e-3 else float(np.expm1(a) / a)


def nodegraph_lobes(params: ABCParameters) -> tuple[LobeFit, LobeFit]:
    """The two GGX lobes (core, tail) of ``NG_abc_bsdf``, the fallback for non-GLSL targets, as ``open_pbr``
    preview lobes (roughness sqrt(alpha), Fresnel of index eta); the core carries the Lambertian kd.

    They share the ABC lobe's microfacet normalisation: D = 4 k A S (Eq. 3 against D F G / (4 (n.l)(n.v)))
    has int D cos(theta_h) d omega_h = 8 pi k A I1, I1 = int_0^1 (1 + B u)^-C (1 - u) du (u = 1 - n.h), in
    closed form through E(a) = (e^a - 1) / a. The core has the ABC half-maximum width, alpha_c^2 =
    2 (2^(1/C) - 1) / (B (sqrt 2 - 1)), and at most the ABC peak height (its share alpha_c^2 / 2); the tail,
    the GGX whose median u is the ABC lobe's (alpha_t^2 = 2 u_m / (1 - 2 u_m)), takes the rest, the heavier
    tail of C < 2 lobes. The formulas are those of the nodegraph's nodes.
    """
    log_b = np.log(1.0 + params.B)
    a, a2 = (1.0 - params.C) * log_b, (2.0 - params.C) * log_b
    e = _expm1_ratio(a)
    i1 = log_b / params.B * e - log_b / params.B ** 2 * (_expm1_ratio(a2) - e)
    u_half = (2.0 ** (1.0 / params.C) - 1.0) / params.B
    alpha_core = float(np.clip(np.sqrt(u_half * 2.0 / (np.sqrt(2.0) - 1.0)), 0.001, 1.0))
    q = 0.5 * log_b * (1.0 + a / 4.0) if abs(a) <= 1e-3 else np.log(1.0 + 0.5 * np.expm1(a)) / a * log_b
    u_median = min(np.expm1(q) / params.B, 0.4999)
    alpha_tail = float(np.clip(np.sqrt(2.0 * u_median / (1.0 - 2.0 * u_median)), alpha_core, 1.0))
    core = min(alpha_core ** 2 / 2.0, i1)
    scale = 8.0 * np.pi * CONVENTIONS[params.convention] * params.A
    return (LobeFit("open_pbr", params.kd, scale * core, float(np.sqrt(alpha_core)), float(params.eta), 0.0, 0.0),
            LobeFit("open_pbr", np.zeros_like(params.kd), scale * (i1 - core), float(np.sqrt(alpha_tail)),
                    float(params.eta), 0.0, 0.0))


def nodegraph_lobe(params: ABCParameters) -> LobeFit:
    """What ``NG_abc_bsdf`` renders, summarised for the export report: its core roughness, the two lobes'
    summed tint, and the relative RMSE (Eq. 5) of the two-lobe BRDF against the ABC lobe in-plane."""
    from brdfx.model.abc import evaluate
    from brdfx.model.geometry import inplane_directions
    from brdfx.model.metrics import glossy_rrmse_by_incidence, relative_rmse

    from .lobe_fit import FIT_RANGE_DEG, FIT_STEP_DEG, evaluate_preview

    core, tail = nodegraph_lobes(params)
    a = np.arange(-FIT_RANGE_DEG, FIT_RANGE_DEG + FIT_STEP_DEG / 2, FIT_STEP_DEG)
    ti, tr = (x.reshape(-1) for x in np.meshgrid(a, a, indexing="ij"))
    l, v = inplane_directions(ti, tr)
    ref, pred = evaluate(params, l, v), evaluate_preview(core, l, v) + evaluate_preview(tail, l, v)
    return LobeFit("nodegraph", params.kd, core.specular + tail.specular, core.roughness, core.ior,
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


def write(job, staging: Path, refs: Mapping[str, str]) -> Written:
    """Write ``<stem>.mtlx`` and ``mx_abc_bsdf.glsl`` into ``staging``; publishes ``mtlx``."""
    import MaterialX as mx

    params = job.rgb_parameters("MaterialX")
    artifact_ref = refs.get("onnx") or refs.get("spectral_onnx")
    doc, _ = material_document(params, job.stem, artifact_ref=artifact_ref, artifact_id=job.artifact_id,
                               provenance=job.provenance, surface_fit=job.surface_fit())
    job.fits["nodegraph"] = nodegraph_lobe(params)
    mtlx_name = f"{job.stem}.mtlx"
    (staging / mtlx_name).write_text(mx.writeToXmlString(doc), encoding="utf-8")
    (staging / GLSL_FILE).write_text(glsl_source(), encoding="utf-8")
    return Written([mtlx_name, GLSL_FILE], {"mtlx": mtlx_name})
