"""Study of the spectral models of Objective B on every simulated material, over 5 seeds.

    .venv/bin/python benchmarks/bench_spectral_models.py [--seeds 5] [--materials gold,gonio,...]
        [--reduced] [--auto] [-o out/bench_spectral_models]

For each material (gold, gonio, cn, mag, thinfilm, colourtravel, pearl) and each model (``paper-mlp``,
``spectral-abc``, ``hybrid``; :mod:`brdfx.fitting.selection`), trained on Table 2's training incident
angles and scored on its held-out test angles: the median per-wavelength relative RMSE (Eq. 5) over the
glossy region at 1° steps (:func:`brdfx.fitting.spectral.spectral_scores`), and the training time.
Seed k is the k-th repeated measurement run of the material (:func:`brdfx.materials.simulated.simulate`,
``repeat=k``: another instrument-noise draw; k = 0 is the default measurement) and, for the MLP, the
initial weights and shuffling (``TrainingConfig(seed=k)``); the table shows mean ± sd over the seeds.
The goals of issue 13 are checked at the end (≤ 0.08 on the goniochromatic materials, ≤ 0.03 on gold,
cn, mag, never worse than the paper MLP, training ≤ 10 s). ``--auto`` also runs ``brdfx train --model
auto``'s cross-validation (seed 0) and reports whether its choice is within 10 % of the best model on
the test angles; ``--reduced`` the reduced-data study (fewer training incident angles, DS2-DS4 pairs;
seed 0) for the three models. A figure (mean ± sd bars) and the raw numbers (JSON) go to ``-o``.
The machine may be shared: the times are wall-clock on whatever cores the run got.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

MATERIALS = ("gold", "gonio", "cn", "mag", "thinfilm", "colourtravel", "pearl")
GOAL_GONIO, GOAL_PLAIN, GOAL_SECONDS = 0.08, 0.03, 10.0


def run_seed(material: str, seed: int, models: tuple[str, ...]) -> dict:
    from brdfx.fitting.mlp import TrainingConfig, table2_split
    from brdfx.fitting.spectral import fit_model, spectral_scores
    from brdfx.materials import simulated

    m = simulated.simulate(material, repeat=seed)
    split = table2_split(m)
    out = {}
    for name in models:
        fitted = fit_model(name, split, TrainingConfig(seed=seed))
        score = spectral_scores(split.test, fitted.predict(split.test))["glossy_median"]
        out[name] = {"glossy_median": score, "seconds": fitted.seconds}
    return out


def plot(results: dict, models: tuple[str, ...], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from brdfx.studies.figures import MODEL_COLOURS

    materials = list(results)
    x = np.arange(len(materials))
    width = 0.8 / len(models)
    fig, ax = plt.subplots(figsize=(9, 4))
    for j, model in enumerate(models):
        vals = np.array([[r[model]["glossy_median"] for r in results[mat]] for mat in materials])
        ax.bar(x + (j - (len(models) - 1) / 2) * width, vals.mean(1), width, yerr=vals.std(1), capsize=3,
               color=MODEL_COLOURS.get({"paper-mlp": "mlp"}.get(model, model)), label=model)
    ax.axhline(GOAL_GONIO, color="grey", ls="--", lw=0.8, label=f"goal {GOAL_GONIO} (goniochromatic)")
    ax.axhline(GOAL_PLAIN, color="grey", ls=":", lw=0.8, label=f"goal {GOAL_PLAIN} (gold, cn, mag)")
    ax.set_xticks(x, materials)
    ax.set_yscale("log")
    ax.set_ylabel("test glossy Eq. 5, median over θi × λ")
    ax.set_title(f"Table 2 test angles, mean ± sd over {len(next(iter(results.values())))} seeds")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both", axis="y")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> None:
    from brdfx.fitting.spectral import MODELS
    from brdfx.materials.simulated import GONIOCHROMATIC

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--materials", default=",".join(MATERIALS))
    ap.add_argument("--reduced", action="store_true", help="also the reduced-data study (seed 0)")
    ap.add_argument("--auto", action="store_true", help="also check --model auto's choice (seed 0)")
    ap.add_argument("-o", "--output", default="out/bench_spectral_models")
    args = ap.parse_args()
    materials = tuple(args.materials.split(","))
    out = Path(args.output)
    results: dict[str, list[dict]] = {}
    started = time.perf_counter()
    for material in materials:
        results[material] = [run_seed(material, k, MODELS) for k in range(args.seeds)]
        print(f"  {material} done ({time.perf_counter() - started:.0f} s)", flush=True)

    print(f"\nmedian per-wavelength relative RMSE (Eq. 5), glossy region at 1° steps, Table 2 test angles; "
          f"mean ± sd over {args.seeds} seeds; training seconds (mean)")
    print(f"{'material':13s} " + " ".join(f"{m:>24s}" for m in MODELS))
    failures = []
    for material, runs in results.items():
        cells = []
        for model in MODELS:
            v = np.array([r[model]["glossy_median"] for r in runs])
            t = np.mean([r[model]["seconds"] for r in runs])
            cells.append(f"{v.mean():.4f} ± {v.std():.4f} ({t:4.1f} s)")
        print(f"{material:13s} " + " ".join(f"{c:>24s}" for c in cells))
        h = np.array([r["hybrid"]["glossy_median"] for r in runs])
        p = np.array([r["paper-mlp"]["glossy_median"] for r in runs])
        goal = GOAL_GONIO if material in GONIOCHROMATIC else GOAL_PLAIN
        if h.mean() > goal:
            failures.append(f"{material}: hybrid {h.mean():.4f} > goal {goal}")
        if np.any(h > p):
            failures.append(f"{material}: hybrid worse than the paper MLP on {int(np.sum(h > p))} seed(s)")
        if max(r["hybrid"]["seconds"] for r in runs) > GOAL_SECONDS:
            failures.append(f"{material}: hybrid training over {GOAL_SECONDS} s")
    print("goals: " + ("all met" if not failures else "; ".join(failures)))
    plot(results, MODELS, out / "models_by_material.png")
    report = {"seeds": args.seeds, "results": results}

    if args.auto:
        from brdfx.fitting.selection import cross_validate
        from brdfx.materials import simulated

        print("\n--model auto (seed 0): CV choice vs the best model on the test angles")
        report["auto"] = {}
        for material in materials:
            cv = cross_validate(simulated.simulate(material))
            test = {m: results[material][0][m]["glossy_median"] for m in MODELS}
            best = min(test, key=test.get)
            ratio = test[cv.choice] / test[best]
            report["auto"][material] = {"cv": cv.to_dict(), "test": test, "ratio_to_best": ratio}
            print(f"{material:13s} chose {cv.choice:13s} (CV " + ", ".join(f"{m} {v:.4f}" for m, v in cv.means.items())
                  + f"); test best {best}; chosen/best = {ratio:.3f} " + ("ok" if ratio <= 1.1 else "NOT within 10 %"))

    if args.reduced:
        from brdfx.fitting.spectral import reduced_data_study
        from brdfx.materials import simulated

        print("\nreduced data (seed 0): test glossy Eq. 5 median against training subsets")
        report["reduced"] = {}
        names = ("mlp", "spectral-abc", "hybrid")
        for material in materials:
            rows = reduced_data_study(simulated.simulate(material), models=names)
            report["reduced"][material] = rows
            print(f"{material}:")
            for r in rows:
                cells = [f"{r[m]['glossy_median']:.4f}" if "glossy_median" in r.get(m, {}) else "n/a" for m in names]
                print(f"  {r['subset']:32s} {r['n_pairs']:5d} pairs {r['n_incident']:3d} θi  "
                      + "  ".join(f"{m} {c}" for m, c in zip(names, cells)))
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(report, indent=1, default=float) + "\n")
    print(f"\nwrote {out / 'models_by_material.png'}, {out / 'results.json'} "
          f"({time.perf_counter() - started:.0f} s in all; the machine may be shared)")


if __name__ == "__main__":
    main()
