"""Optimal and adaptive acquisition (brdfx.design, brdfx.acquisition_study, dense virtual samples): the
linearised algebra against brute force and finite differences (appearance cost and Eq. 4, the ΔE00 target),
instrument limits, the prior-exclusion rule, the design against random plans, adaptive runs that resume by
replay, the DS1-free acquire -> fit -> export path, and the study's Eq. 5 and ΔE00 against the truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from brdfx.acquisition import design
from brdfx.model.abc import ABCParameters, evaluate_inplane
from brdfx.studies.acquisition import study_prior
from brdfx.cli.main import main
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.fitting.abc import _InplaneProblem, appearance_floor, fit_abc, fit_coordinates, fit_metrics
from brdfx.acquisition.journal import read_journal
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.materials.merl_nbrdf import inplane_measurement, nbrdf_evaluate
from brdfx.model.appearance import ciede2000, multi_angle_geometries, rgb_lab
from brdfx.model.geometry import inplane_directions
from brdfx.measurement.plan_file import get_plan
from brdfx.materials.loew2012 import loew2012_parameters
from brdfx.acquisition.virtual.optics import MIN_ARM_SEPARATION_DEG
from brdfx.acquisition.virtual.sample import open_sample, rgb_to_spectrum

TRUTH = ABCParameters(kd=[0.05, 0.04, 0.03], A=[40.0, 35.0, 30.0], B=3000.0, C=0.8, eta=1.6)


def _within_limits(pairs: np.ndarray, cost: str = "appearance") -> bool:
    """|theta| <= 60°, the arm separation, and theta_r != 0 where Eq. 4 (weight 0 there) is the cost."""
    pairs = np.asarray(pairs).reshape(-1, 2)
    return bool(np.all(np.abs(pairs) <= 60) and np.all(np.abs(pairs.sum(1)) >= MIN_ARM_SEPARATION_DEG)
                and (cost != "paper" or np.all(pairs[:, 1] != 0)))


def test_woodbury_gain_equals_the_explicit_posterior_and_rows_match_finite_differences():
    """Eq. 4 mode (cost="paper"): the gains against explicit inversion, the rows against differences of g."""
    rng = np.random.default_rng(1)
    x = fit_coordinates(TRUTH)
    cands = design.candidate_pairs(step_deg=5.0, region="all", cost="paper")
    lin = design.Linearisation(cands, cost="paper")
    rows = lin.information_rows(x) / 0.05
    M = design.Target().matrix(x)      # the glossy and the ΔE00 target
    A = rng.standard_normal((9, 9))
    sigma = A @ A.T + np.eye(9)
    g = design.gains(rows, sigma, M)
    for k in rng.choice(len(cands), 5, replace=False):
        after = np.linalg.inv(np.linalg.inv(sigma) + rows[k].T @ rows[k])
        assert g[k] == pytest.approx(np.trace(sigma @ M) - np.trace(after @ M), rel=1e-8)
        assert np.allclose(design.add_reading(sigma, rows[k]), after, rtol=1e-8, atol=1e-12)
    # information rows: sqrt(|sin theta_r|) dg/dx by central differences
    w = np.sqrt(np.abs(np.sin(np.radians(cands[:, 1]))))[:, None]

    def g_of(xx):
        f = lin.problem.prediction(xx).copy()
        return w * np.log1p(np.cos(np.radians(cands[:, 0]))[:, None] * f)
    J = lin.information_rows(x)
    for j in range(9):
        h = 1e-6 * max(abs(x[j]), 1.0)
        e = np.zeros(9)
        e[j] = h
        fd = (g_of(x + e) - g_of(x - e)) / (2 * h)
        assert np.allclose(J[:, :, j], fd, rtol=1e-5, atol=1e-9)


def test_appearance_rows_are_finite_differences_of_the_appearance_residuals():
    """The default linearisation is the default fit's: its rows are d/dx of the appearance cost's residuals
    sqrt(N C) r = ln(1 + f_pred/floor) - ln(1 + f_mea/floor) (weight 1, theta_r = 0 included) at the floor of
    the readings, and without a floor given, at the floor of the model's own values."""
    rng = np.random.default_rng(3)
    x = fit_coordinates(TRUTH)
    cands = design.candidate_pairs(step_deg=5.0, region="all")
    assert np.any(cands[:, 1] == 0)
    lin = design.Linearisation(cands)
    f = lin.prediction(x)
    values = f * np.exp(rng.normal(0, 0.1, f.shape))
    problem = _InplaneProblem(cands[:, 0], cands[:, 1], values, "chitnis2024", "appearance")
    floor = appearance_floor(values)
    J = lin.information_rows(x, floor)
    nc = problem.n * problem.nc

    def r(xx):
        return problem.residuals(xx)[:nc].reshape(problem.n, problem.nc) * np.sqrt(nc)
    for j in range(9):
        h = 1e-6 * max(abs(x[j]), 1.0)
        e = np.zeros(9)
        e[j] = h
        fd = (r(x + e) - r(x - e)) / (2 * h)
        assert np.allclose(J[:, :, j], fd, rtol=1e-5, atol=1e-8 * np.abs(J[:, :, j]).max())
    own = _InplaneProblem(cands[:, 0], cands[:, 1], f, "chitnis2024", "appearance")
    assert np.array_equal(lin.information_rows(x), lin.information_rows(x, appearance_floor(f)))
    assert own.k[0, 0] == pytest.approx(1.0 / appearance_floor(f), rel=1e-12)
    assert not np.allclose(lin.information_rows(x), design.Linearisation(cands, cost="paper").information_rows(x))


def test_the_colour_target_is_the_first_order_ciede2000_at_the_multi_angle_geometries():
    """x^T M_colour x is the mean ΔE00^2 of a small parameter change at the five geometries (to first order)."""
    rng = np.random.default_rng(5)
    x = fit_coordinates(TRUTH)
    target = design.Target()
    lin = design.Linearisation(design.colour_targets())
    assert design.colour_targets().tolist() == np.stack(multi_angle_geometries(), 1).tolist()
    M = target.colour(x)
    for _ in range(3):
        dx = rng.normal(0, 1, 9) * np.concatenate([np.full(6, 1e-3), np.full(3, 1e-3)])
        de2 = ciede2000(rgb_lab(lin.prediction(x)), rgb_lab(lin.prediction(x + dx))) ** 2
        assert dx @ M @ dx == pytest.approx(de2.mean(), rel=0.05)
    assert np.allclose(target.matrix(x), target.glossy(x) + design.COLOUR_WEIGHT * M, rtol=1e-12)
    assert np.array_equal(design.Target(0.0).matrix(x), target.glossy(x))


def test_designs_honour_the_instrument_limits_and_travel_order(tmp_path, capsys):
    cands = design.candidate_pairs()
    assert _within_limits(cands) and len(np.unique(design.orbit_keys(cands))) > 400
    # where the targets are: the glossy region and around the multi-angle geometries (45°, 0° included)
    glossy = np.abs(cands[:, 1] - cands[:, 0]) <= 7
    assert np.all(glossy | (design.colour_distance(cands) <= design.NEAR_COLOUR_DEG))
    assert set(design.orbit_keys(design.colour_targets())) <= set(design.orbit_keys(cands))
    paper = design.candidate_pairs(cost="paper")     # Eq. 4: the glossy region, theta_r != 0
    assert _within_limits(paper, "paper") and np.all(np.abs(paper[:, 1] - paper[:, 0]) <= 7)
    assert design.orbit_keys([[20, 30]])[0] == design.orbit_keys([[-30, -20]])[0]  # reciprocity + isotropy
    pairs = [[0, 0], [-30, 32], [30, 0], [61, 61]]
    assert not design.allowed(pairs, cost="paper").any()
    assert design.allowed(pairs).tolist() == [False, False, True, False]   # theta_r = 0 counts in the appearance cost
    with pytest.raises(Exception, match="unknown candidate region"):
        design.candidate_pairs(region="everywhere")
    prior = design.load_prior()
    plan = design.static_design(prior, 10)
    assert _within_limits(plan.pairs()) and len(set(design.orbit_keys(plan.pairs()))) == 10
    greedy = design.greedy_design(prior, 10)
    assert design.travel(plan.pairs()) <= design.travel(greedy)
    assert design.travel([[45, 10], [30, 10]]) == 25.0      # max(|d theta_i|, |d theta_r|) per move
    out = tmp_path / "plan.csv"
    assert main(["plan", "design", "--budget", "8", "--on", "DS1", "--prior", "loew2012/nylon", "-o", str(out)]) == 0
    assert "8 readings" in capsys.readouterr().out
    assert main(["fit", "merl/nylon", "--plan", str(out), "--json"]) == 0   # the CSV is a plan file for fit
    assert json.loads(capsys.readouterr().out)["fit"]["n_samples"] == 8
    assert main(["plan", "design", "--budget", "0", "-o", str(out)]) == 2
    assert "--budget" in capsys.readouterr().err


def test_the_prior_never_holds_the_scored_materials_own_fit():
    full = design.load_prior()
    assert len(full.members) == 100 and "loew2012/nylon" in full.members
    for material in ("merl/nylon", "merl/alum-bronze", "merl/white-acrylic"):
        prior = study_prior(material)
        own = "loew2012/" + material.split("/", 1)[1]
        assert own not in prior.members and 75 <= len(prior.members) < 100
        assert not any(np.allclose(row, fit_coordinates(loew2012_parameters(own.split("/")[1])))
                       for row in prior.x)
    assert study_prior("gold").members == full.members
    with pytest.raises(Exception, match="must not leak"):
        design.load_prior("loew2012/nylon", exclude=["merl/nylon"])


def test_the_design_beats_random_plans_on_a_seeded_synthetic_population():
    """ABC materials drawn around the Löw fits, 2 % noise: 8 designed readings against 8 random ones."""
    rng = np.random.default_rng(7)
    prior = design.load_prior()
    picks = rng.choice(len(prior.x), 6, replace=False)
    plan = design.static_design(prior, 8)
    cands = design.candidate_pairs()
    dense = get_plan("DS1")
    designed, random = [], []
    for m in picks:
        x = prior.x[m].copy()
        x[-3:] += rng.normal(0, 0.2, 3)
        truth = ABCParameters(kd=x[:3], A=x[3:6], B=np.exp(x[6]), C=np.exp(x[7]), eta=1 + np.exp(x[8]))
        ref = Measurement(theta_i=dense.theta_i, theta_r=dense.theta_r, name="truth",
                          values=np.maximum(evaluate_inplane(truth, dense.theta_i, dense.theta_r), 1e-9))

        def score(pairs):
            f = evaluate_inplane(truth, pairs[:, 0], pairs[:, 1]) * np.exp(rng.normal(0, 0.02, (len(pairs), 3)))
            fit = fit_abc(Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=f, name="s"))
            return fit_metrics(fit.parameters, ref)["glossy_rrmse"]
        designed.append(score(plan.pairs()))
        random.append(np.median([score(cands[rng.choice(len(cands), 8, replace=False)]) for _ in range(3)]))
    assert np.median(designed) < 0.7 * np.median(random)


def test_dense_samples_interpolate_and_round_trip_rgb(tmp_path):
    rgb = np.array([[0.2, 0.1, 0.05], [0.01, 0.02, 0.03]])
    back = spectral_to_linear_srgb(rgb_to_spectrum(rgb, DEFAULT_WAVELENGTHS_NM), DEFAULT_WAVELENGTHS_NM)
    assert np.allclose(back, rgb, rtol=1e-9)
    m = inplane_measurement("nylon", "DS2")
    path = m.save(tmp_path / "nylon.meas")
    sample = open_sample(str(path))
    for k in (0, 40, 100):   # a measured pair reads back exactly
        spec = sample.brdf(m.theta_i[k], m.theta_r[k], DEFAULT_WAVELENGTHS_NM)
        assert np.allclose(spectral_to_linear_srgb(spec[None], DEFAULT_WAVELENGTHS_NM)[0], m.values[k], rtol=1e-9)
    a = sample.brdf(15.0, 15.0, DEFAULT_WAVELENGTHS_NM)
    b = sample.brdf(30.0, 30.0, DEFAULT_WAVELENGTHS_NM)
    mid = sample.brdf(22.5, 22.5, DEFAULT_WAVELENGTHS_NM)   # peaks aligned: halfway between the two mirrors
    assert np.allclose(mid, (a + b) / 2)
    with pytest.raises(Exception, match="no simulated material"):
        open_sample("nothing-here")


def _adaptive(tmp_path, *extra, out="ny.meas"):
    return main(["acquire", "--device", "sim:merl/nylon", "--plan", "adaptive:9", "-o", str(tmp_path / out),
                 "--delay-scale", "0", "--no-plot", "--sample-id", "S", *extra])


def test_adaptive_run_resumes_by_replaying_the_same_choices(tmp_path, capsys):
    assert _adaptive(tmp_path, out="ref.meas") == 0
    assert _adaptive(tmp_path, "--fault", "disconnect@9") == 2
    state = read_journal(tmp_path / "ny.meas.journal")
    assert len(state.samples) == 7 and state.samples[-1]["decision"]["source"] == "gain"
    # a journal whose readings the rule would not have chosen is refused (the journal of a complete run is
    # removed, so this is checked on the interrupted one)
    journal = tmp_path / "ny.meas.journal"
    original = journal.read_text()
    lines = original.splitlines()
    bad = json.loads(lines[-1])
    bad["theta_r"] += 1.0
    journal.write_text("\n".join(lines[:-1] + [json.dumps(bad)]) + "\n")
    capsys.readouterr()
    assert _adaptive(tmp_path, "--resume") == 2
    assert "the adaptive rule now chooses" in capsys.readouterr().err
    journal.write_text(original)
    assert _adaptive(tmp_path, "--resume") == 0
    assert not journal.exists()
    done = Measurement.load(tmp_path / "ny.meas").to_document()
    ref = Measurement.load(tmp_path / "ref.meas").to_document()
    for doc in (done, ref):
        for key in ("started", "finished"):
            doc["provenance"].pop(key)
    assert done == ref
    d = done["provenance"]["design"]
    assert d["prior"]["name"] == "loew2012" and len(d["decisions"]) == 9 and d["stopped"] == "budget"
    assert [x["source"] for x in d["decisions"]] == ["seed"] * 6 + ["gain"] * 3
    assert all(x["predicted_rrmse"] > 0 for x in d["decisions"][6:])
    assert _within_limits(np.stack([done["theta_i_deg"], done["theta_r_deg"]], axis=1))


def test_ds1_free_adaptive_acquire_fit_export_usd(tmp_path, capsys):
    assert main(["acquire", "--device", "sim:merl/nylon", "--plan", "adaptive:12", "--target-rrmse", "1e-9",
                 "-o", str(tmp_path / "ny.meas"), "--delay-scale", "0", "--noise", "0"]) == 0
    assert "predicted glossy relative RMSE" in capsys.readouterr().out
    m = Measurement.load(tmp_path / "ny.meas")
    assert len(m) == 12 and "noise_model" not in m.provenance["instrument"]
    assert main(["fit", str(tmp_path / "ny.meas"), "-o", str(tmp_path / "fit")]) == 0
    capsys.readouterr()
    fit = fit_abc(m)
    assert fit_metrics(fit.parameters, inplane_measurement("nylon"))["glossy_rrmse"] < 0.2  # DS2 fit: about 0.09
    assert main(["export", str(tmp_path / "fit" / "ny.brdfx"), "--format", "usd", "-o", str(tmp_path / "usd")]) == 0
    usda = next((tmp_path / "usd").glob("*.usda")).read_text()
    assert "adaptive:12" in usda and "GSP1-DENSE" in usda


def test_acquisition_study_writes_curves_and_scores_on_the_dense_data(tmp_path, capsys):
    """Eq. 5 and the multi-angle ΔE00 of every design, scored on the dense DS1 data (for MERL: the truth)."""
    out = tmp_path / "study"
    assert main(["study", "acquisition", "merl/nylon", "--budgets", "6,12", "--random-plans", "1",
                 "-o", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {p.name for p in out.iterdir()} == {"acquisition.png", "acquisition.md", "acquisition.csv", "study.json"}
    row = json.loads((out / "study.json").read_text())["rows"][0]
    assert "nylon" in row["prior"] and row["prior"].startswith("loew2012 without")   # its fold left out
    assert row["errors"]["DS1"]["909"] == pytest.approx(
        fit_abc(inplane_measurement("nylon")).metrics["glossy_rrmse"], rel=1e-9)
    methods = {(c["method"], c["readings"]) for c in doc["curves"]}
    assert {("adaptive", 6), ("adaptive", 12), ("static", 12), ("random", 12), ("DS2", 169)} <= methods
    assert doc["goals"]["median_12_vs_DS2"]["DS2"] == pytest.approx(row["errors"]["DS2"]["169"])
    # every design's multi-angle ΔE00 beside its Eq. 5, against the Neural-BRDF truth
    de = row["delta_e00"]
    assert {m: set(v) for m, v in de.items()} == {m: set(v) for m, v in row["errors"].items()}
    assert all(0 < v < 50 for per in de.values() for v in per.values())
    fit = fit_abc(inplane_measurement("nylon"))
    l, v = inplane_directions(*multi_angle_geometries())
    truth = ciede2000(rgb_lab(nbrdf_evaluate("nylon", l, v)), rgb_lab(fit.predict(*multi_angle_geometries())))
    assert de["DS1"]["909"] == pytest.approx(float(truth.mean()), rel=1e-9)
    curve = next(c for c in doc["curves"] if c["method"] == "adaptive" and c["readings"] == 12)
    assert curve["delta_e00_median"] == pytest.approx(de["adaptive"]["12"])
    assert doc["goals"]["delta_e00_median_12_vs_DS2"]["DS2"] == pytest.approx(de["DS2"]["169"])
    assert doc["goals"]["DS4_delta_e00_median"]["DS4"] == pytest.approx(de["DS4"]["6"])
    assert "ΔE00" in (out / "acquisition.md").read_text(encoding="utf-8")
    assert "delta_e00_median" in (out / "acquisition.csv").read_text(encoding="utf-8").splitlines()[0]


def test_acquisition_study_on_a_dask_cluster_gives_the_rows_of_one_process(tmp_path, capsys):
    """The study's materials as Dask tasks (brdfx study acquisition's default for several materials): the
    same rows, in the same order, as the serial loop (each material's random plans seeded by its place)."""
    distributed = pytest.importorskip("distributed")
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from brdfx.studies.acquisition import acquisition_study

    materials, budgets = ["merl/nylon", "gold"], (6, 8)
    # bit-identical rows are only meant between equal BLAS set-ups: Dask's workers run BLAS on one thread
    # (OMP/OPENBLAS/MKL_NUM_THREADS=1), so the serial loop does too (a threaded BLAS reduction may round
    # differently on a machine with more cores)
    with threadpoolctl.threadpool_limits(limits=1):
        serial = acquisition_study(materials, budgets, random_plans=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        lines = []
        parallel = acquisition_study(materials, budgets, random_plans=1, client=client, progress=lines.append)
        assert main(["study", "acquisition", *materials, "--budgets", "6,8", "--random-plans", "1", "-o",
                     str(tmp_path / "cli"), "--scheduler", client.scheduler.address]) == 0
        err = capsys.readouterr().err
        assert f"2 materials on 2 Dask workers at {client.scheduler.address}" in err
        assert json.loads((tmp_path / "cli" / "study.json").read_text())["rows"] == json.loads(json.dumps(serial["rows"]))
    assert [r["material"] for r in parallel["rows"]] == materials
    assert json.dumps(parallel["rows"]) == json.dumps(serial["rows"]) and parallel["curves"] == serial["curves"]
    assert sorted(line.split("]")[0] for line in lines) == ["[1/2", "[2/2"]
