"""The acquisition study: glossy relative RMSE and multi-angle colour against the number of readings, for the
adaptive rule, the static design, random plans and the paper's DS1-DS4.

Every fit is the default ABC fit (:func:`brdfx.fitting.abc.fit_abc`, the appearance cost) and is scored on the
material's dense DS1 data, never on the readings it was fitted to: Eq. 5 in the glossy region, channel-averaged,
as :mod:`brdfx.studies.ablation` scores the ablation, and the mean CIEDE2000 at the multi-angle geometries
(45° illumination, aspecular -15°..75°: :func:`brdfx.fitting.abc.fit_metrics`'s ``appearance``; for a MERL
material DS1 is its Neural-BRDF network, so this is ΔE00 against the truth). The adaptive loop runs
on the material itself, without the USB stack: a reading is the noiseless value the virtual instrument's
sample gives (:func:`brdfx.acquisition.virtual.sample.open_sample`, converted to RGB by Eq. 2), which is what
``brdfx acquire --device sim:<material> --noise 0`` measures. DS1-DS4 are fitted to the dense data's own
samples, as in the ablation.

The prior must not leak: for ``merl/<m>`` the prior is the Löw fits of the other folds
(:func:`study_prior`: the 100 MERL names in :data:`FOLDS` folds by index, a material's own fold left out),
so m's own fit is never in it; the built-in prints use all 100 fits.

:func:`write_acquisition_study` writes ``acquisition.png`` (median and p80 curves, one row per material
group, for Eq. 5 and ΔE00), ``acquisition.md``/``.csv`` (the curves) and ``study.json`` (every material's Eq. 5
``errors`` and ΔE00 ``delta_e00``, method by method and budget by budget, and the goals).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

import brdfx.materials
from brdfx.acquisition.design import (SEED_READINGS, AdaptiveRule, Prior, candidate_pairs, greedy_design, load_prior,
                                      orbit_keys, order_for_travel)
from brdfx.acquisition.virtual.sample import open_sample
from brdfx.errors import InputError
from brdfx.fileio import write_into
from brdfx.fitting.abc import fit_abc, fit_metrics
from brdfx.materials.loew2012 import material_names
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.model.plans import BUILTIN_PLANS
from brdfx.studies.ablation import STUDY_MARKER, _pyplot, rows_to_csv, rows_to_markdown

BUDGETS = (6, 8, 10, 12, 16, 20, 25, 30)
FOLDS = 5
RANDOM_PLANS = 3
METHODS = ("adaptive", "static", "random")
PLAN_READINGS = {"DS1": 909, "DS2": 169, "DS3": 53, "DS4": 6}
CURVE_COLUMNS = ("group", "method", "readings", "median", "p80", "delta_e00_median", "delta_e00_p80", "n_materials")
"""median / p80: glossy Eq. 5; delta_e00_*: the multi-angle ΔE00 (mean over the geometries)."""
DS4_DELTA_E00_TARGET = 2.0
"""The fit's own target for DS4 (six readings at theta_i = 30°): median multi-angle ΔE00 at most this."""


def study_prior(material: str, folds: int = FOLDS) -> Prior:
    """The prior for scoring ``material``: without its own Löw fit (its whole fold's, for merl/<m>)."""
    if not material.startswith("merl/"):
        return load_prior()
    names = material_names()
    name = material.split("/", 1)[1]
    fold = names.index(name) % folds if name in names else -1
    return load_prior(exclude=[n for k, n in enumerate(names) if k % folds == fold] or [name])


def _reader(material: str):
    sample = open_sample(material)

    def read(pairs: np.ndarray) -> np.ndarray:
        spectra = np.array([sample.brdf(ti, tr, DEFAULT_WAVELENGTHS_NM) for ti, tr in pairs])
        return np.maximum(spectral_to_linear_srgb(spectra, DEFAULT_WAVELENGTHS_NM), 0.0)
    return read


def scores(metrics: dict) -> tuple[float, float | None]:
    """(glossy Eq. 5, multi-angle ΔE00 mean or None) of :func:`brdfx.fitting.abc.fit_metrics`'s result."""
    appearance = metrics.get("appearance")
    return float(metrics["glossy_rrmse"]), (None if appearance is None else float(appearance["delta_e00_mean"]))


def _score(pairs: np.ndarray, values: np.ndarray, dense: Measurement) -> tuple[float, float | None]:
    m = Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=values, name="readings")
    return scores(fit_metrics(fit_abc(m).parameters, dense))


def _adaptive(rule: AdaptiveRule, read, dense: Measurement,
              budgets: tuple[int, ...]) -> dict[int, tuple[float, float | None]]:
    pairs, values, out = np.zeros((0, 2)), np.zeros((0, 3)), {}
    while True:
        d = rule.next(pairs, values)
        if len(pairs) in budgets:
            out[len(pairs)] = scores(fit_metrics(rule.fit.parameters, dense))
        if d is None:
            return out
        p = np.array([[d.theta_i, d.theta_r]])
        pairs, values = np.vstack([pairs, p]), np.vstack([values, read(p)])


_GREEDY: dict[tuple[str, int], np.ndarray] = {}
"""Greedy designs by (prior name, readings), kept per process: the materials of a fold share one."""


def _design(material: str, folds: int, readings: int) -> tuple[Prior, np.ndarray]:
    """The prior of ``material`` (:func:`study_prior`) and its greedy design of ``readings``."""
    prior = study_prior(material, folds)
    key = (prior.name, readings)
    if key not in _GREEDY:
        _GREEDY[key] = greedy_design(prior, readings, candidates=candidate_pairs())
    return prior, _GREEDY[key]


def study_material(material: str, index: int, budgets: tuple[int, ...], random_plans: int = RANDOM_PLANS,
                   folds: int = FOLDS, seed: int = 0, design: tuple[Prior, np.ndarray] | None = None) -> dict:
    """One material's row of the study: every method's glossy Eq. 5 (``errors``) and multi-angle ΔE00
    (``delta_e00``, None where the dense data lack the geometries) per budget (``index``, the material's place
    in the study, seeds its random plans, so a row does not depend on where or when it runs); ``design``: its
    (prior, greedy design) when already made (:func:`_design`)."""
    prior, greedy = design or _design(material, folds, max(budgets))
    dense = brdfx.materials.load(material).to_rgb()
    read = _reader(material)
    found: dict[str, dict[int, tuple[float, float | None]]] = {}
    for plan in BUILTIN_PLANS:
        r = fit_abc(dense, plan)
        found[plan] = {PLAN_READINGS[plan]: scores(r.metrics.get("all_samples", r.metrics))}
    rule = AdaptiveRule(prior, max(budgets), seed=order_for_travel(greedy[:SEED_READINGS]))
    found["adaptive"] = _adaptive(rule, read, dense, budgets)
    values = read(greedy)
    found["static"] = {n: _score(greedy[:n], values[:n], dense) for n in budgets}
    rng = np.random.default_rng([seed, index])
    candidates = candidate_pairs()
    found["random"] = {}
    for n in budgets:
        picked = []
        for _ in range(random_plans):
            pick = _distinct_random(candidates, n, rng)
            picked.append(_score(pick, read(pick), dense))
        found["random"][n] = (float(np.median([e for e, _ in picked])), _median_or_none([d for _, d in picked]))
    return {"material": material, "prior": prior.name,
            "errors": {m: {n: v[0] for n, v in per.items()} for m, per in found.items()},
            "delta_e00": {m: {n: v[1] for n, v in per.items()} for m, per in found.items()}}


def _median_or_none(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def acquisition_study(materials: list[str], budgets: tuple[int, ...] = BUDGETS, *, random_plans: int = RANDOM_PLANS,
                      folds: int = FOLDS, seed: int = 0, progress: Callable[[str], None] | None = None,
                      client=None) -> dict:
    """Every method's glossy Eq. 5 and ΔE00 per material and budget, the median/p80 curves and the goals;
    ``progress(line)`` after each material. With a ``dask.distributed.Client`` the materials run on its
    workers (:func:`study_material` per material; the same rows as in one process, in the same order)."""
    budgets = tuple(sorted(set(int(b) for b in budgets)))
    if not materials or not budgets or budgets[0] < SEED_READINGS:
        raise InputError(f"study acquisition: name materials and budgets of at least {SEED_READINGS} readings "
                         f"(the adaptive rule's seed)")
    emit = progress or (lambda line: None)
    rows: list[dict | None] = [None] * len(materials)
    t0 = time.perf_counter()

    def done(k: int, row: dict) -> None:
        rows[k] = row
        e, c, n = row["errors"], row["delta_e00"], budgets[-1]

        def both(method: str, readings: int) -> str:
            de = c[method].get(readings)
            return f"{e[method].get(readings, np.nan):.4f}" + ("" if de is None else f"/{de:.2f}")
        emit(f"[{sum(r is not None for r in rows)}/{len(materials)}] {row['material']} (Eq. 5/ΔE00): adaptive@{n} "
             f"{both('adaptive', n)} static {both('static', n)} random {both('random', n)} "
             f"DS1 {both('DS1', 909)} ({time.perf_counter() - t0:.0f} s)")

    if client is None:
        for k, material in enumerate(materials):
            done(k, study_material(material, k + 1, budgets, random_plans, folds, seed))
    else:
        from distributed import as_completed

        # one greedy design per prior (a few seconds each), made once on the cluster and handed to its materials
        priors = [study_prior(m, folds).name for m in materials]
        designs = {name: client.submit(_design, materials[priors.index(name)], folds, max(budgets), pure=False)
                   for name in dict.fromkeys(priors)}
        futures = [client.submit(study_material, m, k + 1, budgets, random_plans, folds, seed, designs[priors[k]],
                                 pure=False) for k, m in enumerate(materials)]
        order = {f.key: k for k, f in enumerate(futures)}
        try:
            for future in as_completed(futures):
                done(order[future.key], future.result())
        finally:  # released before the caller closes the cluster (else Dask warns of lost results)
            client.cancel(futures + list(designs.values()))
    return summarise(rows, budgets)


def _distinct_random(candidates: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` random candidates, no two images of one pair (see :mod:`brdfx.design`)."""
    keys = orbit_keys(candidates)
    _, first = np.unique(keys, return_index=True)
    return candidates[rng.choice(first, size=n, replace=False)]


def _group(material: str) -> str:
    return "MERL" if material.startswith("merl/") else "prints"


def summarise(rows: list[dict], budgets: tuple[int, ...]) -> dict:
    """Median and p80 curves (Eq. 5 and ΔE00) per material group and method, and the goals on MERL."""
    curves = []
    for group in sorted({_group(r["material"]) for r in rows}):
        members = [r for r in rows if _group(r["material"]) == group]
        for method in METHODS + BUILTIN_PLANS:
            points = budgets if method in METHODS else (PLAN_READINGS[method],)
            for n in points:
                vals = _finite([r["errors"][method].get(n) for r in members])
                if not vals.size:
                    continue
                de = _finite([r.get("delta_e00", {}).get(method, {}).get(n) for r in members])
                curves.append({"group": group, "method": method, "readings": n, "median": float(np.median(vals)),
                               "p80": float(np.percentile(vals, 80)),
                               "delta_e00_median": float(np.median(de)) if de.size else None,
                               "delta_e00_p80": float(np.percentile(de, 80)) if de.size else None,
                               "n_materials": int(vals.size)})
    return {"budgets": list(budgets), "rows": rows, "curves": curves, "goals": goals(curves)}


def _finite(values: list) -> np.ndarray:
    a = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    return a[np.isfinite(a)]


def goals(curves: list[dict]) -> dict:
    """The issue's goals on the MERL group (None where the curves lack a point)."""
    def at(method: str, n: int, key: str) -> float | None:
        for c in curves:
            if c["group"] == "MERL" and c["method"] == method and c["readings"] == n:
                return c[key]
        return None

    out = {}
    a12, ds2 = at("adaptive", 12, "median"), at("DS2", 169, "median")
    if a12 is not None and ds2 is not None:
        out["median_12_vs_DS2"] = {"adaptive": a12, "DS2": ds2, "met": a12 <= ds2}
    a12, ds2 = at("adaptive", 12, "delta_e00_median"), at("DS2", 169, "delta_e00_median")
    if a12 is not None and ds2 is not None:
        out["delta_e00_median_12_vs_DS2"] = {"adaptive": a12, "DS2": ds2, "met": a12 <= ds2}
    a30, ds1 = at("adaptive", 30, "median"), at("DS1", 909, "median")
    if a30 is not None and ds1 is not None:
        out["median_30_vs_1.1_DS1"] = {"adaptive": a30, "1.1xDS1": 1.1 * ds1, "met": a30 <= 1.1 * ds1}
    ds3 = at("DS3", 53, "p80")
    p80 = {c["readings"]: c["p80"] for c in curves
           if c["group"] == "MERL" and c["method"] == "adaptive" and c["readings"] >= 10}
    if ds3 is not None and p80:
        out["p80_vs_DS3_p80"] = {"adaptive": p80, "DS3": ds3, "met": all(v <= ds3 for v in p80.values())}
    ds4 = at("DS4", 6, "delta_e00_median")
    if ds4 is not None:
        out["DS4_delta_e00_median"] = {"DS4": ds4, "target": DS4_DELTA_E00_TARGET, "met": ds4 <= DS4_DELTA_E00_TARGET}
    return out


def figure(summary: dict, path: Path) -> None:
    """Median and p80 glossy Eq. 5 and median ΔE00 against readings (log axes), a row per material group."""
    plt = _pyplot()
    groups = sorted({c["group"] for c in summary["curves"]})
    fig, axes = plt.subplots(len(groups), 3, figsize=(15, 3.8 * len(groups)), squeeze=False)
    colours = {"adaptive": "tab:red", "static": "tab:blue", "random": "tab:gray", "DS1": "k", "DS2": "tab:orange",
               "DS3": "tab:green", "DS4": "tab:purple"}
    panels = (("median", "median glossy relative RMSE (Eq. 5)"), ("p80", "p80 glossy relative RMSE (Eq. 5)"),
              ("delta_e00_median", "median multi-angle ΔE00"))
    for row, group in zip(axes, groups):
        for ax, (key, label) in zip(row, panels):
            n_materials = 0
            for method in METHODS + BUILTIN_PLANS:
                pts = [c for c in summary["curves"] if c["group"] == group and c["method"] == method
                       and c.get(key) is not None]
                if not pts:
                    continue
                n_materials = max(n_materials, pts[0]["n_materials"])
                x, y = [c["readings"] for c in pts], [c[key] for c in pts]
                style = {"marker": "o", "ms": 4} if method in METHODS else {"marker": "s", "ms": 7, "ls": "none"}
                ax.plot(x, y, color=colours[method], label=method, **style)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("readings")
            ax.set_ylabel(label)
            ax.set_title(f"{group} ({n_materials} materials): {label.split(' (')[0]}", fontsize=10)
            ax.grid(alpha=0.3, which="both", lw=0.4)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def goals_text(summary: dict) -> str:
    g = summary["goals"]
    lines = []
    if "median_12_vs_DS2" in g:
        v = g["median_12_vs_DS2"]
        lines.append(f"MERL median, adaptive 12 readings {v['adaptive']:.4f} vs DS2 (169) {v['DS2']:.4f}: "
                     f"{'met' if v['met'] else 'NOT met'}")
    if "delta_e00_median_12_vs_DS2" in g:
        v = g["delta_e00_median_12_vs_DS2"]
        lines.append(f"MERL median multi-angle ΔE00, adaptive 12 readings {v['adaptive']:.3f} vs DS2 (169) "
                     f"{v['DS2']:.3f}: {'met' if v['met'] else 'NOT met'}")
    if "median_30_vs_1.1_DS1" in g:
        v = g["median_30_vs_1.1_DS1"]
        lines.append(f"MERL median, adaptive 30 readings {v['adaptive']:.4f} vs 1.1 x DS1 (909) {v['1.1xDS1']:.4f}: "
                     f"{'met' if v['met'] else 'NOT met'}")
    if "p80_vs_DS3_p80" in g:
        v = g["p80_vs_DS3_p80"]
        worst = max(v["adaptive"].values())
        lines.append(f"MERL p80, adaptive at every budget >= 10 (worst {worst:.4f}) vs DS3 (53) {v['DS3']:.4f}: "
                     f"{'met' if v['met'] else 'NOT met'}")
    if "DS4_delta_e00_median" in g:
        v = g["DS4_delta_e00_median"]
        lines.append(f"MERL median multi-angle ΔE00 of DS4 (6) {v['DS4']:.3f} vs the fit's target {v['target']:.1f}: "
                     f"{'met' if v['met'] else 'NOT met'}")
    return "\n".join(lines)


ACQUISITION_FILES = ("acquisition.png", "acquisition.md", "acquisition.csv", STUDY_MARKER)


def write_acquisition_study(summary: dict, out_dir: str | os.PathLike, *, force: bool = False) -> Path:
    """Write ``acquisition.png``, ``acquisition.md``, ``acquisition.csv`` and ``study.json`` into ``out_dir``
    (:func:`brdfx.fileio.write_into`: existing ones only with ``force``, other files kept)."""
    def build(tmp: Path) -> None:
        figure(summary, tmp / "acquisition.png")
        (tmp / "acquisition.csv").write_text(rows_to_csv(summary["curves"], CURVE_COLUMNS), encoding="utf-8")
        (tmp / "acquisition.md").write_text(
            "# Glossy relative RMSE (Eq. 5) and multi-angle ΔE00 (scored on the dense DS1 data) against the number "
            "of readings\n\n"
            + goals_text(summary) + "\n\n" + rows_to_markdown(summary["curves"], CURVE_COLUMNS), encoding="utf-8")
        doc = {"study": "acquisition", **summary}
        (tmp / STUDY_MARKER).write_text(json.dumps(doc, indent=1, default=float) + "\n", encoding="utf-8")

    write_into(out_dir, build, force=force)
    return Path(out_dir)
