"""Benchmark of the designs (:mod:`brdfx.acquisition.design`): how good, and how fast.

Run on demand: ``.venv/bin/python benchmarks/bench_design.py [--materials 20] [--repeats 20]``
(about 2 minutes on one core; ``--no-study`` or ``--no-timing`` runs one half).

* **Designs against DS1-DS4** on ``--materials`` MERL materials spread over the study's folds (the k-th is
  MERL name number 5k + k mod 5, so four per fold), each against its Neural-BRDF truth through its dense
  DS1 data, as ``brdfx study acquisition`` scores them: the median glossy Eq. 5 and the median multi-angle
  ΔE00 of ``adaptive:6/12/18`` (the rule of ``brdfx acquire --plan adaptive:N``, on noiseless readings of the
  virtual sample, prior without the material's fold) and of the default fit to DS1-DS4, each with its
  ratio to DS2 measured in the same run and the number of materials where it is at least as good as DS2.
  Beside them the rule before issue 20 (``cost="paper"``: Eq. 4 linearisation, glossy candidates, Eq. 5
  target) with its 12 readings refitted by the default fit, so only the design differs. "Time" is the
  mean wall time per material of making the design (the seed's static design + every choice and refit up
  to N readings) or, for DS1-DS4, of the fit.
* **Next reading**, 1° candidate grid: the time of one :meth:`AdaptiveRule.next` after 12 readings of
  ``merl/nylon`` (refit with warm start + posterior + gains over every candidate at the three B
  hypotheses), median of ``--repeats``; and the choice alone (gains, without the refit). Target <= 50 ms.
  Measured for the rule's candidate region (``targets``) and for every pair of the ±60° 1° grid within the
  limits. **Baseline in the same run**: the same gains by explicit inversion, (Sigma^-1 + J_c^T J_c)^-1 per
  candidate in a Python loop (over a 500-candidate sample, scaled to the grid) -- the ratio shows what the
  Woodbury rank-3 update and the batched numpy buy.

The machine is shared with other jobs: the CPU time of this process is printed beside the wall clock.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import brdfx.materials
from brdfx.acquisition import design
from brdfx.acquisition.virtual.sample import open_sample
from brdfx.fitting.abc import fit_abc, fit_metrics
from brdfx.materials.loew2012 import material_names
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.studies.acquisition import PLAN_READINGS, _reader, scores, study_prior

BUDGETS = (6, 12, 18)
PLANS = ("DS1", "DS2", "DS3", "DS4")


def bench_materials(n: int) -> list[str]:
    """``n`` MERL materials spread over the study's folds (name number 5k + k mod 5)."""
    names = material_names()
    picks = [5 * k + k % 5 for k in range(n) if 5 * k + k % 5 < len(names)]
    return [f"merl/{names[i]}" for i in picks]


def _material(material: str) -> dict[str, tuple[float, float, float]]:
    """{design: (Eq. 5, ΔE00, seconds)} of one material."""
    dense = brdfx.materials.load(material).to_rgb()
    read = _reader(material)
    prior = study_prior(material)
    out = {}
    for plan in PLANS:
        t = time.perf_counter()
        r = fit_abc(dense, plan)
        seconds = time.perf_counter() - t
        out[plan] = (*scores(r.metrics.get("all_samples", r.metrics)), seconds)
    t = time.perf_counter()
    rule = design.AdaptiveRule(prior, max(BUDGETS))
    pairs, values = np.zeros((0, 2)), np.zeros((0, 3))
    while True:
        d = rule.next(pairs, values)
        if len(pairs) in BUDGETS:
            out[f"adaptive:{len(pairs)}"] = (*scores(fit_metrics(rule.fit.parameters, dense)), time.perf_counter() - t)
        if d is None:
            break
        p = np.array([[d.theta_i, d.theta_r]])
        pairs, values = np.vstack([pairs, p]), np.vstack([values, read(p)])
    t = time.perf_counter()
    old = design.AdaptiveRule(prior, 12, cost="paper", region="glossy")
    pairs, values = np.zeros((0, 2)), np.zeros((0, 3))
    while (d := old.next(pairs, values)) is not None:
        p = np.array([[d.theta_i, d.theta_r]])
        pairs, values = np.vstack([pairs, p]), np.vstack([values, read(p)])
    seconds = time.perf_counter() - t
    m = Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=values, name="readings")
    out["adaptive:12, Eq. 4 rule"] = (*scores(fit_metrics(fit_abc(m).parameters, dense)), seconds)
    return out


def study_table(n_materials: int) -> None:
    materials = bench_materials(n_materials)
    t0 = time.perf_counter()
    rows = []
    for k, material in enumerate(materials):
        rows.append(_material(material))
        print(f"  [{k + 1}/{len(materials)}] {material}: adaptive:12 {rows[-1]['adaptive:12'][0]:.3f}/"
              f"{rows[-1]['adaptive:12'][1]:.2f}, DS2 {rows[-1]['DS2'][0]:.3f}/{rows[-1]['DS2'][1]:.2f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    ds2 = np.array([r["DS2"] for r in rows])
    med2 = np.median(ds2, axis=0)
    print(f"\n{len(materials)} MERL materials (scored on the dense DS1 data against the Neural-BRDF truth; "
          f"Eq. 5 glossy, ΔE00 the mean over the 5 multi-angle geometries):\n")
    print("| design | readings | median Eq. 5 | / DS2 | median ΔE00 | / DS2 | materials >= DS2 (Eq. 5 / ΔE00) "
          "| time per design |")
    print("|---|---|---|---|---|---|---|---|")
    for label in [f"adaptive:{n}" for n in BUDGETS] + ["adaptive:12, Eq. 4 rule"] + list(PLANS):
        a = np.array([r[label] for r in rows])
        med = np.median(a, axis=0)
        wins = (int(np.sum(a[:, 0] <= ds2[:, 0])), int(np.sum(a[:, 1] <= ds2[:, 1])))
        n = PLAN_READINGS.get(label, int(label.split(":")[1].split(",")[0]) if ":" in label else 0)
        what = "fit" if label in PLANS else "design"
        print(f"| {label} | {n} | {med[0]:.4f} | {med[0] / med2[0]:.2f} | {med[1]:.3f} | {med[1] / med2[1]:.2f} | "
              f"{wins[0]} / {wins[1]} | {np.mean(a[:, 2]):.2f} s ({what}) |")


def _timed(fn, repeats: int) -> tuple[float, float]:
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def timing_table(repeats: int) -> None:
    sample = open_sample("merl/nylon")

    def read(p):
        spec = np.array([sample.brdf(a, b, DEFAULT_WAVELENGTHS_NM) for a, b in p])
        return np.maximum(spectral_to_linear_srgb(spec, DEFAULT_WAVELENGTHS_NM), 0.0)

    prior = design.load_prior()
    print("\n| candidates | K | next() incl. refit (wall / CPU) | choice alone | explicit-inverse baseline | ratio |")
    print("|---|---|---|---|---|---|")
    for label, region in (("targets 1° (the rule's)", "targets"), ("all ±60° 1° pairs", "all")):
        rule = design.AdaptiveRule(prior, 40, region=region)
        pairs, values = np.zeros((0, 2)), np.zeros((0, 3))
        for _ in range(12):
            d = rule.next(pairs, values)
            p = np.array([[d.theta_i, d.theta_r]])
            pairs, values = np.vstack([pairs, p]), np.vstack([values, read(p)])
        fit = rule.fit

        def step():
            rule.fit = fit
            rule.next(pairs, values)
        wall, cpu = _timed(step, repeats)
        sigma = rule.posterior(pairs, values)
        M = rule._tgt.matrix(rule._x)
        rows = rule._lin.information_rows(rule._x, rule._floor) / rule._sigma_g

        def choice():
            for shift in design.HYPOTHESES_LOG_B:
                x = rule._x.copy()
                x[-3] += shift
                design.gains(rule._lin.information_rows(x, rule._floor) / rule._sigma_g, sigma, rule._tgt.matrix(x))
        cw, _ = _timed(choice, repeats)
        sample_k = min(500, len(rows))
        inv = np.linalg.inv(sigma)

        def explicit():
            for k in range(sample_k):
                np.trace(np.linalg.inv(inv + rows[k].T @ rows[k]) @ M)
        bw, _ = _timed(explicit, max(3, repeats // 5))
        base = bw * len(rows) / sample_k * len(design.HYPOTHESES_LOG_B)
        print(f"| {label} | {len(rows)} | {wall * 1e3:.1f} ms / {cpu * 1e3:.1f} ms | {cw * 1e3:.1f} ms | "
              f"{base * 1e3:.0f} ms | {base / cw:.0f}x |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--materials", type=int, default=20, help="MERL materials of the design table (default 20)")
    ap.add_argument("--repeats", type=int, default=20, help="repeats of the next-reading timing")
    ap.add_argument("--no-study", action="store_true", help="skip the design table")
    ap.add_argument("--no-timing", action="store_true", help="skip the next-reading timing")
    args = ap.parse_args()
    if not args.no_study:
        study_table(args.materials)
    if not args.no_timing:
        timing_table(args.repeats)


if __name__ == "__main__":
    main()
