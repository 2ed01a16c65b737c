"""``brdfx fit NAME|FILE``: fit Objective A's model to in-plane data (:func:`brdfx.fitting.objective_a.fit`).

``--model`` ``auto`` (the default: the ABC or the hybrid ABC x exp(g), whichever cross-validates better),
``abc`` or ``hybrid``; ``--cost`` ``appearance`` (the default) or ``paper`` (Eq. 4 as printed). Prints the
ABC parameters with 1-sigma uncertainties, the convention, the cost, the model chosen and why, the Eq. 5
relative RMSE in the glossy region (overall and per incident angle) and the multi-angle colour (CIELAB
and ΔE00 at 45° illumination and the aspecular angles of ASTM E2194/E2539); ``--json`` prints one JSON
document instead. ``-o DIR`` also writes the fit as an artifact (``DIR/<name>.brdfx``, see
:func:`artifact_name`), ``--plot FILE`` a PNG of the in-plane fit and the multi-angle swatches. The report
warns when the data do not determine the fit (a parameter on its bound, the prior needed, σ above the
value, an ill-conditioned JᵀJ, a large error on the samples the plan left out).
"""

from __future__ import annotations

import argparse
import math

from brdfx.cli.outputs import add_force_option, appearance_lines


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("material", help="a built-in material (gold, gonio, cn, mag, merl/<name>; see "
                                         "'brdfx materials') or a measurement file")
    parser.add_argument("--plan", default=None,
                        help="sampling plan: DS1, DS2, DS3, DS4 or a plan CSV (default: every sample of the "
                             "measurement; the built-in materials are on DS1)")
    parser.add_argument("--convention", default="chitnis2024", choices=["chitnis2024", "loew2012"],
                        help="ABC convention of the fitted parameters (default: the paper's Eq. 3)")
    parser.add_argument("--spectral", action="store_true",
                        help="fit every wavelength band (kd, A per band; B, C, eta shared) instead of Eq. 2 RGB")
    parser.add_argument("--model", default="auto", choices=["auto", "abc", "hybrid"],
                        help="auto (default): the ABC or the hybrid ABC x exp(g), chosen by leave-incident-angles-out "
                             "cross-validation; abc; hybrid")
    parser.add_argument("--cost", default="appearance", choices=["appearance", "paper"],
                        help="appearance (default): relative error above a noise floor; paper: Eq. 4 as printed")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument("--plot", metavar="FILE", help="also write a PNG of the in-plane fit and the multi-angle colours")
    parser.add_argument("-o", "--output", metavar="DIR",
                        help="also write the fit as an artifact "
                             "DIR/NAME[-PLAN][-loew2012][-spectral][-MODEL][-COST].brdfx")
    add_force_option(parser)


def artifact_name(material: str, plan: str | None, convention: str, spectral: bool, model: str = "auto",
                  cost: str = "appearance") -> str:
    """The artifact's name: the material's output stem (``merl_nylon``), then the plan (when one is given),
    the convention (when not the paper's), ``spectral``, the model and the cost when not the defaults:
    ``gold``, ``gold-DS4``, ``gold-loew2012``, ``gold-abc-paper``."""
    from brdfx.fileio import file_stem
    from brdfx.pipeline import material_stem, output_stem

    parts = [output_stem(material)]
    if plan:
        parts.append(material_stem(plan))
    if convention != "chitnis2024":
        parts.append(convention)
    if spectral:
        parts.append("spectral")
    parts += [part for part, default in ((model, "auto"), (cost, "appearance")) if part != default]
    return file_stem("-".join(parts))


CONDITION_WARNING = 1e8
"""Warn when the fitted parameters' correlation matrix has a condition number above this."""
ALL_SAMPLES_WARNING = 1.0
"""Warn when the glossy Eq. 5 error on all samples (a plan's fit) exceeds this (100 %)."""


def fit_warnings(result) -> list[str]:
    """What makes a fit untrustworthy although the optimiser stopped: one sentence each."""
    import numpy as np

    from brdfx.fitting.abc import LOG_BOUNDS

    p, unc, out = result.parameters, result.uncertainties, []
    if not result.success:
        out.append(f"the optimiser did not converge ({result.message})")
    on_bound = [f"kd_{c}" for c, v in zip(p.channels, p.kd) if v <= 0.0]
    on_bound += [f"A_{c}" for c, v in zip(p.channels, p.A) if v <= 0.0]
    at_bound = list(on_bound)
    for name, log_value in (("B", np.log(p.B)), ("C", np.log(p.C)), ("eta", np.log(p.eta - 1.0))):
        lo, hi = LOG_BOUNDS[name]
        if min(log_value - lo, hi - log_value) < 1e-6 * (hi - lo):
            at_bound.append(name)
            # eta at its upper bound is F = 1 at every angle (a metal's flat Fresnel), a limit of the model
            if not (name == "eta" and hi - log_value < 1e-6 * (hi - lo)):
                on_bound.append(name)
    if on_bound:
        out.append(f"{', '.join(on_bound)} on {'its' if len(on_bound) == 1 else 'their'} bound: the data "
                   f"push past the model's range")
    if result.metrics.get("prior_used"):
        out.append("the prior was needed: the data alone leave B, C or eta undetermined, so their values "
                   "lean toward the start of the search")
    # (a parameter on its bound has no meaningful 1σ)
    loose = [k for k, v in zip(result.parameter_names, _values(p))
             if k not in at_bound and np.isfinite(unc[k]) and unc[k] > abs(v)]
    if loose:
        out.append(f"the data cannot determine {', '.join(loose)} (1σ larger than the value)")
    if result.covariance is not None:
        d = np.sqrt(np.maximum(np.diag(result.covariance), 0.0))
        if np.all(d > 0):
            cond = float(np.linalg.cond(result.covariance / np.outer(d, d)))
            if cond > CONDITION_WARNING:
                out.append(f"the parameters are nearly interchangeable (correlation condition number {cond:.2g})")
    every = result.metrics.get("all_samples") or {}
    if (every.get("glossy_rrmse") or 0.0) > ALL_SAMPLES_WARNING:
        out.append(f"on all {every['n_samples']} samples the glossy error is {every['glossy_rrmse']:.3g}: the fit "
                   f"does not describe the material beyond the plan's {result.n_samples} samples")
    return out


ETA_AT_LIMIT_NOTE = ("eta at its upper bound: F = 1 at every angle (a metal's flat Fresnel), where a larger eta "
                     "changes nothing")


def fit_notes(result) -> list[str]:
    """What the report says about a fit besides warnings: a limit of the model the data reach."""
    from brdfx.fitting.abc import LOG_BOUNDS

    lo, hi = LOG_BOUNDS["eta"]
    return [ETA_AT_LIMIT_NOTE] if hi - math.log(result.parameters.eta - 1.0) < 1e-6 * (hi - lo) else []


def _values(p) -> list[float]:
    return [*map(float, p.kd), *map(float, p.A), p.B, p.C, p.eta]


def format_report(fit) -> str:
    """The human-readable fit report of an :class:`~brdfx.fitting.objective_a.InplaneFit`: the ABC's aligned
    parameter table, the model chosen and the metrics of the chosen model."""
    result = fit.abc
    p = result.parameters
    unc = result.uncertainties
    lines = [f"ABC fit of {result.measurement} on {f'plan {result.plan}' if result.plan else 'all samples'} "
             f"({result.n_samples} samples, {p.n_channels} channels), convention {p.convention}"]
    rows = []
    for i, ch in enumerate(p.channels):
        rows.append((f"kd_{ch}", p.kd[i], unc[f"kd_{ch}"]))
    for i, ch in enumerate(p.channels):
        rows.append((f"A_{ch}", p.A[i], unc[f"A_{ch}"]))
    rows += [("B", p.B, unc["B"]), ("C", p.C, unc["C"]), ("eta", p.eta, unc["eta"])]
    width = max(len(r[0]) for r in rows)
    lines.append(f"  {'parameter':<{max(width, 9)}}  {'value':>12}  {'± 1 sigma':>11}")
    for name, value, sigma in rows:
        lines.append(f"  {name:<{max(width, 9)}}  {value:12.6g}  {sigma:11.3g}")
    m = fit.metrics
    warnings = fit_warnings(result)
    lines.append(f"{'Eq. 4' if result.cost_function == 'paper' else 'appearance'} cost {result.cost:.4g} "
                 f"(start {result.initial_cost:.4g}); optimiser "
                 f"{'stopped' if result.success else 'did NOT converge'}: {result.message}; "
                 f"{result.iterations} iterations, {result.n_starts} starts, {result.time_s * 1e3:.1f} ms")
    lines.append("converged: yes, the data determine the fit" if not warnings else
                 f"converged: NO, the data do not determine this fit ({len(warnings)} warning"
                 f"{'s' if len(warnings) > 1 else ''}):")
    lines += [f"  warning: {w}" for w in warnings]
    lines += [f"  note: {n}" for n in fit_notes(result)]
    lines.append(model_line(fit))
    for label, mm in (("fitted samples", m), ("all samples", m.get("all_samples"))):
        if not mm or mm.get("glossy_rrmse") is None:
            continue
        per_channel = ""
        if p.n_channels <= 4:
            per_channel = " (" + ", ".join(f"{c} {v:.4f}" for c, v in mm["glossy_rrmse_by_channel"].items()
                                           if v is not None) + ")"
        lines.append(f"Eq. 5 relative RMSE, glossy region, {label} ({mm['n_glossy']} samples): "
                     f"{mm['glossy_rrmse']:.4f}{per_channel}; per incident angle:")
        angles = sorted(mm["glossy_rrmse_by_incidence"].items(), key=lambda kv: float(kv[0]))
        for k in range(0, len(angles), 5):
            lines.append("  " + "  ".join(f"θi {a:>4}°: {v:.4f}" for a, v in angles[k:k + 5]))
    lines += appearance_lines(m)
    return "\n".join(lines)


def model_line(fit) -> str:
    """What model was fitted and why (the cross-validation's scores under ``auto``)."""
    sel = fit.selection
    if sel["requested"] != "auto":
        return f"model: {fit.model} (as asked)"
    if "models" not in sel:
        return f"model: {fit.model} ({sel['rule']})"
    scores = ", ".join(f"{m} {v['mean']:.4g}" for m, v in sel["models"].items())
    return (f"model: {fit.model}, chosen by cross-validation over {len(sel['folds_theta_i_deg'])} folds of incident "
            f"angles (held-out log error: {scores})")


def run(args: argparse.Namespace) -> int:
    import json
    import sys
    from pathlib import Path

    from brdfx.materials import load as load_material
    from brdfx.errors import InputError, naming
    from brdfx.fileio import refuse_existing
    from brdfx.fitting.objective_a import fit
    from brdfx.measurement.plan_file import get_plan

    plan = get_plan(args.plan) if args.plan else None
    target = None
    if args.output:  # refused before the fit
        name = artifact_name(args.material, args.plan, args.convention, args.spectral, args.model, args.cost)
        target = Path(args.output) / f"{name}.brdfx"
        refuse_existing([target], force=args.force)
    if args.plot:
        refuse_existing([Path(args.plot)], force=args.force)
    measurement = load_material(args.material)
    with naming(args.material if Path(args.material).exists() else None):
        fitted = fit(measurement, plan, model=args.model, cost=args.cost, spectral=args.spectral,
                     convention=args.convention)
    result = fitted.abc
    doc = result.to_dict()
    doc["warnings"] = fit_warnings(result)
    doc["converged"] = not doc["warnings"]
    doc["notes"] = fit_notes(result)
    doc["model"] = {"name": fitted.model, "kind": fitted.kind, "selection": fitted.selection,
                    **({"parameters": fitted.parameters.to_dict()} if fitted.hybrid is not None else {})}
    doc["metrics"] = fitted.metrics
    doc["abc_metrics"] = result.metrics
    if target is not None:
        try:
            Path(args.output).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{args.output}: cannot create the output folder ({exc.strerror or exc})") from None
        extra = {"uncertainties": doc["uncertainties"], "warnings": doc["warnings"], "notes": doc["notes"]}
        doc["artifact"] = str(fitted.to_artifact(target, name=name, extra_metrics=extra).path)
    if args.plot:
        from brdfx.studies.figures import fit_figure

        fit_figure(fitted, measurement if args.spectral else measurement.to_rgb(), Path(args.plot))
        doc["plot"] = args.plot
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print(format_report(fitted))
        for key in ("artifact", "plot"):
            if key in doc:
                print(f"wrote {doc[key]}")
    sys.stdout.flush()
    return 0
