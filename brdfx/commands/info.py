"""``brdfx info ARTIFACT|FILE``: the provenance and a summary of an artifact directory or a measurement."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="an artifact directory (NAME.brdfx/) or a measurement file (.meas, CSV, ...)")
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


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    path = Path(args.path)
    if path.is_dir():
        from ..artifact import load_artifact

        art = load_artifact(path)
        provenance = art.provenance
        summary = [f"{path}: artifact {art.name!r} (kind {art.kind}, id {art.id}, signature {art.signature})",
                   f"  onnx: {art.onnx_path.name}, sha256 {art.document['onnx']['sha256'][:16]}..."]
        if art.metrics:
            summary.append("  metrics:")
            summary += _lines(art.metrics, 4)
    else:
        from ..catalogue import load_measurement

        m = load_measurement(str(path))
        provenance = m.provenance
        channels = (f"{len(m.channels)} wavelengths {m.wavelengths_nm[0]:g}-{m.wavelengths_nm[-1]:g} nm"
                    if m.is_spectral else "RGB")
        summary = [f"{path}: measurement {m.name!r}, {len(m)} in-plane samples, {len(m.incident_angles)} incident "
                   f"angles ({m.incident_angles.min():g}..{m.incident_angles.max():g}°), {channels}, "
                   f"BRDF {m.values.min():.4g}-{m.values.max():.4g} {m.units}"]
        if m.reference_white:
            summary.append(f"  reference white: {m.reference_white['name']}, reflectance "
                           f"{m.reference_white['reflectance']}")
        if m.raw:
            summary.append(f"  raw readings kept: {', '.join(sorted(m.raw))}")
    if args.json:
        print(json.dumps(provenance, indent=2, ensure_ascii=False))
        return 0
    print("\n".join(summary))
    print("  provenance:")
    print("\n".join(_lines(provenance, 4)))
    return 0
