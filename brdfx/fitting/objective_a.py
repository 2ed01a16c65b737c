"""Objective A with a choice of model: the ABC fit alone, or the hybrid ABC x exp(g), chosen by cross-validation.

* ``abc`` -- Eq. 3 fitted by :func:`brdfx.fitting.abc.fit_abc` with the chosen cost (``appearance``, the
  default, or ``paper``, Eq. 4 exactly).
* ``hybrid`` -- that ABC fit times exp(g): for RGB data one g per channel in (sin theta_h, cos theta_d)
  (:func:`brdfx.fitting.hybrid.fit_rgb_hybrid`); for spectral data the hybrid of issue 13 in (theta_h,
  theta_d, lambda) (:func:`brdfx.fitting.hybrid.fit_hybrid`). g is clamped to the trained feature range,
  so out of the measured (theta_h, theta_d) range (grazing, out of the plane) it holds its edge value.
* ``auto`` -- leave-incident-angles-out cross-validation: the incident angles are dealt into
  :data:`CV_FOLDS` folds (every k-th, so each spans the range); each fold is held out in turn, both models
  are fitted on the rest and scored on it with the appearance cost's residual (the log error with the
  noise floor of :func:`brdfx.fitting.abc.appearance_floor`, mean over samples and channels); the hybrid
  is chosen when its mean over folds is below the ABC's by more than :data:`CV_MARGIN` (relative), else the
  simpler ABC stays (on data the ABC describes exactly both errors are rounding, and g would be noise). With fewer than :data:`MIN_CV_ANGLES` incident angles (DS4 measures one) there is
  nothing to hold out: ``auto`` keeps the ABC (an angle-independent g only rescales kd and A together).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from brdfx.errors import InputError
from brdfx.fitting.abc import (COSTS, DEFAULT_STARTS, FitResult, appearance_floor, fit_abc, prediction_metrics,
                               resolve_plan)
from brdfx.measurement.core import Measurement
from brdfx.model.abc import ABCParameters
from brdfx.model.abc import evaluate as abc_evaluate
from brdfx.model.abc import evaluate_inplane as abc_inplane
from brdfx.model.hybrid import HybridParameters
from brdfx.model.hybrid import evaluate as hybrid_evaluate
from brdfx.model.hybrid import evaluate_inplane as hybrid_inplane

MODELS = ("auto", "abc", "hybrid")
DEFAULT_MODEL = "auto"
DEFAULT_COST = "appearance"
CV_FOLDS = 4
MIN_CV_ANGLES = 3
CV_MARGIN = 0.05
"""The hybrid must lower the ABC's held-out error by more than this fraction to be chosen ..."""
CV_RESOLUTION = 1e-10
"""... and by more than this (a mean square log error: 1e-5 relative), below which both fit exactly."""


@dataclass
class InplaneFit:
    """An Objective A fit: the ABC fit (always made), the hybrid on top of it when chosen, the choice's record
    and the metrics of the chosen model on the fitted samples (Eq. 4, Eq. 5, multi-angle colour)."""

    model: str
    abc: FitResult
    hybrid: object | None  # brdfx.fitting.hybrid.RGBHybridFit | HybridFit
    metrics: dict
    selection: dict
    seconds: float
    cost: str
    provenance: dict = field(default_factory=dict, repr=False)

    @property
    def parameters(self) -> ABCParameters | HybridParameters:
        return self.abc.parameters if self.hybrid is None else self.hybrid.parameters

    @property
    def kind(self) -> str:
        """The artifact kind this fit writes."""
        spectral = self.abc.parameters.wavelengths_nm is not None
        if self.hybrid is None:
            return "spectral-abc" if spectral else "abc"
        return "hybrid" if spectral else "rgb-hybrid"

    def evaluate(self, l: np.ndarray, v: np.ndarray) -> np.ndarray:
        """f [N, C] (1/sr) of an RGB fit at unit directions [N, 3] in the shading frame."""
        if self.hybrid is None:
            return abc_evaluate(self.abc.parameters, l, v)
        return hybrid_evaluate(self.hybrid.parameters, l, v)

    def predict(self, theta_i_deg, theta_r_deg) -> np.ndarray:
        """f [N, C] at signed in-plane angles (degrees), every band of a spectral fit."""
        return _predict(self.abc.parameters if self.hybrid is None else self.hybrid.parameters,
                        np.asarray(theta_i_deg, np.float64).reshape(-1), np.asarray(theta_r_deg, np.float64).reshape(-1))

    def to_artifact(self, path: str | os.PathLike, name: str | None = None, extra_metrics: dict | None = None):
        """Write the chosen model as an artifact folder (validated on write) with its metrics (and
        ``extra_metrics``); returns the loaded artifact."""
        from brdfx.artifact.document import (load_artifact, write_abc_artifact, write_hybrid_artifact,
                                             write_rgb_hybrid_artifact)

        path = Path(path)
        name = name or path.stem
        metrics = {**self.metrics, "model_selection": self.selection, "cost_function": self.cost,
                   **(extra_metrics or {})}
        if self.hybrid is None:
            written = write_abc_artifact(self.abc.parameters, path, name=name, metrics=metrics,
                                         provenance=self.provenance)
        elif self.kind == "hybrid":
            written = write_hybrid_artifact(self.hybrid, path, name=name, metrics=metrics, provenance=self.provenance)
        else:
            written = write_rgb_hybrid_artifact(self.hybrid, path, name=name, metrics=metrics,
                                                provenance=self.provenance)
        return load_artifact(written)


def _predict(params: ABCParameters | HybridParameters, ti: np.ndarray, tr: np.ndarray) -> np.ndarray:
    """f [N, C] of either model at in-plane pairs (a spectral hybrid evaluated at every band)."""
    if isinstance(params, ABCParameters):
        return abc_inplane(params, ti, tr)
    if not params.is_spectral:
        return hybrid_inplane(params, ti, tr)
    wl = params.abc.wavelengths_nm
    return hybrid_inplane(params, np.repeat(ti, len(wl)), np.repeat(tr, len(wl)),
                          np.tile(wl, len(ti))).reshape(len(ti), len(wl))


def _fit_hybrid(data: Measurement, abc: ABCParameters):
    from brdfx.fitting.hybrid import fit_hybrid, fit_rgb_hybrid

    return fit_hybrid(data, abc=abc) if data.is_spectral else fit_rgb_hybrid(data, abc)


def heldout_error(pred: np.ndarray, held: Measurement, floor: float) -> float:
    """The appearance cost's residual on held-out samples: mean of (ln(pred + floor) - ln(f + floor))^2."""
    return float(np.mean((np.log(np.maximum(pred, 0.0) + floor) - np.log(np.maximum(held.values, 0.0) + floor)) ** 2))


def cross_validate(data: Measurement, *, cost: str = DEFAULT_COST, n_starts: int = DEFAULT_STARTS,
                   convention: str = "chitnis2024", k: int = CV_FOLDS) -> dict:
    """Leave-incident-angles-out scores of ``abc`` and ``hybrid`` on ``data`` (see the module docstring)."""
    angles = np.sort(data.incident_angles)
    k = min(k, len(angles))
    floor = appearance_floor(data.values)
    folds = [angles[j::k] for j in range(k)]
    scores: dict[str, list[float]] = {"abc": [], "hybrid": []}
    errors: dict[str, str] = {}
    for held_angles in folds:
        held = np.isin(data.theta_i, held_angles)
        train, test = data.subset(~held), data.subset(held)
        abc = fit_abc(train, cost=cost, n_starts=n_starts, spectral=data.is_spectral, convention=convention).parameters
        scores["abc"].append(heldout_error(_predict(abc, test.theta_i, test.theta_r), test, floor))
        if "hybrid" in errors:
            continue
        try:
            hybrid = _fit_hybrid(train, abc).parameters
        except InputError as exc:
            errors["hybrid"] = str(exc)
            continue
        scores["hybrid"].append(heldout_error(_predict(hybrid, test.theta_i, test.theta_r), test, floor))
    if "hybrid" in errors:
        del scores["hybrid"]
    means = {m: float(np.mean(s)) for m, s in scores.items()}
    return {"rule": f"{k} folds of whole incident angles (every {k}-th); the appearance cost's log residual "
                    "(noise floor) on the held-out angles, mean over samples and channels; mean over folds",
            "folds_theta_i_deg": [[float(a) for a in f] for f in folds],
            "models": {m: {"fold_scores": s, "mean": means[m]} for m, s in scores.items()},
            "errors": errors,
            "choice": "hybrid" if "hybrid" in means and means["hybrid"] + CV_RESOLUTION < (1.0 - CV_MARGIN) * means["abc"]
            else "abc"}


def fit(measurement: Measurement, plan=None, *, model: str = DEFAULT_MODEL, cost: str = DEFAULT_COST,
        spectral: bool = False, convention: str = "chitnis2024", n_starts: int = DEFAULT_STARTS) -> InplaneFit:
    """Fit Objective A's model to ``measurement`` (restricted to ``plan``'s pairs; RGB by Eq. 2 unless
    ``spectral``): ``model`` ``abc``, ``hybrid`` or ``auto`` (cross-validated), with the ABC fitted by
    ``cost`` (``appearance`` or ``paper``, see :mod:`brdfx.fitting.abc`).

    Examples
    --------
    >>> import brdfx
    >>> result = brdfx.fit(brdfx.materials.load("merl/blue-acrylic"), plan="DS1")
    >>> result.model, result.kind
    ('hybrid', 'rgb-hybrid')
    """
    if model not in MODELS:
        raise InputError(f"unknown model {model!r} (known: {', '.join(MODELS)})")
    if cost not in COSTS:
        raise InputError(f"unknown cost {cost!r} (known: {', '.join(COSTS)})")
    started = time.perf_counter()
    abc_fit = fit_abc(measurement, plan, spectral=spectral, n_starts=n_starts, cost=cost, convention=convention)
    full = measurement if spectral else measurement.to_rgb()
    plan_obj = resolve_plan(plan)
    data = plan_obj.select(full) if plan_obj is not None else full
    chosen, selection = model, {"requested": model}
    if model == "auto":
        if len(data.incident_angles) < MIN_CV_ANGLES:
            chosen = "abc"
            selection["rule"] = (f"{len(data.incident_angles)} incident angle(s): fewer than {MIN_CV_ANGLES}, "
                                 "nothing to cross-validate; the ABC is kept")
        else:
            selection.update(cross_validate(data, cost=cost, n_starts=n_starts, convention=convention))
            chosen = selection["choice"]
    selection["choice"] = chosen
    hybrid = _fit_hybrid(data, abc_fit.parameters) if chosen == "hybrid" else None
    params = abc_fit.parameters if hybrid is None else hybrid.parameters
    metrics = prediction_metrics(_predict(params, data.theta_i, data.theta_r), data)
    metrics["plan"] = abc_fit.plan
    metrics["model"] = chosen
    if len(data) < len(full):
        metrics["all_samples"] = prediction_metrics(_predict(params, full.theta_i, full.theta_r), full)
    return InplaneFit(chosen, abc_fit, hybrid, metrics, selection, time.perf_counter() - started, cost,
                      provenance=measurement.provenance)
