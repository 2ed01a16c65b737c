"""Appearance-true fits (issue 20): the default fit against the paper's Eq. 4 fit and Löw et al.'s published fits,
on the 100 MERL materials, scored against each material's full 3D truth (its Neural-BRDF network).

For every material, every plan (DS1-DS4) and every fit:

* **multi-angle ΔE00** at the trade's geometries (45° illumination, aspecular -15..75°; brdfx.model.appearance),
  and the same at **other geometries**: illumination 15°, 20°, 30°, 45°, 60° in the plane at the trade's and a few
  more aspecular angles, and 20 out-of-plane views (polar 15-60°, azimuth 30-150°) under 45° illumination, so a
  cost tuned to the five standard points alone would show here;
* the **rendered image metric** of ``brdfx study appearance`` (exact sphere photographs under three directional
  lights, HDR-FLIP and log-radiance RMSE; ``--size`` pixels, default 64; ``--no-images`` skips it);
* the **glossy Eq. 5** on the material's DS1 in-plane data;
* **speed**: the ABC DS1 fit with the appearance cost and with Eq. 4, and the default fit with its
  cross-validation (``--model auto``), timed in the same run.

    .venv/bin/python benchmarks/bench_appearance.py [--materials N] [--size 64] [--no-images] [--json rows.json]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import brdfx
from brdfx.fitting.abc import fit_abc
from brdfx.materials.loew2012 import loew2012_parameters
from brdfx.materials.merl_nbrdf import inplane_measurement, material_names, nbrdf_evaluate
from brdfx.model.abc import evaluate as abc_evaluate
from brdfx.model.appearance import ciede2000, multi_angle_geometries, rgb_lab
from brdfx.model.geometry import inplane_directions
from brdfx.model.metrics import glossy_rrmse_by_incidence

PLANS = ("DS1", "DS2", "DS3", "DS4")


def other_geometries() -> tuple[np.ndarray, np.ndarray]:
    """In-plane pairs at five illumination angles and aspecular angles within ±60°, and out-of-plane views."""
    ti, tr = [], []
    for illumination in (15.0, 20.0, 30.0, 45.0, 60.0):
        for gamma in (-30.0, -15.0, 5.0, 15.0, 25.0, 35.0, 45.0, 75.0, 110.0):
            if abs(illumination - gamma) <= 60.0:
                ti.append(illumination)
                tr.append(illumination - gamma)
    l, v = inplane_directions(np.array(ti), np.array(tr))
    polar, azimuth = np.meshgrid(np.radians([15.0, 30.0, 45.0, 60.0]), np.radians([30.0, 60.0, 90.0, 120.0, 150.0]))
    polar, azimuth = polar.ravel(), azimuth.ravel()
    v_out = np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], axis=1)
    l_out = np.repeat(inplane_directions([45.0], [45.0])[0], len(v_out), axis=0)
    return np.concatenate([l, l_out]), np.concatenate([v, v_out])


STANDARD = inplane_directions(*multi_angle_geometries())
OTHER = other_geometries()


def scores(name: str, evaluate, ds1, images: dict | None) -> dict:
    """ΔE00 at the standard and the other geometries, glossy Eq. 5 on DS1, and the image metrics."""
    out = {}
    for label, (l, v) in (("de_standard", STANDARD), ("de_other", OTHER)):
        out[label] = float(ciede2000(rgb_lab(nbrdf_evaluate(name, l, v)), rgb_lab(evaluate(l, v))).mean())
    pred = evaluate(*inplane_directions(ds1.theta_i, ds1.theta_r))
    out["eq5"] = glossy_rrmse_by_incidence(ds1.theta_i, ds1.theta_r, pred, ds1.values)["overall"]
    if images is not None:
        from brdfx.studies.appearance import flip_error, log_rmse, render

        test = render(evaluate, images["scene"])
        mask = images["scene"].mask
        out["flip"] = float(np.mean([flip_error(t, r, mask) for t, r in zip(test, images["reference"])]))
        out["log_rmse"] = float(np.mean([log_rmse(t, r, mask) for t, r in zip(test, images["reference"])]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--materials", type=int, default=100, help="the first N MERL materials (default all 100)")
    parser.add_argument("--size", type=int, default=64, help="sphere image size for the image metric")
    parser.add_argument("--no-images", action="store_true", help="skip the rendered image metric")
    parser.add_argument("--json", metavar="FILE", help="also write every material's scores per fit")
    args = parser.parse_args()
    names = material_names()[:args.materials]
    scene = None
    if not args.no_images:
        from brdfx.studies.appearance import scene as make_scene

        scene = make_scene(args.size)
    rows: dict[str, list[dict]] = {}
    times = {"abc appearance DS1": [], "abc paper DS1": [], "default (auto, CV) DS1": []}
    chosen = {plan: 0 for plan in PLANS}
    started = time.perf_counter()
    for k, name in enumerate(names, start=1):
        ds1 = inplane_measurement(name)
        images = None
        if scene is not None:
            from brdfx.studies.appearance import render

            images = {"scene": scene, "reference": render(lambda l, v: nbrdf_evaluate(name, l, v), scene)}
        low = loew2012_parameters(name)
        rows.setdefault("loew2012", []).append(scores(name, lambda l, v: abc_evaluate(low, l, v), ds1, images))
        t = time.perf_counter()
        paper = fit_abc(ds1, "DS1", cost="paper")
        times["abc paper DS1"].append(time.perf_counter() - t)
        rows.setdefault("DS1 paper (Eq. 4, ABC)", []).append(
            scores(name, lambda l, v: abc_evaluate(paper.parameters, l, v), ds1, images))
        t = time.perf_counter()
        abc = fit_abc(ds1, "DS1")
        times["abc appearance DS1"].append(time.perf_counter() - t)
        rows.setdefault("DS1 appearance, ABC", []).append(
            scores(name, lambda l, v: abc_evaluate(abc.parameters, l, v), ds1, images))
        for plan in PLANS:
            t = time.perf_counter()
            fit = brdfx.fit(ds1, plan)
            if plan == "DS1":
                times["default (auto, CV) DS1"].append(time.perf_counter() - t)
            chosen[plan] += fit.model == "hybrid"
            rows.setdefault(f"{plan} default", []).append(scores(name, fit.evaluate, ds1, images))
        if k % 10 == 0 or k == len(names):
            print(f"  {k}/{len(names)} materials, {time.perf_counter() - started:.0f} s", flush=True)

    if args.json:
        import json
        from pathlib import Path

        Path(args.json).write_text(json.dumps({"materials": names, "rows": rows}, indent=1))
    low = rows["loew2012"]
    metrics = ["de_standard", "de_other", "eq5"] + ([] if scene is None else ["flip", "log_rmse"])
    header = "| fit | " + " | ".join(f"{m} median | p90" for m in metrics) + " | ≤ Löw: " + \
             ", ".join(metrics) + " |"
    print(f"\n{len(names)} MERL materials against the Neural-BRDF truth "
          f"(image metric at {args.size}² px, 3 lights)" if scene is not None else "")
    print(header)
    print("|" + "---|" * (2 * len(metrics) + 2))
    for label, rs in rows.items():
        cells = []
        for m in metrics:
            a = np.array([r[m] for r in rs])
            cells.append(f"{np.median(a):.3g} | {np.percentile(a, 90):.3g}")
        counts = "" if label == "loew2012" else ", ".join(
            str(sum(r[m] <= q[m] for r, q in zip(rs, low))) for m in metrics)
        print(f"| {label} | " + " | ".join(cells) + f" | {counts} |")
    print("\nhybrid chosen by the cross-validation: " + ", ".join(f"{p} {chosen[p]}/{len(names)}" for p in PLANS))
    print("\n| fit | median | p90 | max | × abc paper DS1 (median) |\n|---|---|---|---|---|")
    base = np.median(times["abc paper DS1"])
    for label, ts in times.items():
        ts = np.array(ts) * 1e3
        print(f"| {label} | {np.median(ts):.1f} ms | {np.percentile(ts, 90):.1f} ms | {ts.max():.1f} ms | "
              f"{np.median(ts) / (base * 1e3):.2f} |")


if __name__ == "__main__":
    main()
