"""Fit the surfaces renderers understand (UsdPreviewSurface, OpenPBR) to an ABC model (Eq. 3).

The written surface is the **metallic workflow** both standards share: a base colour C, a metalness m,
a GGX roughness r (alpha = r^2) and a dielectric IOR n, read as Blender's Principled BSDF (what its USD
importer makes of a UsdPreviewSurface) and OpenPBR's ``open_pbr_surface`` define it (energy-preserving
multiple-scattering GGX, a Lambertian base under the specular layer)::

    E(mu) = m E_metal(mu; C) + (1 - m) [E_diel(mu; n) + (1 - E_diel(mu; n)) C]

with the directional albedos (mu = n.v; a uniform environment of radiance 1 shows exactly E(mu))

* E_metal = E_ss,F (1 + F_ms (1 - E1)/E1): single-scattering GGX with Schlick's Fresnel of F0 = C
  (Blender's F82-tint Fresnel with a white tint), scaled by the multiple-scattering compensation of
  Kulla and Conty (2017), F_ms = F_avg E_avg / (1 - F_avg (1 - E_avg)), E1 the white lobe's albedo;
* E_diel the same for the dielectric Fresnel of index n (Eq. 8 is the exact unpolarised dielectric
  Fresnel), the base weighted by 1 - E_diel at the view direction (Cycles' and OpenPBR's layering).

**The match** (the only thing a renderer shows of the ABC model under uniform light is its
directional albedo, under other light its lobe shape):

1. *Lobe shape* -> roughness: GGX (D G1 G1 with the ABC model's own Fresnel, so that only the lobe
   shapes are compared) + Lambert fitted to the ABC model in-plane by the paper's Eq. 4 (log-compressed,
   cosine- and |sin theta_r|-weighted, theta_i, theta_r in -60..60 deg at 2 deg), as Objective A fits
   the ABC model itself; the colours are solved per roughness (bounded least squares by a projected
   Levenberg-Marquardt iteration with the analytic Jacobian, all roughness values of the grid and all
   channels at once), the roughness by a log-grid search refined by a bounded 1-D minimisation.
2. *Albedo* -> m, n, C: the ABC model's diffuse albedo kd and lobe albedo L(mu) (Eq. 3 integrated over
   the hemisphere by a deterministic quadrature in half-vector space, see :func:`abc_albedo`) against
   the candidate's base part (1 - m) C (1 - E_diel) and specular part m E_metal + (1 - m) E_diel, at 24
   view cosines weighted as a sphere's disk shows them (2 mu d mu), relative per channel; n in
   [:data:`IOR_MIN`, :data:`IOR_MAX`] (a dielectric's IOR, never the fitted eta of a conductor-like ABC lobe, which
   the metalness carries), m in [0, 1] (grid + refinement), C in [0, 1] per channel.

The result records the disk-mean albedo of the ABC model and of the fitted surface (what a sphere
under a white environment shows) and the in-plane relative RMSE (Eq. 5) of the fitted surface's BRDF
(single scattering, base weighted by 1 - E_diel) against the ABC model, in the glossy region
(|theta_r - theta_i| <= 7 deg) and over the whole range.

:class:`LobeFit` and :func:`evaluate_preview` are the in-plane GGX + Lambert lobe of step 1 (also the
form of the MaterialX nodegraph fallback's lobe).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from brdfx.model.abc import CONVENTIONS, ABCParameters, evaluate, fresnel
from brdfx.model.geometry import half_vector_terms, inplane_directions
from brdfx.model.metrics import eq4_weights, glossy_rrmse_by_incidence, relative_rmse

FIT_RANGE_DEG = 60.0
FIT_STEP_DEG = 2.0
IOR_MIN, IOR_MAX = 1.001, 3.0
"""Bounds of the fitted dielectric IOR (F0 = 0 .. 25 %; real dielectrics stay below the upper one)."""
VIEW_NODES = 24
HALF_NODES = 96
"""Gauss-Legendre nodes per view cosine, and per axis of the half-vector quadratures."""


@dataclass(frozen=True)
class LobeFit:
    """An in-plane GGX + Lambert lobe (linear RGB), F = specular * F_eta(v.h), and its relative RMSE (Eq. 5)."""

    model: str
    diffuse: np.ndarray
    specular: np.ndarray
    roughness: float
    ior: float
    rrmse_glossy: float
    rrmse_all: float

    def summary(self) -> str:
        return (f"{self.model} lobe vs the ABC lobe: roughness {self.roughness:.3f}, relative RMSE (Eq. 5) "
                f"{self.rrmse_glossy:.3f} glossy, {self.rrmse_all:.3f} over -60..60 deg in-plane")


@dataclass(frozen=True)
class SurfaceFit:
    """A metallic-workflow surface fitted to an ABC model (module doc), with its albedo and in-plane errors."""

    base_color: np.ndarray
    metallic: float
    roughness: float
    ior: float
    albedo_abc: np.ndarray
    albedo_fit: np.ndarray
    rrmse_glossy: float
    rrmse_all: float

    @property
    def albedo_error(self) -> np.ndarray:
        """Relative error of the fitted surface's disk-mean albedo, per channel."""
        return self.albedo_fit / np.maximum(self.albedo_abc, 1e-12) - 1.0

    def summary(self) -> str:
        c = ", ".join(f"{x:.3f}" for x in self.base_color)
        e = ", ".join(f"{100.0 * x:+.1f} %" for x in self.albedo_error)
        return (f"UsdPreviewSurface/OpenPBR vs the ABC model: base colour ({c}), metallic {self.metallic:.3f}, "
                f"roughness {self.roughness:.3f}, ior {self.ior:.3f}; disk-mean albedo {e}; relative RMSE "
                f"(Eq. 5) {self.rrmse_glossy:.3f} glossy, {self.rrmse_all:.3f} over -60..60 deg in-plane")

    @classmethod
    def from_dict(cls, d: dict) -> "SurfaceFit":
        return cls(np.asarray(d["base_color"]), float(d["metallic"]), float(d["roughness"]), float(d["ior"]),
                   np.asarray(d["albedo_abc"]), np.asarray(d["albedo_fit"]), float(d["rrmse_glossy"]),
                   float(d["rrmse_all"]))

    def to_dict(self) -> dict:
        return {"base_color": [float(x) for x in self.base_color], "metallic": self.metallic,
                "roughness": self.roughness, "ior": self.ior, "albedo_abc": [float(x) for x in self.albedo_abc],
                "albedo_fit": [float(x) for x in self.albedo_fit], "rrmse_glossy": self.rrmse_glossy,
                "rrmse_all": self.rrmse_all}


# --- directional albedo -------------------------------------------------------------------------------

def _read_only(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for a in arrays:
        a.flags.writeable = False
    return arrays


@lru_cache(maxsize=None)
def view_cosines(n: int = VIEW_NODES) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre view cosines mu in (0, 1) and their disk weights (2 mu d mu, summing to 1), read-only."""
    x, w = np.polynomial.legendre.leggauss(n)
    mu = 0.5 * (x + 1.0)
    return _read_only(mu, w * mu)


@lru_cache(maxsize=None)
def _unit_square(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, phi, weight) of a tensor Gauss-Legendre rule on t in (0, 1) x phi in (0, pi), weights summing to 1."""
    x, w = np.polynomial.legendre.leggauss(n)
    t, phi = np.meshgrid(0.5 * (x + 1.0), 0.5 * np.pi * (x + 1.0), indexing="ij")
    return _read_only(t.reshape(-1), phi.reshape(-1), (np.outer(w, w) / 4.0).reshape(-1))


def _reflect(mu: np.ndarray, cos_h: np.ndarray, phi: np.ndarray):
    """For views v = (sqrt(1 - mu^2), 0, mu) [K] and half vectors (cos_h, phi) [M]: (n.l, v.h) [K, M]."""
    sin_h = np.sqrt(np.maximum(1.0 - cos_h * cos_h, 0.0))
    vh = np.sqrt(1.0 - mu * mu)[:, None] * (sin_h * np.cos(phi))[None] + mu[:, None] * cos_h[None]
    return 2.0 * vh * cos_h[None] - mu[:, None], vh


def abc_albedo(params: ABCParameters, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(kd [C], L [K, C]): the ABC model's diffuse albedo and lobe albedo L(mu) = int f_lobe (n.l) dl.

    With u = 1 - n.h, dl = 4 (v.h) du dphi and the lobe's own profile as the measure, t = Q(u) / Q(1),
    Q(u) = int_0^u (1 + B x)^-C dx (closed form), the integrand k F G 4 (v.h) / (n.v) is smooth in
    (t, phi) however sharp the lobe (B up to 10^7): a Gauss-Legendre rule in (t, phi) integrates it.
    """
    B, C = float(params.B), float(params.C)
    t, phi, w = _unit_square(HALF_NODES)
    if abs(1.0 - C) < 1e-6:
        q1 = np.log1p(B) / B
        u = np.expm1(t * np.log1p(B)) / B
    else:
        a = (1.0 + B) ** (1.0 - C) - 1.0
        q1 = a / (B * (1.0 - C))
        u = ((1.0 + t * a) ** (1.0 / (1.0 - C)) - 1.0) / B
    cos_h = 1.0 - u
    nl, vh = _reflect(mu, cos_h, phi)
    G = np.minimum(1.0, 2.0 * cos_h[None] * np.minimum(mu[:, None], nl) / np.maximum(vh, 1e-300))
    integrand = np.where((nl > 0) & (vh > 0), fresnel(vh, params.eta) * G * 4.0 * vh, 0.0)
    # phi over (0, pi) by symmetry: the (0, 2 pi) integral is 2 pi times the mean over (0, pi)
    lobe = CONVENTIONS[params.convention] * q1 * 2.0 * np.pi * (integrand @ w) / mu
    return params.kd.copy(), lobe[:, None] * params.A[None]


def _ggx_kernel(alpha2: float, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v.h, G2 (v.h) / (mu n.h) x weight) [K, M]: half vectors drawn from D(h) (n.h), tan^2 theta_h =
    alpha^2 t / (1 - t) on a Gauss-Legendre rule in (t, phi); G2 the height-correlated Smith term;
    0 where l is below the horizon. Summed over M with a Fresnel factor: the single-scattering albedo."""
    t, phi, w = _unit_square(HALF_NODES)
    cos_h = 1.0 / np.sqrt(1.0 + alpha2 * t / (1.0 - t))
    nl, vh = _reflect(mu, cos_h, phi)

    def lam(x):
        x = np.clip(x, 1e-12, 1.0)
        return 0.5 * (np.sqrt(1.0 + alpha2 * (1.0 / (x * x) - 1.0)) - 1.0)

    g2 = 1.0 / (1.0 + lam(nl) + lam(mu)[:, None])
    return vh, np.where((nl > 0) & (vh > 0), g2 * vh / (mu[:, None] * cos_h[None]), 0.0) * w


FRESNEL_NODES = np.linspace(0.0, 1.0, 2048) ** 2
"""Nodes in c = v.h of the piecewise-linear Fresnel table (dense near grazing, where F of an index near 1
turns steeply to 1); the tabulated E_diel is within 2e-5 (relative) of the quadrature over every sample."""


@dataclass(frozen=True)
class _GGXAlbedo:
    """Single-scattering GGX albedos [K] at view cosines mu: white (E1), Schlick weight (E5), and the
    weights of the Fresnel table for any other Fresnel; E_avg the white lobe's hemispherical average."""

    mu: np.ndarray
    E1: np.ndarray
    E5: np.ndarray
    E_avg: float
    fresnel_table: np.ndarray  # [K, nodes]: sum_j table[k, j] F(FRESNEL_NODES[j]) = int F dl at view k

    @classmethod
    def of(cls, roughness: float, mu: np.ndarray) -> "_GGXAlbedo":
        alpha2 = max(roughness, 1e-3) ** 4
        vh, kernel = _ggx_kernel(alpha2, mu)
        mu_avg, w_avg = view_cosines()
        E1 = kernel.sum(axis=1)
        E_avg = float((E1 if np.array_equal(mu, mu_avg) else _ggx_kernel(alpha2, mu_avg)[1].sum(axis=1)) @ w_avg)
        c = np.clip(vh, 0.0, 1.0)
        # each sample's weight shared by the nodes j, j + 1 around its c by linear interpolation: with
        # c_j = (j / (J - 1))^2 and s = sqrt(c) (J - 1), the share of node j + 1 is (s^2 - j^2) / (2 j + 1)
        nodes = len(FRESNEL_NODES)
        s = np.sqrt(c) * (nodes - 1)
        j = np.minimum(s.astype(np.intp), nodes - 2)
        upper = kernel * (s * s - j * j) / (2 * j + 1)
        cell = (np.arange(len(mu))[:, None] * nodes + j).ravel()
        table = np.bincount(cell, (kernel - upper).ravel(), len(mu) * nodes)
        table[1:] += np.bincount(cell, upper.ravel(), len(mu) * nodes)[:-1]
        return cls(mu, E1, (kernel * (1.0 - c) ** 5).sum(axis=1), E_avg, table.reshape(len(mu), nodes))

    def compensation(self, F_avg: np.ndarray) -> np.ndarray:
        """Kulla-Conty multiple-scattering factor 1 + F_ms (1 - E1)/E1 [K, ...] for average Fresnel F_avg."""
        F_avg = np.asarray(F_avg)
        F_ms = F_avg * self.E_avg / (1.0 - F_avg * (1.0 - self.E_avg))
        missing = (1.0 - self.E1) / np.maximum(self.E1, 1e-12)
        return 1.0 + F_ms[None] * missing.reshape(missing.shape + (1,) * F_ms.ndim)

    def metal(self, C: np.ndarray) -> np.ndarray:
        """E_metal [K, ...] for Schlick F0 = C (any shape); F_avg = C + (1 - C)/21."""
        C = np.asarray(C, dtype=np.float64)
        ss = C[None] * self.E1.reshape((-1,) + (1,) * C.ndim) + (1.0 - C[None]) * self.E5.reshape(
            (-1,) + (1,) * C.ndim)
        return ss * self.compensation(C + (1.0 - C) / 21.0)

    def dielectric(self, ior: float) -> np.ndarray:
        """E_diel [K] for the dielectric Fresnel (Eq. 8) of index ior > 1, by the Fresnel table (the fit
        evaluates it for some twenty indices); F_avg = 2 int F mu dmu."""
        mu_avg, w_avg = view_cosines()
        F_avg = float(fresnel(mu_avg, ior) @ w_avg)
        return (self.fresnel_table @ fresnel(FRESNEL_NODES, ior)) * self.compensation(np.asarray(F_avg))


@lru_cache(maxsize=8)
def _default_views_ggx(roughness: float) -> _GGXAlbedo:
    return _GGXAlbedo.of(roughness, view_cosines()[0])


def _ggx_albedo(roughness: float, mu: np.ndarray) -> _GGXAlbedo:
    """:meth:`_GGXAlbedo.of`, kept for the last few roughness values at the default view cosines (a fit,
    its albedo and its BRDF use the same one)."""
    return _default_views_ggx(float(roughness)) if np.array_equal(mu, view_cosines()[0]) else _GGXAlbedo.of(roughness, mu)


def surface_albedo(fit: SurfaceFit, mu: np.ndarray) -> np.ndarray:
    """E(mu) [K, 3] of the metallic-workflow surface (module doc)."""
    ggx = _ggx_albedo(fit.roughness, mu)
    e_d = ggx.dielectric(fit.ior)[:, None]
    return fit.metallic * ggx.metal(fit.base_color) + (1.0 - fit.metallic) * (e_d + (1.0 - e_d) * fit.base_color)


# --- step 1: the lobe shape, in-plane ------------------------------------------------------------------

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


def _basis(eta: float, roughness: float, g: _Geometry):
    """(diffuse column, specular column) of the linear-in-colour in-plane lobe."""
    return np.where(g.above, 1.0 / np.pi, 0.0), preview_specular(roughness, g) * fresnel(g.vh, eta)


def evaluate_preview(fit: LobeFit, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The in-plane lobe's BRDF [N, 3] (1/sr) at unit directions l, v [N, 3]."""
    d, s = _basis(fit.ior, fit.roughness, _Geometry.of(l, v))
    return d[:, None] * fit.diffuse + s[:, None] * fit.specular


def _fit_grid() -> tuple[np.ndarray, np.ndarray]:
    a = np.arange(-FIT_RANGE_DEG, FIT_RANGE_DEG + FIT_STEP_DEG / 2, FIT_STEP_DEG)
    ti, tr = (x.reshape(-1) for x in np.meshgrid(a, a, indexing="ij"))
    return ti, tr


def _half_fit_grid() -> tuple[np.ndarray, np.ndarray]:
    """The samples of :func:`_fit_grid` that carry Eq. 4 cost, one of each mirror pair (each counts twice).

    An isotropic BRDF and the Eq. 4 weights (cos theta_i, |sin theta_r|) are the same at (theta_i, theta_r)
    and (-theta_i, -theta_r), so the cost over the grid is twice that over the half theta_i > 0, or
    theta_i = 0 and theta_r > 0; the samples at theta_r = 0 have weight 0.
    """
    ti, tr = _fit_grid()
    half = ((ti > 0) | ((ti == 0) & (tr > 0))) & (tr != 0)
    return ti[half], tr[half]


def _linear_start(a: np.ndarray, b: np.ndarray, sqrt_w: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Start colours [K, 2] for :func:`_solve`: the least-squares fit of a x0 + b x1 to y = expm1(target),
    weighted by the derivative of log1p there (the problem linearised at the data), moved onto the
    bounds (and the other unknown re-solved) where it falls outside."""
    w2 = (sqrt_w / (1.0 + y)) ** 2
    m00, m01, m11 = w2 @ (a * a), np.einsum("kp,kp->k", w2 * a, b), np.einsum("kp,kp->k", w2, b * b)
    r0, r1 = (w2 * y) @ a, np.einsum("kp,kp->k", w2 * y, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = np.clip(np.nan_to_num((r0 * m11 - r1 * m01) / (m00 * m11 - m01 * m01)), 0.0, 1.0)
        x1 = np.clip(np.nan_to_num((r1 - m01 * x0) / m11), 0.0, None)
        x0 = np.clip(np.nan_to_num((r0 - m01 * x1) / m00), 0.0, 1.0)
    return np.stack([x0, x1], axis=-1)


SOLVE_ITERATIONS, STEP_TOLERANCE, GRID_STEP_TOLERANCE = 100, 1e-10, 1e-6
"""Most Levenberg-Marquardt steps of :func:`_solve`; a problem is done once its step is below the tolerance
(relative; STEP_TOLERANCE, or GRID_STEP_TOLERANCE where only the cost is needed to pick the roughness
bracket) or no longer lowers its cost by more than 1e-15 (relative)."""


def _solve(a: np.ndarray, b: np.ndarray, sqrt_w: np.ndarray, target: np.ndarray,
           tolerance: float = STEP_TOLERANCE):
    """The colours minimising Eq. 4 for every roughness row of ``b`` and every channel: (coef [R, 2, C], cost [R]).

    The lobe of colours (x0, x1) predicts cos_i f = a x0 + b x1 (a = cos_i / pi, b = cos_i times the
    specular column, [R, P]); each (roughness, channel) is a 2-unknown bounded least-squares problem
    (x0 in [0, 1], x1 >= 0) on the log-compressed residuals sqrt_w (log1p(a x0 + b x1) - target), solved
    by a projected Levenberg-Marquardt iteration over all R x C problems at once, each dropping out when
    done (analytic Jacobian; an unknown on its bound whose gradient points outwards stays there).
    """
    rows, channels = b.shape[0], target.shape[1]
    b = np.repeat(b, channels, axis=0)  # problem k = (roughness k // C, channel k % C)
    tgt = np.tile(target.T, (rows, 1))
    a2 = a * a

    def residuals(x, b, tgt):
        pred = a * x[:, :1] + b * x[:, 1:]
        return pred, sqrt_w * (np.log1p(pred) - tgt)

    x = _linear_start(a, b, sqrt_w, np.expm1(tgt))
    pred, res = residuals(x, b, tgt)
    cost = np.einsum("kp,kp->k", res, res)
    x_out, cost_out = x, cost  # every problem's result; the loop works on the rows of the problems still open
    k, lam = np.arange(len(b)), np.full(len(b), 1e-3)
    for _ in range(SOLVE_ITERATIONS):
        q = sqrt_w / (1.0 + pred)
        qr, q2 = q * res, q * q
        q2b = q2 * b
        g0, g1 = qr @ a, np.einsum("kp,kp->k", qr, b)
        h00, h01, h11 = q2 @ a2, q2b @ a, np.einsum("kp,kp->k", q2b, b)
        free0 = ~(((x[:, 0] <= 0.0) & (g0 > 0)) | ((x[:, 0] >= 1.0) & (g0 < 0)))
        free1 = ~((x[:, 1] <= 0.0) & (g1 > 0))
        a00, a11 = h00 * (1.0 + lam), h11 * (1.0 + lam)
        det = a00 * a11 - h01 * h01
        with np.errstate(divide="ignore", invalid="ignore"):
            both = free0 & free1 & (det > 0)
            d0 = np.where(both, (h01 * g1 - a11 * g0) / det, np.where(free0 & ~free1, -g0 / a00, 0.0))
            d1 = np.where(both, (h01 * g0 - a00 * g1) / det, np.where(free1 & ~free0, -g1 / a11, 0.0))
        trial = np.clip(x + np.nan_to_num(np.stack([d0, d1], axis=-1)), 0.0, [1.0, np.inf])
        moving = np.abs(trial - x).max(axis=-1) > tolerance * np.maximum(1.0, np.abs(x).max(axis=-1))
        if not moving.all():
            k, trial, x, b, tgt, pred, res, cost, lam = (v[moving] for v in (k, trial, x, b, tgt, pred, res, cost, lam))
        if not len(k):
            break
        trial_pred, trial_res = residuals(trial, b, tgt)
        trial_cost = np.einsum("kp,kp->k", trial_res, trial_res)
        better = trial_cost < cost
        gain = cost - trial_cost
        x[better], pred[better], res[better] = trial[better], trial_pred[better], trial_res[better]
        cost[better] = trial_cost[better]
        x_out[k[better]], cost_out[k[better]] = x[better], cost[better]
        lam = np.where(better, lam / 3.0, lam * 4.0)
        still = ~better | (gain > 1e-15 * cost)
        if not still.all():
            k, x, b, tgt, pred, res, cost, lam = (v[still] for v in (k, x, b, tgt, pred, res, cost, lam))
    return x_out.reshape(rows, channels, 2).swapaxes(1, 2), cost_out.reshape(rows, channels).sum(axis=1)


def fit_lobe_shape(params: ABCParameters) -> LobeFit:
    """Step 1 of the module doc: the GGX + Lambert lobe fitted to the RGB ABC ``params`` in-plane by Eq. 4."""
    from scipy.optimize import minimize_scalar

    ti, tr = _half_fit_grid()
    l, v = inplane_directions(ti, tr)
    geo = _Geometry.of(l, v)
    cos_i = np.cos(np.radians(ti))
    sqrt_w, target = np.sqrt(2.0 * eq4_weights(tr)), np.log1p(cos_i[:, None] * evaluate(params, l, v))
    eta = float(params.eta)
    diffuse, fresnel_eta = cos_i * _basis(eta, 1.0, geo)[0], cos_i * fresnel(geo.vh, eta)

    def solve(roughness: np.ndarray, tolerance: float = STEP_TOLERANCE):  # _basis's specular column, its Fresnel once
        return _solve(diffuse, np.stack([fresnel_eta * preview_specular(r, geo) for r in roughness]), sqrt_w, target,
                      tolerance)

    grid = np.geomspace(0.01, 1.0, 21)
    i = int(np.argmin(solve(grid, GRID_STEP_TOLERANCE)[1]))
    res = minimize_scalar(lambda r: float(solve([r])[1][0]), bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]),
                          method="bounded", options={"xatol": 1e-4})
    r = float(res.x)
    coef = solve([r])[0][0]
    fit = LobeFit("lobe", coef[0], coef[1], r, eta, 0.0, 0.0)
    ti, tr = _fit_grid()
    l, v = inplane_directions(ti, tr)
    ref, pred = evaluate(params, l, v), evaluate_preview(fit, l, v)
    glossy = glossy_rrmse_by_incidence(ti, tr, pred, ref)["overall"]
    return LobeFit("lobe", coef[0], coef[1], r, eta, float(glossy), relative_rmse(pred, ref))


# --- step 2: the albedo --------------------------------------------------------------------------------

METALLIC_GRID = np.linspace(0.0, 1.0, 21)
IOR_GRID = np.linspace(IOR_MIN, IOR_MAX, 12)
COLOR_GRID = np.linspace(0.0, 1.0, 1001)


SPLIT_WEIGHT, MEAN_WEIGHT = 0.3, 4.0
"""Weights of the base/specular split and of the disk mean against the total albedo curve in the albedo cost."""


class _AlbedoCost:
    """The albedo cost of a candidate (metalness m, E_diel(mu) e_d [K]) and its best base colour per channel on
    :data:`COLOR_GRID`, relative to the ABC model's albedo (kd [C], lobe L(mu) [K, C], view weights w [K]).

    Per channel, the squared error of the total albedo curve plus :data:`SPLIT_WEIGHT` times those of its
    base and specular parts (kd and L(mu)), disk-weighted over the view cosines, plus :data:`MEAN_WEIGHT`
    times the squared error of the disk mean (what a sphere under uniform light shows). With the base
    part (1 - m) C (1 - e_d) and the specular part m E_metal(C) + (1 - m) e_d, every term is a weighted
    sum over the views of products of E_metal [K, G] (``metal``, on the colour grid), e_d, L and 1, so
    the sums over the views of the products that do not involve e_d are taken once here, and a
    candidate costs a few operations per grid colour.
    """

    def __init__(self, metal: np.ndarray, w: np.ndarray, kd: np.ndarray, lobe: np.ndarray):
        self.w, self.kd, self.lobe = w, kd, lobe
        self.sum_w = float(w.sum())
        self.metal = metal
        self.sum_m, self.sum_mm = w @ metal, w @ (metal * metal)  # [G]
        self.sum_mt = (w[:, None] * lobe).T @ metal  # [C, G]
        self.sum_t, self.sum_tt = w @ lobe, w @ (lobe * lobe)  # [C]
        self.scale = np.maximum(w @ (kd[None] + lobe) ** 2, 1e-12)

    def __call__(self, m: np.ndarray | float, e_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cost summed over the channels [M], base colour [M, C]) for metalnesses m [M] (or one) and E_diel e_d [K]."""
        cost = self._costs(m, e_d)
        j = np.argmin(cost, axis=2)  # [M, C]
        return np.take_along_axis(cost, j[..., None], axis=2)[..., 0].sum(axis=1), COLOR_GRID[j]

    def best_costs(self, m: np.ndarray, e_d: np.ndarray) -> np.ndarray:
        """The cost of ``__call__`` [M] (without the colours) for many metalnesses m [M] at one e_d: every
        term is a quadratic in m, so the costs at m = 0, 1/2, 1 give all the others."""
        c0, c_half, c1 = self._costs(np.array([0.0, 0.5, 1.0]), e_d)
        quadratic = 2.0 * (c1 - 2.0 * c_half + c0)
        m = np.asarray(m, dtype=np.float64)[:, None, None]
        cost = c0 + m * (c1 - c0 - quadratic) + (m * m) * quadratic
        return cost.min(axis=2).sum(axis=1)

    def _costs(self, m: np.ndarray | float, e_d: np.ndarray) -> np.ndarray:
        """The cost of every (metalness [M], channel [C], grid colour [G])."""
        w, c = self.w, COLOR_GRID[None, None]  # [1, 1, G]
        m = np.atleast_1d(np.asarray(m, dtype=np.float64))[:, None, None]  # [M, 1, 1]
        u = 1.0 - m
        kd, s_t, s_tt = self.kd[:, None], self.sum_t[:, None], self.sum_tt[:, None]  # [C, 1]
        s_e, s_ee = float(w @ e_d), float(w @ (e_d * e_d))
        s_b, s_bb, s_be = self.sum_w - s_e, self.sum_w - 2.0 * s_e + s_ee, s_e - s_ee  # b = 1 - e_d
        s_me = (w * e_d) @ self.metal  # [G]
        s_bm = self.sum_m - s_me
        s_et = ((w * e_d) @ self.lobe)[:, None]  # [C, 1]
        s_bt = s_t - s_et
        # D1 = base - kd, D2 = spec - L: the two parts' errors; the total error is D1 + D2  [M, C, G]
        d1 = u * c * s_b - kd * self.sum_w
        d1d1 = (u * c) ** 2 * s_bb - 2.0 * u * c * kd * s_b + kd * kd * self.sum_w
        d2 = m * self.sum_m + u * s_e - s_t
        d2d2 = m * m * self.sum_mm + u * u * s_ee + s_tt + 2.0 * m * u * s_me - 2.0 * m * self.sum_mt - 2.0 * u * s_et
        d1d2 = u * c * (m * s_bm + u * s_be - s_bt) - kd * d2
        return ((1.0 + SPLIT_WEIGHT) * (d1d1 + d2d2) + 2.0 * d1d2 + MEAN_WEIGHT * (d1 + d2) ** 2) / self.scale[:, None]


def fit_surface(params: ABCParameters) -> SurfaceFit:
    """The metallic-workflow surface matching the RGB ABC ``params``' lobe shape and albedo (module doc)."""
    from scipy.optimize import minimize

    shape = fit_lobe_shape(params)
    r = shape.roughness
    mu, w = view_cosines()
    kd, lobe = abc_albedo(params, mu)
    ggx = _ggx_albedo(r, mu)
    albedo_cost = _AlbedoCost(ggx.metal(COLOR_GRID), w, kd, lobe)
    dielectric = lru_cache(maxsize=None)(ggx.dielectric)  # the search often returns to the bound IOR_MIN
    grid = np.stack([albedo_cost.best_costs(METALLIC_GRID, dielectric(float(n))) for n in IOR_GRID], axis=1)  # [m, n]
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    best = (float(grid[i, j]), float(METALLIC_GRID[i]), float(IOR_GRID[j]))

    def cost(x):
        m, n = float(np.clip(x[0], 0.0, 1.0)), float(np.clip(x[1], IOR_MIN, IOR_MAX))
        return float(albedo_cost(m, dielectric(n))[0][0])

    res = minimize(cost, [best[1], best[2]], method="Nelder-Mead", bounds=[(0.0, 1.0), (IOR_MIN, IOR_MAX)],
                   options={"xatol": 1e-4, "fatol": 1e-9})
    m, n = (best[1], best[2]) if res.fun > best[0] else (float(res.x[0]), float(res.x[1]))
    colours = albedo_cost(m, dielectric(n))[1][0]
    fit = SurfaceFit(colours, m, r, n, kd + lobe.T @ w, np.zeros(3), 0.0, 0.0)
    albedo_fit = surface_albedo(fit, mu).T @ w
    ti, tr = _fit_grid()
    l, v = inplane_directions(ti, tr)
    ref, pred = evaluate(params, l, v), evaluate_surface(fit, l, v)
    return SurfaceFit(colours, m, r, n, fit.albedo_abc, albedo_fit,
                      float(glossy_rrmse_by_incidence(ti, tr, pred, ref)["overall"]), relative_rmse(pred, ref))


def evaluate_surface(fit: SurfaceFit, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The fitted surface's single-scattering BRDF [N, 3] (1/sr), base weighted by 1 - E_diel(n.v)."""
    g = _Geometry.of(l, v)
    m = preview_specular(fit.roughness, g)[:, None]
    schlick = fit.base_color + (1.0 - fit.base_color) * ((1.0 - np.clip(g.vh, 0.0, 1.0)) ** 5)[:, None]
    mu, _ = view_cosines()
    e_d = np.interp(np.clip(g.nv, 0.0, 1.0), mu, _ggx_albedo(fit.roughness, mu).dielectric(fit.ior))[:, None]
    dielectric = m * fresnel(g.vh, fit.ior)[:, None] + np.where(g.above, 1.0 / np.pi, 0.0)[:, None] * (
        1.0 - e_d) * fit.base_color
    return fit.metallic * m * schlick + (1.0 - fit.metallic) * dielectric


def openpbr_inputs(fit: SurfaceFit) -> dict:
    """The ``open_pbr_surface`` inputs of the fitted surface (OpenPBR's metallic workflow: a white specular
    layer of weight 1, so base_color is the metal's F0 and the dielectric base's albedo)."""
    return {"base_weight": 1.0, "base_color": fit.base_color, "base_metalness": fit.metallic,
            "specular_weight": 1.0, "specular_color": np.ones(3), "specular_roughness": fit.roughness,
            "specular_ior": fit.ior}
