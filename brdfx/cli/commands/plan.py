"""``brdfx plan show NAME``: a sampling plan's angle pairs (Tables 1, 3, 4)."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["show"])
    parser.add_argument("plan", help="DS1, DS2, DS3, DS4 or a CSV plan file (header theta_i,theta_r)")
    parser.add_argument("--csv", action="store_true", help="print the pairs as CSV (a plan file)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from brdfx.model.plans import glossy_mask

    from brdfx.measurement.plan_file import get_plan

    plan = get_plan(args.plan)
    if args.csv:
        print("theta_i,theta_r")
        for a, b in plan.pairs():
            print(f"{a:g},{b:g}")
        return 0
    print(f"{plan.name}: {len(plan)} pair{'s' if len(plan) != 1 else ''}. {plan.description}")
    print("theta_r = theta_i is the mirror direction; * marks the glossy region (|theta_r - theta_i| <= 7°)")
    for ti in np.unique(plan.theta_i):
        sel = plan.theta_i == ti
        tr = plan.theta_r[sel]
        g = glossy_mask(plan.theta_i[sel], tr)
        cells = " ".join(f"{b:g}{'*' if gl else ''}" for b, gl in zip(tr, g))
        print(f"theta_i {ti:+4g}° ({sel.sum():2d}): {cells}")
    return 0
