"""``brdfx plan show NAME``: a sampling plan's angle pairs (Tables 1, 3, 4).
``brdfx plan design --budget N [--prior P] -o plan.csv``: a static optimal design (:mod:`brdfx.acquisition.design`)."""

from __future__ import annotations

import argparse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["show", "design"])
    parser.add_argument("plan", nargs="?", help="show: DS1, DS2, DS3, DS4 or a CSV plan file (header theta_i,theta_r)")
    parser.add_argument("--csv", action="store_true", help="show: print the pairs as CSV (a plan file)")
    design = parser.add_argument_group("design")
    design.add_argument("--budget", type=int, metavar="N", help="number of readings")
    design.add_argument("--prior", metavar="P", help="loew2012 (default: the 100 published fits), loew2012/NAME, "
                                                     "or a material/measurement file (its ABC fit)")
    design.add_argument("--exclude", action="append", default=[], metavar="NAME",
                        help="leave a material out of the prior (repeatable), e.g. merl/nylon")
    design.add_argument("--on", metavar="PLAN", help="choose among this plan's pairs only (e.g. DS1, so that "
                                                     "'fit MATERIAL --plan' finds every pair in a built-in material)")
    design.add_argument("-o", "--output", metavar="CSV", help="the plan file to write")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from brdfx.errors import InputError
    from brdfx.measurement.plan_file import get_plan
    from brdfx.model.plans import glossy_mask

    if args.action == "design":
        return _design(args)
    if args.plan is None:
        raise InputError("plan show: name a plan (DS1-DS4 or a CSV plan file)")
    plan = get_plan(args.plan)
    if args.csv:
        print(plan_csv(plan), end="")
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


def plan_csv(plan) -> str:
    """A plan file's text: header ``theta_i,theta_r`` and one pair per row."""
    return "theta_i,theta_r\n" + "".join(f"{a:g},{b:g}\n" for a, b in plan.pairs())


def _design(args: argparse.Namespace) -> int:
    from pathlib import Path

    from brdfx.acquisition.design import candidate_pairs, load_prior, static_design, travel
    from brdfx.errors import InputError
    from brdfx.fileio import atomic_write_text
    from brdfx.measurement.plan_file import get_plan

    if args.budget is None or args.budget < 1:
        raise InputError("plan design: give --budget N with N >= 1 readings")
    if not args.output:
        raise InputError("plan design: give the plan file to write with -o plan.csv")
    out = Path(args.output)
    if not out.parent.is_dir():
        raise InputError(f"{out}: the folder {out.parent} does not exist")
    prior = load_prior(args.prior, exclude=args.exclude)
    candidates = candidate_pairs(on=get_plan(args.on) if args.on else None)
    plan = static_design(prior, args.budget, candidates=candidates, name=out.stem)
    atomic_write_text(out, plan_csv(plan))
    print(f"{out}: {len(plan)} readings, arm travel {travel(plan.pairs()):.0f}° from the white at 45°/0°. "
          f"{plan.description}")
    return 0
