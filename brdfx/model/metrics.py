"""Error measures of a fitted BRDF against in-plane data: the paper's Eq. 4 cost and Eq. 5 relative RMSE.

* :func:`eq4_cost` — L = 1/N sum (g_mea - g_pred)^2 |sin theta_r|, g = ln(1 + cos theta_i f) (Eq. 4),
  over every sample and channel. Eq. 4 prints sin theta_r; with signed in-plane angles (theta_r < 0 on
  the light's side) that would turn half of the weights negative, so the weight is |sin theta_r| (the
  solid-angle factor of the polar angle). theta_r = 0 gets weight 0, as Eq. 4 says.
* :func:`relative_rmse` — sqrt(mean(((f_pred - f_mea) / f_mea)^2)) (Eq. 5). A relative error is
  undefined where f_mea = 0, so entries with f_mea <= 0 are skipped (and counted by
  :func:`glossy_rrmse_by_incidence`); if nothing is left, that is a BrdfxError.
* :func:`glossy_rrmse_by_incidence` — Eq. 5 in the glossy region (:func:`brdfx.model.plans.glossy_mask`) per
  incident angle, per channel and channel-averaged, as Section 3.3 and Fig. 8 report it.
"""

from __future__ import annotations

import numpy as np

from brdfx.errors import InputError
from brdfx.model.plans import glossy_mask


def eq4_weights(theta_r_deg: np.ndarray) -> np.ndarray:
    """The Eq. 4 sample weight |sin theta_r| for signed in-plane reflected angles in degrees."""
    return np.abs(np.sin(np.radians(np.asarray(theta_r_deg, dtype=np.float64))))


def eq4_cost(theta_i_deg: np.ndarray, theta_r_deg: np.ndarray, pred: np.ndarray, meas: np.ndarray) -> float:
    """Eq. 4 averaged over all N samples and C channels (pred, meas [N, C] or [N] in 1/sr)."""
    pred = np.asarray(pred, dtype=np.float64)
    meas = np.asarray(meas, dtype=np.float64)
    if pred.shape != meas.shape:
        raise InputError(f"Eq. 4 cost: prediction shape {pred.shape} differs from measurement shape {meas.shape}")
    if pred.ndim == 1:
        pred, meas = pred[:, None], meas[:, None]
    cos_i = np.cos(np.radians(np.asarray(theta_i_deg, dtype=np.float64)))[:, None]
    w = eq4_weights(theta_r_deg)[:, None]
    return float(np.mean((np.log1p(cos_i * meas) - np.log1p(cos_i * pred)) ** 2 * w))


def relative_rmse(pred: np.ndarray, meas: np.ndarray) -> float:
    """Eq. 5 over all entries; entries with meas <= 0 are skipped (a relative error needs meas > 0)."""
    pred = np.asarray(pred, dtype=np.float64).reshape(-1)
    meas = np.asarray(meas, dtype=np.float64).reshape(-1)
    if pred.shape != meas.shape:
        raise InputError(f"relative RMSE: {pred.size} predictions for {meas.size} measurements")
    keep = meas > 0
    if not keep.any():
        raise InputError("relative RMSE (Eq. 5): every measurement is zero, the relative error is undefined")
    return float(np.sqrt(np.mean(((pred[keep] - meas[keep]) / meas[keep]) ** 2)))


def glossy_rrmse_by_incidence(theta_i_deg: np.ndarray, theta_r_deg: np.ndarray, pred: np.ndarray,
                              meas: np.ndarray, channels: tuple[str, ...] | None = None) -> dict:
    """Eq. 5 in the glossy region, per incident angle and overall, per channel and channel-averaged.

    Returns ``{"overall", "overall_by_channel", "by_incidence", "by_incidence_by_channel", "n_glossy",
    "n_skipped_zero"}``: ``by_incidence`` maps the incident angle (a string like ``"-30"``) to the
    channel-averaged Eq. 5 over that angle's glossy samples; ``overall`` averages over channels the
    Eq. 5 of all glossy samples pooled. A channel whose glossy measurements are all zero at an angle is
    left out of that angle's average.
    """
    ti = np.asarray(theta_i_deg, dtype=np.float64)
    tr = np.asarray(theta_r_deg, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    meas = np.asarray(meas, dtype=np.float64)
    if pred.ndim == 1:
        pred, meas = pred[:, None], meas[:, None]
    if pred.shape != meas.shape:
        raise InputError(f"relative RMSE: prediction shape {pred.shape} differs from measurement shape {meas.shape}")
    n_ch = meas.shape[1]
    channels = tuple(channels) if channels is not None else tuple(str(c) for c in range(n_ch))
    glossy = glossy_mask(ti, tr)
    if not glossy.any():
        raise InputError("relative RMSE (Eq. 5): no samples in the glossy region (|theta_r - theta_i| <= 7°)")
    p, m = pred[glossy], meas[glossy]
    keep = m > 0
    sq = np.where(keep, (p - m) / np.where(keep, m, 1.0), 0.0) ** 2
    angles, group = np.unique(ti[glossy], return_inverse=True)
    sums = np.stack([np.bincount(group, sq[:, c], len(angles)) for c in range(n_ch)], axis=1)
    counts = np.stack([np.bincount(group, keep[:, c], len(angles)) for c in range(n_ch)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        per = np.sqrt(sums / counts)                                   # [angles, C], NaN where no data
        overall_ch = np.sqrt(sq.sum(0) / keep.sum(0))
    if not np.isfinite(overall_ch).any():
        raise InputError("relative RMSE (Eq. 5): every glossy measurement is zero, the relative error is undefined")
    by_angle, by_angle_ch = {}, {}
    for a, row in zip(angles, per):
        known = row[np.isfinite(row)]
        if known.size:
            by_angle[f"{a:g}"] = float(known.mean())
            by_angle_ch[f"{a:g}"] = {c: (float(v) if np.isfinite(v) else None) for c, v in zip(channels, row)}
    return {
        "overall": float(overall_ch[np.isfinite(overall_ch)].mean()),
        "overall_by_channel": {c: (float(v) if np.isfinite(v) else None) for c, v in zip(channels, overall_ch)},
        "by_incidence": by_angle,
        "by_incidence_by_channel": by_angle_ch,
        "n_glossy": int(glossy.sum()),
        "n_skipped_zero": int(np.sum(~keep)),
    }
