"""The hybrid spectral BRDF: a spectral ABC times exp(g), g a tensor Chebyshev basis (pure maths).

    f(l, v, lambda) = f_ABC,lambda(l, v) * exp(g(sin theta_h, cos theta_d, lambda))
    g = sum_{a,b,c} c_abc T_a(x_h) T_b(x_d) T_c(x_lambda)

The features s = sin theta_h = |H_xy| / |H| and d = cos theta_d = v.h (H = l + v; the Rusinkiewicz half
and difference angles) and the wavelength are each clamped to the range the training samples spanned and
mapped to [-1, 1] (x = 2 (u - lo)/(hi - lo) - 1), so g never extrapolates a polynomial: outside the
measured angles (out of the plane, grazing) it holds its edge value. The model is isotropic and
reciprocal. f_ABC interpolates kd, A linearly in wavelength as the spectral ABC graph does
(:func:`brdfx.model.abc.evaluate_tabulated`). This float64 evaluation is the reference of the ONNX graph
(:mod:`brdfx.artifact.onnx_hybrid`); :mod:`brdfx.fitting.hybrid` fits it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev

from brdfx.errors import InputError
from brdfx.model.abc import ABCParameters, evaluate_tabulated
from brdfx.model.geometry import half_vector_terms, inplane_directions

FEATURES = ("sin_theta_h", "cos_theta_d", "wavelength_nm")


@dataclass(frozen=True)
class HybridParameters:
    """A spectral ABC, the coefficients c [Dh+1, Dd+1, Dl+1] of g and the features' clamp ranges."""

    abc: ABCParameters
    coefficients: np.ndarray
    ranges: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficients", np.asarray(self.coefficients, dtype=np.float64))
        if self.abc.wavelengths_nm is None:
            raise InputError("hybrid model: its ABC part must be spectral (wavelengths_nm)")
        if self.coefficients.ndim != 3 or len(self.ranges) != 3 or any(hi <= lo for lo, hi in self.ranges):
            raise InputError("hybrid model: coefficients must be [Dh+1, Dd+1, Dl+1] with 3 increasing ranges")

    @property
    def degrees(self) -> tuple[int, int, int]:
        return tuple(int(n) - 1 for n in self.coefficients.shape)

    @property
    def wavelength_range_nm(self) -> tuple[float, float]:
        wl = self.abc.wavelengths_nm
        return float(wl[0]), float(wl[-1])

    def to_dict(self) -> dict:
        return {"abc": self.abc.to_dict(), "basis": "chebyshev-tensor", "features": list(FEATURES),
                "degrees": list(self.degrees), "ranges": [[float(lo), float(hi)] for lo, hi in self.ranges],
                "coefficients": self.coefficients.reshape(-1).tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "HybridParameters":
        shape = tuple(int(k) + 1 for k in d["degrees"])
        coefficients = np.asarray(d["coefficients"], dtype=np.float64)
        if coefficients.size != int(np.prod(shape)):
            raise InputError(f"hybrid model: {coefficients.size} coefficients do not fill degrees {d['degrees']}")
        return cls(ABCParameters.from_dict(d["abc"]), coefficients.reshape(shape),
                   tuple((float(lo), float(hi)) for lo, hi in d["ranges"]))


def angular_features(l: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin theta_h, cos theta_d) for unit directions [N, 3] (sin theta_h from the cancellation-free 1 - n.h)."""
    nh, one_minus_nh, vh = half_vector_terms(l, v)
    return np.sqrt(np.maximum(one_minus_nh * (1.0 + nh), 0.0)), vh


def basis(ranges, degrees, *features: np.ndarray) -> list[np.ndarray]:
    """Chebyshev Vandermonde matrices [N, D+1] of the clamped, mapped features."""
    out = []
    for u, (lo, hi), deg in zip(features, ranges, degrees):
        x = 2.0 * (np.clip(u, lo, hi) - lo) / (hi - lo) - 1.0
        out.append(chebyshev.chebvander(x, deg))
    return out


def correction(params: HybridParameters, sin_h: np.ndarray, cos_d: np.ndarray, wavelength_nm: np.ndarray) -> np.ndarray:
    """g [N] at flat feature arrays."""
    Vh, Vd, Vl = basis(params.ranges, params.degrees, sin_h, cos_d, wavelength_nm)
    return np.einsum("na,nb,nc,abc->n", Vh, Vd, Vl, params.coefficients, optimize=True)


def evaluate(params: HybridParameters, l: np.ndarray, v: np.ndarray, wavelength_nm: np.ndarray) -> np.ndarray:
    """f [N, 1] in 1/sr at unit directions [N, 3] and wavelengths [N] (float64; 0 below the horizon)."""
    l = np.asarray(l, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    lam = np.asarray(wavelength_nm, dtype=np.float64).reshape(-1)
    f_abc = evaluate_tabulated(params.abc, l, v, lam)
    above = (l[:, 2] > 0) & (v[:, 2] > 0)
    g = np.zeros(len(lam))
    if above.any():
        g[above] = correction(params, *angular_features(l[above], v[above]), lam[above])
    return np.where(above[:, None], f_abc * np.exp(g)[:, None], 0.0)


def evaluate_inplane(params: HybridParameters, theta_i_deg, theta_r_deg, wavelength_nm) -> np.ndarray:
    """f [N, 1] at signed in-plane angles (degrees) and wavelengths, flat arrays of one length."""
    ti, tr, lam = np.broadcast_arrays(*(np.asarray(a, np.float64).reshape(-1)
                                        for a in (theta_i_deg, theta_r_deg, wavelength_nm)))
    l, v = inplane_directions(ti, tr)
    return evaluate(params, l, v, lam)
