"""How the Eq. 6 weight gamma changes the spectral MLP's test error (the README's gamma table).

    .venv/bin/python examples/mlp_gamma_sweep.py [--materials gold gonio] [--gammas 3 1 0.3 0.1 0.05236 0.03 0]
                                                 [--epochs 30] [--seed 0]

For each material and gamma (per degree; 0.05236/° = 3/rad), trains the Section 4.2 network on Table 2's
training angles and prints Eq. 5 on the test angles: the glossy median over (theta_i, lambda) (Fig. 11's
data), the glossy overall value and the value over every theta_r. About 5 s per training.
"""

from __future__ import annotations

import argparse
import math

from brdfx.fitting.mlp import TrainingConfig, table2_split, train_mlp
from brdfx.materials.simulated import simulate
from brdfx.fitting.spectral import spectral_scores


def sweep(materials: list[str], gammas: list[float], epochs: int = 30, seed: int = 0) -> list[dict]:
    """One row per (material, gamma): the three Eq. 5 summaries on Table 2's test angles."""
    rows = []
    for name in materials:
        m = simulate(name)
        split = table2_split(m)
        for gamma in gammas:
            trained = train_mlp(m, TrainingConfig(gamma=gamma, gamma_unit="deg", epochs=epochs, seed=seed), split=split)
            s = spectral_scores(split.test, trained.predict_measurement(split.test))
            rows.append({"material": name, "gamma_per_deg": gamma, "best_epoch": trained.best_epoch,
                         **{k: s[k] for k in ("glossy_median", "glossy_overall", "all_overall")}})
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", nargs="+", default=["gold", "gonio"])
    parser.add_argument("--gammas", nargs="+", type=float, default=[3.0, 1.0, 0.3, 0.1, 3 * math.pi / 180, 0.03, 0.0])
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"{'material':8s} {'gamma/deg':>9s} {'epoch':>5s} {'glossy med':>10s} {'glossy':>8s} {'all θr':>8s}")
    for r in sweep(args.materials, args.gammas, args.epochs, args.seed):
        print(f"{r['material']:8s} {r['gamma_per_deg']:9.4g} {r['best_epoch']:5d} {r['glossy_median']:10.4f} "
              f"{r['glossy_overall']:8.4f} {r['all_overall']:8.3g}", flush=True)


if __name__ == "__main__":
    main()
