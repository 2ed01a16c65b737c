"""The hybrid spectral model: a fitted spectral ABC (the physics) times a learned hue correction.

    f(l, v, lambda) = f_ABC,lambda(l, v) * exp(g(theta_h, theta_d, lambda))
    g = sum_{a,b,c} c_abc T_a(x_h) T_b(x_d) T_c(x_lambda)

The spectral ABC (Eq. 3; kd_lambda, A_lambda per band, B, C, eta shared; fitted by Eq. 4 with
:func:`brdfx.fitting.fit_abc`) gives the lobe shape; g, a low-order spectral-angular basis in the
Rusinkiewicz half and difference angles, learns what one spectrum per lobe cannot hold: the hue shift of
interference colours, which depends on the angle between the light and the microfacet (theta_d), and how
much of it shows against the diffuse floor (theta_h). Choices, fixed here:

* **Features** (isotropic, reciprocal): s = sin theta_h = |H_xy| / |H| and d = cos theta_d = v.h, H = l + v,
  and the wavelength. Each is clamped to the range the training samples span, then mapped to [-1, 1]
  (x = 2 (u - lo)/(hi - lo) - 1), so g never extrapolates a polynomial: outside the measured angles
  (out of the plane, grazing) it holds its edge value. In the plane, theta_h = |theta_r - theta_i| / 2 and
  theta_d = |theta_r + theta_i| / 2.
* **Basis**: tensor-product Chebyshev polynomials T_a T_b T_c of degrees :data:`DEGREES` (6 in x_h, 6 in
  x_d, 10 in x_lambda: 539 coefficients, all bounded by 1 on the clamped domain). In-plane data sample the
  (theta_h, theta_d) plane along one line per incident angle, so the angular degrees are capped at
  n_incident - 3 (:func:`default_degrees`): on 5 incident angles degree 6 doubled the test error of
  degree 2 on ``gonio`` (0.085 vs 0.034); from 9 angles on, 6 is best (0.012 vs 0.032 for 2).
* **Loss**: Eq. 6's weight on the log residual, L = sum w (ln f_mea - ln f_ABC - g)^2 / sum w with
  w = exp(-gamma |theta_i - theta_r|) (gamma = 3 per radian, as :mod:`brdfx.mlp`), samples with f_mea
  <= 0 (noise clipped at 0) left out. It is linear in c: a ridge-regularised weighted least-squares
  problem, (Phi^T W Phi + r tr(Phi^T W Phi)/K I) c = Phi^T W y with r = :data:`RIDGE`, solved exactly.
  Training is deterministic (no seed, no iterations) and takes about a second.

The model itself (parameters, features, float64 evaluation) is :mod:`brdfx.model.hybrid`; its ONNX graph
is :mod:`brdfx.artifact.onnx_hybrid`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from brdfx.errors import InputError
from brdfx.fitting.abc import fit_abc
from brdfx.fitting.mlp import eq6_weights, flatten_samples, require_spectral
from brdfx.measurement.core import Measurement
from brdfx.model.abc import ABCParameters
from brdfx.model.abc import evaluate_inplane as abc_inplane
from brdfx.model.geometry import inplane_directions
from brdfx.model.hybrid import HybridParameters, angular_features, basis, evaluate_inplane

DEGREES = (6, 6, 10)
"""Chebyshev degrees of g in x_h (sin theta_h), x_d (cos theta_d) and x_lambda with enough incident angles."""


def default_degrees(n_incident: int) -> tuple[int, int, int]:
    """:data:`DEGREES` with the angular degrees capped at n_incident - 3 (at least 0): each incident angle
    samples (theta_h, theta_d) along one line, and with few lines a high degree overfits between them."""
    angular = min(DEGREES[0], max(0, n_incident - 3))
    return angular, angular, DEGREES[2]
RIDGE = 1e-3
"""Ridge weight relative to the mean diagonal of Phi^T W Phi."""


def _widened(lo: float, hi: float) -> tuple[float, float]:
    return lo, hi if hi > lo else lo + 1.0


def _features_and_ranges(train: Measurement, used: np.ndarray):
    """(sin theta_h, cos theta_d) [N] of the in-plane pairs and their clamp ranges over the ``used`` pairs."""
    sin_h, cos_d = angular_features(*inplane_directions(train.theta_i, train.theta_r))
    return sin_h, cos_d, tuple(_widened(float(u[used].min()), float(u[used].max())) for u in (sin_h, cos_d))


def predict_measurement(params: HybridParameters, measurement: Measurement) -> np.ndarray:
    """f [N, C] on a spectral measurement's angle pairs and wavelengths."""
    ti, tr, lam, _ = flatten_samples(measurement)
    return evaluate_inplane(params, ti, tr, lam).reshape(measurement.values.shape)


@dataclass
class HybridFit:
    """A fitted hybrid model with the record of its fit."""

    parameters: HybridParameters
    abc_cost: float
    loss: float
    seconds: float
    train_angles: np.ndarray
    n_samples: int
    gamma: float
    gamma_unit: str
    ridge: float
    abc_seconds: float = 0.0
    history: list = field(default_factory=list)

    def model_dict(self) -> dict:
        """The artifact's ``model`` (``schemas/hybrid-artifact.schema.json``)."""
        return {
            "equation": "f = f_ABC,lambda(l, v) * exp(g(sin theta_h, cos theta_d, lambda)); f_ABC: Eq. 3 "
                        "(Eqs. 8-10), kd and A linear in wavelength; g: tensor Chebyshev polynomials of the "
                        "clamped features mapped to [-1, 1]",
            "parameters": self.parameters.to_dict(),
            "training": {
                "abc": "Eq. 4 (brdfx.fitting.fit_abc, spectral)", "abc_cost_eq4": self.abc_cost,
                "loss": "Eq. 6 weight on the log residual: sum w (ln f_mea - ln f_ABC - g)^2 / sum w, "
                        f"|theta_i - theta_r| in {'degrees' if self.gamma_unit == 'deg' else 'radians'}",
                "gamma": self.gamma, "ridge": self.ridge, "solver": "weighted ridge least squares (exact)",
                "train_incident_angles_deg": [float(a) for a in self.train_angles],
                "train_samples": self.n_samples, "final_loss": self.loss, "duration_s": round(self.seconds, 3),
            },
            "wavelength_range_nm": list(self.parameters.wavelength_range_nm),
        }


def fit_hybrid(train: Measurement, *, degrees: tuple[int, int, int] | None = None, ridge: float = RIDGE,
               gamma: float = 3.0, gamma_unit: str = "rad", abc: ABCParameters | None = None) -> HybridFit:
    """Fit the spectral ABC (Eq. 4; or take ``abc``) and then g (see the module docstring) to ``train``;
    ``degrees`` defaults to :func:`default_degrees` of its number of incident angles."""
    require_spectral(train)
    degrees = degrees or default_degrees(len(train.incident_angles))
    started = time.perf_counter()
    abc_cost = float("nan")
    if abc is None:
        fit = fit_abc(train, spectral=True, cost="paper")  # the lobe of issue 13's hybrid, as measured there
        abc, abc_cost = fit.parameters, fit.cost
    abc_seconds = time.perf_counter() - started
    n, nc = train.values.shape
    f = train.values
    f_abc = abc_inplane(abc, train.theta_i, train.theta_r)
    ok = (f > 0) & (f_abc > 0)
    w = eq6_weights(train.theta_i, train.theta_r, gamma, gamma_unit)[:, None] * ok  # [pairs, C]
    n_coef = int(np.prod(np.asarray(degrees) + 1))
    if np.count_nonzero(w) <= n_coef:
        raise InputError(f"measurement {train.name!r}: {np.count_nonzero(w)} positive samples are too few for "
                         f"the hybrid's {n_coef} coefficients")
    sin_h, cos_d, ranges = _features_and_ranges(train, w.any(axis=1))
    lam = train.wavelengths_nm
    ranges = ranges + (_widened(float(lam.min()), float(lam.max())),)
    Vh, Vd, Vl = basis(ranges, degrees, sin_h, cos_d, lam)
    # The basis is a Kronecker product per sample (pair p, wavelength k): phi = (Vh_p x Vd_p) x Vl_k, so the
    # normal equations contract the wavelengths first: A = sum_p (u_p u_p^T) x (Vl^T diag(w_p) Vl), u = Vh x Vd.
    u = np.einsum("pa,pb->pab", Vh, Vd).reshape(n, -1)
    y = np.where(ok, np.log(np.where(ok, f, 1.0)) - np.log(np.where(ok, f_abc, 1.0)), 0.0)
    M = np.einsum("pk,kc,kd->pcd", w, Vl, Vl)
    ni, nl = u.shape[1], Vl.shape[1]
    G = (u[:, :, None, None] * M[:, None]).reshape(n, -1)  # [p, (i c d)]
    A = (G.T @ u).reshape(ni, nl, nl, ni).transpose(0, 1, 3, 2).reshape(n_coef, n_coef)
    rhs = (u.T @ ((w * y) @ Vl)).reshape(-1)
    A[np.diag_indices_from(A)] += ridge * np.trace(A) / len(A)
    c = np.linalg.solve(A, rhs)
    params = HybridParameters(abc, c.reshape(tuple(d + 1 for d in degrees)), ranges)
    r = y - u @ c.reshape(ni, nl) @ Vl.T
    loss = float(np.sum(w * r * r) / np.sum(w))
    return HybridFit(params, abc_cost, loss, time.perf_counter() - started, train.incident_angles, int(f.size),
                     gamma, gamma_unit, ridge, abc_seconds)


@dataclass
class RGBHybridFit:
    """A fitted RGB hybrid (ABC x exp(g_k)) with the record of its fit."""

    parameters: HybridParameters
    loss: float
    seconds: float
    degrees: tuple[int, int]
    ridge: float

    def training_dict(self) -> dict:
        return {"loss": "one Gauss-Newton step of the appearance cost in g: sum w (ln f_mea - ln f_ABC - g)^2 / sum w, "
                        "w = (f_mea / (f_mea + floor))^2 (brdfx.fitting.abc appearance cost's floor)",
                "ridge": self.ridge, "solver": "weighted ridge least squares per channel (exact)",
                "final_loss": self.loss, "duration_s": round(self.seconds, 4)}


def fit_rgb_hybrid(train: Measurement, abc: ABCParameters, *, degrees: tuple[int, int] | None = None,
                   ridge: float = RIDGE) -> RGBHybridFit:
    """Fit g_k (one per channel) of an RGB hybrid on top of the fitted ``abc`` (see :mod:`brdfx.model.hybrid`).

    g_k is linear in its coefficients, and ln(f_ABC e^g + floor) - ln(f_mea + floor), the appearance
    cost's residual (:func:`brdfx.fitting.abc.appearance_floor`), is to first order
    (f/(f + floor)) (ln f_ABC + g - ln f_mea): the weighted ridge problem of that linearisation is solved
    exactly per channel (the same ridge as the spectral hybrid). ``degrees`` defaults to the angular
    degrees of :func:`default_degrees`.
    """
    from brdfx.fitting.abc import appearance_floor

    if train.is_spectral:
        raise InputError(f"measurement {train.name!r}: an RGB hybrid needs RGB data (use the Eq. 2 RGB)")
    started = time.perf_counter()
    degrees = degrees or default_degrees(len(train.incident_angles))[:2]
    f = train.values
    f_abc = abc_inplane(abc, train.theta_i, train.theta_r)
    ok = (f > 0) & (f_abc > 0)
    w = np.where(ok, (f / (f + appearance_floor(f))) ** 2, 0.0)
    n_coef = (degrees[0] + 1) * (degrees[1] + 1)
    if np.count_nonzero(w.all(axis=1)) <= n_coef:
        raise InputError(f"measurement {train.name!r}: {np.count_nonzero(w.all(axis=1))} positive samples are too "
                         f"few for the hybrid's {n_coef} coefficients per channel")
    sin_h, cos_d, ranges = _features_and_ranges(train, w.any(axis=1))
    Vh, Vd = basis(ranges, degrees, sin_h, cos_d)
    phi = np.einsum("pa,pb->pab", Vh, Vd).reshape(len(f), -1)
    y = np.where(ok, np.log(np.where(ok, f, 1.0)) - np.log(np.where(ok, f_abc, 1.0)), 0.0)
    coefficients, loss = [], 0.0
    for k in range(f.shape[1]):
        # numpy's own loops, not BLAS: a 49 x 909 x 49 product goes multithreaded there, which costs 30x on a
        # loaded machine (0.1 s instead of 3 ms per fit)
        A = np.einsum("pa,pb->ab", phi * w[:, k:k + 1], phi)
        A[np.diag_indices_from(A)] += ridge * np.trace(A) / len(A)
        c = np.linalg.solve(A, np.einsum("pa,p->a", phi, w[:, k] * y[:, k]))
        coefficients.append(c)
        loss += float(np.sum(w[:, k] * (y[:, k] - phi @ c) ** 2))
    shape = (degrees[0] + 1, degrees[1] + 1, f.shape[1])
    used = w.any(axis=1)
    limit = float(np.max(np.maximum(np.abs(train.theta_i[used]), np.abs(train.theta_r[used]))))
    params = HybridParameters(abc, np.stack(coefficients, axis=-1).reshape(shape), ranges, limit)
    return RGBHybridFit(params, loss / float(np.sum(w)), time.perf_counter() - started, tuple(degrees), ridge)
