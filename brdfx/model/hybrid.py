"""The hybrid BRDF: an ABC lobe (Eq. 3) times exp(g), g a tensor Chebyshev basis (pure maths).

    spectral:  f(l, v, lambda) = f_ABC,lambda(l, v) * exp(g(sin theta_h, cos theta_d, lambda))
               g = sum_{a,b,c} c_abc T_a(x_h) T_b(x_d) T_c(x_lambda)
    RGB:       f_k(l, v)       = f_ABC,k(l, v) * exp(g_k(sin theta_h, cos theta_d)),  k = R, G, B
               g_k = sum_{a,b} c_abk T_a(x_h) T_b(x_d)

The features s = sin theta_h = |H_xy| / |H| and d = cos theta_d = v.h (H = l + v; the Rusinkiewicz half
and difference angles) and the wavelength are each clamped to the range the training samples spanned and
mapped to [-1, 1] (x = 2 (u - lo)/(hi - lo) - 1), so g never extrapolates a polynomial: outside the
measured angles (out of the plane, grazing) it holds its edge value, and |g| is bounded by the sum of
|c| (every T is bounded by 1 there). In-plane readings within ±T_max (the instrument's ±60°) reach only
theta_h + theta_d <= T_max (max(|theta_i|, |theta_r|) = theta_h + theta_d), half of the (theta_h, theta_d)
box: with ``angle_limit_deg`` = T_max, theta_h is first limited to T_max and then theta_d to T_max - theta_h,

    s' = min(s, sin T_max),   d' = max(d, cos T_max sqrt(1 - s'^2) + sin T_max s')   (= cos(T_max - theta_h'))

so g holds its value on the measured edge there too, at the same half angle (the lobe's coordinate). A sphere
lit from the side or grazing sees those pairs on most of its pixels: without the limit the polynomial's values
off the data made the rendered log-radiance error of the MERL fits worse than the ABC alone (median 0.25);
limiting theta_h at fixed theta_d gave 0.167 (83 of 100 at or below Löw's fits), theta_d at fixed theta_h 0.149
(91 of 100; exact images at 48², three lights). The model is isotropic and reciprocal. A spectral f_ABC interpolates
kd, A linearly in wavelength as the spectral ABC graph does (:func:`brdfx.model.abc.evaluate_tabulated`);
an RGB one has a g per channel (the last axis of the coefficients is the channel). This float64
evaluation is the reference of the ONNX graphs (:mod:`brdfx.artifact.onnx_hybrid`); :mod:`brdfx.fitting.hybrid`
fits it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev

from brdfx.errors import InputError
from brdfx.model.abc import ABCParameters, evaluate_tabulated
from brdfx.model.geometry import half_vector_terms, inplane_directions

FEATURES = ("sin_theta_h", "cos_theta_d", "wavelength_nm")
"""The features of a spectral hybrid's g; an RGB hybrid's are the first two."""


@dataclass(frozen=True)
class HybridParameters:
    """An ABC (spectral or RGB), the coefficients c of g and the features' clamp ranges: [Dh+1, Dd+1, Dl+1]
    and three ranges for a spectral ABC, [Dh+1, Dd+1, channels] and two ranges for an RGB one."""

    abc: ABCParameters
    coefficients: np.ndarray
    ranges: tuple[tuple[float, float], ...]
    angle_limit_deg: float | None = None
    """T_max of the measured domain theta_h + theta_d <= T_max (None: the feature box alone)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficients", np.asarray(self.coefficients, dtype=np.float64))
        n_ranges = 3 if self.is_spectral else 2
        if self.coefficients.ndim != 3 or len(self.ranges) != n_ranges or any(hi <= lo for lo, hi in self.ranges):
            raise InputError(f"hybrid model: coefficients must be [Dh+1, Dd+1, {'Dl+1' if self.is_spectral else 'C'}] "
                             f"with {n_ranges} increasing ranges")
        if not self.is_spectral and self.coefficients.shape[2] != self.abc.n_channels:
            raise InputError(f"hybrid model: {self.coefficients.shape[2]} coefficient channels for an ABC of "
                             f"{self.abc.n_channels}")

    @property
    def is_spectral(self) -> bool:
        return self.abc.wavelengths_nm is not None

    @property
    def features(self) -> tuple[str, ...]:
        return FEATURES if self.is_spectral else FEATURES[:2]

    @property
    def degrees(self) -> tuple[int, ...]:
        """(Dh, Dd, Dl) of a spectral hybrid, (Dh, Dd) of an RGB one."""
        shape = self.coefficients.shape if self.is_spectral else self.coefficients.shape[:2]
        return tuple(int(n) - 1 for n in shape)

    @property
    def wavelength_range_nm(self) -> tuple[float, float]:
        wl = self.abc.wavelengths_nm
        return float(wl[0]), float(wl[-1])

    def to_dict(self) -> dict:
        return {"abc": self.abc.to_dict(), "basis": "chebyshev-tensor", "features": list(self.features),
                "degrees": list(self.degrees), "ranges": [[float(lo), float(hi)] for lo, hi in self.ranges],
                "coefficients": self.coefficients.reshape(-1).tolist(),
                **({} if self.angle_limit_deg is None else {"angle_limit_deg": float(self.angle_limit_deg)})}

    @classmethod
    def from_dict(cls, d: dict) -> "HybridParameters":
        abc = ABCParameters.from_dict(d["abc"])
        shape = tuple(int(k) + 1 for k in d["degrees"]) + (() if abc.wavelengths_nm is not None else (abc.n_channels,))
        coefficients = np.asarray(d["coefficients"], dtype=np.float64)
        if coefficients.size != int(np.prod(shape)):
            raise InputError(f"hybrid model: {coefficients.size} coefficients do not fill degrees {d['degrees']}")
        return cls(abc, coefficients.reshape(shape), tuple((float(lo), float(hi)) for lo, hi in d["ranges"]),
                   None if d.get("angle_limit_deg") is None else float(d["angle_limit_deg"]))


def angular_features(l: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin theta_h, cos theta_d) for unit directions [N, 3] (sin theta_h from the cancellation-free 1 - n.h)."""
    nh, one_minus_nh, vh = half_vector_terms(l, v)
    return np.sqrt(np.maximum(one_minus_nh * (1.0 + nh), 0.0)), vh


def within_domain(sin_h: np.ndarray, cos_d: np.ndarray, angle_limit_deg: float | None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(sin theta_h, cos theta_d) limited to the measured domain theta_h + theta_d <= angle_limit_deg: theta_h to
    the limit, then theta_d to the limit minus theta_h (see the module doc)."""
    if angle_limit_deg is None:
        return sin_h, cos_d
    t = np.radians(angle_limit_deg)
    s = np.minimum(sin_h, np.sin(t))
    return s, np.maximum(cos_d, np.cos(t) * np.sqrt(np.maximum(1.0 - s * s, 0.0)) + np.sin(t) * s)


def basis(ranges, degrees, *features: np.ndarray) -> list[np.ndarray]:
    """Chebyshev Vandermonde matrices [N, D+1] of the clamped, mapped features."""
    out = []
    for u, (lo, hi), deg in zip(features, ranges, degrees):
        x = 2.0 * (np.clip(u, lo, hi) - lo) / (hi - lo) - 1.0
        out.append(chebyshev.chebvander(x, deg))
    return out


def correction(params: HybridParameters, sin_h: np.ndarray, cos_d: np.ndarray,
               wavelength_nm: np.ndarray | None = None) -> np.ndarray:
    """g at flat feature arrays: [N] for a spectral hybrid (at per-row wavelengths), [N, C] for an RGB one."""
    sin_h, cos_d = within_domain(sin_h, cos_d, params.angle_limit_deg)
    if not params.is_spectral:
        Vh, Vd = basis(params.ranges, params.degrees, sin_h, cos_d)
        return np.einsum("na,nb,abc->nc", Vh, Vd, params.coefficients, optimize=True)
    Vh, Vd, Vl = basis(params.ranges, params.degrees, sin_h, cos_d, wavelength_nm)
    return np.einsum("na,nb,nc,abc->n", Vh, Vd, Vl, params.coefficients, optimize=True)


def evaluate(params: HybridParameters, l: np.ndarray, v: np.ndarray, wavelength_nm: np.ndarray | None = None) -> np.ndarray:
    """f in 1/sr at unit directions [N, 3] (float64; 0 below the horizon): [N, 1] at per-row wavelengths [N]
    for a spectral hybrid, [N, C] for an RGB one (``wavelength_nm`` unused)."""
    l = np.asarray(l, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    above = (l[:, 2] > 0) & (v[:, 2] > 0)
    if params.is_spectral:
        lam = np.asarray(wavelength_nm, dtype=np.float64).reshape(-1)
        f_abc = evaluate_tabulated(params.abc, l, v, lam)
        g = np.zeros((len(lam), 1))
        if above.any():
            g[above, 0] = correction(params, *angular_features(l[above], v[above]), lam[above])
    else:
        f_abc = evaluate_tabulated(params.abc, l, v)
        g = np.zeros(f_abc.shape)
        if above.any():
            g[above] = correction(params, *angular_features(l[above], v[above]))
    return np.where(above[:, None], f_abc * np.exp(g), 0.0)


def evaluate_inplane(params: HybridParameters, theta_i_deg, theta_r_deg, wavelength_nm=None) -> np.ndarray:
    """f at signed in-plane angles (degrees): [N, 1] at per-row wavelengths (flat arrays of one length) for a
    spectral hybrid, [N, C] for an RGB one."""
    if not params.is_spectral:
        return evaluate(params, *inplane_directions(theta_i_deg, theta_r_deg))
    ti, tr, lam = np.broadcast_arrays(*(np.asarray(a, np.float64).reshape(-1)
                                        for a in (theta_i_deg, theta_r_deg, wavelength_nm)))
    l, v = inplane_directions(ti, tr)
    return evaluate(params, l, v, lam)
