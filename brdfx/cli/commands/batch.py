"""``brdfx batch fit|train|export|validate SOURCE... [-o DIR]``: one step over a catalogue, on Dask.

A SOURCE is a folder, a glob, a list file (one SOURCE per line) or built-in names (``merl/*``). The
batch runs on an embedded local cluster (one worker process per core) unless ``--scheduler`` or
``DASK_SCHEDULER_ADDRESS`` names a real one (:mod:`brdfx.batch`). Shows one progress bar over the
materials (and Dask's dashboard link when one runs), writes ``DIR/summary.csv``, ``summary.json`` and
``report.html``, and prints the worst materials. A rerun skips what is done. Exit code 1 when a
material failed.
"""

from __future__ import annotations

import argparse
import os
import sys

TASKS = ("fit", "train", "export", "validate")
WORST_SHOWN = 5


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("task", choices=TASKS, help="the step run on every material")
    parser.add_argument("sources", nargs="+", metavar="SOURCE",
                        help="a folder, glob, list file (.txt/.lst), measurement file, artifact folder or built-in "
                             "names such as 'merl/*' (quote globs)")
    parser.add_argument("-o", "--output", default="batch", metavar="DIR", help="output folder (default ./batch)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="a Dask scheduler, e.g. tcp://host:8786 (default: DASK_SCHEDULER_ADDRESS, else a local "
                             "cluster)")
    parser.add_argument("--workers", type=int, metavar="N", help="local cluster: worker processes (default: one per core)")
    parser.add_argument("--group", type=int, metavar="N",
                        help="materials per Dask task (default: 1 for small batches, up to 100 for large ones)")
    parser.add_argument("--format", "-f", action="append", metavar="FORMAT",
                        help="export: usd, mtlx, exr, artifact or all (comma-separated or repeated; default artifact)")
    parser.add_argument("--plan", help="fit: sampling plan DS1-DS4 or a plan CSV (default: every sample)")
    parser.add_argument("--convention", choices=["chitnis2024", "loew2012"], help="fit: ABC convention")
    parser.add_argument("--spectral", action="store_true", help="fit: one ABC per wavelength band")
    parser.add_argument("--model", choices=["auto", "abc", "hybrid"], help="fit: model (default auto, as 'brdfx fit')")
    parser.add_argument("--cost", choices=["appearance", "paper"], help="fit: cost (default appearance)")
    parser.add_argument("--epochs", type=int, help="train: epochs (default 30)")
    parser.add_argument("--seed", type=int, help="train: seed (default 0)")
    parser.add_argument("--no-thumbnails", action="store_true", help="do not render the report's thumbnails")
    parser.add_argument("--json", action="store_true", help="print the results table as JSON")


def _options(args: argparse.Namespace) -> dict:
    from brdfx.errors import InputError

    given = {"formats": args.format, "plan": args.plan, "convention": args.convention,
             "spectral": args.spectral or None, "model": args.model, "cost": args.cost, "epochs": args.epochs,
             "seed": args.seed}
    flags = {"formats": "--format", "plan": "--plan", "convention": "--convention", "spectral": "--spectral",
             "model": "--model", "cost": "--cost", "epochs": "--epochs", "seed": "--seed"}
    allowed = {"fit": {"plan", "convention", "spectral", "model", "cost"}, "export": {"formats"},
               "train": {"epochs", "seed"},
               "validate": set()}[args.task]
    extra = sorted(k for k, v in given.items() if v is not None and k not in allowed)
    if extra:
        raise InputError(f"'batch {args.task}' takes no {', '.join(flags[k] for k in extra)}")
    options = {k: v for k, v in given.items() if v is not None}
    if args.task == "export":
        from brdfx.converters import parse_formats

        options["formats"] = sorted(parse_formats(args.format or ["artifact"]))
    return options


def run(args: argparse.Namespace) -> int:
    import json
    from contextlib import ExitStack

    from brdfx.batch import run as run_batch
    from brdfx.cli.exit_codes import INVALID, OK
    from brdfx.cli.progress import progress_bar
    from brdfx.errors import InputError

    for flag, value in (("--workers", args.workers), ("--group", args.group)):
        if value is not None and value < 1:
            raise InputError(f"{flag} {value}: need at least 1")
    options = _options(args)
    bars = ExitStack()
    progress, counts = None, {"done": 0, "total": 0}

    def on_start(client, total: int, pending: int) -> None:
        nonlocal progress
        import importlib.util

        info = client.scheduler_info()
        local = not args.scheduler and not os.environ.get("DASK_SCHEDULER_ADDRESS")
        # a local cluster serves the dashboard only with bokeh installed; a remote one says whether it has one
        shown = "dashboard" in info.get("services", {}) and (not local or importlib.util.find_spec("bokeh"))
        link = client.dashboard_link if shown else None
        workers = len(info.get("workers", {}))
        print(f"brdfx batch {args.task}: {total} distinct materials ({total - pending} already done) on {workers} Dask "
              f"workers at {client.scheduler.address}" + (f"; dashboard {link}" if link else ""), file=sys.stderr)
        progress = bars.enter_context(progress_bar(f"batch {args.task}", "material"))
        counts.update(done=total - pending, total=total)
        progress(counts["done"], total)

    def on_row(row: dict) -> None:
        if progress is not None and row["status"] != "skipped":
            counts["done"] += 1
            progress(counts["done"], counts["total"])
            if row["status"] == "failed":
                error = row["error"] if row["error"].startswith(row["material"]) else f"{row['material']}: {row['error']}"
                progress.write(f"failed  {error}")

    with bars:
        rows = run_batch(args.sources, args.task, output=args.output, options=options, scheduler=args.scheduler,
                         n_workers=args.workers, group=args.group, thumbnails=not args.no_thumbnails,
                         on_start=on_start, on_row=on_row)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        _print_summary(args, rows)
    return INVALID if any(r["status"] == "failed" for r in rows) else OK


def _print_summary(args: argparse.Namespace, rows: list[dict]) -> None:
    from pathlib import Path

    from brdfx.batch.report import worst_first

    counts = {s: sum(r["status"] == s for r in rows) for s in ("done", "skipped", "duplicate", "failed")}
    print(f"{len(rows)} materials: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n))
    worst = [r for r in worst_first(rows) if r["status"] == "failed" or r.get("eq5") is not None][:WORST_SHOWN]
    if worst:
        print("worst first (Eq. 5 relative RMSE, glossy region; multi-angle ΔE00):")
        for r in worst:
            if r["status"] == "failed":
                print(f"  failed  {r['error'] if r['error'].startswith(r['material']) else r['material'] + ': ' + r['error']}")
            else:
                de00 = f"ΔE00 {r['de00']:5.2f}" if r.get("de00") is not None else " " * 10
                print(f"  {r['eq5']:.4f}  {de00}  {r['material']}")
    out = Path(args.output)
    print(f"wrote {out / 'summary.csv'}, {out / 'summary.json'}, {out / 'report.html'}")
