"""The ABC model (Eq. 3 with Eqs. 8-10) in Dr.Jit, and importance sampling of its lobe.

The native backend of :mod:`brdfx.mitsuba.bsdf` evaluates ``abc`` and ``spectral-abc`` artifacts with
:func:`lobe` alone (f = kd/pi + A lobe) and ``rgb-hybrid`` ones as that f times exp(g_k) per channel
(:mod:`brdfx.mitsuba.hybrid`); all of them, and the onnx backend's artifacts that carry ABC parameters,
sample with :class:`LobeSampler` (of a hybrid: its ABC part's, since g is bounded).

Evaluation follows :func:`brdfx.model.abc.evaluate` term by term (both conventions, k = 1 or 1/pi on the
specular term; F the Cook-Torrance Fresnel with the square root in g; G Eq. 9; S(sqrt(1 - n.h)) with
x^2 = 1 - n.h formed without cancellation, so lobes with B ~ 1e6 stay exact in float32).

Sampling. With x = 1 - cos theta_h in [0, 1] and phi uniform, the half vector is drawn with density
q(x) = (1 + B x)^-C / Z per dx dphi / (2 pi) (dω_h = dx dphi), whose CDF inverts in closed form:

    s = 1 - C, L = log(1 + B), E = expm1(s L), Z = E / (s B)   (Z -> L / B at C = 1)
    B x = expm1(log1p(u E) / s)                                (B x = expm1(u L) at C = 1)

and wi = reflect(wo, h), so p(wi) = q(x) / (2 pi) / (4 |wo.h|). expm1/log1p use Kahan's corrections, so
the inverse is accurate in float32 for C arbitrarily close to 1. Cosine-weighted directions are mixed in
with probability proportional to the diffuse albedo mean(kd); the lobe's share is proportional to its
albedo at normal view, about 8 pi Z k mean(A) F(1) (Eq. 3 integrated with G = 1).
"""

from __future__ import annotations

import math

import drjit as dr

from brdfx.model.abc import CONVENTIONS, ABCParameters

MIN_MIX = 0.02
"""Each strategy keeps at least this share, so a mis-estimated albedo never starves the other part."""


def log1p(y):
    """log(1 + y) with full relative precision for small y (Kahan)."""
    u = 1.0 + y
    return dr.select(u == 1.0, y, dr.log(u) * y / (u - 1.0))


def expm1(z):
    """exp(z) - 1 with full relative precision for small z (Kahan)."""
    u = dr.exp(z)
    return dr.select(u == 1.0, z, dr.select(u - 1.0 == -1.0, -1.0, (u - 1.0) * z / dr.log(u)))


def half_vector_terms(wi, wo):
    """(n.h, 1 - n.h, wo.h) for h = normalize(wi + wo), 1 - n.h without cancellation
    (as :func:`brdfx.model.geometry.half_vector_terms`)."""
    H = wi + wo
    hxy2 = dr.fma(H.x, H.x, H.y * H.y)
    norm = dr.sqrt(hxy2 + H.z * H.z)
    safe = dr.select(norm > 0, norm, 1.0)
    nh = H.z / safe
    one_minus_nh = hxy2 / (safe * dr.maximum(safe + H.z, 1e-30))
    vh = dr.dot(wo, H) / safe
    return nh, one_minus_nh, vh


def fresnel(c, eta):
    """Cook-Torrance Fresnel (Eq. 8 with g = sqrt(eta^2 + c^2 - 1)), c = v.h clamped to [0, 1]."""
    c = dr.clip(c, 0.0, 1.0)
    g = dr.sqrt(dr.maximum(eta * eta + c * c - 1.0, 0.0))
    gpc, gmc = g + c, g - c
    a = c * gpc - 1.0
    b = c * gmc + 1.0
    r = gmc / gpc
    q = a / b
    return 0.5 * r * r * (1.0 + q * q)


def lobe(wi, wo, B, C, eta, convention: str):
    """The scalar specular factor k F G / ((n.l)(n.v)) (1 + B (1 - n.h))^-C; f = kd/pi + lobe A.
    Zero unless both directions are above the horizon."""
    nl, nv = wi.z, wo.z
    above = (nl > 0) & (nv > 0)
    nh, x, vh = half_vector_terms(wi, wo)
    inv = 2.0 * nh / dr.maximum(vh, 1e-30)
    G = dr.minimum(1.0, dr.minimum(inv * nv, inv * nl))
    value = CONVENTIONS[convention] * fresnel(vh, eta) * G / (nl * nv) * dr.power(1.0 + B * x, -C)
    return dr.select(above, value, 0.0)


class LobeSampler:
    """Sampling constants of the half-vector density q(x) for scalar B, C (float64 on the host)."""

    def __init__(self, B: float, C: float, eta: float, kd_mean: float, A_mean: float, convention: str):
        self.B, self.C = float(B), float(C)
        self.s = 1.0 - self.C
        self.L = math.log1p(self.B)
        self.E = math.expm1(self.s * self.L)
        self.Z = (self.E / self.s if self.s != 0.0 else self.L) / self.B
        c = 1.0  # Fresnel at normal incidence, Eq. 8
        g = math.sqrt(max(eta * eta + c * c - 1.0, 0.0))
        f0 = 0.5 * ((g - c) / (g + c)) ** 2 * (1.0 + ((c * (g + c) - 1.0) / (c * (g - c) + 1.0)) ** 2)
        spec = 8.0 * math.pi * self.Z * CONVENTIONS[convention] * max(A_mean, 0.0) * f0
        diff = max(kd_mean, 0.0)
        share = spec / (spec + diff) if spec + diff > 0 else 0.5
        self.p_lobe = min(max(share, MIN_MIX), 1.0 - MIN_MIX)

    @classmethod
    def of(cls, params: ABCParameters) -> "LobeSampler":
        """The sampler of an ABC parameter set."""
        return cls(params.B, params.C, params.eta, float(params.kd.mean()), float(params.A.mean()), params.convention)

    def sample_x(self, u):
        """x = 1 - cos theta_h for uniform u in [0, 1) (the closed-form inverse CDF)."""
        if self.s == 0.0:
            bx = expm1(u * self.L)
        else:
            bx = expm1(log1p(u * self.E) / self.s)
        return dr.clip(bx / self.B, 0.0, 1.0)

    def density_x(self, x):
        """q(x) = (1 + B x)^-C / Z."""
        return dr.power(1.0 + self.B * x, -self.C) / self.Z

    def sample_half(self, mi, u):
        """A half vector h (Vector3f) from q(x) dx dphi / (2 pi)."""
        x = self.sample_x(u.x)
        sin_t = dr.sqrt(dr.maximum(x * (2.0 - x), 0.0))
        s, c = dr.sincos(2.0 * math.pi * u.y)
        return mi.Vector3f(sin_t * c, sin_t * s, 1.0 - x)

    def pdf(self, wi, wo):
        """Solid-angle density of the light direction wi given the view wo, for the mixture."""
        nh, x, vh = half_vector_terms(wi, wo)
        lobe_pdf = self.density_x(x) / (2.0 * math.pi) / (4.0 * dr.maximum(dr.abs(vh), 1e-30))
        cos_pdf = dr.maximum(wi.z, 0.0) / math.pi
        valid = (wi.z > 0) & (wo.z > 0) & (nh > 0)
        return dr.select(valid, self.p_lobe * lobe_pdf + (1.0 - self.p_lobe) * cos_pdf, 0.0)
