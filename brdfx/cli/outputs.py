"""The ``--force`` option every writing command shares (the policy itself: :func:`brdfx.fileio.refuse_existing`)."""

from __future__ import annotations

import argparse


def add_force_option(parser: argparse.ArgumentParser, *aliases: str) -> None:
    """``--force``: replace outputs that exist (only the files the command writes; nothing else is touched)."""
    parser.add_argument("--force", *aliases, dest="force", action="store_true",
                        help="replace outputs that already exist (only the files this command writes)")


def appearance_lines(metrics: dict, indent: str = "") -> list[str]:
    """The multi-angle colour table of a fit's metrics (of the fitted samples, else of all samples when a
    plan left the geometries out): per aspecular angle the measured and fitted CIELAB and ΔE00."""
    appearance, on = metrics.get("appearance"), "measured"
    if not appearance and (metrics.get("all_samples") or {}).get("appearance"):
        appearance, on = metrics["all_samples"]["appearance"], "all samples"
    if not appearance:
        return [f"{indent}multi-angle colour: not available (the data lack the 45° illumination geometries of "
                "ASTM E2194)"]
    lines = [f"{indent}multi-angle colour, {on} vs fit ({appearance['colour_space']}): ΔE00 mean "
             f"{appearance['delta_e00_mean']:.2f}, max {appearance['delta_e00_max']:.2f} (≤ 1 is a match)"]
    for g in appearance["geometries"]:
        ref, fit = g["lab_reference"], g["lab_fit"]
        lines.append(f"{indent}  45as{g['aspecular_deg']:+4.0f}  measured L*a*b* {ref[0]:6.1f} {ref[1]:6.1f} {ref[2]:6.1f}   "
                     f"fit {fit[0]:6.1f} {fit[1]:6.1f} {fit[2]:6.1f}   ΔE00 {g['delta_e00']:5.2f}")
    return lines
