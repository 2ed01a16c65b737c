"""Optimal in-plane sampling for the ABC fit: a static design over a prior and a sequential rule.

Linearised model of a reading, for the cost the fit minimises (:data:`brdfx.fitting.abc.COSTS`; the default
``appearance``, as :func:`brdfx.fitting.abc.fit_abc`): at (theta_i, theta_r) each channel gives
g = ln(1 + f / floor) with noise variance sigma^2 / w, w = 1 (``paper``, Eq. 4: g = ln(1 + cos theta_i f),
w = |sin theta_r|; the fitter's Gauss-Newton covariance assumes the same). The floor is the fit's
(:func:`brdfx.fitting.abc.appearance_floor` of the readings): the sequential rule takes it from the
readings so far, a static design from each prior member's own f at the candidates. With J = dg/dx in the
fitter's coordinates x = [kd_c, A_c, log B, log C, log(eta - 1)] (Eq. 3 differentiated,
:meth:`brdfx.fitting.abc._InplaneProblem.model_derivatives`), the posterior covariance after the readings R is

    Sigma = (Lambda_0 + sum_{n in R} w_n J_n^T J_n / sigma^2)^-1,

Lambda_0 the precision of the prior population (diagonal, from its spread). The target is
tr(Sigma M), M = M_glossy + w_colour M_colour (:class:`Target`): M_glossy the mean over DS1's glossy pairs
(|theta_r - theta_i| <= 7°) and the channels of grad ln f grad ln f^T, to first order the mean square
relative error of f where Eq. 5 is scored; M_colour the mean over the five multi-angle geometries
(45° illumination, aspecular -15°, 15°, 25°, 45°, 75°: :mod:`brdfx.model.appearance`) of J_Lab^T G J_Lab,
J_Lab = d Lab/dx of the CIELAB of R = pi f and G the CIEDE2000 metric there (ΔE00^2 = d^T G d to second
order), to first order the mean square ΔE00 the fit is judged by; w_colour = :data:`COLOUR_WEIGHT`.
sqrt(tr(Sigma M_glossy)) is the predicted glossy relative RMSE the rule reports and stops at. A candidate c
(C rows J_c, weight w_c) lowers tr(Sigma M) by (Woodbury)

    gain_c = tr((I + J_c Sigma J_c^T w_c / sigma^2)^-1 J_c Sigma M Sigma J_c^T w_c / sigma^2).

* :func:`static_design`: greedy; each step takes the candidate with the largest mean over the prior's
  members of gain / tr(Sigma M) (the expected relative reduction, so that no one material dominates), at a
  fixed sigma (:data:`DESIGN_SIGMA_G`); then :func:`order_for_travel` orders the pairs.
* :class:`AdaptiveRule`: a seed (a static design of :data:`SEED_READINGS`), then after each reading a
  warm-started refit with the rule's cost (:func:`brdfx.fitting.abc.fit_abc`), sigma^2 = weighted residual
  sum / (m - p) in the cost's g (floored at :data:`SIGMA_G_FLOOR`^2), and the candidate of largest gain,
  summed over three peak-width hypotheses (:data:`HYPOTHESES_LOG_B`) and damped near earlier readings
  (:data:`SPACING_DEG`); it stops at the budget or once the predicted glossy relative RMSE is below the
  target. The rule is deterministic: the same readings give the same choices (a resumed run replays them).

``cost="paper"`` (with its defaults ``colour_weight=0`` and glossy candidates) is the rule before the
appearance cost: Eq. 4's weights and g, the glossy target alone.

Measurements behind the choices (noiseless virtual readings of 20 MERL materials, MERL name number
5k + (k + 2) mod 5, each scored against its Neural-BRDF truth on its dense DS1 data with the default fit,
prior without the material's fold; median glossy Eq. 5 / median multi-angle ΔE00 at 12 readings; DS2 on
the same materials 0.171 / 1.16; ``benchmarks/bench_design.py`` measures the result on 20 other ones):

* **Candidates where the targets are** (``region="targets"``, :func:`candidate_pairs`): the glossy region
  and the pairs within :data:`NEAR_COLOUR_DEG` of a multi-angle geometry (or an image of one). The ABC model
  cannot follow a real material everywhere and the fit spends its misfit where the readings are, so a
  reading far from every target shifts the fit's compromise away from where it is scored: 0.183 / 1.47
  from these candidates, 0.187 / 1.54 from the whole ±60° grid and 0.134 / 7.1 from the glossy region
  alone (no reading then sees the diffuse colour). Under Eq. 4 the glossy region alone was the better
  choice (10 materials, 30 readings: glossy Eq. 5 0.198 against 0.262 from the whole grid).
* **The colour target in ΔE00**: the mean of d ln f d ln f^T at the five geometries instead of M_colour
  gave, over 10-18 readings, 0.186 / 1.79 at its best weight (1; 0.3: 0.184 / 2.05; 3: 0.196 / 1.95)
  against 0.192 / 1.51: a relative error of a dark or of a minor channel moves the colour little.
* **COLOUR_WEIGHT** 0.01 (one ΔE00 counts as a glossy relative error of 0.1): 0.003 gave 0.213 / 1.73,
  0.02 gave 0.210 / 1.43; the glossy target alone (0) 0.167 / 2.05 from the whole grid.
* **DESIGN_SIGMA_G** 0.1 for the appearance cost (the rule's own sigma after 12 readings has a median of
  0.08-0.16 on these materials): 0.05 gave 0.173 / 1.79, 0.2 gave 0.185 / 1.42.
* These medians are noisy: the rule's choices are argmaxes over near-equal gains, each one changing the
  refit, so a change in the last bits of the gains (a 3 x 3 solve replaced by its adjugate) moved the
  median glossy Eq. 5 of ``adaptive:12`` on the benchmark's 20 materials from 0.150 to 0.175 (ΔE00 1.09
  either way): differences below about 10 % between the variants above are not significant.
* Also tried and dropped: a model-discrepancy term in the target (the fit's misfit as a Gaussian process
  in (theta_h, theta_d), so a reading near a target also pulls the fit's compromise there): ΔE00 1.36 at
  12 and 1.08 at 18 readings, but glossy Eq. 5 0.21-0.29; the five geometries forced into the seed: ΔE00
  0.55 at 6 readings, 1.67 at 12 (the glossy readings then pull the compromise away), Eq. 5 0.200.

Result on the 100 MERL materials (``brdfx study acquisition``, median glossy Eq. 5 / ΔE00): ``adaptive:12``
0.166 / 1.16, 30 readings 0.151 / 1.06, against DS2 (169 readings) 0.153 / 1.03 and DS1 (909) 0.133 / 1.07:
a dozen readings come within 10-15 % of DS2 on both, not below it; the Eq. 4 rule's glossy readings,
refitted by the default fit, give half DS2's Eq. 5 but three times its ΔE00 (``benchmarks/bench_design.py``).

Instrument limits (:func:`candidate_pairs`): |theta| <= 60° (:data:`brdfx.model.plans.ANGLE_LIMIT_DEG`),
arms at least :data:`brdfx.acquisition.virtual.optics.MIN_ARM_SEPARATION_DEG` apart (|theta_i + theta_r|),
and for the paper cost theta_r != 0 (Eq. 4 weight 0: that fit learns nothing there; the appearance cost
weighs it like any other, and (45°, 0°) is the 45° aspecular geometry). An isotropic reciprocal BRDF (the
ABC model, MERL) has the same value at (ti, tr), (-ti, -tr), (tr, ti) and (-tr, -ti): candidates have
theta_i >= 0, and a measured pair removes all four images (repeating a deterministic value adds no
information).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

import brdfx.materials
from brdfx.acquisition.run import WHITE_GEOMETRY_DEG
from brdfx.acquisition.virtual.optics import MIN_ARM_SEPARATION_DEG
from brdfx.errors import InputError
from brdfx.fitting.abc import COSTS, FitResult, _InplaneProblem, appearance_floor, fit_abc, fit_coordinates
from brdfx.materials.loew2012 import loew2012_parameters, material_names
from brdfx.measurement.core import Measurement
from brdfx.model.appearance import SRGB_TO_XYZ, ciede2000, multi_angle_geometries, rgb_lab
from brdfx.model.plans import ANGLE_LIMIT_DEG, Plan, builtin_plan, glossy_mask

DEFAULT_COST = "appearance"
"""The fit the designs linearise by default: :func:`brdfx.fitting.abc.fit_abc`'s default cost."""
DESIGN_SIGMA_G = {"appearance": 0.1, "paper": 0.02}
"""Noise (model-mismatch) level in g of a static design, per unit weight, by cost (see the module docstring)."""
SIGMA_G_FLOOR = 1e-3
"""The sequential rule's sigma never drops below this (an exact fit does not make the model certain)."""
COLOUR_WEIGHT = 0.01
"""w_colour of the target M = M_glossy + w_colour M_colour (appearance cost): one ΔE00 at the multi-angle
geometries counts as much as a glossy relative error of sqrt(w_colour) = 0.1 (see the module docstring)."""
SEED_READINGS = 6
"""Readings of the adaptive rule's seed (a static design), before the first refit."""
HYPOTHESES_LOG_B = (0.0, -np.log(10.0), np.log(10.0))
"""The sequential rule scores candidates at the fit and at B / 10 and B x 10 (the peak width is what a
few readings misjudge most), summing each hypothesis's relative gain."""
SPACING_DEG = 3.0
"""The sequential rule multiplies a candidate's gain by 1 - exp(-d^2 / (2 SPACING_DEG^2)), d its distance
(degrees, in theta_i, theta_r) to the nearest reading taken: the linearised gain ignores where the ABC
model misfits the material, and a reading next to an earlier one tells the fit little new about that
(appearance cost, the materials of the module docstring, mean over 10-18 readings of the median glossy
Eq. 5 / ΔE00: 0.192 / 1.51 with it, 0.204 / 1.62 without, 0.195 / 1.63 at 6°; under Eq. 4, 30 readings:
Eq. 5 0.135 with it, 0.150 without)."""
HOME_DEG = WHITE_GEOMETRY_DEG
"""Arm position before the first sample reading: the reference white's geometry."""
RULES = {
    "appearance": "greedy expected reduction of the linearised prediction variance of ln f over DS1's glossy "
                  "pairs plus w_colour x ΔE00^2 at the multi-angle geometries (Woodbury rank-C update, "
                  "appearance-cost weights and g)",
    "paper": "greedy expected reduction of the linearised prediction variance of ln f over DS1's glossy "
             "pairs (Woodbury rank-C update, Eq. 4 weights and g)",
}
RULE = RULES[DEFAULT_COST]
CHANNELS = 3


def _check_cost(cost: str) -> None:
    if cost not in COSTS:
        raise InputError(f"unknown cost {cost!r} (known: {', '.join(COSTS)})")


# -- candidates and symmetry ------------------------------------------------------------------------

REGIONS = ("targets", "glossy", "all")
"""Candidate regions: where the targets are (the default), the glossy region only, every allowed pair."""
NEAR_COLOUR_DEG = 4.0
"""The ``targets`` region holds the pairs within this many degrees (in theta_i and in theta_r) of a
multi-angle geometry or of one of its images, beside the glossy region."""


def candidate_pairs(step_deg: float = 1.0, on: Plan | None = None, *, region: str = "targets",
                    cost: str = DEFAULT_COST) -> np.ndarray:
    """[K, 2] pairs within the instrument's limits (:func:`allowed`) with theta_i >= 0, on a ``step_deg``
    grid or on ``on``'s pairs, in ``region`` (:data:`REGIONS`; see the module docstring): ``targets``, where
    the design's target scores: the glossy region and, for the appearance cost, the neighbourhoods of the
    multi-angle geometries (:data:`NEAR_COLOUR_DEG`); ``glossy``: the glossy region; ``all``: everywhere."""
    if region not in REGIONS:
        raise InputError(f"unknown candidate region {region!r} (known: {', '.join(REGIONS)})")
    if on is not None:
        pairs = on.pairs()
    else:
        axis = np.round(np.arange(-ANGLE_LIMIT_DEG, ANGLE_LIMIT_DEG + 1e-9, step_deg), 6)
        ti, tr = np.meshgrid(axis, axis, indexing="ij")
        pairs = np.stack([ti.ravel(), tr.ravel()], axis=1)
    keep = allowed(pairs, cost) & (pairs[:, 0] >= 0)
    if region != "all":
        near = glossy_mask(pairs[:, 0], pairs[:, 1])
        if region == "targets" and cost == "appearance":
            near |= colour_distance(pairs) <= NEAR_COLOUR_DEG + 1e-9
        keep &= near
    return pairs[keep]


def colour_distance(pairs: np.ndarray) -> np.ndarray:
    """[K]: max(|d theta_i|, |d theta_r|) from each pair to the nearest multi-angle geometry or image of one."""
    pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
    c = colour_targets()
    images = np.concatenate([c, -c, c[:, ::-1], -c[:, ::-1]])
    return np.abs(pairs[:, None, :] - images[None, :, :]).max(axis=2).min(axis=1)


def allowed(pairs: np.ndarray, cost: str = DEFAULT_COST) -> np.ndarray:
    """True where a pair is within ±60° and keeps the arm separation (and, for ``cost="paper"``, has a
    non-zero Eq. 4 weight: theta_r != 0)."""
    _check_cost(cost)
    pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
    ok = (np.all(np.abs(pairs) <= ANGLE_LIMIT_DEG + 1e-9, axis=1)
          & (np.abs(pairs.sum(1)) >= MIN_ARM_SEPARATION_DEG - 1e-9))
    return ok & (pairs[:, 1] != 0) if cost == "paper" else ok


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
    """f, the information rows sqrt(w) dg/dx of a cost and the target rows d ln f/dx at fixed pairs, for any x."""

    def __init__(self, pairs: np.ndarray, channels: int = CHANNELS, cost: str = DEFAULT_COST):
        _check_cost(cost)
        pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
        self.pairs, self.cost = pairs, cost
        self.problem = _InplaneProblem(pairs[:, 0], pairs[:, 1], np.zeros((len(pairs), channels)), "chitnis2024",
                                       cost)

    def prediction(self, x: np.ndarray) -> np.ndarray:
        """f [N, C] of Eq. 3 at the pairs."""
        return self.problem.prediction(x).copy()

    def floor(self, x: np.ndarray) -> float:
        """The appearance cost's floor (:func:`brdfx.fitting.abc.appearance_floor`) of f(x) at the pairs."""
        return appearance_floor(self.problem.prediction(x))

    def information_rows(self, x: np.ndarray, floor: float | None = None) -> np.ndarray:
        """[N, C, P]: sqrt(w) dg/dx, the cost's residual rows without the 1/(N C).

        appearance: w = 1, g = ln(1 + f / floor), so the rows are df/dx / (floor + f), with ``floor`` (None:
        :meth:`floor` at x); paper (Eq. 4): w = |sin theta_r|, g = ln(1 + cos theta_i f).
        """
        p = self.problem
        f = p.prediction(x)
        if self.cost == "paper":
            scale = (np.sqrt(p.weight) * p.nl)[:, None] / (1.0 + p.nl[:, None] * f)
        else:
            fl = appearance_floor(f) if floor is None else float(floor)
            scale = np.sqrt(p.weight)[:, None] / (fl + f)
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

    def lab_rows(self, x: np.ndarray) -> np.ndarray:
        """[N, 3, P]: d Lab/dx of the CIELAB of R = pi f (linear sRGB, D65; :func:`brdfx.model.appearance.rgb_lab`)."""
        f = self.problem.prediction(x)
        return np.einsum("nkc,ncp->nkp", lab_jacobian(f), _dense(self.problem.model_derivatives(x)))

    def colour_matrix(self, x: np.ndarray) -> np.ndarray:
        """M_colour [P, P]: the mean over the pairs of J^T G J, J = d Lab/dx and G the CIEDE2000 metric at f(x)
        (:func:`ciede2000_metric`): to first order the mean square ΔE00 per unit parameter perturbation."""
        J = self.lab_rows(x)
        G = ciede2000_metric(rgb_lab(self.problem.prediction(x)))
        return np.einsum("nkp,nkl,nlq->pq", J, G, J) / J.shape[0]


def lab_jacobian(f_rgb: np.ndarray) -> np.ndarray:
    """[N, 3, 3]: d Lab / d f of :func:`brdfx.model.appearance.rgb_lab` at linear-sRGB BRDF values [N, 3]."""
    white = SRGB_TO_XYZ.sum(axis=1)
    t = (np.pi * np.asarray(f_rgb, dtype=np.float64)) @ SRGB_TO_XYZ.T / white
    eps = (6.0 / 29.0) ** 3
    d = np.where(t > eps, np.cbrt(np.maximum(t, eps)) ** -2 / 3.0, 1.0 / (3.0 * (6.0 / 29.0) ** 2))  # CIELAB's f'(t)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    zero = np.zeros_like(dx)
    dlab_dt = np.stack([np.stack([zero, 116.0 * dy, zero], -1),
                        np.stack([500.0 * dx, -500.0 * dy, zero], -1),
                        np.stack([zero, 200.0 * dy, -200.0 * dz], -1)], axis=1)
    return dlab_dt @ (np.pi * SRGB_TO_XYZ / white[:, None])


_METRIC_STEP = 1e-2


def ciede2000_metric(lab: np.ndarray) -> np.ndarray:
    """[N, 3, 3]: G with ΔE00(lab, lab + d)^2 = d^T G d + O(|d|^3) at CIELAB colours [N, 3] (by central
    differences of :func:`brdfx.model.appearance.ciede2000`, steps of 0.01 in Lab; positive semi-definite)."""
    lab = np.asarray(lab, dtype=np.float64).reshape(-1, 3)
    h = _METRIC_STEP
    E = np.eye(3) * h

    def sq(d):  # ΔE00^2 of lab + d and of lab - d, averaged (removes the cubic term)
        return 0.5 * (ciede2000(lab, lab + d) ** 2 + ciede2000(lab, lab - d) ** 2)
    G = np.empty((len(lab), 3, 3))
    diag = [sq(E[i]) for i in range(3)]
    for i in range(3):
        G[:, i, i] = diag[i] / h ** 2
        for j in range(i + 1, 3):
            G[:, i, j] = G[:, j, i] = (sq(E[i] + E[j]) - diag[i] - diag[j]) / (2 * h ** 2)
    w, V = np.linalg.eigh(G)
    return np.einsum("nij,nj,nkj->nik", V, np.maximum(w, 0.0), V)


def glossy_targets() -> np.ndarray:
    """DS1's glossy pairs: where Eq. 5 scores the fit, and where the designs aim."""
    ds1 = builtin_plan("DS1")
    return ds1.pairs()[glossy_mask(ds1.theta_i, ds1.theta_r)]


def colour_targets() -> np.ndarray:
    """[5, 2]: the multi-angle geometries (45° illumination, aspecular -15°..75°; :mod:`brdfx.model.appearance`)."""
    return np.stack(multi_angle_geometries(), axis=1)


class Target:
    """The design's target M = M_glossy + w_colour M_colour (w_colour = ``colour_weight``; 0: the glossy target alone,
    the paper's).

    M_glossy: :meth:`Linearisation.target_matrix` over DS1's glossy pairs (Eq. 5 to first order);
    M_colour: :meth:`Linearisation.colour_matrix` at the multi-angle geometries (ΔE00^2 to first order).
    """

    def __init__(self, colour_weight: float = COLOUR_WEIGHT, channels: int = CHANNELS):
        self.colour_weight = float(colour_weight)
        # the target rows do not depend on the cost (it sets the information rows only)
        self._glossy = Linearisation(glossy_targets(), channels, "paper")
        self._colour = Linearisation(colour_targets(), channels, "paper") if self.colour_weight > 0 else None

    def glossy(self, x: np.ndarray) -> np.ndarray:
        """M_glossy [P, P] at x."""
        return self._glossy.target_matrix(x)

    def colour(self, x: np.ndarray) -> np.ndarray:
        """M_colour [P, P] at x (needs ``colour_weight`` > 0)."""
        return self._colour.colour_matrix(x)

    def matrix(self, x: np.ndarray) -> np.ndarray:
        """M [P, P] at x."""
        M = self.glossy(x)
        return M + self.colour_weight * self.colour(x) if self._colour is not None else M


def gains(rows: np.ndarray, sigma: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[K]: the reduction of tr(Sigma M) by each candidate's reading (rows [K, C, P] already / sigma)."""
    P1 = rows @ sigma
    S = P1 @ rows.transpose(0, 2, 1)
    S += np.eye(rows.shape[1])
    Q = P1 @ target @ P1.transpose(0, 2, 1)
    if rows.shape[1] == 3:   # tr(S^-1 Q) by the adjugate (S, Q symmetric): a batched 3 x 3 solve costs more
        a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
        e, f, i = S[:, 1, 1], S[:, 1, 2], S[:, 2, 2]
        A, B, C = e * i - f * f, c * f - b * i, b * f - c * e
        E, F, I = a * i - c * c, b * c - a * f, a * e - b * b
        det = a * A + b * B + c * C
        tr = (A * Q[:, 0, 0] + E * Q[:, 1, 1] + I * Q[:, 2, 2]
              + 2.0 * (B * Q[:, 0, 1] + C * Q[:, 0, 2] + F * Q[:, 1, 2]))
        return tr / det
    return np.einsum("kii->k", np.linalg.solve(S, Q))


def add_reading(sigma: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Sigma after one reading with rows [C, P] (already / sigma): the Woodbury update."""
    P1 = rows @ sigma
    S = P1 @ rows.T + np.eye(rows.shape[0])
    return sigma - P1.T @ np.linalg.solve(S, P1)


def residual_sigma(pairs: np.ndarray, values: np.ndarray, x: np.ndarray, cost: str = DEFAULT_COST) -> float:
    """sqrt(weighted residual sum / (m - p)) of the fit x to the readings in the cost's g (floored at
    :data:`SIGMA_G_FLOOR`)."""
    pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
    values = np.asarray(values, dtype=np.float64)
    p = _InplaneProblem(pairs[:, 0], pairs[:, 1], values, "chitnis2024", cost)
    r = p.residuals(x)[:p.n * p.nc] * np.sqrt(p.n * p.nc)      # sqrt(w) (g_pred - g_mea)
    dof = max(p.n_effective_residuals - len(x), 1)
    return max(float(np.sqrt(np.sum(r ** 2) / dof)), SIGMA_G_FLOOR)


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

def static_design(prior: Prior, n: int, *, candidates: np.ndarray | None = None, sigma_g: float | None = None,
                  name: str | None = None, cost: str = DEFAULT_COST, colour_weight: float | None = None) -> Plan:
    """A greedy ``n``-reading design minimising the prior's expected relative prediction variance of the
    target, ordered for least arm travel (see the module docstring)."""
    pairs = order_for_travel(greedy_design(prior, n, candidates=candidates, sigma_g=sigma_g, cost=cost,
                                           colour_weight=colour_weight))
    return Plan(name or f"design-{n}", pairs[:, 0], pairs[:, 1],
                f"static design, {n} readings, prior {prior.name} ({len(prior.members)} member"
                f"{'s' if len(prior.members) != 1 else ''}): {RULES[cost]}")


def _colour_weight(cost: str, colour_weight: float | None) -> float:
    return (COLOUR_WEIGHT if cost == "appearance" else 0.0) if colour_weight is None else float(colour_weight)


def greedy_design(prior: Prior, n: int, *, candidates: np.ndarray | None = None, sigma_g: float | None = None,
                  cost: str = DEFAULT_COST, colour_weight: float | None = None) -> np.ndarray:
    """[n, 2] pairs in the greedy order (every prefix is the greedy design of its size).

    ``cost``: the fit linearised (appearance: each member's floor from its own f at the candidates);
    ``sigma_g``: default :data:`DESIGN_SIGMA_G` of the cost; ``colour_weight``: w_colour of :class:`Target`
    (default :data:`COLOUR_WEIGHT` for the appearance cost, 0 for the paper's).
    """
    if n < 1:
        raise InputError(f"a design needs a budget of at least 1 reading, not {n}")
    _check_cost(cost)
    sigma_g = DESIGN_SIGMA_G[cost] if sigma_g is None else sigma_g
    cands = candidate_pairs(cost=cost) if candidates is None else np.asarray(candidates, dtype=np.float64)
    keys = orbit_keys(cands)
    if len(np.unique(keys)) < n:
        raise InputError(f"the candidate pairs allow only {len(np.unique(keys))} distinct readings, not {n}")
    lin, tgt = Linearisation(cands, cost=cost), Target(_colour_weight(cost, colour_weight))
    rows = [lin.information_rows(x) / sigma_g for x in prior.x]
    targets = [tgt.matrix(x) for x in prior.x]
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
    region: str = "targets"             # the candidates' region (candidate_pairs)
    cost: str = DEFAULT_COST
    colour_weight: float | None = None   # None: COLOUR_WEIGHT for the appearance cost, 0 for the paper's

    def __post_init__(self) -> None:
        if self.budget < self.seed_readings:
            raise InputError(f"adaptive:{self.budget}: the budget must be at least the "
                             f"{self.seed_readings} seed readings")
        _check_cost(self.cost)
        self.colour_weight = _colour_weight(self.cost, self.colour_weight)
        self.candidates = candidate_pairs(self.step_deg, region=self.region, cost=self.cost)
        self.keys = orbit_keys(self.candidates)
        if self.seed is None:
            self.seed = static_design(self.prior, self.seed_readings, candidates=self.candidates, cost=self.cost,
                                      colour_weight=self.colour_weight).pairs()
        self._lin, self._tgt = Linearisation(self.candidates, cost=self.cost), Target(self.colour_weight)
        self._floor: float | None = None

    def describe(self) -> dict:
        """The rule's identity for the journal header and the provenance."""
        return {"rule": RULES[self.cost], "cost": self.cost, "colour_weight": self.colour_weight,
                "prior": self.prior.describe(), "budget": self.budget,
                "target_rrmse": self.target_rrmse, "seed": self.seed.tolist(), "candidate_step_deg": self.step_deg,
                "candidate_region": self.region, "near_colour_deg": NEAR_COLOUR_DEG,
                "min_arm_separation_deg": MIN_ARM_SEPARATION_DEG, "angle_limit_deg": ANGLE_LIMIT_DEG,
                "sigma_g_floor": SIGMA_G_FLOOR, "spacing_deg": self.spacing_deg,
                "hypotheses_log_b": list(HYPOTHESES_LOG_B)}

    def next(self, pairs: np.ndarray, values: np.ndarray) -> Decision | None:
        """The next reading after ``pairs`` [n, 2] gave RGB ``values`` [n, 3], or None to stop.

        Call it once per reading, in order (the refit is warm-started from the previous call's).
        ``predicted_rrmse`` is the glossy part, sqrt(tr(Sigma M_glossy)): the predicted glossy Eq. 5 that
        ``target_rrmse`` stops at; the gains use the whole target.
        """
        n = len(pairs)
        if n < self.seed_readings:
            ti, tr = self.seed[n]
            return self._record(Decision(n, float(ti), float(tr), "seed"))
        sigma = self.posterior(pairs, values)
        self.predicted_rrmse = float(np.sqrt(max(np.trace(sigma @ self._tgt.glossy(self._x)), 0.0)))
        if n >= self.budget or (self.target_rrmse is not None and self.predicted_rrmse < self.target_rrmse):
            return None
        free = ~np.isin(self.keys, orbit_keys(pairs))
        g = np.zeros(int(free.sum()))
        for shift in HYPOTHESES_LOG_B:
            x = self._x.copy()
            x[-3] += shift
            S = sigma if shift == 0 else self._covariance(pairs, x)
            M = self._tgt.matrix(x)
            rows = self._lin.information_rows(x, self._floor)[free] / self._sigma_g
            g += gains(rows, S, M) / max(np.trace(S @ M), 1e-300)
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
        """Refit (warm start, the rule's cost) to the readings and return Sigma (fitter coordinates)."""
        pairs = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
        values = np.asarray(values, dtype=np.float64)
        m = Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=values, name="adaptive")
        self.fit = fit_abc(m, warm_start=self.fit.parameters if self.fit is not None else None, cost=self.cost)
        self._x = fit_coordinates(self.fit.parameters)
        self._floor = appearance_floor(values) if self.cost == "appearance" else None   # the refit's floor
        self._sigma_g = residual_sigma(pairs, values, self._x, self.cost)
        return self._covariance(pairs, self._x)

    def _covariance(self, pairs: np.ndarray, x: np.ndarray) -> np.ndarray:
        rows = Linearisation(pairs, cost=self.cost).information_rows(x, self._floor)
        H = np.einsum("ncp,ncq->pq", rows, rows) / self._sigma_g ** 2
        return np.linalg.inv(np.diag(self.prior.precision) + H)
