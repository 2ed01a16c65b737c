"""``brdfx info ARTIFACT|FILE``: what an artifact directory, a measurement or an acquisition journal holds.

An artifact: a header (kind, name, id, schema version, created), the model (ABC parameters with ± 1σ when
the fit recorded them, or the MLP's layers and wavelength range), a provenance summary (source,
instrument serial, plan) and the headline metrics; ``-v`` adds the per-angle and per-wavelength tables
(angles in numeric order) and the full provenance. ``--json`` prints all of it as one document. A
journal: how far the run got and the command that continues it.
"""

from __future__ import annotations

import argparse

from brdfx.cli.outputs import appearance_lines


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="an artifact directory (NAME.brdfx/), a measurement file (.meas, CSV, ...) "
                                     "or an acquisition journal (OUT.meas.journal)")
    parser.add_argument("--json", action="store_true", help="print everything shown (and more) as one JSON document")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="also the full per-angle / per-wavelength metric tables and the whole provenance")


def _lines(value, indent: int = 2) -> list[str]:
    """Nested dicts and lists as indented 'key: value' lines."""
    pad = " " * indent
    out = []
    for key, item in (value.items() if isinstance(value, dict) else enumerate(value)):
        label = f"{key}:" if isinstance(value, dict) else "-"
        if isinstance(item, dict) and item:
            out += [f"{pad}{label}"] + _lines(item, indent + 2)
        elif isinstance(item, list) and item and any(isinstance(x, (dict, list)) for x in item):
            out += [f"{pad}{label}"] + _lines(item, indent + 2)
        elif isinstance(item, list) and all(isinstance(x, str) for x in item) and item:
            out += [f"{pad}{label}"] + [f"{pad}  - {x}" for x in item]
        else:
            shown = f"0x{item:04x} ({item})" if key in ("vendor_id", "product_id") and isinstance(item, int) else item
            out.append(f"{pad}{label} {shown}")
    return out


def _numeric_order(value):
    """Dicts whose keys are all numbers (θi, wavelengths) sorted numerically, at every depth."""
    if isinstance(value, dict):
        items = [(k, _numeric_order(v)) for k, v in value.items()]
        try:
            items.sort(key=lambda kv: float(kv[0]))
        except ValueError:
            pass
        return dict(items)
    if isinstance(value, list):
        return [_numeric_order(v) for v in value]
    return value


def _provenance_summary(provenance: dict) -> dict:
    """Source, sample, instrument (product, serial), plan and dates: what a reader asks first."""
    inst = provenance.get("instrument") or {}
    sample = provenance.get("sample") or {}
    summary = {"source": provenance.get("source"), "simulated": provenance.get("simulated"),
               "sample": sample.get("id") if isinstance(sample, dict) else sample,
               "instrument": inst.get("product") or inst.get("name"), "serial_number": inst.get("serial_number"),
               "plan": provenance.get("plan"), "file": provenance.get("file"),
               "started": provenance.get("started"), "citation": provenance.get("citation")}
    return {k: v for k, v in summary.items() if v is not None}


def _model_lines(art) -> tuple[dict, list[str]]:
    """The model part of ``info``: (JSON, text lines)."""
    model = art.document["model"]
    if art.kind == "mlp":
        arch = model["architecture"]
        lo, hi = model["wavelength_range_nm"]
        angles = model["training"]["split"]["train_incident_angles_deg"]
        doc = {"layers": arch["layers"], "activation": arch["activation"], "parameters": arch["parameters"],
               "output_transform": arch["output_transform"], "wavelength_range_nm": [lo, hi],
               "train_incident_angles_deg": [min(angles), max(angles)]}
        return doc, [f"  network: {' x '.join(map(str, arch['layers']))} ({arch['activation']}, output "
                     f"{arch['output_transform']}), {arch['parameters']} weights",
                     f"  trained on {lo:g}-{hi:g} nm and θi {min(angles):g}..{max(angles):g}° (no extrapolation)"]
    params = art.abc_parameters()
    sigma = (art.metrics or {}).get("uncertainties") or {}
    rows = [*((f"kd_{c}", v) for c, v in zip(params.channels, params.kd)),
            *((f"A_{c}", v) for c, v in zip(params.channels, params.A)),
            ("B", params.B), ("C", params.C), ("eta", params.eta)]
    what = "RGB" if params.wavelengths_nm is None else \
        f"{len(params.channels)} bands {params.wavelengths_nm[0]:g}-{params.wavelengths_nm[-1]:g} nm"
    doc = {"convention": params.convention, "channels": list(params.channels),
           "parameters": {k: float(v) for k, v in rows}, "uncertainties": sigma or None}
    if params.wavelengths_nm is not None:
        doc["wavelength_range_nm"] = [float(params.wavelengths_nm[0]), float(params.wavelengths_nm[-1])]
    lines = [f"  ABC, convention {params.convention}, {what}"
             + ("" if sigma else " (no ± 1σ: 'brdfx fit -o' records them)")]
    shown = rows if len(rows) <= 12 else rows[:3] + [("...", None)] + rows[-3:]
    lines.append(f"  {'parameter':<10} {'value':>12}" + (f"  {'± 1σ':>10}" if sigma else ""))
    for name, value in shown:
        if value is None:
            lines.append(f"  {'...':<10} ({len(rows) - 6} more; -v or --json for all)")
            continue
        s = sigma.get(name)
        lines.append(f"  {name:<10} {value:12.6g}" + (f"  {s:10.3g}" if sigma and s is not None else ""))
    if art.kind in ("hybrid", "rgb-hybrid"):
        g = model["parameters"]
        doc["correction"] = {k: g[k] for k in ("features", "degrees", "ranges")}
        lines.append(f"  x exp(g): Chebyshev degrees {', '.join(map(str, g['degrees']))} in "
                     f"{', '.join(g['features'])}{' per channel' if art.kind == 'rgb-hybrid' else ''}, clamped to the "
                     f"trained range, |g| <= {_g_bound(art):.3g}")
    return doc, lines


def _g_bound(art) -> float:
    """The largest |g| a hybrid can reach: the sum of |c| (of a channel's, for an RGB hybrid), every
    Chebyshev polynomial being bounded by 1 on the clamped features."""
    from brdfx.model.hybrid import HybridParameters
    import numpy as np

    c = np.abs(HybridParameters.from_dict(art.document["model"]["parameters"]).coefficients)
    return float(c.sum() if art.kind == "hybrid" else c.sum(axis=(0, 1)).max())


def _headline(metrics: dict) -> dict:
    """Metrics that are single values (the tables go with -v)."""
    return {k: v for k, v in metrics.items() if not isinstance(v, (dict, list))}


def _rounded(value):
    """Floats to 4 significant digits, for reading (metrics; provenance is shown exactly)."""
    if isinstance(value, float):
        return float(f"{value:.4g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    path = Path(args.path)
    if path.is_dir():
        from brdfx.artifact.document import load_artifact
        from brdfx.errors import InputError

        inside = sorted(p.name for p in path.glob("*.brdfx") if p.is_dir())
        if inside and not (path / "artifact.json").exists():
            raise InputError(f"{path}: a folder of artifacts, not one: give one of {', '.join(inside)}")

        art = load_artifact(path)
        doc = art.document
        provenance = art.provenance
        model, model_text = _model_lines(art)
        metrics = _numeric_order(art.metrics or {})
        info = {"path": str(path), "kind": art.kind, "name": art.name, "id": art.id,
                "schema_version": doc["schema_version"], "created": doc["created"],
                "brdfx_version": doc.get("brdfx_version"), "signature": art.signature, "model": model,
                "provenance_summary": _provenance_summary(provenance), "metrics": metrics,
                "onnx": doc["onnx"], "provenance": provenance}
        summary = [f"{path}: {art.kind} artifact {art.name!r}",
                   f"  id {art.id}, schema {doc['schema_version']}, created {doc['created']} by brdfx "
                   f"{doc.get('brdfx_version', '?')}, signature {art.signature}",
                   "model:", *model_text, *(f"  warning: {w}" for w in metrics.get("warnings", [])),
                   *(f"  note: {n}" for n in metrics.get("notes", [])),
                   "provenance:", *_lines(info["provenance_summary"], 2)]
        shown = {k: v for k, v in metrics.items() if k not in ("uncertainties", "warnings", "notes", "appearance")}
        shown = shown if args.verbose else _headline(shown)
        if shown:
            summary += ["metrics:" if args.verbose else "metrics (-v for the per-angle tables):",
                        *_lines(_rounded(shown), 2)]
        if "appearance" in metrics or "appearance" in (metrics.get("all_samples") or {}):
            summary += appearance_lines(metrics, "  ")
        if args.json:
            print(json.dumps(info, indent=2, ensure_ascii=False))
            return 0
        print("\n".join(summary))
        if args.verbose:
            print("  full provenance:")
            print("\n".join(_lines(provenance, 4)))
        return 0
    if path.name.endswith(".journal") and path.is_file():
        from brdfx.acquisition.journal import read_journal
        from brdfx.model.plans import BUILTIN_PLANS

        state = read_journal(path)
        h = state.header
        output = path.parent / path.name[: -len(".journal")]
        done = (state.dark is not None) + (state.white is not None) + len(state.samples)
        plan = h["plan"] if h["plan"] in BUILTIN_PLANS or "design" in h else f"<the plan file of '{h['plan']}'>"
        settings = f" --integration-ms {h['integration_time_us'] / 1000:g}"
        if h.get("noise_seed") is not None:
            settings += f" --seed {h['noise_seed']}"
        status = "complete" if state.complete else \
            f"interrupted; continue it with: brdfx acquire --device {h['device']} --plan {plan} -o {output}" \
            f"{settings} --resume"
        provenance = {key: h[key] for key in ("plan", "started", "sample_id", "operator", "instrument")}
        summary = [f"{path}: acquisition journal of {output}, {done} of {h.get('design', {}).get('budget', len(h['pairs'])) + 2} readings "
                   f"(plan {h['plan']}, device {h['device']}, serial {h['serial_number']}), {status}"]
        info = {"path": str(path), "kind": "journal", "output": str(output), "readings": done,
                "total": len(h["pairs"]) + 2, "complete": state.complete, "device": h["device"],
                "serial_number": h["serial_number"], "provenance": provenance}
    else:
        from brdfx.materials import load as load_material

        m = load_material(str(path))
        provenance = m.provenance
        channels = (f"{len(m.channels)} wavelengths {m.wavelengths_nm[0]:g}-{m.wavelengths_nm[-1]:g} nm"
                    if m.is_spectral else "RGB")
        info = {"path": str(path), "kind": "measurement", "name": m.name, "samples": len(m),
                "channels": list(m.channels), "incident_angles_deg": [float(a) for a in m.incident_angles],
                "units": m.units, "provenance_summary": _provenance_summary(provenance), "provenance": provenance}
        summary = [f"{path}: measurement {m.name!r}, {len(m)} in-plane samples, {len(m.incident_angles)} incident "
                   f"angle{'' if len(m.incident_angles) == 1 else 's'} ({m.incident_angles.min():g}..{m.incident_angles.max():g}°), {channels}, "
                   f"BRDF {m.values.min():.4g}-{m.values.max():.4g} {m.units}"]
        if m.reference_white:
            summary.append(f"  reference white: {m.reference_white['name']}, reflectance "
                           f"{m.reference_white['reflectance']}")
        if m.raw:
            import numpy as np

            def shape(value: list) -> str:
                try:
                    return " x ".join(map(str, np.shape(value)))
                except ValueError:  # ragged
                    return str(len(value))

            shown = ", ".join(f"{k} [{shape(v)}]" for k, v in m.raw.items() if isinstance(v, list))
            units = f" ({m.raw['units']})" if isinstance(m.raw.get("units"), str) else ""
            summary.append(f"  raw readings kept{units}: {shown or 'none'}")
    if args.json:
        print(json.dumps(info, indent=2, ensure_ascii=False))
        return 0
    print("\n".join(summary))
    print("  provenance:")
    print("\n".join(_lines(provenance, 4)))
    return 0
