"""Fit the lobes renderers understand (UsdPreviewSurface, OpenPBR) to an ABC lobe, in-plane.

Renderers without a custom ABC node get a GGX microfacet lobe over a Lambertian base. Its parameters
are chosen by minimising the paper's own fitting cost, Eq. 4 (log-compressed, cosine- and
|sin theta_r|-weighted, as Objective A fits the ABC model), against the ABC model (Eq. 3) over the
in-plane range the measurements cover (theta_i, theta_r in -60..60 deg, 2 deg steps, convention of
:mod:`brdfx.model.geometry`). Eq. 4 follows the lobe where the light is (the peak and its flanks) rather than
the relative error of the dim tails. The fit error is reported as the paper's relative RMSE (Eq. 5),
in the glossy region (|theta_r - theta_i| <= 7 deg) and over the whole range (where the dim tails,
which GGX cannot follow, dominate it).

The preview BRDF both models share (alpha = roughness^2, as UsdPreviewSurface and OpenPBR define it):

    f = d / pi + F(v.h) D(n.h) G1(n.l) G1(n.v) / (4 (n.l)(n.v))
    D = alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2),  G1(x) = 2x / (x + sqrt(alpha^2 + (1 - alpha^2) x^2))

* ``usd_preview``: UsdPreviewSurface's specular workflow, Schlick F = F0 + (1 - F0)(1 - v.h)^5 with
  F0 = specularColor, d = diffuseColor.
* ``open_pbr``: OpenPBR's dielectric specular, F = specular_weight * specular_color * F_eta(v.h) with the
  Fresnel of the ABC model's own eta (specular_ior = eta), d = base_color. OpenPBR's energy-conserving
  layering (the base scaled by 1 - E_spec) is not modelled, so the reported error is that of the fitted
  lobe, not of a particular renderer's full OpenPBR implementation.

For each roughness the colours (diffuse in [0, 1], specular in [0, 1] for UsdPreviewSurface and
unbounded above for OpenPBR's weight x colour) are a small bounded least-squares problem with an
analytic Jacobian; the roughness is a log-grid search refined by a bounded 1-D minimisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from brdfx.model.abc import ABCParameters, evaluate, fresnel
from brdfx.model.geometry import half_vector_terms, inplane_directions
from brdfx.model.metrics import glossy_rrmse_by_incidence, relative_rmse

MODELS = ("usd_preview", "open_pbr")
FIT_RANGE_DEG = 60.0
FIT_STEP_DEG = 2.0
SPECULAR_BOUND = {"usd_preview": 1.0, "open_pbr": np.inf}
"""Upper bound of the fitted specular colour: F0 = specularColor is a reflectance; OpenPBR's
specular_weight * specular_color may exceed 1."""


@dataclass(frozen=True)
class LobeFit:
    """Fitted preview-lobe parameters (linear RGB) and their relative RMSE (Eq. 5) against the ABC lobe."""

    model: str
    diffuse: np.ndarray
    specular: np.ndarray
    roughness: float
    ior: float
    rrmse_glossy: float
    rrmse_all: float

    @property
    def specular_weight(self) -> float:
        """OpenPBR: the specular colour split as weight * colour with max(colour) = 1."""
        return float(max(np.max(self.specular), 1e-12))

    @property
    def specular_color(self) -> np.ndarray:
        return self.specular / self.specular_weight

    @classmethod
    def from_dict(cls, d: dict) -> "LobeFit":
        return cls(d["model"], np.asarray(d["diffuse"]), np.asarray(d["specular"]), float(d["roughness"]),
                   float(d["ior"]), float(d["rrmse_glossy"]), float(d["rrmse_all"]))

    def to_dict(self) -> dict:
        return {"model": self.model, "diffuse": [float(x) for x in self.diffuse],
                "specular": [float(x) for x in self.specular], "roughness": self.roughness, "ior": self.ior,
                "rrmse_glossy": self.rrmse_glossy, "rrmse_all": self.rrmse_all}


@dataclass(frozen=True)
class _Geometry:
    """Cosines of in-plane direction pairs, computed once per fit."""

    nl: np.ndarray
    nv: np.ndarray
    nh: np.ndarray
    vh: np.ndarray

    @classmethod
    def of(cls, l: np.ndarray, v: np.ndarray) -> "_Geometry":
        nh, _, vh = half_vector_terms(l, v)
        return cls(l[:, 2], v[:, 2], nh, vh)

    @property
    def above(self) -> np.ndarray:
        return (self.nl > 0) & (self.nv > 0)


def preview_specular(roughness: float, g: _Geometry) -> np.ndarray:
    """D G1 G1 / (4 (n.l)(n.v)) of the GGX lobe [N] (without Fresnel); 0 below the horizon."""
    alpha2 = max(roughness, 1e-3) ** 4
    D = alpha2 / (np.pi * (g.nh * g.nh * (alpha2 - 1.0) + 1.0) ** 2)

    def g1(x: np.ndarray) -> np.ndarray:
        return 2.0 * x / (x + np.sqrt(alpha2 + (1.0 - alpha2) * x * x))

    with np.errstate(divide="ignore", invalid="ignore"):
        m = D * g1(g.nl) * g1(g.nv) / (4.0 * g.nl * g.nv)
    return np.where(g.above, m, 0.0)


def _basis(model: str, eta: float, roughness: float, g: _Geometry):
    """(diffuse column, specular column, constant column) of the linear-in-colour preview model."""
    m = preview_specular(roughness, g)
    diffuse = np.where(g.above, 1.0 / np.pi, 0.0)
    if model == "usd_preview":
        w = (1.0 - np.clip(g.vh, 0.0, 1.0)) ** 5
        return diffuse, m * (1.0 - w), m * w
    return diffuse, m * fresnel(g.vh, eta), np.zeros_like(m)


def evaluate_preview(fit: LobeFit, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The fitted preview BRDF [N, 3] (1/sr) at unit directions l, v [N, 3]."""
    d, s, c = _basis(fit.model, fit.ior, fit.roughness, _Geometry.of(l, v))
    return d[:, None] * fit.diffuse + s[:, None] * fit.specular + c[:, None]


@dataclass(frozen=True)
class _Target:
    """The ABC values on the fit grid in the Eq. 4 domain: g = ln(1 + cos(theta_i) f), weight |sin theta_r|."""

    cos_i: np.ndarray
    sqrt_w: np.ndarray
    g: np.ndarray  # [N, C]


def _solve(model: str, eta: float, roughness: float, geo: _Geometry, target: _Target, start: np.ndarray):
    """The colours minimising Eq. 4 at this roughness, per channel; (coef [2, C], cost).

    The diffuse albedo lies in [0, 1] (what the renderers accept), the specular colour in
    [0, :data:`SPECULAR_BOUND`], so the reported error is that of the values written.
    """
    from scipy.optimize import least_squares

    d, s, c = _basis(model, eta, roughness, geo)
    n_ch = target.g.shape[1]
    coef = np.zeros((2, n_ch))
    cost = 0.0
    hi = [1.0, SPECULAR_BOUND[model]]
    for ch in range(n_ch):
        def pred(x):
            return d * x[0] + s * x[1] + c

        def residuals(x):
            return target.sqrt_w * (np.log1p(target.cos_i * pred(x)) - target.g[:, ch])

        def jacobian(x):
            q = target.sqrt_w * target.cos_i / (1.0 + target.cos_i * pred(x))
            return np.stack([q * d, q * s], axis=1)

        x0 = np.clip(start[:, ch], 1e-9, np.minimum(hi, 10.0) - 1e-9)
        res = least_squares(residuals, x0, jac=jacobian, bounds=([0.0, 0.0], hi), method="trf")
        coef[:, ch] = res.x
        cost += 2.0 * res.cost
    return coef, cost


def fit_preview_lobe(params: ABCParameters, model: str = "usd_preview") -> LobeFit:
    """Fit ``model`` (``usd_preview`` or ``open_pbr``) to the RGB ABC ``params`` in-plane (see module doc)."""
    from scipy.optimize import minimize_scalar

    from brdfx.model.metrics import eq4_weights

    if model not in MODELS:
        raise ValueError(f"unknown preview model {model!r}")
    a = np.arange(-FIT_RANGE_DEG, FIT_RANGE_DEG + FIT_STEP_DEG / 2, FIT_STEP_DEG)
    ti, tr = (x.reshape(-1) for x in np.meshgrid(a, a, indexing="ij"))
    l, v = inplane_directions(ti, tr)
    geo = _Geometry.of(l, v)
    ref = evaluate(params, l, v)
    cos_i = np.cos(np.radians(ti))
    target = _Target(cos_i, np.sqrt(eq4_weights(tr)), np.log1p(cos_i[:, None] * ref))
    eta = float(params.eta)
    start = np.stack([np.clip(np.pi * params.kd, 0.0, 1.0), np.full(len(params.kd), 0.5)])

    def cost(r: float) -> float:
        return _solve(model, eta, r, geo, target, start)[1]

    grid = np.geomspace(0.01, 1.0, 21)
    i = int(np.argmin([cost(r) for r in grid]))
    res = minimize_scalar(cost, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]), method="bounded",
                          options={"xatol": 1e-4})
    r = float(res.x)
    coef, _ = _solve(model, eta, r, geo, target, start)
    fit = LobeFit(model, coef[0], coef[1], r, eta, 0.0, 0.0)
    pred = evaluate_preview(fit, l, v)
    glossy = glossy_rrmse_by_incidence(ti, tr, pred, ref)["overall"]
    return LobeFit(model, coef[0], coef[1], r, eta, float(glossy), relative_rmse(pred, ref))
