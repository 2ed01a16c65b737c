"""PNG figures of spectral models, in the style of the paper's Figs. 10 and 11 (matplotlib, Agg backend).

* :func:`plot_curves` (Fig. 10) — measured and predicted BRDF against theta_r at one incident angle for
  seven wavelengths; the prediction is drawn at 1° steps, the measurement as points.
* :func:`plot_rrmse_boxes` (Fig. 11) — one box per wavelength of the Eq. 5 relative RMSE on the test
  incident angles (each point an incident angle), with the mean measured glossy BRDF as a line on a
  second axis.
* :func:`plot_model_comparison` — the median per wavelength of both models' glossy Eq. 5 boxes.
* :func:`plot_training` — Eq. 6 training and test loss per epoch, with the kept epoch marked.
* :func:`plot_reduced_study` — test error against the number of training angle pairs.
* :func:`fit_figure` — an Objective A fit: measured points and fitted curves at a few incident angles,
  and the multi-angle colour swatches (measured above, fit below, ΔE00 under each).

Each function writes one PNG atomically and returns its path.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Callable

import numpy as np

from brdfx.fileio import atomic_write_bytes
from brdfx.measurement.core import Measurement
from brdfx.model.plans import glossy_mask

FIG10_WAVELENGTHS_NM = (400.0, 450.0, 500.0, 550.0, 600.0, 650.0, 700.0)
MODEL_COLOURS = {"mlp": "tab:blue", "spectral-abc": "tab:orange", "hybrid": "tab:green"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def plot_curves(measurement: Measurement, predict: Callable[[np.ndarray, np.ndarray], np.ndarray],
                theta_i_deg: float, path: str | Path, *, title: str,
                wavelengths_nm: tuple[float, ...] = FIG10_WAVELENGTHS_NM) -> Path:
    """Fig. 10: measured points and predicted curves (``predict(ti, tr) -> [N, C]`` at the measurement's
    wavelengths) at ``theta_i_deg`` for the given wavelengths (those present in the measurement)."""
    plt = _pyplot()
    rows = np.isclose(measurement.theta_i, theta_i_deg)
    tr_meas = measurement.theta_r[rows]
    lo, hi = float(measurement.theta_r.min()), float(measurement.theta_r.max())
    tr_fine = np.arange(np.ceil(lo), np.floor(hi) + 0.5, 1.0)
    pred = predict(np.full(len(tr_fine), theta_i_deg), tr_fine)
    fig, ax = plt.subplots(figsize=(9.0, 4.5))
    cmap = plt.get_cmap("turbo")
    for w in wavelengths_nm:
        k = np.flatnonzero(np.isclose(measurement.wavelengths_nm, w))
        if not k.size:
            continue
        colour = cmap((w - 380.0) / 340.0)
        ax.plot(tr_fine, pred[:, k[0]], "-", color=colour, lw=1.5, label=f"{w:g} nm predicted")
        ax.plot(tr_meas, measurement.values[rows, k[0]], "o", color=colour, ms=3, mfc="none", label=f"{w:g} nm measured")
    ax.axvline(theta_i_deg, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("θr (°)   (mirror direction θr = θi)")
    ax.set_ylabel("BRDF (1/sr)")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_rrmse_boxes(scores: dict, test: Measurement, path: str | Path, *, title: str) -> Path:
    """Fig. 11: per wavelength, a box of Eq. 5 over the test incident angles, and the mean measured
    glossy BRDF (second axis)."""
    plt = _pyplot()
    gm = scores["glossy_matrix"]
    matrix = np.array([[np.nan if v is None else v for v in row] for row in gm["values"]], dtype=float)
    waves = np.asarray(gm["wavelengths_nm"])
    fig, ax = plt.subplots(figsize=(10, 4.5))
    data = [col[np.isfinite(col)] for col in matrix.T]
    ax.boxplot(data, positions=np.arange(len(waves)), widths=0.6, showfliers=True,
               medianprops={"color": "tab:orange"})
    ax.set_xticks(np.arange(len(waves)), [f"{w:g}" for w in waves], rotation=90, fontsize=7)
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("relative RMSE (Eq. 5), glossy region")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    glossy = glossy_mask(test.theta_i, test.theta_r)
    ax2 = ax.twinx()
    ax2.plot(np.arange(len(waves)), test.values[glossy].mean(axis=0), "-", color="tab:green", lw=1.2)
    ax2.set_ylabel("mean measured glossy BRDF (1/sr)", color="tab:green")
    return _save(fig, path)


def plot_model_comparison(scores_by_model: dict[str, dict], path: str | Path, *, title: str) -> Path:
    """Median (line) and interquartile range (band) of glossy Eq. 5 per wavelength, one per model,
    and Eq. 5 over every reflected angle (dashed)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for model, s in scores_by_model.items():
        waves = np.array([float(w) for w in s["glossy_by_wavelength"]])
        stats = list(s["glossy_by_wavelength"].values())
        colour = MODEL_COLOURS.get(model)
        ax.plot(waves, [b["median"] for b in stats], "-", color=colour,
                label=f"{model}: glossy, median over θi (overall {s['glossy_overall']:.3f})")
        ax.fill_between(waves, [b["q1"] for b in stats], [b["q3"] for b in stats], color=colour, alpha=0.2)
        aw = np.array([float(w) for w in s["all_by_wavelength"]])
        ax.plot(aw, list(s["all_by_wavelength"].values()), "--", color=colour,
                label=f"{model}: all θr (overall {s['all_overall']:.3f})")
    ax.set_yscale("log")
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("relative RMSE (Eq. 5) on test θi")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def plot_training(history: list[dict], best_epoch: int, path: str | Path, *, title: str) -> Path:
    """Eq. 6 loss per epoch on the training and test incident angles."""
    plt = _pyplot()
    epochs = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.semilogy(epochs, [h["train_loss"] for h in history], "-o", ms=3, label="train (Eq. 6)")
    ax.semilogy(epochs, [h["test_loss"] for h in history], "-o", ms=3, label="test (Eq. 6)")
    ax.axvline(best_epoch, color="0.5", ls=":", label=f"kept: epoch {best_epoch}")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def plot_reduced_study(rows_by_material: dict[str, list[dict]], path: str | Path, *,
                       metric: str = "glossy_median") -> Path:
    """Test error against the number of training angle pairs, one panel per material."""
    plt = _pyplot()
    n = len(rows_by_material)
    fig, axes = plt.subplots(1, n, figsize=(6.0 * n, 4.2), squeeze=False)
    for ax, (material, rows) in zip(axes[0], rows_by_material.items()):
        for model, colour in MODEL_COLOURS.items():
            pts = [(r["n_pairs"], r[model][metric], r["subset"]) for r in rows
                   if model in r and metric in r[model]]
            if not pts:
                continue
            pts.sort()
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=colour, label=model)
            for x, y, label in pts:
                ax.annotate(label.replace(" (Table 2)", ""), (x, y), fontsize=6, xytext=(3, 3),
                            textcoords="offset points", color=colour)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("training angle pairs (each with 31 wavelengths)")
        ax.set_ylabel(f"test relative RMSE (Eq. 5, {metric.replace('_', ' ')})")
        ax.set_title(f"{material}: error on Table 2's test angles")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    return _save(fig, path)


def swatch_panel(ax, appearance: dict, labels: tuple[str, str] = ("measured", "fit"), compact: bool = False) -> None:
    """The multi-angle colours of an appearance record (:func:`brdfx.model.appearance.multi_angle_comparison`)
    as two rows of swatches, one column per aspecular angle, the ΔE00 under each column (``compact``: the
    ΔE00 alone under each, the angles in the axis label)."""
    from brdfx.model.appearance import display_srgb

    geoms = appearance["geometries"]
    colours = display_srgb(np.array([[g["lab_reference"] for g in geoms], [g["lab_fit"] for g in geoms]]),
                           separate_axis=1)
    ax.imshow(colours, aspect="equal", interpolation="nearest")
    if compact:
        ax.set_xticks(range(len(geoms)), [f"{g['delta_e00']:.1f}" for g in geoms], fontsize=7)
        ax.set_xlabel("ΔE00 at 45as " + ", ".join(f"{g['aspecular_deg']:+.0f}" for g in geoms), fontsize=7)
    else:
        ax.set_xticks(range(len(geoms)), [f"45as{g['aspecular_deg']:+.0f}\nΔE00 {g['delta_e00']:.2f}" for g in geoms],
                      fontsize=7)
    ax.set_yticks([0, 1], list(labels), fontsize=8)
    ax.tick_params(length=0)
    for side in ax.spines.values():
        side.set_visible(False)


def fit_figure(fit, measurement: Measurement, path: str | Path, incident_deg: tuple[float, ...] = (0.0, 30.0, 45.0, 60.0)) -> Path:
    """An Objective A fit (:class:`brdfx.fitting.objective_a.InplaneFit`) on its data: measured points and
    fitted curves f(theta_r) (log scale, every channel of RGB data) at the incident angles present, and the
    multi-angle swatches when the data have the geometries."""
    plt = _pyplot()
    appearance = fit.metrics.get("appearance")
    angles = [a for a in incident_deg if np.isclose(measurement.theta_i, a).any()] or [float(measurement.theta_i[0])]
    fig = plt.figure(figsize=(11.0, 5.6 if appearance else 3.8))
    grid = fig.add_gridspec(2 if appearance else 1, len(angles), height_ratios=[3, 1.4] if appearance else [1],
                            hspace=0.45)
    rgb = not measurement.is_spectral
    shown = range(3) if rgb else np.linspace(0, measurement.values.shape[1] - 1, 4).astype(int)
    colours = ({0: "tab:red", 1: "tab:green", 2: "tab:blue"} if rgb else
               {c: plt.get_cmap("turbo")(k / 3) for k, c in enumerate(shown)})
    for k, a in enumerate(angles):
        ax = fig.add_subplot(grid[0, k])
        rows = np.isclose(measurement.theta_i, a)
        fine = np.arange(-60.0, 60.25, 0.25)
        pred = fit.predict(np.full(len(fine), a), fine)
        for c in shown:
            ax.semilogy(fine, np.maximum(pred[:, c], 1e-6), color=colours[c], lw=1.2,
                        label=None if rgb else measurement.channels[c])
            ax.semilogy(measurement.theta_r[rows], np.maximum(measurement.values[rows, c], 1e-6), ".",
                        color=colours[c], ms=3)
        if not rgb and k == 0:
            ax.legend(fontsize=7)
        ax.set_title(f"θi = {a:g}°", fontsize=9)
        ax.set_xlabel("θr (°)", fontsize=8)
        if k == 0:
            ax.set_ylabel("f (1/sr): points measured, lines fit", fontsize=8)
        ax.tick_params(labelsize=7)
    if appearance:
        swatch_panel(fig.add_subplot(grid[1, :]), appearance)
    rr = fit.metrics.get("glossy_rrmse")
    fig.suptitle(f"{fit.abc.measurement}: {fit.model} fit ({fit.cost} cost); glossy Eq. 5 "
                 f"{rr:.3f}" + (f", multi-angle ΔE00 mean {appearance['delta_e00_mean']:.2f}" if appearance else ""),
                 fontsize=10)
    return _save(fig, path)
