"""``brdfx info ARTIFACT|FILE``: the provenance and a summary of an artifact directory, a measurement or an
acquisition journal (how far the run got, and the command that continues it)."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="an artifact directory (NAME.brdfx/), a measurement file (.meas, CSV, ...) "
                                     "or an acquisition journal (OUT.meas.journal)")
    parser.add_argument("--json", action="store_true", help="print the provenance as JSON")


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
        provenance = art.provenance
        summary = [f"{path}: artifact {art.name!r} (kind {art.kind}, id {art.id}, signature {art.signature})",
                   f"  onnx: {art.onnx_path.name}, sha256 {art.document['onnx']['sha256'][:16]}..."]
        if art.metrics:
            summary.append("  metrics:")
            summary += _lines(_rounded(art.metrics), 4)
    elif path.name.endswith(".journal") and path.is_file():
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
    else:
        from brdfx.materials import load as load_material

        m = load_material(str(path))
        provenance = m.provenance
        channels = (f"{len(m.channels)} wavelengths {m.wavelengths_nm[0]:g}-{m.wavelengths_nm[-1]:g} nm"
                    if m.is_spectral else "RGB")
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
        print(json.dumps(provenance, indent=2, ensure_ascii=False))
        return 0
    print("\n".join(summary))
    print("  provenance:")
    print("\n".join(_lines(provenance, 4)))
    return 0
