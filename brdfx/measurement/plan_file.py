"""Plan files: a user's sampling plan as CSV (header ``theta_i,theta_r``, signed in-plane degrees).

:func:`get_plan` resolves a plan argument: a built-in plan name (DS1-DS4, :mod:`brdfx.model.plans`) or a
plan file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from brdfx.errors import InputError
from brdfx.fileio import read_csv_rows
from brdfx.model.plans import BUILTIN_PLANS, Plan, builtin_plan


def read_plan_file(path: str | Path) -> Plan:
    """A plan from a CSV file with header ``theta_i,theta_r``."""
    path = Path(path)
    rows = read_csv_rows(path, "plan")
    if not rows or [c.strip() for c in rows[0]][:2] != ["theta_i", "theta_r"]:
        raise InputError(f"{path}: a plan file needs the header 'theta_i,theta_r'")
    pairs = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        try:
            a, b = (float(x) for x in row[:2])
        except ValueError:
            raise InputError(f"{path}: line {lineno}: non-numeric angle") from None
        if not (np.isfinite(a) and np.isfinite(b)) or abs(a) > 90 or abs(b) > 90:
            raise InputError(f"{path}: line {lineno}: angles must be finite and within ±90°")
        pairs.append((a, b))
    if not pairs:
        raise InputError(f"{path}: the plan has no angle pairs")
    if len(set(pairs)) != len(pairs):
        raise InputError(f"{path}: the plan repeats an angle pair")
    arr = np.array(pairs)
    return Plan(path.stem, arr[:, 0], arr[:, 1], f"read from {path}")


def get_plan(name_or_path: str) -> Plan:
    """A built-in plan (DS1-DS4, case-insensitive) or a plan file."""
    if name_or_path.upper() in BUILTIN_PLANS:
        return builtin_plan(name_or_path)
    if Path(name_or_path).suffix.lower() == ".csv" or Path(name_or_path).exists():
        return read_plan_file(name_or_path)
    raise InputError(f"unknown plan {name_or_path!r} (built-in: {', '.join(BUILTIN_PLANS)}, or a CSV plan file)")
