"""``brdfx train NAME|FILE``: train a spectral model of Objective B (default: the Section 4.2 MLP, loss Eq. 6).

``--model`` picks the model: ``paper-mlp`` (default, the paper's network, as below), ``spectral-abc``,
``hybrid`` (:mod:`brdfx.hybrid`) or ``auto``, which cross-validates all three over the training incident
angles (:mod:`brdfx.model_selection`; Table 2's test angles untouched), prints the CV table and trains
the winner. Other models than ``paper-mlp`` write ``<name>-<model>.brdfx``, ``fig10_curves.png``,
``fig11_rrmse.png`` and ``summary.json`` into ``out/<name>-<model>/`` (``out/<name>-auto/`` for auto).

Writes into the output folder (default ``out/<name>-mlp/``): the MLP artifact ``<name>-mlp.brdfx``, the
figures ``fig10_curves.png`` (Fig. 10 at theta_i = -50°), ``fig11_rrmse.png`` (Fig. 11) and
``training.png``, and ``summary.json``. ``--compare-abc`` also fits the spectral ABC on the same
training angles, exports it (``<name>-spectral-abc.brdfx``) and adds ``compare_abc_mlp.png``;
``--reduced-study`` trains and fits both models on fewer incident angles and on DS2-DS4's pairs
(``reduced_study.png``, ``reduced_study.csv``). The files are made in a folder beside the target and moved
in when complete; an existing one is replaced only with ``--force``, and other files there are kept.
"""

from __future__ import annotations

import argparse
import sys

from brdfx.cli.outputs import add_force_option

FIG10_THETA_I_DEG = -50.0
SUMMARY_FILE = "summary.json"
FIGURES = ("fig10_curves.png", "fig11_rrmse.png", "training.png")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("material", help="a spectral material: gold, gonio, cn, mag, thinfilm, colourtravel, pearl, "
                                         "or a spectral measurement file")
    parser.add_argument("--model", choices=["paper-mlp", "spectral-abc", "hybrid", "auto"], default="paper-mlp",
                        help="the spectral model (default paper-mlp, the paper's 3 x 10 network); auto chooses by "
                             "cross-validation over whole training incident angles and prints the CV table")
    parser.add_argument("--gamma", type=float, default=3.0,
                        help="Eq. 6 weight exp(-gamma |theta_i - theta_r|) (default 3; 0 = plain MSE)")
    parser.add_argument("--gamma-unit", choices=["deg", "rad"], default="rad",
                        help="unit of |theta_i - theta_r| in Eq. 6: rad (default; reproduces the paper's reported "
                             "accuracy) or deg (Eq. 6 as printed: only samples within ~2° of the mirror train)")
    parser.add_argument("--epochs", type=int, default=30, help="training epochs (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the initial weights and shuffling (default 0)")
    parser.add_argument("--batch-size", type=int, default=256, help="minibatch size (default 256)")
    parser.add_argument("--compare-abc", action="store_true",
                        help="also fit and export the spectral ABC on the same training angles and compare "
                             "(about 7 s of CPU more)")
    parser.add_argument("--reduced-study", action="store_true",
                        help="test error of both models against fewer training angles / DS2-DS4 pairs "
                             "(about 12 s of CPU more)")
    parser.add_argument("-o", "--output", help="output folder (default out/<name>-mlp; out/<name>-<model> for others)")
    add_force_option(parser)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON instead of tables")


def _output_name(material: str, suffix: str = "mlp") -> str:
    """``<stem>-<suffix>``: the material argument's output stem (a file's own stem, ``virtual.csv`` ->
    ``virtual-mlp``, whatever its measurement is called); a stem already ending in ``-<suffix>`` is kept."""
    from brdfx.pipeline import output_stem

    stem = output_stem(material)
    return stem if stem.endswith(f"-{suffix}") else f"{stem}-{suffix}"


def _planned_files(name: str, args: argparse.Namespace, model: str) -> list[str]:
    """Every top-level entry the run writes into the output folder (checked against --force before training)."""
    if model != "paper-mlp":
        return [f"{name}.brdfx", *FIGURES[:2], SUMMARY_FILE] if model != "auto" else [SUMMARY_FILE]
    files = [f"{name}.brdfx"]
    if args.compare_abc:
        files.append(f"{name[:-len('-mlp')]}-spectral-abc.brdfx")
    files += FIGURES
    if args.compare_abc:
        files.append("compare_abc_mlp.png")
    if args.reduced_study:
        files += ["reduced_study.png", "reduced_study.csv"]
    return files + [SUMMARY_FILE]


def _status(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _score_line(label: str, s: dict) -> str:
    return (f"{label:14s} {s['glossy_median']:10.4f} {s['glossy_overall']:10.4f} {s['all_overall']:10.4f}")


def _print_tables(summary: dict) -> None:
    mlp = summary["mlp"]
    training = mlp["training"]
    print(f"{summary['material']}: spectral MLP (3 x 10 tanh, Eq. 6 gamma={training['gamma']:g}/"
          f"{mlp['gamma_unit']}), "
          f"{training['epochs']} epochs in {training['duration_s']:.1f} s, kept epoch {mlp['loss']['best_epoch']}")
    print(f"  train theta_i: {', '.join(f'{a:g}' for a in training['split']['train_incident_angles_deg'])}")
    print(f"  test  theta_i: {', '.join(f'{a:g}' for a in training['split']['test_incident_angles_deg'])}")
    print(f"  Eq. 6 loss: train {mlp['loss']['train_loss_eq6']:.4g}, test {mlp['loss']['test_loss_eq6']:.4g}")
    print()
    print("relative RMSE (Eq. 5) on the test incident angles")
    print(f"{'model':14s} {'glossy med':>10s} {'glossy':>10s} {'all θr':>10s}")
    for model, s in summary["scores"].items():
        print(_score_line(model, s))
    print()
    waves = list(summary["scores"]["mlp"]["glossy_by_wavelength"])
    shown = [w for w in waves if float(w) % 50 == 0]
    print("glossy Eq. 5 per wavelength, median over test theta_i")
    print(f"{'model':14s} " + " ".join(f"{w + 'nm':>8s}" for w in shown))
    for model, s in summary["scores"].items():
        print(f"{model:14s} " + " ".join(f"{s['glossy_by_wavelength'][w]['median']:8.4f}" for w in shown))
    if summary.get("reduced_study"):
        print()
        print("reduced data: test relative RMSE (Eq. 5, glossy, median) against training pairs")
        print(f"{'training subset':32s} {'pairs':>6s} {'θi':>3s} {'mlp':>10s} {'spectral-abc':>13s}")
        for row in summary["reduced_study"]:
            cells = [f"{row[m]['glossy_median']:.4f}" if "glossy_median" in row.get(m, {}) else "n/a"
                     for m in ("mlp", "spectral-abc")]
            print(f"{row['subset']:32s} {row['n_pairs']:6d} {row['n_incident']:3d} {cells[0]:>10s} {cells[1]:>13s}")
    _print_appearance(summary)
    print()
    print(f"wrote {summary['output']}: " + ", ".join(summary["files"]))


def _reduced_csv(rows: list[dict]) -> str:
    lines = ["subset,n_pairs,n_incident,n_samples,model,glossy_median,glossy_overall,all_overall,error"]
    for r in rows:
        for model in ("mlp", "spectral-abc"):
            s = r.get(model, {})
            cells = [f"{s[k]:.6g}" if k in s else "" for k in ("glossy_median", "glossy_overall", "all_overall")]
            err = s.get("error", "").replace(",", ";")
            lines.append(f"{r['subset']},{r['n_pairs']},{r['n_incident']},{r['n_samples']},{model},"
                         + ",".join(cells) + f",{err}")
    return "\n".join(lines) + "\n"


def _train(m, split, config, args: argparse.Namespace, name: str):
    """Train the MLP (and, with --compare-abc, fit the spectral ABC); returns (mlp, abc or None, scores)."""
    from brdfx.fitting.mlp import train_mlp
    from brdfx.fitting.spectral import compare_spectral_models, spectral_scores

    from brdfx.cli.progress import progress_bar

    if args.compare_abc:
        _status(f"training the MLP, then fitting the spectral ABC (Eq. 4) to the same {len(split.train)} pairs")
    with progress_bar(f"training {name}", "epoch") as bar:
        def on_epoch(rec: dict) -> None:
            bar(rec["epoch"], config.epochs, f"train={rec['train_loss']:.3g}, test={rec['test_loss']:.3g}")

        if args.compare_abc:
            comparison = compare_spectral_models(m, config, split=split, on_epoch=on_epoch)
            return comparison.mlp, comparison.abc, comparison.scores
        trained = train_mlp(m, config, split=split, on_epoch=on_epoch)
        return trained, None, {"mlp": spectral_scores(split.test, trained.predict_measurement(split.test))}


def _multi_angle(m, predict) -> dict | None:
    """The multi-angle colour of a trained model against the measurement (spectral CIELAB, D65 and the 10°
    observer; :func:`brdfx.fitting.abc.appearance_metrics`) at the trade's geometries: 45° illumination is one
    of Table 2's training angles, so this is the model's colour where it was trained, not a held-out score."""
    from brdfx.fitting.abc import appearance_metrics

    appearance = appearance_metrics(predict(m), m)
    return None if appearance is None else {**appearance, "note": "45° illumination is a training incident angle"}


def _write_artifacts(tmp, name: str, trained, abc, scores: dict, split, appearance: dict | None) -> list[str]:
    from brdfx.artifact.document import write_abc_artifact
    from brdfx.fitting.spectral import score_summary

    _status("writing the MLP artifact (ONNX) ...")
    metrics = {**trained.loss_metrics(), **score_summary(scores["mlp"]), "appearance": appearance}
    files = [trained.to_artifact(tmp / f"{name}.brdfx", metrics=metrics).path.name]
    if abc is not None:
        abc_name = f"{name[:-len('-mlp')]}-spectral-abc"
        abc_metrics = {"cost_eq4": abc.cost, "train_glossy_rrmse": abc.metrics.get("glossy_rrmse"),
                       "train_incident_angles_deg": [float(a) for a in split.train_angles],
                       **score_summary(scores["spectral-abc"])}
        files.append(write_abc_artifact(abc.parameters, tmp / f"{abc_name}.brdfx", name=abc_name,
                                        metrics=abc_metrics, provenance=trained.provenance).name)
    return files


def _write_figures(tmp, label: str, test, trained, scores: dict, compared: bool, reduced, wavelengths_nm,
                   config) -> list[str]:
    """Figs. 10 and 11, the loss curves and, when asked for, the comparison and reduced-data figures."""
    import brdfx.studies.figures as figs
    from brdfx.fileio import atomic_write_text

    theta = FIG10_THETA_I_DEG if FIG10_THETA_I_DEG in test.incident_angles else float(test.incident_angles[0])
    figs.plot_curves(test, lambda ti, tr: trained.predict_grid(ti, tr, wavelengths_nm), theta,
                     tmp / "fig10_curves.png",
                     title=f"{label}: measured (points) and MLP-predicted (lines) BRDF at θi = {theta:g}° (test angle)")
    figs.plot_rrmse_boxes(scores["mlp"], test, tmp / "fig11_rrmse.png",
                          title=f"{label}: MLP relative RMSE on the test θi, glossy region (one point per θi)")
    figs.plot_training(trained.history, trained.best_epoch, tmp / "training.png",
                       title=f"{label}: Eq. 6 loss (γ = {config.gamma:g}/{config.gamma_unit})")
    files = list(FIGURES)
    if compared:
        figs.plot_model_comparison(scores, tmp / "compare_abc_mlp.png",
                                   title=f"{label}: spectral ABC vs MLP on Table 2's test θi")
        files.append("compare_abc_mlp.png")
    if reduced is not None:
        figs.plot_reduced_study({label: reduced}, tmp / "reduced_study.png")
        atomic_write_text(tmp / "reduced_study.csv", _reduced_csv(reduced))
        files += ["reduced_study.png", "reduced_study.csv"]
    return files


def _summary(m, target, files: list[str], trained, abc, scores: dict, reduced, config, appearance) -> dict:
    """``summary.json``: where everything went, the training record and the scores."""
    summary = {
        "material": m.name, "output": str(target), "files": files + [SUMMARY_FILE],
        "mlp": {"artifact": str(target / files[0]),
                "training": {**trained.model_dict()["training"], "lr_decay": config.lr_decay},
                "gamma_unit": config.gamma_unit,
                "loss": trained.loss_metrics(), "history": trained.history},
        "scores": scores, "appearance": appearance,
    }
    if abc is not None:
        summary["spectral_abc"] = {"artifact": str(target / files[1]), "parameters": abc.parameters.to_dict(),
                                   "cost_eq4": abc.cost, "seconds": abc.time_s}
    if reduced is not None:
        summary["reduced_study"] = reduced
    return summary


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from brdfx.errors import naming
    from brdfx.fileio import check_outputs
    from brdfx.fitting.mlp import TrainingConfig, require_spectral, table2_split
    from brdfx.fitting.spectral import reduced_data_study
    from brdfx.materials import load as load_material

    if args.model != "paper-mlp" and (args.compare_abc or args.reduced_study):
        from brdfx.errors import InputError

        raise InputError("--compare-abc and --reduced-study go with --model paper-mlp (the paper's comparison); "
                         "benchmarks/bench_spectral_models.py --reduced compares every model")
    config = TrainingConfig(gamma=args.gamma, gamma_unit=args.gamma_unit, epochs=args.epochs, seed=args.seed,
                            batch_size=args.batch_size)
    m = load_material(args.material)
    source = args.material if Path(args.material).exists() else None
    with naming(source):
        require_spectral(m)
        split = table2_split(m)
    suffix = "mlp" if args.model == "paper-mlp" else args.model
    name = _output_name(args.material, suffix)
    stem = name[:-len(suffix) - 1]
    target = Path(args.output or Path("out") / name)
    check_outputs(target, _planned_files(name, args, args.model), force=args.force)
    cv = None
    if args.model == "auto":
        from brdfx.fitting.selection import cross_validate
        from brdfx.fitting.spectral import MODELS

        _status(f"cross-validating {', '.join(MODELS)} over the {len(split.train_angles)} training incident angles ...")
        with naming(source):
            cv = cross_validate(m, config=config, split=split,
                                on_fold=lambda model, j: _status(f"  {model}: fold {j + 1} done"))
        _print_cv(cv)
    model_name = cv.choice if cv is not None else args.model
    if model_name != "paper-mlp":
        return _run_model(args, model_name, m, split, config, target, stem, source, cv)
    name = f"{stem}-mlp"
    with naming(source):
        trained, abc, scores = _train(m, split, config, args, name)
        reduced = None
        if args.reduced_study:
            _status("reduced-data study: training and fitting both models on each subset ...")
            reduced = reduced_data_study(m, config, on_row=lambda r: _status(
                f"  {r['subset']}: {r['n_pairs']} pairs done"))

    appearance = _multi_angle(m, trained.predict_measurement)

    def build(tmp: Path) -> dict:
        files = _write_artifacts(tmp, name, trained, abc, scores, split, appearance)
        files += _write_figures(tmp, stem, split.test, trained, scores, abc is not None, reduced,
                                m.wavelengths_nm, config)
        return _save_summary(tmp, _summary(m, target, files, trained, abc, scores, reduced, config, appearance), cv)

    return _write_and_report(target, build, args, _print_tables)


def _save_summary(tmp, summary: dict, cv) -> dict:
    """Write ``summary.json`` (with the cross-validation, if any) into the folder being assembled."""
    import json

    from brdfx.fileio import atomic_write_text

    if cv is not None:
        summary["cross_validation"] = cv.to_dict()
    atomic_write_text(tmp / SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")
    return summary


def _write_and_report(target, build, args, print_tables) -> int:
    """Assemble the output folder with ``build`` and print its summary (JSON or tables)."""
    import json

    from brdfx.fileio import write_into

    summary = write_into(target, build, force=args.force)
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print_tables(summary)
    return 0


def _print_cv(cv) -> None:
    import numpy as np

    print("cross-validation over the training incident angles (Table 2's test angles untouched)")
    print("  folds (held-out theta_i): " + " | ".join(", ".join(f"{a:g}" for a in f) for f in cv.folds))
    print(f"{'model':14s} {'CV glossy med':>13s} {'sd':>8s} {'train s':>8s}")
    for model, scores in cv.scores.items():
        mark = "  <- chosen" if model == cv.choice else ""
        print(f"{model:14s} {np.mean(scores):13.4f} {np.std(scores):8.4f} {cv.seconds[model]:8.1f}{mark}")
    for model, error in cv.errors.items():
        print(f"{model:14s} not trainable here: {error}")
    print()


def _run_model(args, model_name: str, m, split, config, target, name: str, source, cv) -> int:
    """Train ``model_name`` (spectral-abc or hybrid) on the Table 2 split, score, export and plot it."""
    import brdfx.studies.figures as figs
    from brdfx.artifact.document import write_abc_artifact, write_hybrid_artifact
    from brdfx.errors import naming
    from brdfx.fitting.spectral import fit_model, score_summary, spectral_scores

    _status(f"fitting the {model_name} model to the {len(split.train_angles)} training incident angles ...")
    with naming(source):
        fitted = fit_model(model_name, split, config)
    test = split.test
    scores = {model_name: spectral_scores(test, fitted.predict(test))}
    appearance = _multi_angle(m, fitted.predict)
    art_name = f"{name}-{model_name}"

    def build(tmp):
        metrics = {"train_incident_angles_deg": [float(a) for a in split.train_angles],
                   **score_summary(scores[model_name]), "appearance": appearance}
        if model_name == "hybrid":
            art = write_hybrid_artifact(fitted.model, tmp / f"{art_name}.brdfx", name=art_name, metrics=metrics,
                                        provenance=m.provenance)
        else:
            art = write_abc_artifact(fitted.model.parameters, tmp / f"{art_name}.brdfx", name=art_name,
                                     metrics={"cost_eq4": fitted.model.cost, **metrics}, provenance=m.provenance)
        wl = m.wavelengths_nm
        theta = FIG10_THETA_I_DEG if FIG10_THETA_I_DEG in test.incident_angles else float(test.incident_angles[0])
        figs.plot_curves(test, lambda ti, tr: fitted.predict(_pairs(m, ti, tr)), theta, tmp / "fig10_curves.png",
                         title=f"{name}: measured (points) and {model_name} (lines) BRDF at θi = {theta:g}° (test angle)")
        figs.plot_rrmse_boxes(scores[model_name], test, tmp / "fig11_rrmse.png",
                              title=f"{name}: {model_name} relative RMSE on the test θi, glossy region")
        files = [art.name, "fig10_curves.png", "fig11_rrmse.png", SUMMARY_FILE]
        summary = {"material": m.name, "model": model_name, "output": str(target), "files": files,
                   "artifact": str(target / art.name), "training_seconds": round(fitted.seconds, 3),
                   "train_incident_angles_deg": [float(a) for a in split.train_angles],
                   "test_incident_angles_deg": [float(a) for a in split.test_angles],
                   "wavelengths_nm": [float(x) for x in wl], "scores": scores, "appearance": appearance}
        return _save_summary(tmp, summary, cv)

    return _write_and_report(target, build, args, _print_model_tables)


def _print_model_tables(summary: dict) -> None:
    model = summary["model"]
    print(f"{summary['material']}: {model} trained in {summary['training_seconds']:.1f} s on theta_i "
          + ", ".join(f"{a:g}" for a in summary["train_incident_angles_deg"]))
    print("relative RMSE (Eq. 5) on the test incident angles")
    print(f"{'model':14s} {'glossy med':>10s} {'glossy':>10s} {'all θr':>10s}")
    print(_score_line(model, summary["scores"][model]))
    _print_appearance(summary)
    print()
    print(f"wrote {summary['output']}: " + ", ".join(summary["files"]))


def _print_appearance(summary: dict) -> None:
    from brdfx.cli.outputs import appearance_lines

    if summary.get("appearance"):
        print()
        print("\n".join(appearance_lines({"appearance": summary["appearance"]})) + " (45° is a training angle)")


def _pairs(m, theta_i, theta_r):
    """A measurement shell with ``m``'s wavelengths at the pairs (theta_i, theta_r), for a model's predict."""
    import numpy as np

    from brdfx.measurement.core import Measurement

    ti, tr = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (theta_i, theta_r))
    return Measurement(theta_i=ti, theta_r=tr, values=np.zeros((len(ti), len(m.wavelengths_nm))),
                       wavelengths_nm=m.wavelengths_nm, name=m.name)
