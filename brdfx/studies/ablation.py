"""The paper's Objective A studies: the DS1-DS4 ablation (Section 3.3, Appendix C) and DS1 against the
published full-data fits.

* :func:`ablation` fits DS1-DS4 (Tables 1, 3, 4) to each material's in-plane data and evaluates every
  fit on all of the material's DS1 samples (Eq. 4 cost, Eq. 5 relative RMSE in the glossy region per
  incident angle), so the datasets are compared on the same samples, as Figs. 8, 14 and 15 do. For a
  ``merl/<name>`` material the published Löw et al. (2012) fit ``loew2012/<name>`` (fitted to the full
  MERL table, ~256x more data) is evaluated on the same samples as the comparison.
* :func:`write_ablation` writes the figures (PNG, matplotlib Agg) and a table (markdown and CSV):
  ``fit-<material>.png`` (Figs. 6/7/13/16: fitted vs measured per incident angle and channel),
  ``rrmse-vs-incidence.png`` (Figs. 8/9), ``rrmse-boxplots.png`` (Figs. 14/15), ``ablation.md``,
  ``ablation.csv`` and ``study.json``.
* :func:`compare_with_published` answers: for how many MERL materials does a DS1 in-plane fit match the
  in-plane data at least as well as the published full-data fit (glossy Eq. 5, and Eq. 4)?

Output folders are written whole: into a temporary folder beside the target, renamed into place.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from brdfx.model.abc import ABCParameters, evaluate_inplane
from brdfx.errors import InputError, naming
from brdfx.fileio import check_outputs, write_into
from brdfx.pipeline import output_stem
from brdfx.fitting.abc import FitResult, fit_abc, fit_metrics
from brdfx.measurement.core import Measurement
from brdfx.model.plans import BUILTIN_PLANS
from brdfx.materials.loew2012 import loew2012_parameters
from brdfx.materials import load as load_material
from brdfx.materials.merl_nbrdf import inplane_measurement, material_names

FIGURE_INCIDENT_ANGLES = (0.0, 30.0, 45.0, 60.0)
PUBLISHED = "loew2012"
STUDY_MARKER = "study.json"


@dataclass
class StudyFit:
    """One fit of one material (a plan's fit, or the published parameters), evaluated on all DS1 samples."""

    material: str
    label: str                    # DS1..DS4, or "loew2012"
    parameters: ABCParameters
    evaluation: dict              # fit_metrics on every sample of the material
    fit: FitResult | None = None  # None for the published parameters


@dataclass
class MaterialStudy:
    material: str
    measurement: Measurement      # RGB, every sample (DS1)
    fits: list[StudyFit]


def _published_for(material: str) -> ABCParameters | None:
    if not material.startswith("merl/"):
        return None

    return loew2012_parameters(material.split("/", 1)[1])


def ablation(materials: list[str], plans: tuple[str, ...] = BUILTIN_PLANS, *,
             convention: str = "chitnis2024", cost: str = "paper",
             progress: Callable[[str], None] | None = None) -> list[MaterialStudy]:
    """Fit each plan to each material by ``cost`` (the paper's Eq. 4 by default: this study reproduces the
    paper's Figs. 7-9) and evaluate every fit on all the material's samples (Eq. 4, Eq. 5, multi-angle colour)."""
    if not materials:
        raise InputError("study ablation: name at least one material")
    emit = progress or (lambda line: None)
    total = len(materials) * len(plans)
    done = 0
    out = []
    for material in materials:
        measurement = load_material(material).to_rgb()
        fits = []
        for plan in plans:
            with naming(material if Path(material).exists() else None):
                r = fit_abc(measurement, plan, convention=convention, cost=cost)
            done += 1
            evaluation = r.metrics.get("all_samples", r.metrics)
            emit(f"[{done}/{total}] {material} {r.plan}: {r.n_samples} samples, Eq. 4 cost {evaluation['cost']:.3g}, "
                 f"glossy rel-RMSE {_fmt(evaluation.get('glossy_rrmse'))}, "
                 f"{'converged' if r.success else 'NOT converged'}, {r.time_s * 1e3:.0f} ms")
            fits.append(StudyFit(material, r.plan, r.parameters, evaluation, r))
        published = _published_for(material)
        if published is not None:
            fits.append(StudyFit(material, PUBLISHED, published, fit_metrics(published, measurement)))
        out.append(MaterialStudy(material, measurement, fits))
    return out


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4f}"


# -- tables -------------------------------------------------------------------------------------------

TABLE_COLUMNS = ("material", "fit", "n_fit_samples", "cost_eq4", "glossy_rrmse", "median_rrmse_by_incidence",
                 "max_rrmse_by_incidence", "delta_e00_mean", "delta_e00_max", "B", "C", "eta", "converged",
                 "fit_time_ms")


def table_rows(studies: list[MaterialStudy]) -> list[dict]:
    """One row per (material, fit): Eq. 4 cost, Eq. 5 figures and the multi-angle ΔE00 on all DS1 samples,
    shape parameters."""
    rows = []
    for st in studies:
        for f in st.fits:
            per_angle = np.array(list(f.evaluation["glossy_rrmse_by_incidence"].values()))
            rows.append({
                "material": st.material, "fit": f.label,
                "n_fit_samples": f.fit.n_samples if f.fit else None,
                "cost_eq4": f.evaluation["cost"], "glossy_rrmse": f.evaluation.get("glossy_rrmse"),
                "median_rrmse_by_incidence": float(np.median(per_angle)) if per_angle.size else None,
                "max_rrmse_by_incidence": float(per_angle.max()) if per_angle.size else None,
                **_delta_e00(f.evaluation),
                "B": f.parameters.B, "C": f.parameters.C, "eta": f.parameters.eta,
                "converged": f.fit.success if f.fit else None,
                "fit_time_ms": f.fit.time_s * 1e3 if f.fit else None,
            })
    return rows


def _delta_e00(evaluation: dict) -> dict:
    appearance = evaluation.get("appearance") or {}
    return {"delta_e00_mean": appearance.get("delta_e00_mean"), "delta_e00_max": appearance.get("delta_e00_max")}


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def rows_to_csv(rows: list[dict], columns: tuple[str, ...]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r[k] is None else r[k]) for k in columns})
    return buf.getvalue()


def rows_to_markdown(rows: list[dict], columns: tuple[str, ...]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r[k]) for k in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


# -- figures ------------------------------------------------------------------------------------------

def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _style(label: str) -> dict:
    colours = {"DS1": "tab:red", "DS2": "tab:orange", "DS3": "tab:green", "DS4": "tab:purple",
               PUBLISHED: "tab:blue"}
    return {"color": colours.get(label, "tab:gray"), "linestyle": "--" if label == PUBLISHED else "-",
            "label": f"{PUBLISHED} (published, full data)" if label == PUBLISHED else f"{label} fit"}


def figure_fit(study: MaterialStudy, path: Path) -> None:
    """Figs. 6/7 (13/16): measured in-plane BRDF and every fit, per incident angle (columns) and channel (rows)."""
    plt = _pyplot()
    m = study.measurement
    angles = [a for a in FIGURE_INCIDENT_ANGLES if np.any(np.isclose(m.theta_i, a))] or list(m.incident_angles[:4])
    fig, axes = plt.subplots(len(m.channels), len(angles), figsize=(3.3 * len(angles), 2.6 * len(m.channels)),
                             squeeze=False, sharex=True)
    dense = np.linspace(-60.0, 60.0, 481)
    for j, a in enumerate(angles):
        sel = np.isclose(m.theta_i, a)
        for c, ch in enumerate(m.channels):
            ax = axes[c, j]
            ax.semilogy(m.theta_r[sel], np.maximum(m.values[sel, c], 1e-6), "k.", ms=3, label="measured")
            for f in study.fits:
                y = evaluate_inplane(f.parameters, np.full_like(dense, a), dense)[:, c]
                ax.semilogy(dense, np.maximum(y, 1e-6), lw=1.1, **_style(f.label))
            ax.axvline(a, color="0.85", lw=0.8, zorder=0)
            if c == 0:
                ax.set_title(f"θi = {a:g}°")
            if j == 0:
                ax.set_ylabel(f"{ch}: f (1/sr)")
            if c == len(m.channels) - 1:
                ax.set_xlabel("θr (°)")
            ax.grid(alpha=0.3, which="both", lw=0.4)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.suptitle(f"{study.material}: ABC fits (Eq. 3) vs in-plane data (mirror direction θr = θi)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=len(labels), fontsize=8,
               frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _log_if_wide(ax, values: np.ndarray) -> bool:
    """Use a log y axis when the values span more than a factor 30 (e.g. a poor DS4 fit beside DS1)."""
    values = values[np.isfinite(values) & (values > 0)]
    if values.size and values.max() > 30 * values.min():
        ax.set_yscale("log")
        return True
    return False


def _material_panels(plt, n: int):
    """A figure with one panel per material, three per row; unused panels hidden."""
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.3 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat[:n])


def _save(plt, fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_rrmse_vs_incidence(studies: list[MaterialStudy], path: Path) -> None:
    """Figs. 8/9: channel-averaged Eq. 5 in the glossy region vs incident angle, one panel per material."""
    plt = _pyplot()
    fig, panels = _material_panels(plt, len(studies))
    for ax, st in zip(panels, studies):
        for f in st.fits:
            d = f.evaluation["glossy_rrmse_by_incidence"]
            ax.plot([float(a) for a in d], list(d.values()), marker="o", ms=3, lw=1.1, **_style(f.label))
        ax.set_title(st.material, fontsize=10)
        ax.set_xlabel("θi (°)")
        ax.set_ylabel("relative RMSE (Eq. 5), glossy")
        values = np.concatenate([list(f.evaluation["glossy_rrmse_by_incidence"].values()) for f in st.fits])
        if not _log_if_wide(ax, values):
            ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _save(plt, fig, path)


def figure_boxplots(studies: list[MaterialStudy], path: Path) -> None:
    """Figs. 14/15: box plots of the per-incident-angle Eq. 5 (glossy region) for each dataset."""
    _boxplots(studies, path, lambda f: list(f.evaluation["glossy_rrmse_by_incidence"].values()),
              "relative RMSE per θi (Eq. 5)", log_if_wide=True)


def figure_delta_e00(studies: list[MaterialStudy], path: Path) -> None:
    """Beside Figs. 14/15: box plots of the ΔE00 at the five multi-angle geometries for each dataset."""
    _boxplots(studies, path, lambda f: [g["delta_e00"] for g in (f.evaluation.get("appearance") or {}).get(
        "geometries", [])], "ΔE00 at 45as-15..75 (≤ 1: a match)", log_if_wide=False)


def _boxplots(studies: list[MaterialStudy], path: Path, values, ylabel: str, *, log_if_wide: bool) -> None:
    plt = _pyplot()
    fig, panels = _material_panels(plt, len(studies))
    for ax, st in zip(panels, studies):
        data = [values(f) for f in st.fits]
        ax.boxplot(data, positions=np.arange(1, len(data) + 1), widths=0.6,
                   medianprops={"color": "tab:orange"})
        ax.set_xticks(np.arange(1, len(data) + 1))
        ax.set_xticklabels([f.label for f in st.fits], fontsize=8)
        if log_if_wide:
            _log_if_wide(ax, np.concatenate([np.asarray(d, dtype=float) for d in data]))
        else:
            ax.set_ylim(bottom=0)
        ax.set_title(st.material, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, axis="y")
    _save(plt, fig, path)


# -- output folders -----------------------------------------------------------------------------------

COMPARISON_FILES = ("merl-vs-published.csv", "merl-vs-published.md", "merl-vs-published.png", STUDY_MARKER)


def ablation_files(materials: list[str]) -> list[str]:
    """The files :func:`write_ablation` writes for ``materials``."""
    return [*(f"fit-{output_stem(m)}.png" for m in materials), "rrmse-vs-incidence.png", "rrmse-boxplots.png",
            "delta-e00-boxplots.png", "ablation.csv", "ablation.md", STUDY_MARKER]


def check_output(out_dir: str | os.PathLike, files: list[str], *, force: bool = False) -> None:
    """Refuse, before any fitting, an output folder that :func:`write_ablation`/:func:`write_comparison`
    could not write, or ``files`` in it that exist (unless ``force``)."""
    check_outputs(out_dir, files, force=force)


def write_ablation(studies: list[MaterialStudy], out_dir: str | os.PathLike, *, force: bool = False) -> Path:
    """Write the ablation's PNG figures, ``ablation.md``, ``ablation.csv`` and ``study.json`` into ``out_dir``
    (:func:`brdfx.fileio.write_into`: existing ones only with ``force``, other files kept)."""
    rows = table_rows(studies)

    def build(tmp: Path) -> None:
        for st in studies:
            figure_fit(st, tmp / f"fit-{output_stem(st.material)}.png")
        figure_rrmse_vs_incidence(studies, tmp / "rrmse-vs-incidence.png")
        figure_boxplots(studies, tmp / "rrmse-boxplots.png")
        figure_delta_e00(studies, tmp / "delta-e00-boxplots.png")
        (tmp / "ablation.csv").write_text(rows_to_csv(rows, TABLE_COLUMNS), encoding="utf-8")
        (tmp / "ablation.md").write_text(
            "# ABC ablation over DS1-DS4 (Appendix C)\n\nEvery fit evaluated on all DS1 samples of its material: "
            "Eq. 4 cost, Eq. 5 relative RMSE in the glossy region (|θr − θi| ≤ 7°), channel-averaged, and the "
            "multi-angle ΔE00 (45° illumination, aspecular -15..75°; ASTM E2194).\n\n"
            + rows_to_markdown(rows, TABLE_COLUMNS), encoding="utf-8")
        doc = {"study": "ablation", "materials": [st.material for st in studies], "rows": rows,
               "fits": [{"material": f.material, "fit": f.label, "parameters": f.parameters.to_dict(),
                         "evaluation": f.evaluation,
                         "uncertainties": f.fit.to_dict()["uncertainties"] if f.fit else None}
                        for st in studies for f in st.fits]}
        (tmp / STUDY_MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")

    write_into(out_dir, build, force=force)
    return Path(out_dir)


# -- DS1 vs the published full-data fits ---------------------------------------------------------------

def compare_with_published(names: list[str] | None = None, plan: str = "DS1", *,
                           convention: str = "chitnis2024", cost: str = "paper",
                           progress: Callable[[str], None] | None = None) -> dict:
    """For MERL materials: does a ``plan`` in-plane fit match the in-plane data at least as well as the
    published full-data ``loew2012`` fit? Both are evaluated on the material's DS1 samples (Eq. 5 in
    the glossy region, channel-averaged; and Eq. 4). Returns counts, medians and one row per material.
    """

    names = list(names) if names else material_names()
    emit = progress or (lambda line: None)
    rows = []
    for k, name in enumerate(names, start=1):
        m = inplane_measurement(name)
        r = fit_abc(m, plan, convention=convention, cost=cost)
        ours = r.metrics.get("all_samples", r.metrics)
        pub = fit_metrics(loew2012_parameters(name), m)
        row = {"material": name, "fit_rrmse": ours["glossy_rrmse"], "published_rrmse": pub["glossy_rrmse"],
               "fit_cost": ours["cost"], "published_cost": pub["cost"], "converged": r.success,
               "fit_time_ms": r.time_s * 1e3}
        row["rrmse_at_least_as_good"] = row["fit_rrmse"] <= row["published_rrmse"]
        row["cost_at_least_as_good"] = row["fit_cost"] <= row["published_cost"]
        rows.append(row)
        emit(f"[{k}/{len(names)}] merl/{name} {plan}: glossy rel-RMSE {row['fit_rrmse']:.4f} vs published "
             f"{row['published_rrmse']:.4f}, Eq. 4 {row['fit_cost']:.3g} vs {row['published_cost']:.3g}")
    return {
        "plan": plan, "convention": convention, "n_materials": len(rows),
        "rrmse_at_least_as_good": sum(r["rrmse_at_least_as_good"] for r in rows),
        "cost_at_least_as_good": sum(r["cost_at_least_as_good"] for r in rows),
        "both_at_least_as_good": sum(r["rrmse_at_least_as_good"] and r["cost_at_least_as_good"] for r in rows),
        "converged": sum(r["converged"] for r in rows),
        "median_fit_rrmse": float(np.median([r["fit_rrmse"] for r in rows])),
        "median_published_rrmse": float(np.median([r["published_rrmse"] for r in rows])),
        "total_fit_time_s": float(sum(r["fit_time_ms"] for r in rows) / 1e3),
        "rows": rows,
    }


COMPARISON_COLUMNS = ("material", "fit_rrmse", "published_rrmse", "rrmse_at_least_as_good", "fit_cost",
                      "published_cost", "cost_at_least_as_good", "converged", "fit_time_ms")


def figure_comparison(summary: dict, path: Path) -> None:
    """Scatter of the fit's glossy Eq. 5 against the published fit's, one point per material."""
    plt = _pyplot()
    fit = np.array([r["fit_rrmse"] for r in summary["rows"]])
    pub = np.array([r["published_rrmse"] for r in summary["rows"]])
    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    better = fit <= pub
    ax.loglog(pub[better], fit[better], "o", ms=4, color="tab:red",
              label=f"{summary['plan']} fit at least as good ({better.sum()})")
    ax.loglog(pub[~better], fit[~better], "o", ms=4, color="tab:blue", label=f"published better ({(~better).sum()})")
    lo, hi = min(fit.min(), pub.min()) * 0.8, max(fit.max(), pub.max()) * 1.25
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
    ax.set_xlabel("published loew2012 fit (full MERL data)")
    ax.set_ylabel(f"{summary['plan']} in-plane fit")
    ax.set_title(f"Glossy relative RMSE (Eq. 5) on the in-plane samples,\n{summary['n_materials']} MERL materials",
                 fontsize=10)
    ax.grid(alpha=0.3, which="both", lw=0.4)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_comparison(summary: dict, out_dir: str | os.PathLike, *, force: bool = False) -> Path:
    """Write ``merl-vs-published.csv``, ``.md``, ``.png`` and ``study.json`` into ``out_dir`` (as
    :func:`write_ablation`)."""
    def build(tmp: Path) -> None:
        (tmp / "merl-vs-published.csv").write_text(rows_to_csv(summary["rows"], COMPARISON_COLUMNS), encoding="utf-8")
        (tmp / "merl-vs-published.md").write_text(comparison_text(summary) + "\n\n"
                                                  + rows_to_markdown(summary["rows"], COMPARISON_COLUMNS),
                                                  encoding="utf-8")
        figure_comparison(summary, tmp / "merl-vs-published.png")
        (tmp / STUDY_MARKER).write_text(json.dumps({"study": "merl-vs-published", **summary}, indent=1) + "\n",
                                        encoding="utf-8")

    write_into(out_dir, build, force=force)
    return Path(out_dir)


def comparison_text(summary: dict) -> str:
    n = summary["n_materials"]
    return (f"{summary['plan']} in-plane fit vs published full-data loew2012 fit, on the in-plane samples of "
            f"{n} MERL materials:\n"
            f"  glossy relative RMSE (Eq. 5) at least as good: {summary['rrmse_at_least_as_good']}/{n} "
            f"(median {summary['median_fit_rrmse']:.4f} vs {summary['median_published_rrmse']:.4f})\n"
            f"  Eq. 4 cost at least as good:                   {summary['cost_at_least_as_good']}/{n}\n"
            f"  both:                                          {summary['both_at_least_as_good']}/{n}\n"
            f"  converged: {summary['converged']}/{n}; fitting time {summary['total_fit_time_s']:.2f} s in total")
