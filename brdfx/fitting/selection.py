"""Choosing a spectral model for Objective B by cross-validation over whole incident angles.

Three models can make a software measurement from a spectral measurement:

* ``paper-mlp`` -- the Section 4.2 network (:func:`brdfx.fitting.mlp.train_mlp`, loss Eq. 6);
* ``spectral-abc`` -- the ABC model with kd, A per band (:func:`brdfx.fitting.abc.fit_abc`, Eq. 4);
* ``hybrid`` -- the spectral ABC times a learned hue correction (:func:`brdfx.fitting.hybrid.fit_hybrid`).

:func:`cross_validate` scores each on the training part of Table 2's split only: the training incident
angles are dealt into ``k`` folds (every k-th angle, so each fold spans the range), each fold's angles
are held out in turn, the model is trained on the rest and scored on them with Eq. 5 per wavelength
over the glossy region (:func:`brdfx.fitting.spectral.spectral_scores`, median over held-out
theta_i x lambda). Table 2's test angles are never seen: they stay for the final, honest score. The
MLP keeps the epoch with the lowest Eq. 6 loss on the held-out fold, as the paper keeps the one with
the lowest test loss, which slightly favours it in the table. The chosen model is the one with the
lowest mean over the folds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from brdfx.errors import InputError
from brdfx.fitting.mlp import TABLE2_TEST_INCIDENT_DEG, Split, TrainingConfig, require_spectral, table2_split
from brdfx.fitting.spectral import MODELS, fit_model, spectral_scores
from brdfx.measurement.core import Measurement

CV_FOLDS = 4


def cv_folds(train_angles: np.ndarray, k: int = CV_FOLDS,
             test_angles: tuple[float, ...] = TABLE2_TEST_INCIDENT_DEG) -> list[np.ndarray]:
    """The held-out incident angles of each fold: every k-th of the sorted training angles.

    Refuses training angles that are test angles (the folds must never touch Table 2's test set)."""
    angles = np.sort(np.asarray(train_angles, dtype=np.float64))
    if np.isin(np.round(angles, 6), np.round(np.asarray(test_angles, dtype=np.float64), 6)).any():
        raise InputError("cross-validation: the training angles include test angles")
    if len(angles) < 2:
        raise InputError(f"cross-validation needs at least 2 training incident angles, not {len(angles)}")
    k = min(k, len(angles))
    return [angles[j::k] for j in range(k)]


@dataclass
class CrossValidation:
    """Per model: the held-out score of each fold, their mean and sd, training seconds; the choice."""

    folds: list[list[float]]
    scores: dict[str, list[float]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)

    @property
    def means(self) -> dict[str, float]:
        return {m: float(np.mean(s)) for m, s in self.scores.items()}

    @property
    def choice(self) -> str:
        means = self.means
        if not means:
            raise InputError("cross-validation: no model could be trained on any fold")
        return min(means, key=means.get)

    def to_dict(self) -> dict:
        return {"rule": f"{len(self.folds)} folds of whole training incident angles (every {len(self.folds)}-th); "
                        "Eq. 5 per wavelength over the glossy region of the held-out angles, median; mean over folds",
                "folds_theta_i_deg": self.folds,
                "models": {m: {"fold_scores": s, "mean": float(np.mean(s)), "sd": float(np.std(s)),
                               "seconds": self.seconds[m]} for m, s in self.scores.items()},
                "errors": self.errors, "choice": self.choice}


def cross_validate(measurement: Measurement, models: tuple[str, ...] = MODELS,
                   config: TrainingConfig = TrainingConfig(), *, k: int = CV_FOLDS,
                   split: Split | None = None, on_fold: Callable[[str, int], None] | None = None) -> CrossValidation:
    """Cross-validate ``models`` over the training incident angles of ``split`` (Table 2 by default)."""
    require_spectral(measurement)
    split = split or table2_split(measurement)
    train = split.train
    folds = cv_folds(split.train_angles, k, tuple(float(a) for a in split.test_angles))
    cv = CrossValidation(folds=[[float(a) for a in f] for f in folds])
    for name in models:
        scores, seconds = [], 0.0
        try:
            for j, held in enumerate(folds):
                inner = table2_split(train, tuple(float(a) for a in held))
                fitted = fit_model(name, inner, config)
                seconds += fitted.seconds
                scores.append(spectral_scores(inner.test, fitted.predict(inner.test))["glossy_median"])
                if on_fold is not None:
                    on_fold(name, j)
        except InputError as exc:
            cv.errors[name] = str(exc)
            continue
        cv.scores[name], cv.seconds[name] = scores, seconds
    return cv
