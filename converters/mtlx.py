"""MaterialX (``.mtlx``): the ABC model as a custom ``ND_abc_bsdf`` node (an RGB hybrid as ``ND_abc_hybrid_bsdf``),
plus an OpenPBR fallback.

The written document holds, self-contained:

* the ``ND_abc_bsdf`` nodedef, its ``genglsl`` implementation (``mx_abc_bsdf.glsl``, written beside the
  document and found relative to it) and the ``NG_abc_bsdf`` nodegraph every other target (OSL, MDL,
  MSL, ...) falls back to (all from ``converters/mtlx/abc_bsdf_defs.mtlx``);
* ``M_<name>_abc``: a ``surfacematerial`` whose ``surface`` shader scatters with an ``abc_bsdf`` node
  carrying the artifact's ABC parameters (Eq. 3; the convention constant k as an input);
* ``M_<name>_openpbr``: an ``open_pbr_surface`` fallback matched to the ABC model's directional albedo
  and lobe shape (:mod:`brdfx.converters.lobe_fit`; its albedo and Eq. 5 errors in the doc string).

An RGB hybrid artifact (:mod:`brdfx.model.hybrid`: the ABC times exp(g_k), g_k a tensor Chebyshev polynomial in
sin theta_h and cos theta_d) gets ``M_<name>_hybrid`` in place of ``M_<name>_abc``: an ``abc_hybrid_bsdf`` node
(``converters/mtlx/abc_hybrid_bsdf_defs.mtlx``, beside ``ND_abc_bsdf``) with the ABC inputs, the features'
trained ranges (``range_h``, ``range_d``), the measured domain's ``angle_limit`` (degrees; 0: none) and the
coefficients c_ab as 49 ``vector3`` inputs ``c00`` .. ``c66`` (R, G, B; degrees up to :data:`HYBRID_MAX_DEGREE`,
zeros beyond the artifact's): plain inputs that every generator declares (MaterialX 1.39 declares a ``floatarray``
as a GLSL uniform array, but writes it as a scalar OSL parameter and an unsized MDL one). Its genglsl implementation ``mx_abc_hybrid_bsdf.glsl`` (written beside ``mx_abc_bsdf.glsl``,
which it includes) evaluates f_ABC exp(g) exactly for direct light and samples it for the environment. Its
nodegraph ``NG_abc_hybrid_bsdf`` is the ABC part alone (a BSDF nodegraph cannot see the light direction g
needs): what that omits, the fallback's disk-mean albedo against the hybrid's (:func:`hybrid_albedo`), is in the
material's doc string and the export report, as are the OpenPBR fallback's (fitted to the ABC part).

The materials carry ``brdfx_artifact`` / ``brdfx_artifact_id`` attributes naming the ONNX artifact by a
relative path, and ``brdfx_provenance``: the measurement's provenance (JSON), unchanged.
"""

from __future__ import annotations

from importlib import resources
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from brdfx.errors import InputError
from brdfx.model.abc import CONVENTIONS, ABCParameters, fresnel
from brdfx.model.hybrid import HybridParameters, angular_features, correction
from brdfx.converters import Written

from .lobe_fit import HALF_NODES, LobeFit, SurfaceFit, fit_surface, openpbr_inputs, surface_albedo, view_cosines

DEFS_FILE = "abc_bsdf_defs.mtlx"
GLSL_FILE = "mx_abc_bsdf.glsl"
HYBRID_DEFS_FILE = "abc_hybrid_bsdf_defs.mtlx"
HYBRID_GLSL_FILE = "mx_abc_hybrid_bsdf.glsl"
HYBRID_MAX_DEGREE = 6
"""Highest Chebyshev degree per feature ``ND_abc_hybrid_bsdf`` holds (inputs c00 .. c66); brdfx's fits use 6 at most."""
REQUIRES = ("artifact",)


def defs_path() -> Path:
    """The packaged ``ND_abc_bsdf`` definitions (nodedef, genglsl implementation, nodegraph)."""
    return Path(str(resources.files("brdfx.converters").joinpath(f"mtlx/{DEFS_FILE}")))


def glsl_source() -> str:
    """The genglsl implementation of ``ND_abc_bsdf``."""
    return resources.files("brdfx.converters").joinpath(f"glsl/{GLSL_FILE}").read_text(encoding="utf-8")


def hybrid_defs_path() -> Path:
    """The packaged ``ND_abc_hybrid_bsdf`` definitions (nodedef, genglsl implementation, nodegraph)."""
    return Path(str(resources.files("brdfx.converters").joinpath(f"mtlx/{HYBRID_DEFS_FILE}")))


def hybrid_glsl_source() -> str:
    """The genglsl implementation of ``ND_abc_hybrid_bsdf`` (it includes :func:`glsl_source`'s file)."""
    return resources.files("brdfx.converters").joinpath(f"glsl/{HYBRID_GLSL_FILE}").read_text(encoding="utf-8")


def glsl_files(params: ABCParameters | HybridParameters) -> dict[str, str]:
    """The GLSL files a document of ``params`` needs beside it, {file name: source}."""
    files = {GLSL_FILE: glsl_source()}
    if isinstance(params, HybridParameters):
        files[HYBRID_GLSL_FILE] = hybrid_glsl_source()
    return files


def hybrid_albedo(params: HybridParameters, mu: np.ndarray) -> np.ndarray:
    """The directional albedo a(mu) = int f (n.l) dl [K, C] of an RGB hybrid at view cosines mu [K].

    The lobe as :func:`brdfx.converters.lobe_fit.abc_albedo` integrates it, in the ABC lobe's own measure
    t = Q(u) / Q(1) (u = 1 - n.h, Q(u) = int_0^u (1 + B x)^-C dx), so the integrand k F G 4 (v.h) / (n.v), now times
    exp(g) at each half vector, is smooth however sharp the lobe; the diffuse term kd / pi exp(g) over the
    hemisphere in (sin^2 theta_l, phi_l). Both on Gauss-Legendre rules, phi over (0, pi) by symmetry.
    """
    if params.is_spectral:
        raise InputError("hybrid_albedo: an RGB hybrid is needed (this one is spectral)")
    abc = params.abc
    mu = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    x, w = np.polynomial.legendre.leggauss(HALF_NODES)
    t, phi = (g.reshape(-1) for g in np.meshgrid(0.5 * (x + 1.0), 0.5 * np.pi * (x + 1.0), indexing="ij"))
    weight = (np.outer(w, w) / 4.0).reshape(-1)  # sums to 1 over (0, 1) x (0, pi)
    B, C = float(abc.B), float(abc.C)
    if abs(1.0 - C) < 1e-6:
        q1, u = np.log1p(B) / B, np.expm1(t * np.log1p(B)) / B
    else:
        a = (1.0 + B) ** (1.0 - C) - 1.0
        q1, u = a / (B * (1.0 - C)), ((1.0 + t * a) ** (1.0 / (1.0 - C)) - 1.0) / B
    cos_h, sin_h = 1.0 - u, np.sqrt(u * (2.0 - u))
    sin_v = np.sqrt(np.maximum(1.0 - mu * mu, 0.0))
    vh = sin_v[:, None] * (sin_h * np.cos(phi))[None] + mu[:, None] * cos_h[None]
    nl = 2.0 * vh * cos_h[None] - mu[:, None]
    G = np.minimum(1.0, 2.0 * cos_h[None] * np.minimum(mu[:, None], nl) / np.maximum(vh, 1e-300))
    lobe = np.where((nl > 0) & (vh > 0), fresnel(vh, abc.eta) * G * 4.0 * vh, 0.0)
    exp_g = np.exp(correction(params, np.broadcast_to(sin_h, vh.shape).reshape(-1), vh.reshape(-1)))
    lobe = np.einsum("km,kmc->kc", lobe * weight, exp_g.reshape(vh.shape + (-1,)))
    lobe *= (CONVENTIONS[abc.convention] * q1 * 2.0 * np.pi / mu)[:, None] * abc.A[None]
    # the diffuse term: int exp(g) (n.l) dl = pi x the mean over l = (sqrt(t) cos phi, sqrt(t) sin phi, sqrt(1 - t))
    l = np.stack([np.sqrt(t) * np.cos(phi), np.sqrt(t) * np.sin(phi), np.sqrt(1.0 - t)], axis=1)
    diffuse = np.stack([weight @ np.exp(correction(params, *angular_features(
        l, np.broadcast_to([s, 0.0, m], l.shape)))) for s, m in zip(sin_v, mu)])
    return abc.kd[None] * diffuse + lobe


def hybrid_disk_albedo(params: HybridParameters) -> np.ndarray:
    """The hybrid's mean directional albedo over a sphere's visible disk (2 mu d mu), as
    :attr:`brdfx.converters.lobe_fit.SurfaceFit.albedo_abc` is the ABC model's [C]."""
    mu, w = view_cosines()
    return w @ hybrid_albedo(params, mu)


def nodegraph_albedo(params: ABCParameters) -> np.ndarray:
    """The disk-mean albedo [C] of what ``NG_abc_bsdf`` renders: the Lambertian kd plus the two GGX dielectric lobes of
    :func:`nodegraph_lobes`, each its tint times the energy-compensated dielectric albedo of its roughness and index
    (:func:`brdfx.converters.lobe_fit.surface_albedo` of a surface with metallic 0 and base colour 0)."""
    mu, w = view_cosines()
    albedo = np.array(params.kd, dtype=np.float64)
    for lobe in nodegraph_lobes(params):
        dielectric = SurfaceFit(np.zeros(1), 0.0, lobe.roughness, lobe.ior, np.zeros(1), np.zeros(1), 0.0, 0.0)
        albedo = albedo + lobe.specular * float(w @ surface_albedo(dielectric, mu)[:, 0])
    return albedo


def _percent(x: np.ndarray) -> str:
    return ", ".join(f"{100.0 * v:+.1f} %" for v in np.atleast_1d(x))


@dataclass(frozen=True)
class HybridFallback:
    """What a fallback of an RGB hybrid's ``.mtlx`` leaves out: exp(g) (each is fitted to the ABC part); its
    disk-mean albedo against the hybrid's, per channel."""

    what: str
    albedo_fallback: np.ndarray
    albedo_hybrid: np.ndarray
    lobe: LobeFit | None = None

    @property
    def albedo_error(self) -> np.ndarray:
        return self.albedo_fallback / np.maximum(self.albedo_hybrid, 1e-12) - 1.0

    def omission(self) -> str:
        return (f"{self.what} omits the hybrid's exp(g): disk-mean albedo {_percent(self.albedo_error)} against the "
                f"hybrid's")

    def summary(self) -> str:
        return (f"{self.lobe.summary()}; " if self.lobe is not None else "") + self.omission()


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


def _set_typed_input(node, name: str, kind: str, value) -> None:
    """Set an input of type ``kind`` (float, vector2, vector3) with 9 significant digits (as :func:`_set_input`)."""
    node.addInput(name, kind).setValueString(", ".join(f"{x:.9g}" for x in np.ravel(value)))


def hybrid_inputs(params: HybridParameters) -> dict[str, tuple[str, np.ndarray]]:
    """The inputs of ``ND_abc_hybrid_bsdf`` beyond the ABC's: {name: (type, value)}: the features' ranges, the angle
    limit of the measured domain in degrees (0: none) and c00 .. c66 (each the three channels' coefficient c_ab;
    zero above the artifact's degrees)."""
    dh, dd = params.degrees
    if params.is_spectral or params.coefficients.shape[2] != 3:
        raise InputError("MaterialX export: an RGB hybrid (3 channels) is needed for ND_abc_hybrid_bsdf")
    if max(dh, dd) > HYBRID_MAX_DEGREE:
        raise InputError(f"MaterialX export: ND_abc_hybrid_bsdf holds Chebyshev degrees up to {HYBRID_MAX_DEGREE} per "
                         f"feature; this hybrid has ({dh}, {dd})")
    c = np.zeros((HYBRID_MAX_DEGREE + 1, HYBRID_MAX_DEGREE + 1, 3))
    c[:dh + 1, :dd + 1] = params.coefficients
    out = {"range_h": ("vector2", np.asarray(params.ranges[0])), "range_d": ("vector2", np.asarray(params.ranges[1])),
           "angle_limit": ("float", np.asarray(params.angle_limit_deg or 0.0))}
    out.update({f"c{a}{b}": ("vector3", c[a, b]) for a in range(HYBRID_MAX_DEGREE + 1)
                for b in range(HYBRID_MAX_DEGREE + 1)})
    return out


def hybrid_fallbacks(params: HybridParameters, surface_fit: SurfaceFit) -> dict[str, HybridFallback]:
    """The nodegraph and OpenPBR fallbacks of a hybrid's document against the hybrid (:class:`HybridFallback`)."""
    hybrid = hybrid_disk_albedo(params)
    return {"nodegraph": HybridFallback("the nodegraph fallback (NG_abc_hybrid_bsdf: the ABC part)",
                                        nodegraph_albedo(params.abc), hybrid, nodegraph_lobe(params.abc)),
            "openpbr": HybridFallback("the OpenPBR fallback (fitted to the ABC part)",
                                      np.asarray(surface_fit.albedo_fit), hybrid)}


def material_document(params: ABCParameters | HybridParameters, name: str, *, artifact_ref: str | None = None,
                      artifact_id: str | None = None, provenance: dict | None = None,
                      surface_fit: SurfaceFit | None = None, fallbacks: dict[str, HybridFallback] | None = None):
    """A MaterialX document with the ABC (or RGB hybrid) material and its fitted OpenPBR fallback; (doc, fit).

    ``surface_fit`` (default: fitted here) is the OpenPBR surface of the ABC (of a hybrid: its ABC part); a hybrid's
    ``fallbacks`` (default: :func:`hybrid_fallbacks`, computed here) go into the doc strings."""
    import json

    import MaterialX as mx

    hybrid = params if isinstance(params, HybridParameters) else None
    abc_params = hybrid.abc if hybrid is not None else params
    stem = mx.createValidName(name)
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(defs_path()))
    fit = surface_fit or fit_surface(abc_params)
    if hybrid is not None:
        extra = hybrid_inputs(hybrid)
        mx.readFromXmlFile(doc, str(hybrid_defs_path()))
    kind = "hybrid" if hybrid is not None else "abc"

    bsdf = doc.addNode("abc_hybrid_bsdf" if hybrid is not None else "abc_bsdf", f"{kind}_{stem}", "BSDF")
    for key, value in (("kd", abc_params.kd), ("A", abc_params.A), ("B", abc_params.B), ("C", abc_params.C),
                       ("eta", abc_params.eta), ("k", CONVENTIONS[abc_params.convention])):
        _set_input(bsdf, key, value)
    if hybrid is not None:
        for key, (type_name, value) in extra.items():
            _set_typed_input(bsdf, key, type_name, value)
    surface = doc.addNode("surface", f"SR_{stem}_{kind}", "surfaceshader")
    surface.setConnectedNode("bsdf", bsdf)
    m_main = doc.addMaterialNode(f"M_{stem}_{kind}", surface)

    pbr = doc.addNode("open_pbr_surface", f"SR_{stem}_openpbr", "surfaceshader")
    for key, value in openpbr_inputs(fit).items():
        _set_input(pbr, key, value)
    m_pbr = doc.addMaterialNode(f"M_{stem}_openpbr", pbr)
    ng = nodegraph_lobe(abc_params)
    if hybrid is None:
        m_pbr.setDocString(fit.summary())
        m_main.setDocString(f"ABC BRDF (Eq. 3, {abc_params.convention} convention) of {name}; exact in genglsl, other "
                            f"targets use NG_abc_bsdf: relative RMSE (Eq. 5) {ng.rrmse_glossy:.3f} glossy, "
                            f"{ng.rrmse_all:.3f} over -60..60 deg")
    else:
        fallbacks = fallbacks or hybrid_fallbacks(hybrid, fit)
        m_pbr.setDocString(f"{fit.summary()}; {fallbacks['openpbr'].omission()}")
        dh, dd = hybrid.degrees
        m_main.setDocString(f"RGB hybrid BRDF of {name}: ABC (Eq. 3, {abc_params.convention} convention) times exp(g), "
                            f"g Chebyshev degrees ({dh}, {dd}) in sin theta_h, cos theta_d; exact in genglsl, other "
                            f"targets use NG_abc_hybrid_bsdf, the ABC part through NG_abc_bsdf: relative RMSE (Eq. 5) "
                            f"{ng.rrmse_glossy:.3f} glossy, {ng.rrmse_all:.3f} over -60..60 deg against the ABC lobe; "
                            f"{fallbacks['nodegraph'].omission()}")
    for m in (m_main, m_pbr):
        if artifact_ref:
            m.setAttribute("brdfx_artifact", artifact_ref)
        if artifact_id:
            m.setAttribute("brdfx_artifact_id", artifact_id)
        if provenance is not None:
            m.setAttribute("brdfx_provenance", json.dumps(provenance, sort_keys=True))
    return doc, fit


def job_parameters(job) -> ABCParameters | HybridParameters:
    """What the document of an export job carries: an RGB hybrid artifact's :class:`HybridParameters` (ABC and exp(g)),
    else the job's RGB ABC parameters."""
    if job.rgb is not None and job.rgb.kind == "rgb-hybrid":
        return HybridParameters.from_dict(job.rgb.document["model"]["parameters"])
    return job.rgb_parameters("MaterialX")


def write(job, staging: Path, refs: Mapping[str, str]) -> Written:
    """Write ``<stem>.mtlx`` and its GLSL (``mx_abc_bsdf.glsl``; for an RGB hybrid also ``mx_abc_hybrid_bsdf.glsl``)
    into ``staging``; publishes ``mtlx``."""
    import MaterialX as mx

    params = job_parameters(job)
    artifact_ref = refs.get("onnx") or refs.get("spectral_onnx")
    surface_fit = job.surface_fit()
    fallbacks = hybrid_fallbacks(params, surface_fit) if isinstance(params, HybridParameters) else None
    doc, _ = material_document(params, job.stem, artifact_ref=artifact_ref, artifact_id=job.artifact_id,
                               provenance=job.provenance, surface_fit=surface_fit, fallbacks=fallbacks)
    if fallbacks is None:
        job.fits["nodegraph"] = nodegraph_lobe(params)
    else:  # the report's lines: what each fallback omits
        job.fits["nodegraph"] = fallbacks["nodegraph"]
        job.fits["openpbr-hybrid"] = fallbacks["openpbr"]
    mtlx_name = f"{job.stem}.mtlx"
    (staging / mtlx_name).write_text(mx.writeToXmlString(doc), encoding="utf-8")
    files = glsl_files(params)
    for file_name, source in files.items():
        (staging / file_name).write_text(source, encoding="utf-8")
    return Written([mtlx_name, *files], {"mtlx": mtlx_name})
