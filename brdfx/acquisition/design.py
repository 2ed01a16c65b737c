"""Optimal in-plane sampling for the ABC fit: a static design over a prior and a sequential rule.

Linearised model of a reading (Eq. 4): at (theta_i, theta_r) each channel gives g = ln(1 + cos theta_i f)
with noise variance sigma^2 / w, w = |sin theta_r| (Eq. 4's weight; the fitter's Gauss-Newton covariance
assumes the same). With J = dg/dx in the fitter's coordinates x = [kd_c, A_c, log B, log C, log(eta - 1)]
(Eq. 3 differentiated, :meth:`brdfx.fitting.abc._InplaneProblem.model_derivatives`), the posterior
covariance after the readings R is

    Sigma = (Lambda_0 + sum_{n in R} w_n J_n^T J_n / sigma^2)^-1,

Lambda_0 the precision of the prior population (diagonal, from its spread). The predicted glossy
relative error is eps = sqrt(tr(Sigma M)), M the mean over DS1's glossy pairs (|theta_r - theta_i| <= 7°)
and the channels of grad ln f grad ln f^T: to first order the mean square relative error of f where
Eq. 5 is scored. A candidate c (C rows J_c, weight w_c) lowers tr(Sigma M) by (Woodbury)

    gain_c = tr((I + J_c Sigma J_c^T w_c / sigma^2)^-1 J_c Sigma M Sigma J_c^T w_c / sigma^2).

* :func:`static_design`: greedy; each step takes the candidate with the largest mean over the prior's
  members of gain / eps^2 (the expected relative reduction, so that no one material dominates), at a
  fixed sigma (:data:`DESIGN_SIGMA_G`); then :func:`order_for_travel` orders the pairs.
* :class:`AdaptiveRule`: a seed (a static design of :data:`SEED_READINGS`), then after each reading a
  warm-started refit (:func:`brdfx.fitting.abc.fit_abc`), sigma^2 = weighted residual sum / (m - p) (floored
  at :data:`SIGMA_G_FLOOR`^2), and the candidate of largest gain, summed over three peak-width hypotheses
  (:data:`HYPOTHESES_LOG_B`) and damped near earlier readings (:data:`SPACING_DEG`); it stops at the
  budget or once eps is below the target. The rule is deterministic: the same readings give the same
  choices (a resumed run replays them).

Candidates lie in the glossy region by default: the ABC model cannot follow a real material
everywhere, and the Eq. 4 fit spends its misfit where the readings are, so readings outside the region
Eq. 5 scores bias the glossy prediction (measured on 10 MERL materials, 30 readings: median glossy
Eq. 5 0.198 from glossy candidates, 0.262 from the whole ±60° grid, with an early version of the rule).

Instrument limits (:func:`candidate_pairs`): |theta| <= 60° (:data:`brdfx.model.plans.ANGLE_LIMIT_DEG`),
arms at least :data:`brdfx.acquisition.virtual.optics.MIN_ARM_SEPARATION_DEG` apart (|theta_i + theta_r|),
theta_r != 0 (Eq. 4 weight 0: the fit learns nothing there). An isotropic reciprocal BRDF (the ABC model, MERL) has
the same value at (ti, tr), (-ti, -tr), (tr, ti) and (-tr, -ti): candidates have theta_i >= 0, and a
measured pair removes all four images (repeating a deterministic value adds no information).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

import brdfx.materials
from brdfx.acquisition.run import WHITE_GEOMETRY_DEG
from brdfx.acquisition.virtual.optics import MIN_ARM_SEPARATION_DEG
from brdfx.errors import InputError
from brdfx.fitting.abc import FitResult, _InplaneProblem, fit_abc, fit_coordinates
from brdfx.materials.loew2012 import loew2012_parameters, material_names
from brdfx.measurement.core import Measurement
from brdfx.model.plans import ANGLE_LIMIT_DEG, Plan, builtin_plan, glossy_mask

DESIGN_SIGMA_G = 0.02
"""Noise (model-mismatch) level in g of a static design, per unit Eq. 4 weight."""
SIGMA_G_FLOOR = 1e-3
"""The sequential rule's sigma never drops below this (an exact fit does not make the model certain)."""
SEED_READINGS = 6
"""Readings of the adaptive rule's seed (a static design), before the first refit."""
HYPOTHESES_LOG_B = (0.0, -np.log(10.0), np.log(10.0))
"""The sequential rule scores candidates at the fit and at B / 10 and B x 10 (the peak width is what a
few readings misjudge most), summing each hypothesis's relative gain."""
SPACING_DEG = 3.0
"""The sequential rule multiplies a candidate's gain by 1 - exp(-d^2 / (2 SPACING_DEG^2)), d its distance
(degrees, in theta_i, theta_r) to the nearest reading taken: the linearised gain ignores where the ABC
model misfits the material, and a reading next to an earlier one tells the fit little new about that
(on 20 MERL materials, 30 readings: median glossy Eq. 5 0.135 with it, 0.150 without; p80 0.350 vs 0.366)."""
HOME_DEG = WHITE_GEOMETRY_DEG
"""Arm position before the first sample reading: the reference white's geometry."""
RULE = ("greedy expected reduction of the linearised prediction variance of ln f over DS1's glossy "
        "pairs (Woodbury rank-C update, Eq. 4 weights and g)")
CHANNELS = 3


# -- candidates and symmetry ------------------------------------------------------------------------

def candidate_pairs(step_deg: float = 1.0, on: Plan | None = None, *, glossy_only: bool = True) -> np.ndarray:
    """[K, 2] pairs within the instrument's limits with theta_i >= 0, on a ``step_deg`` grid or on ``on``'s
    pairs; by default in the glossy region only (see the module docstring)."""
    if on is not None:
        pairs = on.pairs()
    else:
        axis = np.round(np.arange(-ANGLE_LIMIT_DEG, ANGLE_LIMIT_DEG + 1e-9, step_deg), 6)
        ti, tr = np.meshgrid(axis, axis, indexing="ij")
        pairs = np.stack([ti.ravel(), tr.ravel()], axis=1)
    keep = allowed(pairs) & (pairs[:, 0] >= 0)
    if glossy_only:
        keep &= glossy_mask(pairs[:, 0], pairs[:, 1])
    return pairs[keep]


def allowed(pairs: np.ndarray) -> np.ndarray:
    """True where a pair is within ±60°, keeps the arm separation and has a non-zero Eq. 4 weight."""
    pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
    return (np.all(np.abs(pairs) <= ANGLE_LIMIT_DEG + 1e-9, axis=1)
            & (np.abs(pairs.sum(1)) >= MIN_ARM_SEPARATION_DEG - 1e-9) & (pairs[:, 1] != 0))


def orbit_keys(pairs: np.ndarray) -> np.ndarray:
    """One integer key per pair, equal for the four images of a reciprocal isotropic BRDF."""
    m = np.rint(np.asarray(pairs, dtype=np.float64).reshape(-1, 2) * 1000).astype(np.int64)
    a, b = m[:, 0], m[:, 1]
    images = np.stack([a, b, -a, -b, b, a, -b, -a], axis=1).reshape(-1, 4, 2)
    code = (images[..., 0] + 2**20) * 2**21 + images[..., 1] + 2**20
    return code.min(axis=1)


# -- the linearised model -----------------------------------------------------------------------------

def _dense(V: np.ndarray) -> np.ndarray:
    """[N, C, P] from the fitter's block columns [5, N, C] (a channel touches its own kd and A)."""
    _, n, nc = V.shape
    J = np.zeros((n, nc, 2 * nc + 3))
    ch = np.arange(nc)
    J[:, ch, ch] = V[0]
    J[:, ch, nc + ch] = V[1]
    J[:, :, 2 * nc:] = V[2:].transpose(1, 2, 0)
    return J


class Linearisation:
    """f, the information rows sqrt(w) dg/dx and the target rows d ln f/dx at fixed pairs, for any x."""

    def __init__(self, pairs: np.ndarray, channels: int = CHANNELS):
        pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
        self.pairs = pairs
        self.problem = _InplaneProblem(pairs[:, 0], pairs[:, 1], np.zeros((len(pairs), channels)), "chitnis2024")

    def information_rows(self, x: np.ndarray) -> np.ndarray:
        """[N, C, P]: sqrt(|sin theta_r|) dg/dx (Eq. 4's residual rows without the 1/(N C))."""
        p = self.problem
        f = p.prediction(x)
        scale = (np.sqrt(p.weight) * p.nl)[:, None] / (1.0 + p.nl[:, None] * f)
        return _dense(p.model_derivatives(x, scale))

    def target_rows(self, x: np.ndarray) -> np.ndarray:
        """[N, C, P]: d ln f/dx (f floored at 1e-6 of its maximum per channel)."""
        f = self.problem.prediction(x)
        floor = 1e-6 * np.maximum(f.max(axis=0, keepdims=True), 1e-300)
        return _dense(self.problem.model_derivatives(x, 1.0 / np.maximum(f, floor)))

    def target_matrix(self, x: np.ndarray) -> np.ndarray:
        """M [P, P]: the mean over pairs and channels of grad ln f grad ln f^T."""
        G = self.target_rows(x)
        return np.einsum("ncp,ncq->pq", G, G) / (G.shape[0] * G.shape[1])


def glossy_targets() -> np.ndarray:
    """DS1's glossy pairs: where Eq. 5 scores the fit, and where the designs aim."""
    ds1 = builtin_plan("DS1")
    return ds1.pairs()[glossy_mask(ds1.theta_i, ds1.theta_r)]


def gains(rows: np.ndarray, sigma: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[K]: the reduction of tr(Sigma M) by each candidate's reading (rows [K, C, P] already / sigma)."""
    P1 = rows @ sigma
    S = P1 @ rows.transpose(0, 2, 1)
    S += np.eye(rows.shape[1])
    Q = P1 @ target @ P1.transpose(0, 2, 1)
    return np.einsum("kii->k", np.linalg.solve(S, Q))


def add_reading(sigma: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Sigma after one reading with rows [C, P] (already / sigma): the Woodbury update."""
    P1 = rows @ sigma
    S = P1 @ rows.T + np.eye(rows.shape[0])
    return sigma - P1.T @ np.linalg.solve(S, P1)


# -- priors -------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Prior:
    """A population of materials as ABC parameter vectors x [M, P] (chitnis2024), with Lambda_0."""

    name: str
    members: tuple[str, ...]
    x: np.ndarray
    precision: np.ndarray  # diagonal of Lambda_0 [P]

    def describe(self) -> dict:
        return {"name": self.name, "members": len(self.members),
                "precision": [float(v) for v in self.precision]}


def _precision(x: np.ndarray) -> np.ndarray:
    spread = x.std(axis=0)
    return 1.0 / np.maximum(spread, 1e-3 * np.maximum(np.abs(x).mean(axis=0), 1e-6)) ** 2


def _merl_name(name: str) -> str:
    return name.split("/", 1)[1] if name.startswith(("merl/", "loew2012/")) else name


def load_prior(spec: str | None = None, *, exclude: Iterable[str] = ()) -> Prior:
    """The prior population ``spec`` names, without the materials in ``exclude``.

    ``None`` or ``loew2012``: the 100 published Löw et al. fits; ``loew2012/<name>``: one of them; any
    other material (gold, merl/<name>, a measurement file): its ABC fit on all its samples. The
    precision Lambda_0 comes from the population's spread (a one-member prior uses the spread of the
    Löw fits it leaves, so a single material sharpens the design, not the regulariser).
    """
    dropped = {_merl_name(n) for n in exclude}
    pool = [n for n in material_names() if n not in dropped]
    population = np.array([fit_coordinates(loew2012_parameters(n)) for n in pool])
    if spec in (None, "loew2012"):
        if len(pool) < 2:
            raise InputError("the prior needs at least two loew2012 fits")
        name = "loew2012" + (f" without {', '.join(sorted(dropped))}" if dropped else "")
        return Prior(name, tuple(f"loew2012/{n}" for n in pool), population, _precision(population))
    if spec.startswith("loew2012/"):
        if _merl_name(spec) in dropped:
            raise InputError(f"prior {spec}: it is the material being scored (the prior must not leak)")
        x = fit_coordinates(loew2012_parameters(_merl_name(spec)))
    else:
        if _merl_name(spec) in dropped:
            raise InputError(f"prior {spec}: it is the material being scored (the prior must not leak)")
        x = fit_coordinates(fit_abc(brdfx.materials.load(spec)).parameters)
    return Prior(spec, (spec,), x[None, :], _precision(population))


# -- the static design ------------------------------------------------------------------------------

def static_design(prior: Prior, n: int, *, candidates: np.ndarray | None = None,
                  sigma_g: float = DESIGN_SIGMA_G, name: str | None = None) -> Plan:
    """A greedy ``n``-reading design minimising the prior's expected relative glossy prediction variance,
    ordered for least arm travel (see the module docstring)."""
    pairs = order_for_travel(greedy_design(prior, n, candidates=candidates, sigma_g=sigma_g))
    return Plan(name or f"design-{n}", pairs[:, 0], pairs[:, 1],
                f"static design, {n} readings, prior {prior.name} ({len(prior.members)} member"
                f"{'s' if len(prior.members) != 1 else ''}): {RULE}")


def greedy_design(prior: Prior, n: int, *, candidates: np.ndarray | None = None,
                  sigma_g: float = DESIGN_SIGMA_G) -> np.ndarray:
    """[n, 2] pairs in the greedy order (every prefix is the greedy design of its size)."""
    if n < 1:
        raise InputError(f"a design needs a budget of at least 1 reading, not {n}")
    cands = candidate_pairs() if candidates is None else np.asarray(candidates, dtype=np.float64)
    keys = orbit_keys(cands)
    if len(np.unique(keys)) < n:
        raise InputError(f"the candidate pairs allow only {len(np.unique(keys))} distinct readings, not {n}")
    lin, tgt = Linearisation(cands), Linearisation(glossy_targets())
    rows = [lin.information_rows(x) / sigma_g for x in prior.x]
    targets = [tgt.target_matrix(x) for x in prior.x]
    sigmas = [np.diag(1.0 / prior.precision) for _ in prior.x]
    free = np.ones(len(cands), dtype=bool)
    chosen = []
    for _ in range(n):
        score = np.zeros(len(cands))
        for R, M, S in zip(rows, targets, sigmas):
            score += gains(R, S, M) / max(float(np.trace(S @ M)), 1e-300)
        k = int(np.argmax(np.where(free, score, -np.inf)))
        chosen.append(k)
        free &= keys != keys[k]
        for m, R in enumerate(rows):
            sigmas[m] = add_reading(sigmas[m], R[k])
    return cands[chosen]


def travel(pairs: np.ndarray, start: tuple[float, float] = HOME_DEG) -> float:
    """Total arm travel in degrees: both arms move at once, so a move costs max(|d theta_i|, |d theta_r|)."""
    path = np.vstack([np.asarray(start, dtype=np.float64), np.asarray(pairs, dtype=np.float64).reshape(-1, 2)])
    return float(np.abs(np.diff(path, axis=0)).max(axis=1).sum())


def order_for_travel(pairs: np.ndarray, start: tuple[float, float] = HOME_DEG) -> np.ndarray:
    """``pairs`` reordered for short arm travel from ``start``: nearest neighbour, then 2-opt."""
    pts = np.vstack([np.asarray(start, dtype=np.float64), np.asarray(pairs, dtype=np.float64).reshape(-1, 2)])
    D = np.abs(pts[:, None, :] - pts[None, :, :]).max(axis=2)
    order, left = [0], set(range(1, len(pts)))
    while left:
        nxt = min(left, key=lambda j: (D[order[-1], j], j))
        order.append(nxt)
        left.remove(nxt)
    order = np.array(order)
    improved = True
    while improved:
        improved = False
        for i in range(1, len(order) - 1):
            for j in range(i + 1, len(order)):
                a, b = order[i - 1], order[i]
                c = order[j]
                d = order[j + 1] if j + 1 < len(order) else None
                before = D[a, b] + (D[c, d] if d is not None else 0.0)
                after = D[a, c] + (D[b, d] if d is not None else 0.0)
                if after < before - 1e-9:
                    order[i:j + 1] = order[i:j + 1][::-1]
                    improved = True
    return pts[order[1:]]


# -- the sequential rule ----------------------------------------------------------------------------

@dataclass
class Decision:
    """One reading the rule chose, and what it knew when it chose it."""

    index: int
    theta_i: float
    theta_r: float
    source: str                          # "seed" or "gain"
    predicted_rrmse: float | None = None  # eps from the readings before this one
    gain: float | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass
class AdaptiveRule:
    """The sequential design: seed, then refit and the largest expected variance reduction per reading."""

    prior: Prior
    budget: int
    target_rrmse: float | None = None
    seed_readings: int = SEED_READINGS
    step_deg: float = 1.0
    seed: np.ndarray | None = None      # the seed pairs; None: the prior's static design
    spacing_deg: float = SPACING_DEG
    decisions: list[Decision] = field(default_factory=list)
    predicted_rrmse: float | None = None
    fit: FitResult | None = None
    glossy_only: bool = True

    def __post_init__(self) -> None:
        if self.budget < self.seed_readings:
            raise InputError(f"adaptive:{self.budget}: the budget must be at least the "
                             f"{self.seed_readings} seed readings")
        self.candidates = candidate_pairs(self.step_deg, glossy_only=self.glossy_only)
        self.keys = orbit_keys(self.candidates)
        if self.seed is None:
            self.seed = static_design(self.prior, self.seed_readings, candidates=self.candidates).pairs()
        self._lin, self._tgt = Linearisation(self.candidates), Linearisation(glossy_targets())

    def describe(self) -> dict:
        """The rule's identity for the journal header and the provenance."""
        return {"rule": RULE, "prior": self.prior.describe(), "budget": self.budget,
                "target_rrmse": self.target_rrmse, "seed": self.seed.tolist(), "candidate_step_deg": self.step_deg,
                "glossy_only": self.glossy_only,
                "min_arm_separation_deg": MIN_ARM_SEPARATION_DEG, "angle_limit_deg": ANGLE_LIMIT_DEG,
                "sigma_g_floor": SIGMA_G_FLOOR, "spacing_deg": self.spacing_deg,
                "hypotheses_log_b": list(HYPOTHESES_LOG_B)}

    def next(self, pairs: np.ndarray, values: np.ndarray) -> Decision | None:
        """The next reading after ``pairs`` [n, 2] gave RGB ``values`` [n, 3], or None to stop.

        Call it once per reading, in order (the refit is warm-started from the previous call's).
        """
        n = len(pairs)
        if n < self.seed_readings:
            ti, tr = self.seed[n]
            return self._record(Decision(n, float(ti), float(tr), "seed"))
        sigma = self.posterior(pairs, values)
        M = self._tgt.target_matrix(self._x)
        self.predicted_rrmse = float(np.sqrt(max(np.trace(sigma @ M), 0.0)))
        if n >= self.budget or (self.target_rrmse is not None and self.predicted_rrmse < self.target_rrmse):
            return None
        free = ~np.isin(self.keys, orbit_keys(pairs))
        g = np.zeros(int(free.sum()))
        for shift in HYPOTHESES_LOG_B:
            x = self._x.copy()
            x[-3] += shift
            S = sigma if shift == 0 else self._covariance(pairs, x)
            Mh = M if shift == 0 else self._tgt.target_matrix(x)
            g += gains(self._lin.information_rows(x)[free] / self._sigma_g, S, Mh) / max(np.trace(S @ Mh), 1e-300)
        if self.spacing_deg > 0:
            c = self.candidates[free]
            d2 = ((c[:, None, :] - pairs[None, :, :]) ** 2).sum(-1).min(1)
            g *= 1.0 - np.exp(-0.5 * d2 / self.spacing_deg ** 2)
        k = int(np.argmax(g))
        ti, tr = self.candidates[free][k]
        return self._record(Decision(n, float(ti), float(tr), "gain", self.predicted_rrmse, float(g[k])))

    def _record(self, d: Decision) -> Decision:
        self.decisions.append(d)
        return d

    def posterior(self, pairs: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Refit (warm start) to the readings and return Sigma (fitter coordinates)."""
        pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
        m = Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=values, name="adaptive")
        self.fit = fit_abc(m, warm_start=self.fit.parameters if self.fit is not None else None)
        self._x = fit_coordinates(self.fit.parameters)
        p = Linearisation(pairs).problem
        resid = np.sqrt(p.weight)[:, None] * (np.log1p(p.nl[:, None] * p.prediction(self._x))
                                              - np.log1p(p.nl[:, None] * np.asarray(values, dtype=np.float64)))
        dof = max(int(np.count_nonzero(p.weight)) * resid.shape[1] - len(self._x), 1)
        self._sigma_g = max(float(np.sqrt(np.sum(resid ** 2) / dof)), SIGMA_G_FLOOR)
        return self._covariance(pairs, self._x)

    def _covariance(self, pairs: np.ndarray, x: np.ndarray) -> np.ndarray:
        rows = Linearisation(pairs).information_rows(x)
        H = np.einsum("ncp,ncq->pq", rows, rows) / self._sigma_g ** 2
        return np.linalg.inv(np.diag(self.prior.precision) + H)

