"""``brdfx fit NAME|FILE``: fit the ABC model (Eq. 3) to in-plane data by minimising Eq. 4.

Prints the parameters with 1-sigma uncertainties, the convention, the Eq. 4 cost and the Eq. 5 relative
RMSE in the glossy region, overall and per incident angle; ``--json`` prints one JSON document instead.
``-o DIR`` also writes the fit as an ABC artifact (``DIR/<name>.brdfx``).
"""

from __future__ import annotations

import argparse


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
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument("-o", "--output", metavar="DIR", help="also write the fit as an ABC artifact into DIR")


def artifact_name(material: str) -> str:
    """A file-safe artifact name for a material argument (``merl/gold-paint`` -> ``merl-gold-paint``)."""
    from pathlib import Path

    stem = Path(material).stem if Path(material).suffix else material
    return "".join(ch if ch.isalnum() or ch in "-_." else "-" for ch in stem).strip(".-") or "fit"


def format_report(result) -> str:
    """The human-readable fit report: an aligned parameter table and the metrics."""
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
    m = result.metrics
    lines.append(f"Eq. 4 cost {result.cost:.4g} (start {result.initial_cost:.4g}); "
                 f"{'converged' if result.success else 'NOT converged'}: {result.message}; "
                 f"{result.iterations} iterations, {result.n_starts} starts, {result.time_s * 1e3:.1f} ms")
    for label, mm in (("fitted samples", m), ("all samples", m.get("all_samples"))):
        if not mm or mm.get("glossy_rrmse") is None:
            continue
        per_channel = ""
        if p.n_channels <= 4:
            per_channel = " (" + ", ".join(f"{c} {v:.4f}" for c, v in mm["glossy_rrmse_by_channel"].items()
                                           if v is not None) + ")"
        lines.append(f"Eq. 5 relative RMSE, glossy region, {label} ({mm['n_glossy']} samples): "
                     f"{mm['glossy_rrmse']:.4f}{per_channel}; per incident angle:")
        angles = list(mm["glossy_rrmse_by_incidence"].items())
        for k in range(0, len(angles), 5):
            lines.append("  " + "  ".join(f"θi {a:>4}°: {v:.4f}" for a, v in angles[k:k + 5]))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json
    import sys
    from pathlib import Path

    from brdfx.materials import load as load_material
    from brdfx.errors import InputError, naming
    from brdfx.fitting.abc import fit_abc
    from brdfx.measurement.plan_file import get_plan

    plan = get_plan(args.plan) if args.plan else None
    measurement = load_material(args.material)
    with naming(args.material if Path(args.material).exists() else None):
        result = fit_abc(measurement, plan, convention=args.convention, spectral=args.spectral)
    doc = result.to_dict()
    if args.output:
        name = artifact_name(args.material)
        try:
            Path(args.output).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{args.output}: cannot create the output folder ({exc.strerror or exc})") from None
        doc["artifact"] = str(result.to_artifact(Path(args.output) / f"{name}.brdfx", name=name).path)
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print(format_report(result))
        if args.output:
            print(f"wrote {doc['artifact']}")
    sys.stdout.flush()
    return 0
