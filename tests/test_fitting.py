import json
import math

import numpy as np
import pytest

import brdfx
import brdfx.fitting.abc as fitting
from brdfx.model.abc import ABCParameters, evaluate_inplane, fresnel
from brdfx.cli.main import main
from brdfx.errors import BrdfxError
from brdfx.fitting.abc import fit_abc, fit_metrics
from brdfx.measurement.core import Measurement
from brdfx.materials.merl_nbrdf import inplane_measurement, material_names
from brdfx.model.metrics import eq4_cost, glossy_rrmse_by_incidence, relative_rmse
from brdfx.measurement.plan_file import get_plan
from brdfx.materials.loew2012 import loew2012_parameters

TRUTH = ABCParameters(kd=[0.12, 0.06, 0.02], A=[2.0, 1.5, 0.8], B=300.0, C=1.2, eta=1.6)


def synthetic(params: ABCParameters, plan: str = "DS1", noise: float = 0.0, seed: int = 0) -> Measurement:
    p = get_plan(plan)
    f = evaluate_inplane(params, p.theta_i, p.theta_r)
    if noise:
        f = f * (1.0 + noise * np.random.default_rng(seed).standard_normal(f.shape))
    return Measurement(p.theta_i, p.theta_r, np.maximum(f, 0.0), name=f"synthetic-{plan}")


def converged(result) -> bool:
    p = result.parameters
    values = np.concatenate([p.kd, p.A, [p.B, p.C, p.eta]])
    return (result.success and np.all(np.isfinite(values)) and np.all(p.kd >= 0) and np.all(p.A >= 0)
            and p.B > 0 and p.C > 0 and p.eta > 1 and result.cost <= result.initial_cost)


# -- Eq. 4 / Eq. 5 against hand computations ----------------------------------------------------------

def test_eq4_cost_matches_a_hand_sum():
    ti, tr = np.array([10.0, 30.0, -20.0]), np.array([-40.0, 31.0, 0.0])
    meas = np.array([[0.1], [2.0], [0.3]])
    pred = np.array([[0.2], [1.5], [0.1]])
    want = 0.0
    for a, b, m, p in zip(ti, tr, meas[:, 0], pred[:, 0]):
        c = math.cos(math.radians(a))
        want += (math.log(1 + c * m) - math.log(1 + c * p)) ** 2 * abs(math.sin(math.radians(b)))
    assert eq4_cost(ti, tr, pred, meas) == pytest.approx(want / 3, rel=1e-12)


def test_relative_rmse_skips_zero_measurements_and_refuses_all_zero():
    assert relative_rmse([1.1, 0.5, 3.0], [1.0, 0.0, 2.0]) == pytest.approx(math.sqrt((0.01 + 0.25) / 2))
    with pytest.raises(BrdfxError, match="every measurement is zero"):
        relative_rmse([1.0], [0.0])


def test_glossy_rrmse_by_incidence_averages_channels_per_angle():
    ti = np.array([0.0, 0.0, 0.0, 20.0, 20.0])
    tr = np.array([0.0, 5.0, 30.0, 21.0, 20.0])          # (0, 30) is outside the glossy region
    meas = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 1.0], [4.0, 0.0], [2.0, 0.0]])
    pred = np.array([[1.1, 2.0], [0.9, 2.4], [9.0, 9.0], [4.0, 1.0], [3.0, 0.5]])
    r = glossy_rrmse_by_incidence(ti, tr, pred, meas, ("R", "G"))
    at0 = (math.sqrt((0.01 + 0.01) / 2) + math.sqrt((0 + 0.04) / 2)) / 2
    at20 = math.sqrt((0 + 0.25) / 2)                      # channel G has only zeros there: left out
    assert r["by_incidence"]["0"] == pytest.approx(at0)
    assert r["by_incidence"]["20"] == pytest.approx(at20)
    assert r["by_incidence_by_channel"]["20"]["G"] is None
    assert r["n_glossy"] == 4 and r["n_skipped_zero"] == 2
    overall_r = math.sqrt((0.01 + 0.01 + 0 + 0.25) / 4)
    overall_g = math.sqrt((0 + 0.04) / 2)
    assert r["overall"] == pytest.approx((overall_r + overall_g) / 2)


# -- the analytic Jacobian ----------------------------------------------------------------------------

def test_fresnel_and_its_eta_derivative():
    c = np.linspace(0.05, 1.0, 40)
    for eta in (1.05, 1.5, 3.0, 80.0):
        F, dF = fitting.fresnel_and_eta_derivative(c, eta)
        np.testing.assert_allclose(F, fresnel(c, eta), rtol=1e-12)
        h = 1e-6 * eta
        fd = (fresnel(c, eta + h) - fresnel(c, eta - h)) / (2 * h)
        np.testing.assert_allclose(dF, fd, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("convention", ["chitnis2024", "loew2012"])
def test_analytic_jacobian_matches_central_differences(convention):
    m = synthetic(TRUTH, "DS2", noise=0.05)
    prob = fitting._InplaneProblem(m.theta_i, m.theta_r, m.values, convention)
    x = np.array([0.1, 0.05, 0.03, 1.7, 1.2, 0.9, math.log(250.0), math.log(1.1), math.log(0.7)])
    prob.x_prior = x[6:] + 0.1
    J = prob.jacobian(x).copy()
    fd = np.empty_like(J)
    for j in range(len(x)):
        h = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd[:, j] = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
    np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-9 * np.abs(J).max())
    r = prob.residuals(x)
    H, g = prob.normal_equations(x, r)
    np.testing.assert_allclose(H, J.T @ J, rtol=1e-10, atol=1e-14 * np.abs(H).max())
    np.testing.assert_allclose(g, J.T @ r, rtol=1e-10, atol=1e-14 * np.abs(g).max())


# -- fits ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("convention", ["chitnis2024", "loew2012"])
def test_recovers_known_parameters_from_noiseless_data(convention):
    truth = ABCParameters(kd=TRUTH.kd, A=TRUTH.A, B=TRUTH.B, C=TRUTH.C, eta=TRUTH.eta, convention=convention)
    r = fit_abc(synthetic(truth), "DS1", convention=convention)
    assert converged(r)
    p = r.parameters
    assert p.convention == convention
    np.testing.assert_allclose(p.kd, truth.kd, rtol=1e-6)
    np.testing.assert_allclose(p.A, truth.A, rtol=1e-6)
    assert (p.B, p.C, p.eta) == pytest.approx((truth.B, truth.C, truth.eta), rel=1e-6)
    assert r.cost < 1e-12 and r.metrics["glossy_rrmse"] < 1e-4


def test_a_loew2012_material_fitted_in_the_paper_convention_scales_A_by_one_over_pi():
    pub = loew2012_parameters("gold-metallic-paint")
    truth = ABCParameters(kd=pub.kd, A=pub.A, B=300.0, C=pub.C, eta=pub.eta, convention="loew2012")
    r = fit_abc(synthetic(truth), "DS1", convention="chitnis2024")
    np.testing.assert_allclose(r.parameters.A, truth.A / np.pi, rtol=1e-3)


def test_reported_cost_is_eq4_of_the_fitted_parameters():
    m = synthetic(TRUTH, "DS1", noise=0.03)
    r = fit_abc(m, "DS1", cost="paper")
    pred = evaluate_inplane(r.parameters, m.theta_i, m.theta_r)
    assert r.cost == pytest.approx(eq4_cost(m.theta_i, m.theta_r, pred, m.values), rel=1e-9)
    assert r.metrics["cost"] == pytest.approx(r.cost, rel=1e-9)


def test_uncertainties_shrink_with_more_data():
    coarse = fit_abc(synthetic(TRUTH, "DS1", noise=0.03), "DS3")
    fine = fit_abc(synthetic(TRUTH, "DS1", noise=0.03), "DS1")
    for name in ("kd_R", "A_G", "B", "C", "eta"):
        assert 0 < fine.uncertainties[name] < coarse.uncertainties[name], name
    # and they are honest: the truth lies within a few sigma of the noisy DS1 fit
    assert abs(fine.parameters.B - TRUTH.B) < 5 * fine.uncertainties["B"]
    assert abs(fine.parameters.C - TRUTH.C) < 5 * fine.uncertainties["C"]


MERL_SAMPLE = ("chrome", "blue-fabric", "gold-metallic-paint", "pvc", "nylon", "tungsten-carbide")


@pytest.mark.parametrize("name", MERL_SAMPLE)
def test_every_plan_converges_on_merl(name):
    m = inplane_measurement(name)
    for plan in ("DS1", "DS2", "DS3", "DS4"):
        r = fit_abc(m, plan)
        assert converged(r), (name, plan, r.message)
        assert r.n_samples == len(get_plan(plan))
        if plan != "DS1":
            assert r.metrics["all_samples"]["n_samples"] == len(m)


@pytest.mark.parametrize("name", ["gold", "gonio", "cn", "mag"])
def test_every_plan_converges_on_the_simulated_materials(name):
    from brdfx.materials.simulated import simulate

    m = simulate(name).to_rgb()
    for plan in ("DS1", "DS2", "DS3", "DS4"):
        for cost in ("appearance", "paper"):
            r = fit_abc(m, plan, cost=cost)
            assert converged(r), (name, plan, cost, r.message)
    # the paper's Eq. 4 fit and the default model (the hybrid where it cross-validates better) describe the glossy region
    assert fit_abc(m, "DS1", cost="paper").metrics["glossy_rrmse"] < 0.1
    assert brdfx.fit(m, "DS1").metrics["glossy_rrmse"] < 0.1


def test_all_100_merl_ds1_fits_converge_and_beat_the_published_cost():
    names = material_names()
    assert len(names) == 100
    for name in names:
        m = inplane_measurement(name)
        r = fit_abc(m, "DS1", cost="paper")
        assert converged(r), (name, r.message)
        # the published fit is one point of the same model family: Eq. 4's minimum must not be above it
        assert r.cost <= fit_metrics(loew2012_parameters(name), m)["cost"] * (1 + 1e-9), name


def test_spectral_fit_shares_B_C_eta_and_keeps_wavelengths():
    from brdfx.materials.simulated import simulate

    m = get_plan("DS2").select(simulate("mag"))
    r = fit_abc(m, None, spectral=True)
    p = r.parameters
    assert converged(r) and p.n_channels == 31 and len(r.uncertainties) == 2 * 31 + 3
    np.testing.assert_array_equal(p.wavelengths_nm, m.wavelengths_nm)


def test_extreme_values_give_no_numpy_warnings():
    import warnings

    p = get_plan("DS3")
    for value in (1e300, 1e-300):
        m = Measurement(p.theta_i, p.theta_r, np.full((len(p), 3), value), name="extreme")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            r = fit_abc(m)
        assert np.all(np.isfinite(r.parameters.kd)) and np.isfinite(r.cost)


def test_too_few_samples_and_wrong_kind_are_refused():
    m = synthetic(TRUTH, "DS1")
    with pytest.raises(BrdfxError, match="too few"):
        fit_abc(m.subset(np.arange(len(m)) < 3))
    with pytest.raises(BrdfxError, match="spectral fit needs a spectral measurement"):
        fit_abc(m, spectral=True)
    with pytest.raises(BrdfxError, match="unknown ABC convention"):
        fit_abc(m, convention="phong")


# -- the command --------------------------------------------------------------------------------------

def test_fit_gold_json_is_one_document_with_the_keys(capsys):
    assert main(["fit", "gold", "--plan", "DS2", "--json"]) == 0
    def refuse(token):
        raise AssertionError(f"non-JSON constant {token}")

    doc = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert set(doc) >= {"parameters", "uncertainties", "metrics", "fit"}
    assert doc["parameters"]["convention"] == "chitnis2024" and len(doc["parameters"]["kd"]) == 3
    assert set(doc["uncertainties"]) == {"kd_R", "kd_G", "kd_B", "A_R", "A_G", "A_B", "B", "C", "eta"}
    m = doc["metrics"]
    assert m["plan"] == "DS2" and 0 < m["glossy_rrmse"] < 1 and m["all_samples"]["n_samples"] == 909
    assert len(m["glossy_rrmse_by_incidence"]) == 9 and doc["fit"]["success"] is True


def test_fit_report_lists_parameters_and_metrics(capsys):
    assert main(["fit", "merl/chrome", "--plan", "DS3", "--convention", "loew2012"]) == 0
    out = capsys.readouterr().out
    assert "convention loew2012" in out and "eta" in out and "± 1 sigma" in out
    assert "relative RMSE" in out and "θi  -60°" in out


def test_fit_writes_an_artifact(tmp_path, capsys):
    from brdfx.artifact.document import load_artifact

    assert main(["fit", "merl/pvc", "--plan", "DS3", "-o", str(tmp_path)]) == 0
    art = load_artifact(tmp_path / "merl_pvc-DS3.brdfx")  # the source prefix and the plan in the name
    assert art.abc_parameters().B == pytest.approx(json.loads(json.dumps(art.document["model"]["parameters"]))["B"])
    assert art.metrics["plan"] == "DS3"


@pytest.mark.parametrize("argv, message", [
    (["fit", "no-such-material"], "unknown material"),
    (["fit", "gold", "--plan", "DS9"], "unknown plan"),
    (["fit", "merl/chrome", "--spectral"], "spectral fit needs a spectral measurement"),
    (["fit", "loew2012/chrome"], "published parameter set"),
])
def test_bad_input_exits_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_a_plan_with_too_few_pairs_is_refused(tmp_path, capsys):
    plan = tmp_path / "tiny.csv"
    plan.write_text("theta_i,theta_r\n30,20\n30,28\n")
    assert main(["fit", "merl/chrome", "--plan", str(plan)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "too few" in err


def test_fit_reads_a_measurement_file(tmp_path, capsys):
    path = synthetic(TRUTH, "DS1", noise=0.01).save(tmp_path / "sample.meas")
    assert main(["fit", str(path), "--plan", "DS2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["measurement"] == "synthetic-DS1" and doc["fit"]["n_samples"] == 169
    assert doc["parameters"]["B"] == pytest.approx(TRUTH.B, rel=0.2)


def test_fit_to_an_unwritable_output_exits_2_and_writes_nothing(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["fit", "merl/pvc", "--plan", "DS3", "-o", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot create the output folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
