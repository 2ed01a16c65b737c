"""Scoring spectral models on held-out incident angles, the MLP against the spectral ABC, and reduced data.

* :func:`spectral_scores` — Eq. 5 per wavelength on a held-out measurement, as Section 4.3.2 reports it:
  for each test incident angle and wavelength, one relative RMSE over the reflected angles of the glossy
  region (:func:`brdfx.model.plans.glossy_mask`; DS1 samples it at 1° steps); Fig. 11's boxes are these values
  per wavelength, one point per incident angle. Also Eq. 5 over every reflected angle, per wavelength.
* :func:`compare_spectral_models` — trains the Section 4.2 MLP and fits the spectral ABC (kd_lambda and
  A_lambda per band, B, C, eta shared; :func:`brdfx.fitting.abc.fit_abc` with ``spectral=True``) on the
  same training incident angles (Table 2) and scores both on the test angles.
* :func:`fit_model` — any of :data:`MODELS` (the paper's MLP, the spectral ABC, the hybrid of
  :mod:`brdfx.fitting.hybrid`) trained on a split, with a common ``predict``.
* :func:`reduced_data_study` — the same two models (and the hybrid) trained on fewer incident angles (every 10°, 15°,
  30° among Table 2's training angles) and on the training pairs of the DS2-DS4 plans, always scored on
  Table 2's test angles: test error against the number of measured angle pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from brdfx.errors import BrdfxError, InputError
from brdfx.measurement.core import Measurement
from brdfx.model.metrics import glossy_rrmse_by_incidence, relative_rmse
from brdfx.fitting.mlp import Split, MLPResult, TrainingConfig, require_spectral, table2_split, train_mlp
from brdfx.fitting.abc import fit_abc
from brdfx.model.abc import evaluate_inplane
from brdfx.measurement.plan_file import get_plan

MODEL_NAMES = ("mlp", "spectral-abc")
"""The models of the paper's comparison; :func:`reduced_data_study` also takes ``hybrid``."""
MODELS = ("paper-mlp", "spectral-abc", "hybrid")
"""The spectral models :func:`fit_model` trains (``brdfx train --model``)."""
_MODEL_ALIASES = {"mlp": "paper-mlp"}
"""Names of the paper's comparison -> :data:`MODELS`."""


def spectral_scores(test: Measurement, pred: np.ndarray) -> dict:
    """Eq. 5 of ``pred`` [N, C] against the spectral ``test`` measurement, per wavelength.

    Returns ``glossy_overall`` (Eq. 5 over every glossy sample, averaged over wavelengths),
    ``glossy_median`` (median over all (incident angle, wavelength) points, Fig. 11's data),
    ``glossy_by_wavelength`` (per wavelength: median, quartiles, min, max over incident angles),
    ``glossy_matrix`` (theta_i x wavelength values), ``all_overall`` and ``all_by_wavelength`` (Eq. 5
    over every reflected angle).
    """
    require_spectral(test)
    pred = np.asarray(pred, dtype=np.float64)
    if pred.shape != test.values.shape:
        raise InputError(f"prediction shape {pred.shape} differs from the test data's {test.values.shape}")
    rr = glossy_rrmse_by_incidence(test.theta_i, test.theta_r, pred, test.values, test.channels)
    angles = sorted(rr["by_incidence_by_channel"], key=float)
    matrix = np.array([[np.nan if rr["by_incidence_by_channel"][a][c] is None else rr["by_incidence_by_channel"][a][c]
                        for c in test.channels] for a in angles])
    by_wavelength = {}
    for k, w in enumerate(test.wavelengths_nm):
        col = matrix[:, k][np.isfinite(matrix[:, k])]
        if col.size:
            q1, med, q3 = np.percentile(col, [25, 50, 75])
            by_wavelength[f"{w:g}"] = {"median": float(med), "q1": float(q1), "q3": float(q3),
                                      "min": float(col.min()), "max": float(col.max())}
    all_by_wavelength = {f"{w:g}": relative_rmse(pred[:, k], test.values[:, k])
                         for k, w in enumerate(test.wavelengths_nm) if np.any(test.values[:, k] > 0)}
    return {
        "glossy_overall": rr["overall"],
        "glossy_median": float(np.nanmedian(matrix)),
        "glossy_by_wavelength": by_wavelength,
        "glossy_matrix": {"theta_i_deg": [float(a) for a in angles],
                          "wavelengths_nm": [float(w) for w in test.wavelengths_nm],
                          "values": [[None if not np.isfinite(v) else float(v) for v in row] for row in matrix]},
        "all_overall": float(np.mean(list(all_by_wavelength.values()))),
        "all_by_wavelength": all_by_wavelength,
        "n_test_pairs": len(test),
        "n_glossy_pairs": rr["n_glossy"],
    }


def score_summary(scores: dict) -> dict:
    """The headline numbers of :func:`spectral_scores` (for an artifact's ``metrics``)."""
    return {"test_glossy_rrmse_median": scores["glossy_median"], "test_glossy_rrmse": scores["glossy_overall"],
            "test_rrmse_all_theta_r": scores["all_overall"],
            "test_glossy_rrmse_median_by_wavelength": {w: b["median"] for w, b in scores["glossy_by_wavelength"].items()},
            "test_incident_angles_deg": scores["glossy_matrix"]["theta_i_deg"]}


@dataclass
class Comparison:
    """The MLP and the spectral ABC trained on one split and scored on its test angles."""

    measurement: str
    split: Split
    mlp: MLPResult
    abc: object  # brdfx.fitting.abc.FitResult
    scores: dict


def fit_spectral_abc(train: Measurement):
    """The spectral ABC fitted by Eq. 4 to ``train`` (kd, A per band; B, C, eta shared): the paper's
    comparison (Fig. 11), so the paper's cost."""
    return fit_abc(train, spectral=True, cost="paper")


def compare_spectral_models(measurement: Measurement, config: TrainingConfig = TrainingConfig(), *,
                            split: Split | None = None,
                            on_epoch: Callable[[dict], None] | None = None) -> Comparison:
    """Train the MLP and fit the spectral ABC on ``split.train`` (Table 2 by default), score both on
    ``split.test`` with :func:`spectral_scores`."""
    require_spectral(measurement)
    split = split or table2_split(measurement)
    trained = train_mlp(measurement, config, split=split, on_epoch=on_epoch)
    abc = fit_spectral_abc(split.train)
    test = split.test
    scores = {"mlp": spectral_scores(test, trained.predict_measurement(test)),
              "spectral-abc": spectral_scores(test, evaluate_inplane(abc.parameters, test.theta_i, test.theta_r))}
    return Comparison(measurement.name, split, trained, abc, scores)


@dataclass
class FittedModel:
    """One trained spectral model: its name (one of :data:`MODELS`), the fitted object, the training time."""

    name: str
    model: object  # brdfx.fitting.mlp.MLPResult | brdfx.fitting.abc.FitResult | brdfx.fitting.hybrid.HybridFit
    seconds: float

    def predict(self, measurement: Measurement) -> np.ndarray:
        """f [N, C] on a spectral measurement's pairs and wavelengths."""
        if self.name == "paper-mlp":
            return self.model.predict_measurement(measurement)
        if self.name == "spectral-abc":
            from brdfx.model.abc import evaluate_inplane

            return evaluate_inplane(self.model.parameters, measurement.theta_i, measurement.theta_r)
        from brdfx.fitting.hybrid import predict_measurement

        return predict_measurement(self.model.parameters, measurement)


def fit_model(name: str, split: Split, config: TrainingConfig = TrainingConfig(), *,
              on_epoch: Callable[[dict], None] | None = None) -> FittedModel:
    """Train model ``name`` on ``split.train`` (the MLP also picks its epoch on ``split.test``, as the paper)."""
    import time

    started = time.perf_counter()
    if name == "paper-mlp":
        model = train_mlp(split.train, config, split=split, on_epoch=on_epoch)
    elif name == "spectral-abc":
        model = fit_spectral_abc(split.train)
    elif name == "hybrid":
        from brdfx.fitting.hybrid import fit_hybrid

        model = fit_hybrid(split.train, gamma=config.gamma, gamma_unit=config.gamma_unit)
    else:
        raise InputError(f"unknown spectral model {name!r} (known: {', '.join(MODELS)})")
    return FittedModel(name, model, time.perf_counter() - started)


def _every(step_deg: float) -> Callable[[Measurement], np.ndarray]:
    return lambda m: np.isclose(np.mod(m.theta_i, step_deg), 0.0) | np.isclose(np.mod(m.theta_i, step_deg), step_deg)


def _on_plan(plan_name: str) -> Callable[[Measurement], np.ndarray]:
    def mask(m: Measurement) -> np.ndarray:
        plan = get_plan(plan_name)
        wanted = set(zip(np.round(plan.theta_i, 6).tolist(), np.round(plan.theta_r, 6).tolist()))
        return np.array([(a, b) in wanted for a, b in
                         zip(np.round(m.theta_i, 6).tolist(), np.round(m.theta_r, 6).tolist())])
    return mask


REDUCED_SUBSETS: dict[str, Callable[[Measurement], np.ndarray]] = {
    "all training angles (Table 2)": lambda m: np.ones(len(m), dtype=bool),
    "theta_i every 10°": _every(10.0),
    "theta_i every 15°": _every(15.0),
    "theta_i every 30°": _every(30.0),
    "DS2 pairs": _on_plan("DS2"),
    "DS3 pairs": _on_plan("DS3"),
    "DS4 pairs": _on_plan("DS4"),
}
"""Training subsets of Table 2's training part: label -> mask over its samples."""


def reduced_data_study(measurement: Measurement, config: TrainingConfig = TrainingConfig(), *,
                       subsets: dict[str, Callable[[Measurement], np.ndarray]] | None = None,
                       models: tuple[str, ...] = MODEL_NAMES,
                       on_row: Callable[[dict], None] | None = None) -> list[dict]:
    """Test error (Table 2 test angles) against the amount of training data, for each model.

    One row per subset: ``subset``, ``n_pairs``, ``n_incident``, ``n_samples`` (pairs x wavelengths) and,
    per model, ``glossy_median`` / ``glossy_overall`` / ``all_overall`` (see :func:`spectral_scores`) or
    ``error`` when the model cannot be trained on that subset (too few samples).
    """
    require_spectral(measurement)
    split = table2_split(measurement)
    test = split.test
    rows = []
    for label, select in (subsets or REDUCED_SUBSETS).items():
        keep = select(split.train)
        row: dict = {"subset": label, "n_pairs": int(keep.sum())}
        if not keep.any():
            row.update({"n_incident": 0, "n_samples": 0,
                        **{m: {"error": "the subset keeps no training samples"} for m in models}})
            rows.append(row)
            continue
        train = split.train.subset(keep)
        row.update({"n_incident": len(train.incident_angles), "n_samples": int(train.values.size),
                    "train_incident_angles_deg": [float(a) for a in train.incident_angles]})
        sub_split = Split(train=train, test=test)
        for model in models:
            try:
                s = spectral_scores(test, fit_model(_MODEL_ALIASES.get(model, model), sub_split, config).predict(test))
                row[model] = {k: s[k] for k in ("glossy_median", "glossy_overall", "all_overall")}
            except BrdfxError as exc:
                row[model] = {"error": str(exc)}
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows
