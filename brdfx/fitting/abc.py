"""Fitting the ABC model (Eq. 3) to in-plane data: Objective A, with the paper's cost (Eq. 4) or the appearance cost.

    paper (Eq. 4):  L = 1/(N C) sum_n sum_c (g_mea - g_pred)^2 |sin theta_r|,   g = ln(1 + cos theta_i f)
    appearance:     L = 1/(N C) sum_n sum_c (g_mea - g_pred)^2,                 g = ln(1 + f / floor)

over kd_c, A_c (per channel) and B, C, eta (shared): 9 parameters for RGB, 2 x 31 + 3 for a spectral
ABC. Both are a log error with a floor: ln(1 + cos theta_i f) = ln(f + 1/cos theta_i) + const, so Eq. 4
compares f on a floor of 1/cos theta_i >= 1 sr^-1. The diffuse level of nearly every material is far
below that (0.005-0.1 sr^-1 against peaks of 10-30), so Eq. 4 weighs a diffuse channel by its absolute
error, a few thousandths: the diffuse colour of a dark glossy material is left free (the fitted kd of
``merl/specular-violet-phenolic`` was (0.053, 0, 0), a saturated red for a dull violet). The
``appearance`` cost (the default) puts the floor at the data's noise level instead
(:func:`appearance_floor`: 2 % of the median channel-mean f plus 1e-4 sr^-1, one floor for all channels,
so a near-black channel counts what it counts in the colour) and weighs every sample alike: a relative
error everywhere above the floor. On the 100 MERL materials (DS1, against the Neural-BRDF truth) it took
the median multi-angle ΔE00 from 2.35 to 1.07 and its p90 from 10.9 to 3.2, at the same glossy Eq. 5
(0.133); see ``benchmarks/bench_appearance.py``. ``cost="paper"`` keeps Eq. 4 exactly as printed (the
ablation study reproducing the paper's figures uses it). Choices the paper leaves open, and how they are
made here:

* **Weight.** Eq. 4 prints sin theta_r; with signed in-plane angles it would be negative for
  theta_r < 0, so the weight is |sin theta_r| (:func:`brdfx.model.metrics.eq4_weights`). theta_r = 0 keeps
  weight 0, exactly as Eq. 4 says: no floor, so the reported cost is Eq. 4 itself; every incident angle
  keeps its neighbouring glossy samples (weights sin 1°, sin 2°, ...), so nothing becomes unidentifiable.
  The channel mean (1/C) only rescales the cost.
* **Bounds and parameterisation.** kd_c >= 0 and A_c >= 0 are box bounds; B, C, eta enter as
  log B, log C, log(eta - 1), which keeps B > 0, C > 0, eta > 1 and conditions B (1 to 10^7 over the
  MERL materials) and C. The boxes ``LOG_BOUNDS`` only exclude numerically meaningless extremes.
* **Jacobian.** Analytic (:meth:`_InplaneProblem.jacobian`, derived from Eqs. 3, 8-10 and checked
  against finite differences in the tests), including dF/deta of the Fresnel term.
* **Initialisation** (variable projection on a grid). For fixed (B, C, eta), f is linear in kd_c and
  A_c, so for every point of a small grid over B, C, eta the best non-negative kd_c, A_c follow from a
  2 x 2 weighted least-squares problem in f with the Gauss-Newton weights of Eq. 4 linearised at the
  data, w (cos theta_i / (1 + cos theta_i f_mea))^2. The grid points with the lowest Eq. 4 cost (with
  distinct B) start a bounded Levenberg-Marquardt (:func:`levenberg_marquardt`); the best end point wins.
  This is the data-driven version of "kd from the off-specular level, A from the peak height, B and C
  from the peak width and tail".
* **Regularisation.** A weak Gaussian prior pulls log B, log C and log(eta - 1) toward the start
  point, with weight ``PRIOR_WEIGHT`` x p / m times the data's weighted sum of g_mea^2 (p parameters,
  m residuals): it scales with the data and fades as 1/m, so it is negligible wherever the data
  constrain the shape (DS1: 3e-6 of the data's scale) and keeps the sparse problems well-posed:
  DS4 has 6 samples x 3 channels = 18 residuals for 9 parameters at one incident angle, where eta and
  the B-C trade-off are otherwise flat. The prior is zero at the start, so the final Eq. 4 cost can
  never exceed the initial one. The prior is applied only where needed: a start whose data-only
  J^T J (correlation form) has a condition number below ``CONDITION_LIMIT`` runs without it, and a
  solution reached with it is polished without it when the data alone then determine every
  parameter. So well-posed fits (all DS1-DS3 fits of the built-in materials) are pure Eq. 4 minima
  with no prior bias (the tests recover noiseless data to 1e-6); ``metrics["prior_used"]`` says which
  case applied.
* **Uncertainties** (which the paper does not give): the Gauss-Newton covariance
  s^2 (J^T J)^-1 at the solution, s^2 = residual sum of squares / (m - p), J including the prior rows
  when the prior was used,
  mapped to the natural parameters by the chain rule (dB/dlog B = B, ...). They are 1-sigma,
  linearised, and meaningless for a parameter sitting on its bound (kd = 0 for a metal).

A spectral measurement is converted to RGB with Eq. 2 (:meth:`Measurement.to_rgb`) unless
``spectral=True``, which fits one ABC per wavelength band with B, C, eta shared.
"""

from __future__ import annotations

import time
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from brdfx.artifact.document import Artifact, load_artifact, write_abc_artifact
from brdfx.model.abc import CONVENTIONS, ABCParameters, evaluate_inplane, geometry_term
from brdfx.errors import InputError
from brdfx.model.geometry import half_vector_terms, inplane_directions
from brdfx.measurement.core import Measurement
from brdfx.cache import spectral_lab_weights
from brdfx.model.appearance import (GEOMETRY_STANDARD, colour_space, find_geometries, multi_angle_comparison, rgb_lab,
                                    spectral_lab)
from brdfx.model.metrics import eq4_cost, eq4_weights, glossy_rrmse_by_incidence
from brdfx.model.plans import Plan, glossy_mask
from brdfx.measurement.plan_file import get_plan

LOG_BOUNDS = {"B": (np.log(1e-2), np.log(1e9)), "C": (np.log(1e-3), np.log(20.0)),
              "eta": (np.log(1e-3), np.log(1e3))}
"""Box on log B, log C and log(eta - 1)."""

PRIOR_WEIGHT = 1e-3
"""Prior weight per log-unit^2: PRIOR_WEIGHT x (parameters / residuals) x the data's weighted sum of g_mea^2."""

DATA_ONLY_MAX_ITER = 60
"""A start without the prior that has not converged after this many iterations is rerun with it."""
CONDITION_LIMIT = 1e6
"""A start, or a solution, whose data-only J^T J (correlation form) is better conditioned than this is
fitted, or polished, without the prior."""

GRID_B = 10.0 ** np.arange(-1.0, 7.01, 0.5)
GRID_C = np.array([0.15, 0.5, 1.5, 4.0])
GRID_ETA = np.array([1.5, 100.0])
GRID_EXACT = 8
DEFAULT_STARTS = 2


def _paper_cost(theta_i: np.ndarray, theta_r: np.ndarray, values: np.ndarray, nl: np.ndarray):
    """Eq. 4 as printed: weight |sin theta_r|, g = ln(1 + cos theta_i f)."""
    return eq4_weights(theta_r), nl[:, None]


FLOOR_RELATIVE = 0.02
"""The appearance cost's noise floor, relative to the median over samples of the channel-mean BRDF."""
FLOOR_ABSOLUTE = 1e-4
"""... plus this absolute floor in 1/sr (a reflectance factor of 3e-4): below it nothing is told apart."""


def appearance_floor(values: np.ndarray) -> float:
    """The noise floor (1/sr) of the appearance cost for data ``values`` [N, C]: FLOOR_RELATIVE x the median
    channel-mean value + FLOOR_ABSOLUTE, one floor for every channel (so a near-black channel of a saturated
    colour weighs what it weighs in the colour, not a relative error of its own)."""
    return FLOOR_RELATIVE * max(float(np.median(np.asarray(values).mean(axis=1))), 0.0) + FLOOR_ABSOLUTE


def _appearance_cost(theta_i: np.ndarray, theta_r: np.ndarray, values: np.ndarray, nl: np.ndarray):
    """The relative error with a noise floor: weight 1 per sample, g = ln(1 + f / floor)."""
    return np.ones(len(theta_r)), np.full((1, values.shape[1]), 1.0 / appearance_floor(values))


COSTS = {"appearance": _appearance_cost, "paper": _paper_cost}
"""The fit's costs by name: each gives the per-sample weight and k of g = ln(1 + k f) (see the module doc)."""
COST_DESCRIPTIONS = {
    "appearance": "appearance: mean of (ln(f_pred + floor) - ln(f_mea + floor))^2 over samples and channels, "
                  f"floor = {FLOOR_RELATIVE:g} x median channel-mean f + {FLOOR_ABSOLUTE:g} 1/sr",
    "paper": "Eq. 4, weight |sin theta_r|, mean over samples and channels",
}


def fresnel_and_eta_derivative(c: np.ndarray, eta: float) -> tuple[np.ndarray, np.ndarray]:
    """The Fresnel term of Eq. 8 (as :func:`brdfx.model.abc.fresnel`) and its derivative dF/deta."""
    c = np.clip(c, 0.0, 1.0)
    g = np.sqrt(np.maximum(eta * eta + c * c - 1.0, 1e-300))
    gpc, gmc = g + c, g - c
    p = gmc / gpc
    a = c * gpc - 1.0
    b = c * gmc + 1.0
    q = a / b
    F = 0.5 * p * p * (1.0 + q * q)
    dp_dg = 2.0 * c / (gpc * gpc)
    dq_dg = 2.0 * c * (1.0 - c * c) / (b * b)
    dF_dg = p * dp_dg * (1.0 + q * q) + p * p * q * dq_dg
    return F, dF_dg * (eta / g)


class _InplaneProblem:
    """Eq. 4 residuals and their analytic Jacobian for fixed in-plane geometry and data.

    x = [kd_1..kd_C, A_1..A_C, log B, log C, log(eta - 1)]; residuals r[n, c] = s_n (g_pred - g_mea)
    with s_n = sqrt(|sin theta_r| / (N C)), so sum r^2 = L (Eq. 4), followed by the 3 prior rows.
    Geometry (n.l, n.v, 1 - n.h, v.h, G) is computed once; the last evaluation is cached for the Jacobian.
    """

    def __init__(self, theta_i: np.ndarray, theta_r: np.ndarray, values: np.ndarray, convention: str,
                 cost: str = "paper"):
        self.convention = convention
        l, v = inplane_directions(theta_i, theta_r)
        nl, nv = l[:, 2], v[:, 2]
        nh, u, vh = half_vector_terms(l, v)
        above = (nl > 1e-12) & (nv > 1e-12)
        n, nc = values.shape
        self.n, self.nc, self.p = n, nc, 2 * nc + 3
        self.nl = np.where(above, nl, 0.0)
        self.u = u
        self.vh = vh
        self.Q = np.where(above, CONVENTIONS[convention] * geometry_term(nh, nl, nv, vh)
                          / np.where(above, nl * nv, 1.0), 0.0)
        weight, self.k = COSTS[cost](theta_i, theta_r, values, self.nl)
        self.weight = np.where(above, weight, 0.0)
        self.s = np.sqrt(self.weight / (n * nc))
        self.f_mea = values
        self.g_mea = np.log1p(self.k * values)
        m = max(int(np.count_nonzero(self.weight)) * nc, 1)
        self.prior_sqrt = np.sqrt(PRIOR_WEIGHT * self.p / m * np.sum(self.s[:, None] ** 2 * self.g_mea ** 2))
        self.prior_sqrt_data = self.prior_sqrt
        self.x_prior = np.zeros(3)
        self._J = np.zeros((n * nc + 3, self.p))
        self._V = np.empty((5, n, nc))
        self._x = None

    @property
    def n_effective_residuals(self) -> int:
        return int(np.count_nonzero(self.weight)) * self.nc

    def _evaluate(self, x: np.ndarray) -> None:
        if self._x is not None and np.array_equal(x, self._x):
            return
        nc = self.nc
        B, Cx, eta_m1 = np.exp(x[2 * nc:])
        self.B, self.C, self.eta = B, Cx, 1.0 + eta_m1
        self.A = x[nc:2 * nc]
        self.bu = B * self.u
        self.log1p_bu = np.log1p(self.bu)
        D = np.exp(-Cx * self.log1p_bu)
        self.F, self.dF = fresnel_and_eta_derivative(self.vh, self.eta)
        self.QD = self.Q * D
        self.spec = self.QD * self.F
        self.f = x[:nc] / np.pi + self.spec[:, None] * self.A
        self.one_plus = 1.0 + self.k * self.f
        self.r = (self.s[:, None] * (np.log(self.one_plus) - self.g_mea)).reshape(-1)
        self._x = x.copy()

    def residuals(self, x: np.ndarray) -> np.ndarray:
        self._evaluate(x)
        return np.concatenate([self.r, self.prior_sqrt * (x[2 * self.nc:] - self.x_prior)])

    def data_cost(self, x: np.ndarray) -> float:
        self._evaluate(x)
        return float(self.r @ self.r)

    def prediction(self, x: np.ndarray) -> np.ndarray:
        """f [N, C] of Eq. 3 at the problem's pairs (0 below the horizon)."""
        self._evaluate(x)
        return self.f

    def model_derivatives(self, x: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
        """[5, N, C]: scale df/dp for kd_c and A_c (of the own channel) and log B, log C, log(eta - 1).

        Eq. 3 with Eqs. 8-10 differentiated: df/dkd_c = 1/pi, df/dA_c = k F G D / ((n.l)(n.v)) (the
        "spec" factor), dD/dlog B = -C B u/(1 + B u) D, dD/dlog C = -C ln(1 + B u) D,
        dF/dlog(eta - 1) = (eta - 1) dF/deta. ``scale`` [N, C] multiplies every row (default 1).
        """
        self._evaluate(x)
        ds = np.ones((self.n, self.nc)) if scale is None else scale
        V = self._V
        V[0] = ds / np.pi
        np.multiply(ds, self.spec[:, None], out=V[1])
        dsA = ds * self.A
        np.multiply(dsA, (self.spec * (-self.C * self.bu / (1.0 + self.bu)))[:, None], out=V[2])
        np.multiply(dsA, (self.spec * (-self.C * self.log1p_bu))[:, None], out=V[3])
        np.multiply(dsA, (self.QD * self.dF * (self.eta - 1.0))[:, None], out=V[4])
        return V

    def _columns(self, x: np.ndarray) -> np.ndarray:
        """[5, N, C]: s dg/dp, with d g / d f = cos theta_i / (1 + cos theta_i f) (see :meth:`model_derivatives`)."""
        self._evaluate(x)
        return self.model_derivatives(x, self.s[:, None] * self.k / self.one_plus)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d residuals / d x [N C + 3, P], analytic (see :meth:`_columns`)."""
        V = self._columns(x)
        n, nc = self.n, self.nc
        J = self._J[:n * nc].reshape(n, nc, self.p)
        ch = np.arange(nc)
        J[:, ch, ch] = V[0]
        J[:, ch, nc + ch] = V[1]
        for j in range(3):
            J[:, :, 2 * nc + j] = V[2 + j]
        self._J[n * nc:, 2 * nc:] = np.eye(3) * self.prior_sqrt
        return self._J

    def prior_hessian(self) -> np.ndarray:
        H = np.zeros((self.p, self.p))
        H[2 * self.nc:, 2 * self.nc:] = self.prior_sqrt ** 2 * np.eye(3)
        return H

    def normal_equations(self, x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J^T J, J^T r) from the block structure of J (each row touches one channel's kd and A)."""
        V = self._columns(x)
        n, nc = self.n, self.nc
        R = r[:n * nc].reshape(n, nc)
        Vc = V.transpose(2, 0, 1)                                  # [C, 5, N]
        M = np.matmul(Vc, V.transpose(2, 1, 0)).transpose(1, 2, 0)   # [5, 5, C], small batched products
        gv = np.matmul(Vc, R.T[:, :, None])[:, :, 0].T              # [5, C]
        ch = np.arange(nc)
        own = (ch, nc + ch)
        H = np.zeros((self.p, self.p))
        for a in range(2):
            for b in range(2):
                H[own[a], own[b]] = M[a, b]
            for j in range(3):
                H[own[a], 2 * nc + j] = M[a, 2 + j]
                H[2 * nc + j, own[a]] = M[a, 2 + j]
        H[2 * nc:, 2 * nc:] = M[2:, 2:].sum(-1) + self.prior_sqrt ** 2 * np.eye(3)
        g = np.concatenate([gv[0], gv[1], gv[2:].sum(-1) + self.prior_sqrt * r[n * nc:]])
        return H, g

    # -- initialisation ---------------------------------------------------------------------------
    def grid_starts(self, n_starts: int) -> list[np.ndarray]:
        """The best grid points of the variable-projection initialisation (see the module docstring)."""
        nc = self.nc
        D = np.exp(-GRID_C[None, :, None] * np.log1p(GRID_B[:, None] * self.u)[:, None, :])  # [nB, nC, N]
        F = np.stack([fresnel_and_eta_derivative(self.vh, e)[0] for e in GRID_ETA])   # [nE, N]
        spec = (self.Q * F)[:, None, None, :] * D[None]                                # [nE, nB, nC, N]
        shape = spec.shape[:3]
        spec = spec.reshape(-1, self.n)
        W = self.weight[:, None] * (self.k / (1.0 + self.k * self.f_mea)) ** 2
        Wf = W * self.f_mea
        a11 = W.sum(0) / np.pi ** 2
        b1 = Wf.sum(0) / np.pi
        # products as a stack of small matrix products (one large product would go multithreaded, which
        # is slow on a loaded machine)
        stacked = spec.reshape(-1, shape[2], self.n)
        a12 = np.matmul(stacked, W).reshape(-1, nc) / np.pi
        a22 = np.matmul(stacked * stacked, W).reshape(-1, nc)
        b2 = np.matmul(stacked, Wf).reshape(-1, nc)
        det = a11 * a22 - a12 * a12
        ok = det > 1e-300 * np.maximum(a11 * a22, 1e-300)
        safe = np.where(ok, det, 1.0)
        kd = np.where(ok, (a22 * b1 - a12 * b2) / safe, -1.0)
        A = np.where(ok, (a11 * b2 - a12 * b1) / safe, -1.0)
        only_A = kd < 0
        A = np.where(only_A, b2 / np.maximum(a22, 1e-300), A)
        kd = np.where(only_A, 0.0, kd)
        only_kd = A < 0
        kd = np.where(only_kd, b1 / np.maximum(a11, 1e-300), kd)
        A = np.where(only_kd, 0.0, A)
        kd, A = np.maximum(kd, 0.0), np.maximum(A, 0.0)
        lin = (-2.0 * (kd * b1 + A * b2) + kd * kd * a11 + 2.0 * kd * A * a12 + A * A * a22).sum(1)
        top = np.argsort(lin)[:GRID_EXACT]
        f = kd[top, None, :] / np.pi + spec[top, :, None] * A[top, None, :]           # [K', N, C]
        cost = np.full(len(lin), np.inf)
        cost[top] = (self.s[None, :, None] ** 2
                     * (np.log1p(self.k[None] * f) - self.g_mea) ** 2).sum((1, 2))
        order = np.argsort(cost)
        starts, used_B = [], []
        for k in order:
            ie, ib, icc = np.unravel_index(k, shape)
            if any(abs(ib - j) < 2 for j in used_B):
                continue
            used_B.append(ib)
            starts.append(np.concatenate([kd[k], A[k], np.log([GRID_B[ib], GRID_C[icc], GRID_ETA[ie] - 1.0])]))
            if len(starts) == n_starts:
                break
        return starts


@dataclass
class _Solution:
    x: np.ndarray
    objective: float
    converged: bool
    message: str
    iterations: int
    evaluations: int


def levenberg_marquardt(residuals, normal_equations, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
                        max_iter: int = 300, ftol: float = 1e-10) -> _Solution:
    """Minimise sum r(x)^2 within the box [lo, hi]: Levenberg-Marquardt with Marquardt's diagonal scaling.

    Variables on a bound whose gradient points out of the box are held there for the step (an active
    set); trial points are projected onto the box and accepted only if they lower the objective, so the
    objective decreases monotonically. Converged when an accepted step lowers the objective by less than
    ``ftol`` relative, or when no damping finds a lower point (a local minimum to machine precision).
    ``normal_equations(x, r)`` returns (J^T J, J^T r); the fitter forms them from J's block structure
    as small per-channel products (most entries of a dense J are zeros).
    """
    x = np.clip(np.asarray(x0, dtype=np.float64), lo, hi)
    r = residuals(x)
    obj = float(r @ r)
    obj0, lam, evals = obj, 1e-3, 1
    for it in range(1, max_iter + 1):
        H, g = normal_equations(x, r)
        free = ~(((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)))
        if not free.any() or obj <= 1e-28 * obj0:
            return _Solution(x, obj, True, "at a bound-constrained stationary point or exact fit", it, evals)
        Hf, gf = H[np.ix_(free, free)], g[free]
        d = np.diag(Hf).copy()
        d = np.maximum(d, 1e-12 * d.max() + 1e-300)
        while True:
            try:
                step = np.linalg.solve(Hf + lam * np.diag(d), -gf)
            except np.linalg.LinAlgError:
                step = None
            if step is not None and np.all(np.isfinite(step)):
                xn = x.copy()
                xn[free] += step
                xn = np.clip(xn, lo, hi)
                rn = residuals(xn)
                evals += 1
                on = float(rn @ rn)
                if on < obj:
                    break
            lam *= 10.0
            if lam > 1e16:
                return _Solution(x, obj, True, "no lower point along any damped step (local minimum)", it, evals)
        decrease = obj - on
        x, r, obj = xn, rn, on
        lam = max(lam * 0.3, 1e-12)
        if decrease <= ftol * obj:
            return _Solution(x, obj, True, f"relative decrease below {ftol:g}", it, evals)
    return _Solution(x, obj, False, f"no convergence in {max_iter} iterations", max_iter, evals)


@dataclass
class FitResult:
    """An ABC fit (Eq. 4): parameters, cost, Eq. 5 metrics, 1-sigma uncertainties, optimiser record."""

    parameters: ABCParameters
    cost: float
    initial_cost: float
    metrics: dict
    uncertainties: dict
    success: bool
    message: str
    iterations: int
    function_evaluations: int
    time_s: float
    plan: str | None
    n_samples: int
    n_starts: int
    measurement: str = ""
    cost_function: str = "paper"
    covariance: np.ndarray | None = field(default=None, repr=False)
    provenance: dict = field(default_factory=dict, repr=False)

    @property
    def parameter_names(self) -> list[str]:
        return parameter_names(self.parameters.channels)

    def predict(self, theta_i_deg: np.ndarray, theta_r_deg: np.ndarray) -> np.ndarray:
        """The fitted model's f [N, C] (1/sr) at signed in-plane angles in degrees, in the fit's convention
        and channels (Eq. 3).

        Examples
        --------
        >>> import brdfx
        >>> fit = brdfx.fit_abc(brdfx.materials.load("gold"), plan="DS4")
        >>> fit.predict([30.0], [30.0]).shape
        (1, 3)
        """
        return evaluate_inplane(self.parameters, theta_i_deg, theta_r_deg)

    def to_artifact(self, path: str | os.PathLike, name: str | None = None,
                    metrics: dict | None = None) -> Artifact:
        """Write the fit as an artifact folder (JSON + ONNX, validated on write) carrying the measurement's
        provenance; returns the loaded :class:`~brdfx.artifact.document.Artifact`.

        ``name`` defaults to the folder's stem (``gold.brdfx`` -> ``gold``), ``metrics`` to the fit's.
        """
        path = Path(path)
        written = write_abc_artifact(self.parameters, path, name=name or path.stem,
                                     metrics=self.metrics if metrics is None else metrics, provenance=self.provenance)
        return load_artifact(written)

    def to_dict(self) -> dict:
        """A JSON-ready summary (no NaN: undefined values are None)."""
        return {
            "measurement": self.measurement,
            "parameters": self.parameters.to_dict(),
            "uncertainties": {k: _json_float(v) for k, v in self.uncertainties.items()},
            "metrics": self.metrics,
            "fit": {
                "method": "bounded Levenberg-Marquardt, analytic Jacobian, grid variable-projection starts",
                "cost_function": COST_DESCRIPTIONS[self.cost_function],
                "plan": self.plan, "n_samples": self.n_samples, "n_starts": self.n_starts,
                "success": self.success, "message": self.message, "initial_cost": self.initial_cost,
                "cost": self.cost, "iterations": self.iterations,
                "function_evaluations": self.function_evaluations, "time_s": self.time_s,
            },
        }


def _json_float(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def parameter_names(channels: tuple[str, ...]) -> list[str]:
    """Names in fit order: kd_<ch>..., A_<ch>..., B, C, eta."""
    return [f"kd_{c}" for c in channels] + [f"A_{c}" for c in channels] + ["B", "C", "eta"]


def fit_metrics(params: ABCParameters, measurement: Measurement) -> dict:
    """Eq. 4 cost, Eq. 5 glossy relative RMSE and multi-angle colour of ``params`` on ``measurement``'s samples.

    The prediction goes through :func:`brdfx.model.abc.evaluate_inplane`, independently of the fitter.
    """
    return prediction_metrics(evaluate_inplane(params, measurement.theta_i, measurement.theta_r), measurement)


def prediction_metrics(pred: np.ndarray, measurement: Measurement) -> dict:
    """Eq. 4 cost, Eq. 5 glossy relative RMSE and multi-angle colour (:func:`appearance_metrics`) of a model's
    prediction ``pred`` [N, C] on ``measurement``'s samples."""
    out = {"cost": eq4_cost(measurement.theta_i, measurement.theta_r, pred, measurement.values),
           "n_samples": len(measurement)}
    if glossy_mask(measurement.theta_i, measurement.theta_r).any():
        rr = glossy_rrmse_by_incidence(measurement.theta_i, measurement.theta_r, pred, measurement.values,
                                       measurement.channels)
        out.update({"glossy_rrmse": rr["overall"], "glossy_rrmse_by_channel": rr["overall_by_channel"],
                    "glossy_rrmse_by_incidence": rr["by_incidence"],
                    "glossy_rrmse_by_incidence_by_channel": rr["by_incidence_by_channel"],
                    "n_glossy": rr["n_glossy"], "n_skipped_zero": rr["n_skipped_zero"]})
    else:
        out.update({"glossy_rrmse": None, "glossy_rrmse_by_incidence": {}, "n_glossy": 0})
    out["appearance"] = appearance_metrics(pred, measurement)
    return out


def appearance_metrics(pred: np.ndarray, measurement: Measurement) -> dict | None:
    """The multi-angle colour (:mod:`brdfx.model.appearance`) of ``pred`` [N, C] against the measurement at
    the trade's geometries, or None when the measurement lacks one of them (e.g. a DS4 run)."""
    rows = find_geometries(measurement.theta_i, measurement.theta_r)
    if rows is None or not (measurement.is_spectral or measurement.values.shape[1] == 3):
        return None
    wl = measurement.wavelengths_nm if measurement.is_spectral else None
    to_lab = rgb_lab if wl is None else (lambda f: spectral_lab(f, spectral_lab_weights(wl)))
    return {"standard": GEOMETRY_STANDARD, "colour_space": colour_space(wl),
            **multi_angle_comparison(measurement.values[rows], np.asarray(pred)[rows], to_lab)}


def fit_coordinates(params: ABCParameters, convention: str = "chitnis2024") -> np.ndarray:
    """The fitter's x = [kd_c, A_c, log B, log C, log(eta - 1)] of ``params`` in ``convention`` (A rescaled
    by the ratio of the conventions' specular constants)."""
    a = params.A * CONVENTIONS[params.convention] / CONVENTIONS[convention]
    eta_m1 = max(params.eta - 1.0, float(np.exp(LOG_BOUNDS["eta"][0])))
    return np.concatenate([params.kd, a, np.log([params.B, params.C, eta_m1])])


def _well_conditioned(H: np.ndarray, limit: float = CONDITION_LIMIT) -> bool:
    """True if the correlation form of J^T J (unit diagonal) has a condition number below ``limit``."""
    d = np.sqrt(np.diag(H))
    if not np.all(d > 0):
        return False
    return bool(np.linalg.cond(H / np.outer(d, d)) < limit)


def resolve_plan(plan: str | Plan | None) -> Plan | None:
    """A plan name (built-in or a plan CSV) as its :class:`~brdfx.model.plans.Plan`; a Plan or None as given."""
    return get_plan(plan) if isinstance(plan, str) else plan


def fit_abc(measurement: Measurement, plan: str | Plan | None = None, *, convention: str = "chitnis2024",
            spectral: bool = False, n_starts: int = DEFAULT_STARTS,
            warm_start: ABCParameters | None = None, cost: str = "appearance") -> FitResult:
    """Fit the ABC model (Eq. 3) to ``measurement`` (restricted to ``plan``'s pairs) by minimising ``cost``
    (``appearance``, or ``paper``: Eq. 4).

    Parameters
    ----------
    measurement : Measurement
        In-plane data (spectral or RGB).
    plan : str, Plan or None
        None (all samples), a plan name (DS1-DS4, a plan CSV) or a :class:`~brdfx.model.plans.Plan`.
    convention : {"chitnis2024", "loew2012"}
        The ABC convention of Eq. 3 to fit (see :mod:`brdfx.model.abc`).
    spectral : bool
        Fit the bands of a spectral measurement (kd, A per band; B, C, eta shared) instead of its Eq. 2 RGB.
    n_starts : int
        Multi-start grid size of the variable-projection initialisation.
    warm_start : ABCParameters or None
        An earlier fit of the same data's channels (e.g. before the last reading), tried as one more
        start beside the grid's.
    cost : {"appearance", "paper"}
        The cost minimised (:data:`COSTS`; see the module docstring).

    Returns
    -------
    FitResult
        Parameters, 1-sigma uncertainties and Eq. 4/Eq. 5 metrics on the fitted samples (and, when the plan
        drops samples, on every sample: ``metrics["all_samples"]``). ``time_s`` counts the fit itself
        (geometry, starts, optimisation, metrics), not the Eq. 2 conversion or the plan selection.

    Examples
    --------
    >>> import brdfx
    >>> fit = brdfx.fit_abc(brdfx.materials.load("gold"), plan="DS1")
    >>> round(fit.parameters.eta, 2) > 1, fit.success
    (True, True)
    """
    if convention not in CONVENTIONS:
        raise InputError(f"unknown ABC convention {convention!r} (known: {', '.join(CONVENTIONS)})")
    if cost not in COSTS:
        raise InputError(f"unknown cost {cost!r} (known: {', '.join(COSTS)})")
    if spectral and not measurement.is_spectral:
        raise InputError(f"measurement {measurement.name!r}: a spectral fit needs a spectral measurement (it is RGB)")
    full = measurement if spectral else measurement.to_rgb()
    plan_obj = resolve_plan(plan)
    data = plan_obj.select(full) if plan_obj is not None else full
    t0 = time.perf_counter()                 # fit time: geometry, starts, optimisation, metrics
    prob = _InplaneProblem(data.theta_i, data.theta_r, data.values, convention, cost)
    _check_enough_residuals(prob, measurement.name)
    starts = prob.grid_starts(n_starts)
    if warm_start is not None:
        starts.append(fit_coordinates(warm_start, convention))
    sol, initial_cost, nfev, njev = _minimise(prob, starts)
    params, cov = _parameters_and_covariance(prob, sol, data, spectral)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    metrics = fit_metrics(params, data)
    metrics["plan"] = plan_obj.name if plan_obj is not None else None
    metrics["prior_used"] = bool(prob.prior_sqrt > 0)
    if len(data) < len(full):
        metrics["all_samples"] = fit_metrics(params, full)
    return FitResult(
        parameters=params, cost=prob.data_cost(sol.x), initial_cost=float(initial_cost), metrics=metrics,
        uncertainties=dict(zip(parameter_names(data.channels), (float(s) for s in std))), success=sol.converged,
        message=sol.message, iterations=int(njev), function_evaluations=int(nfev), time_s=time.perf_counter() - t0,
        plan=metrics["plan"], n_samples=len(data), n_starts=n_starts, measurement=measurement.name,
        cost_function=cost, covariance=cov, provenance=measurement.provenance)


def _check_enough_residuals(prob: _InplaneProblem, name: str) -> None:
    if prob.n_effective_residuals <= prob.p:
        n = prob.n_effective_residuals // prob.nc
        raise InputError(f"measurement {name!r}: {n} sample{'s' if n != 1 else ''} with "
                         f"non-zero Eq. 4 weight x {prob.nc} channels = {prob.n_effective_residuals} residuals "
                         f"are too few for the {prob.p} ABC parameters")


def _minimise(prob: _InplaneProblem, starts: list[np.ndarray]) -> tuple[_Solution, float, int, int]:
    """Eq. 4 from every start (the grid's, and a warm start), the prior only where the data leave a direction undetermined; the best
    solution, polished without the prior when the data alone determine it. Returns (solution, initial
    cost, evaluations, iterations)."""
    nc = prob.nc
    lo = np.concatenate([np.zeros(2 * nc), [LOG_BOUNDS[k][0] for k in ("B", "C", "eta")]])
    hi = np.concatenate([np.full(2 * nc, np.inf), [LOG_BOUNDS[k][1] for k in ("B", "C", "eta")]])
    best, initial_cost, nfev, njev = None, np.inf, 0, 0
    for x0 in starts:
        x0 = np.clip(x0, lo, hi)
        prob.x_prior = x0[2 * nc:].copy()
        initial_cost = min(initial_cost, prob.data_cost(x0))
        prob.prior_sqrt = 0.0
        data_only = _well_conditioned(prob.normal_equations(x0, prob.residuals(x0))[0])
        prob.prior_sqrt = 0.0 if data_only else prob.prior_sqrt_data
        sol = levenberg_marquardt(prob.residuals, prob.normal_equations, x0, lo, hi,
                                  max_iter=DATA_ONLY_MAX_ITER if data_only else 300)
        if not sol.converged and data_only:      # it drifted into a flat direction: regularise after all
            nfev += sol.evaluations
            njev += sol.iterations
            prob.prior_sqrt = prob.prior_sqrt_data
            sol = levenberg_marquardt(prob.residuals, prob.normal_equations, x0, lo, hi)
        nfev += sol.evaluations
        njev += sol.iterations
        if best is None or sol.objective < best[1].objective:
            best = (x0, sol, prob.prior_sqrt)
    x0, sol, prob.prior_sqrt = best
    prob.x_prior = x0[2 * nc:].copy()
    if prob.prior_sqrt > 0 and _well_conditioned(
            prob.normal_equations(sol.x, prob.residuals(sol.x))[0] - prob.prior_hessian()):
        # the data alone determine every parameter at the solution: finish at the pure Eq. 4 minimum
        prob.prior_sqrt = 0.0
        polished = levenberg_marquardt(prob.residuals, prob.normal_equations, sol.x, lo, hi)
        nfev += polished.evaluations
        njev += polished.iterations
        if polished.converged:
            sol = polished
        else:
            prob.prior_sqrt = prob.prior_sqrt_data
    return sol, float(initial_cost), nfev, njev


def _parameters_and_covariance(prob: _InplaneProblem, sol: _Solution, data: Measurement,
                               spectral: bool) -> tuple[ABCParameters, np.ndarray]:
    """The fitted parameters and their covariance (Gauss-Newton (J^T J)^-1 scaled by the residual variance,
    mapped from the optimiser's log B, log C, log(eta - 1) to B, C, eta)."""
    nc, x = prob.nc, sol.x
    J = prob.jacobian(x).copy()
    sigma2 = sol.objective / max(prob.n_effective_residuals - prob.p, 1)
    cov_x = sigma2 * np.linalg.pinv(np.einsum("ij,ik->jk", J, J))
    B, C, eta_m1 = np.exp(x[2 * nc:])
    scale = np.concatenate([np.ones(2 * nc), [B, C, eta_m1]])
    params = ABCParameters(kd=x[:nc], A=x[nc:2 * nc], B=float(B), C=float(C), eta=float(1.0 + eta_m1),
                           convention=prob.convention, channels=data.channels,
                           wavelengths_nm=data.wavelengths_nm if spectral else None)
    return params, cov_x * np.outer(scale, scale)
