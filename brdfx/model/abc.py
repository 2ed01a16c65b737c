"""The ABC microfacet BRDF (the paper's Eq. 3 with Eqs. 8-10; Löw et al. 2012).

    f_c(l, v) = kd_c / pi + k * F(v.h) G(n.l, n.v, n.h, v.h) S_c(sqrt(1 - n.h)) / ((n.l)(n.v))
    S_c(x)    = A_c / (1 + B x^2)^C                                   (Eq. 10)
    F         = Cook-Torrance Fresnel, index eta, c = v.h, g = sqrt(eta^2 + c^2 - 1)   (Eq. 8)
    G         = min(1, 2 (n.h)(n.v)/(v.h), 2 (n.h)(n.l)/(v.h))        (Eq. 9)

Two conventions differ only in the constant k on the specular term:

* ``chitnis2024``: the seed paper's Eq. 3, k = 1.
* ``loew2012``: the published MERL fits (Löw et al. 2012, as redistributed in dj_brdf), k = 1/pi.

Eq. 8 as printed writes g = eta^2 + c^2 - 1; Cook and Torrance (1982) and the published fits use its
square root, which is what both conventions evaluate. The paper's Eq. 7 writes S(sqrt(1 - (n.h)^2));
Eq. 3 and the published fits use S(sqrt(1 - n.h)), which is what is implemented. f = 0 when l or v is
at or below the horizon. Channels are RGB (C = 3) or wavelengths (a spectral ABC, C = number of bands).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from brdfx.errors import InputError
from brdfx.model.geometry import half_vector_terms, inplane_directions

CONVENTIONS = {"chitnis2024": 1.0, "loew2012": 1.0 / np.pi}
"""Convention name -> constant k multiplying the specular term."""

RGB_CHANNELS = ("R", "G", "B")


@dataclass(frozen=True)
class ABCParameters:
    """ABC parameters: per-channel kd and A, shared B, C and eta (9 values for RGB)."""

    kd: np.ndarray
    A: np.ndarray
    B: float
    C: float
    eta: float
    convention: str = "chitnis2024"
    channels: tuple[str, ...] = RGB_CHANNELS
    wavelengths_nm: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kd", np.atleast_1d(np.asarray(self.kd, dtype=np.float64)))
        object.__setattr__(self, "A", np.atleast_1d(np.asarray(self.A, dtype=np.float64)))
        if self.wavelengths_nm is not None:
            object.__setattr__(self, "wavelengths_nm", np.asarray(self.wavelengths_nm, dtype=np.float64))
        if self.convention not in CONVENTIONS:
            raise InputError(f"unknown ABC convention {self.convention!r} (known: {', '.join(CONVENTIONS)})")
        if not (len(self.kd) == len(self.A) == len(self.channels)):
            raise InputError("ABC parameters: kd, A and channels must have the same length")

    @property
    def n_channels(self) -> int:
        return len(self.channels)

    def to_dict(self) -> dict:
        d = {
            "convention": self.convention,
            "channels": list(self.channels),
            "kd": [float(x) for x in self.kd],
            "A": [float(x) for x in self.A],
            "B": float(self.B),
            "C": float(self.C),
            "eta": float(self.eta),
        }
        if self.wavelengths_nm is not None:
            d["wavelengths_nm"] = [float(x) for x in self.wavelengths_nm]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ABCParameters":
        return cls(
            kd=d["kd"], A=d["A"], B=float(d["B"]), C=float(d["C"]), eta=float(d["eta"]),
            convention=d.get("convention", "chitnis2024"), channels=tuple(d.get("channels", RGB_CHANNELS)),
            wavelengths_nm=d.get("wavelengths_nm"),
        )


def fresnel(c: np.ndarray, eta: float | np.ndarray) -> np.ndarray:
    """Unpolarised dielectric Fresnel reflectance (Eq. 8), c = v.h clamped to [0, 1]."""
    c = np.clip(c, 0.0, 1.0)
    g = np.sqrt(np.maximum(np.asarray(eta, dtype=np.float64) ** 2 + c * c - 1.0, 0.0))
    gpc = g + c
    gmc = g - c
    a = c * gpc - 1.0
    b = c * gmc + 1.0
    return 0.5 * (gmc / gpc) ** 2 * (1.0 + (a / b) ** 2)


def geometry_term(nh: np.ndarray, nl: np.ndarray, nv: np.ndarray, vh: np.ndarray) -> np.ndarray:
    """Cook-Torrance shadowing-masking (Eq. 9)."""
    inv = 2.0 * nh / np.maximum(vh, 1e-300)
    return np.minimum(1.0, np.minimum(inv * nv, inv * nl))


def evaluate(params: ABCParameters, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """f [N, C] in 1/sr for unit light and view directions l, v [N, 3] in the shading frame (n = +z)."""
    l = np.asarray(l, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    nl = l[..., 2]
    nv = v[..., 2]
    above = (nl > 0) & (nv > 0)
    nh, one_minus_nh, vh = half_vector_terms(l, v)
    F = fresnel(vh, params.eta)
    G = geometry_term(nh, nl, nv, vh)
    k = CONVENTIONS[params.convention]
    lobe = k * F * G / np.where(above, nl * nv, 1.0) / (1.0 + params.B * one_minus_nh) ** params.C
    f = params.kd / np.pi + lobe[..., None] * params.A
    return np.where(above[..., None], f, 0.0)


def evaluate_inplane(params: ABCParameters, theta_i_deg: np.ndarray, theta_r_deg: np.ndarray) -> np.ndarray:
    """f [N, C] at signed in-plane angles in degrees (the convention of :mod:`brdfx.model.geometry`)."""
    l, v = inplane_directions(theta_i_deg, theta_r_deg)
    return evaluate(params, l, v)


def evaluate_tabulated(params: ABCParameters, l: np.ndarray, v: np.ndarray,
                       wavelength_nm: np.ndarray | None = None) -> np.ndarray:
    """f for unit directions [N, 3]: [N, C] for RGB parameters; [N, 1] at per-row wavelengths [N] for a
    spectral ABC, kd and A interpolated linearly between its bands and clamped outside (as its ONNX graph)."""
    f = evaluate(params, l, v)
    if params.wavelengths_nm is None:
        return f
    wl = params.wavelengths_nm
    lam = np.clip(np.asarray(wavelength_nm, dtype=np.float64), wl[0], wl[-1])
    if len(wl) == 1:
        return f[:, :1]
    # f is linear in (kd, A) at fixed directions, so interpolating kd and A interpolates f
    j = np.clip(np.searchsorted(wl, lam, side="right") - 1, 0, len(wl) - 2)
    t = (lam - wl[j]) / (wl[j + 1] - wl[j])
    rows = np.arange(len(lam))
    return ((1 - t) * f[rows, j] + t * f[rows, j + 1])[:, None]
