"""``brdfx study``: the paper's Objective A studies.

* ``brdfx study ablation NAME... [-o DIR]``: fit DS1-DS4 to each material, evaluate every fit on all DS1
  samples, write Figs. 6/7, 8/9, 14/15 style PNGs and a table (Appendix C).
* ``brdfx study merl-vs-published [NAME...] [-o DIR]``: how many MERL materials a DS1 in-plane fit
  matches at least as well as the published full-data loew2012 fit (Eq. 5 glossy, and Eq. 4).
* ``brdfx study acquisition [NAME...] [-o DIR]``: glossy Eq. 5 against the number of readings for the
  adaptive rule, the static design, random plans and DS1-DS4 (default: the prints and all 100 MERL), one
  material per Dask task on the embedded local cluster (as ``brdfx batch``), or ``--scheduler``'s.
* ``brdfx study appearance merl/NAME... [-o DIR] [--size N]``: exact sphere images and multi-angle colour of
  the DS1-DS4 fits and the published loew2012 fit against the Neural-BRDF reference (HDR-FLIP, log-radiance
  RMSE, ΔE00), with a figure per material.
"""

from __future__ import annotations

import argparse

from brdfx.cli.outputs import add_force_option


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", choices=["ablation", "merl-vs-published", "acquisition", "appearance"])
    parser.add_argument("materials", nargs="*", metavar="NAME",
                        help="ablation: materials (gold, merl/<name>, a file, ...); merl-vs-published: MERL "
                             "names without the merl/ prefix (default: all 100); appearance: merl/<name>")
    parser.add_argument("-o", "--output", metavar="DIR", help="output folder (default: out/study-<study>)")
    parser.add_argument("--plans", default="DS1,DS2,DS3,DS4", help="ablation: comma-separated plans")
    parser.add_argument("--plan", default="DS1", help="merl-vs-published: the plan of the in-plane fit")
    parser.add_argument("--budgets", default="6,8,10,12,16,20,25,30",
                        help="acquisition: comma-separated numbers of readings (each >= 6)")
    parser.add_argument("--random-plans", type=int, default=3, metavar="N",
                        help="acquisition: random plans per material and budget (their median is scored)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="acquisition: run the materials on this Dask scheduler, e.g. tcp://host:8786 (default: "
                             "DASK_SCHEDULER_ADDRESS, else a local cluster when there are several materials)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="acquisition: local cluster worker processes (default: one per core; 1 runs every "
                             "material in this process)")
    parser.add_argument("--size", type=int, default=128, metavar="N",
                        help="appearance: sphere images of N x N pixels (default 128)")
    parser.add_argument("--cost", default="paper", choices=["paper", "appearance"],
                        help="ablation, merl-vs-published: the ABC fit's cost (default paper: Eq. 4, as the paper's "
                             "figures were made; appearance: brdfx's default)")
    parser.add_argument("--convention", default="chitnis2024", choices=["chitnis2024", "loew2012"],
                        help="ABC convention of the fits: chitnis2024 (the paper's Eq. 3, default) or loew2012 "
                             "(the published MERL fits' k = 1/pi)")
    add_force_option(parser)
    parser.add_argument("--json", action="store_true", help="print the table (ablation) or the summary "
                                                               "(merl-vs-published) as one JSON document")


def run(args: argparse.Namespace) -> int:
    import json

    import brdfx.studies.ablation as study
    from brdfx.cli.progress import progress_lines
    from brdfx.errors import InputError
    from brdfx.measurement.plan_file import get_plan

    out = args.output or f"out/study-{args.study}"
    if args.study == "appearance":
        return _appearance(args, out)
    if args.study == "acquisition":
        import brdfx.studies.acquisition as acquisition_study

        study.check_output(out, list(acquisition_study.ACQUISITION_FILES), force=args.force)
        return _acquisition(args, out)
    if args.study == "ablation":
        if not args.materials:
            raise InputError("study ablation: name at least one material (e.g. gold merl/tungsten-carbide)")
        study.check_output(out, study.ablation_files(args.materials), force=args.force)
        plans = tuple(p.strip() for p in args.plans.split(",") if p.strip())
        if not plans:
            raise InputError(f"--plans {args.plans!r}: name at least one plan (e.g. DS1,DS2,DS3,DS4)")
        for p in plans:
            get_plan(p)
        studies = study.ablation(args.materials, plans, convention=args.convention, cost=args.cost,
                                 progress=progress_lines())
        path = study.write_ablation(studies, out, force=args.force)
        rows = study.table_rows(studies)
        if args.json:
            print(json.dumps({"study": "ablation", "output": str(path), "rows": rows}, indent=1))
            return 0
        print(study.rows_to_markdown(rows, ("material", "fit", "n_fit_samples", "cost_eq4", "glossy_rrmse",
                                            "median_rrmse_by_incidence", "delta_e00_mean", "converged")), end="")
        print(f"wrote {path}/ (fit-*.png, rrmse-vs-incidence.png, rrmse-boxplots.png, delta-e00-boxplots.png, "
              f"ablation.md, ablation.csv, study.json)")
        return 0
    study.check_output(out, list(study.COMPARISON_FILES), force=args.force)
    get_plan(args.plan)
    names = [n.split("/", 1)[1] if n.startswith("merl/") else n for n in args.materials]
    if names:
        from brdfx.materials.merl_nbrdf import material_names

        unknown = sorted(set(names) - set(material_names()))
        if unknown:
            raise InputError(f"no MERL material named {unknown[0]!r} (see 'brdfx materials')")
    summary = study.compare_with_published(names or None, args.plan, convention=args.convention, cost=args.cost,
                                           progress=progress_lines())
    path = study.write_comparison(summary, out, force=args.force)
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "rows"}, indent=1))
    else:
        print(study.comparison_text(summary))
        print(f"wrote {path}/ (merl-vs-published.csv, .md, .png, study.json)")
    return 0


def _acquisition(args: argparse.Namespace, out: str) -> int:
    import json
    import os
    import sys
    from contextlib import ExitStack

    import brdfx.studies.acquisition as acquisition_study
    from brdfx.cli.progress import progress_lines
    from brdfx.errors import InputError

    try:
        budgets = tuple(int(b) for b in args.budgets.split(",") if b.strip())
    except ValueError:
        raise InputError(f"--budgets {args.budgets!r}: expected comma-separated whole numbers") from None
    if args.random_plans < 1:
        raise InputError("--random-plans: expected at least 1")
    if args.materials:
        materials = list(args.materials)
    else:
        from brdfx.materials.merl_nbrdf import material_names
        from brdfx.materials.simulated import MATERIALS

        materials = list(MATERIALS) + [f"merl/{n}" for n in material_names()]
    from brdfx.acquisition.virtual.sample import open_sample

    for m in materials:   # every name checked before the first fit
        open_sample(m)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: need at least 1")
    from brdfx.batch.runner import dask_installed, open_client

    remote = args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    local = len(materials) > 1 and (args.workers or os.cpu_count() or 1) > 1 and dask_installed()
    with ExitStack() as owned:
        client = None
        if remote or local:
            client, resources = open_client(args.scheduler, args.workers)
            for resource in resources:
                owned.callback(resource.close)
            print(f"brdfx study acquisition: {len(materials)} materials on "
                  f"{len(client.scheduler_info().get('workers', {}))} Dask workers at {client.scheduler.address}",
                  file=sys.stderr)
        summary = acquisition_study.acquisition_study(materials, budgets, random_plans=args.random_plans,
                                                      progress=progress_lines(), client=client)
    path = acquisition_study.write_acquisition_study(summary, out, force=args.force)
    if args.json:
        print(json.dumps({"curves": summary["curves"], "goals": summary["goals"]}, indent=1))
        return 0
    print(acquisition_study.goals_text(summary))
    print(f"wrote {path}/ (acquisition.png, acquisition.md, acquisition.csv, study.json)")
    return 0


def _appearance(args: argparse.Namespace, out: str) -> int:
    import json

    import brdfx.studies.appearance as appearance
    from brdfx.cli.progress import progress_lines
    from brdfx.studies.ablation import check_output, rows_to_markdown

    appearance.check_arguments(args.materials, args.size)
    check_output(out, appearance.appearance_files(args.materials), force=args.force)
    studies = appearance.appearance_study(args.materials, size=args.size, progress=progress_lines())
    path = appearance.write_appearance(studies, out, force=args.force)
    rows, summary = appearance.table_rows(studies), appearance.summary_rows(studies)
    if args.json:
        print(json.dumps({"study": "appearance", "output": str(path), "rows": rows, "summary": summary}, indent=1))
        return 0
    print(rows_to_markdown(rows, appearance.TABLE_COLUMNS) + "\n" + rows_to_markdown(summary, appearance.SUMMARY_COLUMNS),
          end="")
    print(f"wrote {path}/ (appearance.md, appearance.csv, appearance.json, appearance-*.png)")
    return 0
