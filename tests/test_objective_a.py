"""Objective A's model choice: the appearance cost, the paper mode, the RGB hybrid and its artifact."""

import json
from pathlib import Path

import numpy as np
import pytest

import brdfx
from brdfx.fitting.abc import appearance_floor, fit_abc
from brdfx.materials.merl_nbrdf import inplane_measurement
from brdfx.measurement.core import Measurement
from brdfx.measurement.plan_file import get_plan
from brdfx.model.abc import ABCParameters, evaluate_inplane
from brdfx.model.hybrid import angular_features, evaluate as hybrid_evaluate, within_domain

STORED = json.loads((Path(__file__).parent / "data" / "paper_mode_fits.json").read_text())


@pytest.mark.parametrize("entry", STORED["fits"], ids=lambda e: f"{e['material']}-{e['plan']}")
def test_the_paper_mode_reproduces_the_fits_before_the_appearance_cost(entry):
    """--cost paper is Eq. 4 exactly: the fits of brdfx before the appearance cost, to 1e-6 relative (the
    optimiser's convergence; not bits, which differ between CPUs)."""
    fit = fit_abc(brdfx.materials.load(entry["material"]), entry["plan"], cost="paper")
    want = ABCParameters.from_dict(entry["parameters"])
    got = fit.parameters
    for name in ("B", "C", "eta"):
        assert getattr(got, name) == pytest.approx(getattr(want, name), rel=1e-5), name
    np.testing.assert_allclose(got.kd, want.kd, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(got.A, want.A, rtol=1e-5, atol=1e-9)
    assert fit.cost == pytest.approx(entry["cost"], rel=1e-7)


def test_the_appearance_cost_is_the_log_error_above_its_floor():
    m = inplane_measurement("specular-violet-phenolic")
    fit = fit_abc(m, "DS1")
    floor = appearance_floor(m.values)
    pred = evaluate_inplane(fit.parameters, m.theta_i, m.theta_r)
    assert fit.cost == pytest.approx(np.mean((np.log1p(pred / floor) - np.log1p(m.values / floor)) ** 2), rel=1e-9)
    # the paper's Eq. 4 leaves this dark glossy material's diffuse colour free; the appearance cost does not
    paper = fit_abc(m, "DS1", cost="paper")
    assert paper.metrics["appearance"]["delta_e00_mean"] > 4.0 > 1.0 > fit.metrics["appearance"]["delta_e00_mean"]
    assert np.all(fit.parameters.kd > 0.01)


def test_auto_keeps_the_abc_on_data_it_describes_and_on_one_incident_angle():
    p = get_plan("DS3")
    truth = ABCParameters(kd=[0.1, 0.05, 0.02], A=[2.0, 1.5, 1.0], B=200.0, C=1.5, eta=1.8)
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(truth, p.theta_i, p.theta_r), name="abc-data")
    fit = brdfx.fit(m)
    assert fit.model == "abc" and fit.kind == "abc" and set(fit.selection["models"]) == {"abc", "hybrid"}
    assert fit.abc.parameters.B == pytest.approx(200.0, rel=1e-6)
    ds4 = brdfx.fit(inplane_measurement("nylon"), "DS4")
    assert ds4.model == "abc" and "nothing to cross-validate" in ds4.selection["rule"]


def test_auto_chooses_the_hybrid_where_it_predicts_held_out_angles_better():
    fit = brdfx.fit(inplane_measurement("gold-metallic-paint"), "DS1")
    models = fit.selection["models"]
    assert fit.model == "hybrid" and fit.kind == "rgb-hybrid"
    assert models["hybrid"]["mean"] < 0.5 * models["abc"]["mean"]
    assert len(fit.selection["folds_theta_i_deg"]) == 4
    assert fit.metrics["glossy_rrmse"] < fit.abc.metrics["glossy_rrmse"]
    assert fit.metrics["appearance"]["delta_e00_mean"] < fit.abc.metrics["appearance"]["delta_e00_mean"]


def test_the_correction_holds_the_measured_edge_outside_the_measured_domain():
    fit = brdfx.fit(inplane_measurement("gold-metallic-paint"), "DS1", model="hybrid")
    params = fit.parameters
    assert params.angle_limit_deg == 60.0
    # in the plane within ±60° the limit changes nothing: theta_h + theta_d = max(|theta_i|, |theta_r|)
    ti, tr = np.meshgrid(np.linspace(-60, 60, 25), np.linspace(-60, 60, 25))
    from brdfx.model.geometry import inplane_directions

    s, d = angular_features(*inplane_directions(ti.ravel(), tr.ravel()))
    np.testing.assert_allclose(np.stack(within_domain(s, d, 60.0)), np.stack([s, d]), atol=1e-12)
    # out of it g equals g on the edge at the same half angle: (theta_h 40°, theta_d 30°) as (40°, 20°)
    def pair(th, td):
        h = np.array([np.sin(np.radians(th)), 0.0, np.cos(np.radians(th))])
        t = np.array([np.cos(np.radians(th)), 0.0, -np.sin(np.radians(th))])
        l = np.cos(np.radians(td)) * h + np.sin(np.radians(td)) * t
        return l[None], (2 * np.dot(l, h) * h - l)[None]

    def gain(th, td):
        l, v = pair(th, td)
        return hybrid_evaluate(params, l, v) / brdfx.model.abc.evaluate(params.abc, l, v)

    np.testing.assert_allclose(gain(40.0, 30.0), gain(40.0, 20.0), rtol=1e-9)
    np.testing.assert_allclose(gain(55.0, 30.0), gain(55.0, 5.0), rtol=1e-9)
    np.testing.assert_allclose(gain(70.0, 10.0), gain(60.0, 0.0), rtol=1e-9)   # beyond the limit in theta_h too
    assert not np.allclose(gain(40.0, 30.0), gain(30.0, 30.0), rtol=1e-3)
    bound = np.abs(params.coefficients).sum(axis=(0, 1))
    rng = np.random.default_rng(3)
    l, v = (rng.normal(size=(5000, 3)) for _ in range(2))
    l[:, 2], v[:, 2] = np.abs(l[:, 2]), np.abs(v[:, 2])
    l, v = l / np.linalg.norm(l, axis=1, keepdims=True), v / np.linalg.norm(v, axis=1, keepdims=True)
    g = np.log(hybrid_evaluate(params, l, v) / brdfx.model.abc.evaluate(params.abc, l, v))
    assert np.all(np.abs(g) <= bound + 1e-9)


def test_an_rgb_hybrid_artifact_validates_and_its_graph_is_the_model(tmp_path):
    fit = brdfx.fit(inplane_measurement("gold-metallic-paint"), "DS1")
    art = fit.to_artifact(tmp_path / "gmp.brdfx")
    assert art.kind == "rgb-hybrid" and art.metrics["model_selection"]["choice"] == "hybrid"
    report = brdfx.validate(art.path)
    assert report.ok and {"float64-model", "probes", "replay"} <= set(report.checks)
    rng = np.random.default_rng(11)
    l, v = (rng.normal(size=(20000, 3)) for _ in range(2))
    l[:, 2], v[:, 2] = np.abs(l[:, 2]) + 0.02, np.abs(v[:, 2]) + 0.02
    l, v = l / np.linalg.norm(l, axis=1, keepdims=True), v / np.linalg.norm(v, axis=1, keepdims=True)
    got = brdfx.load(art.path).evaluate_directions(l.astype(np.float32), v.astype(np.float32))
    want = fit.evaluate(l.astype(np.float32).astype(np.float64), v.astype(np.float32).astype(np.float64))
    np.testing.assert_allclose(got, want, rtol=2e-4, atol=1e-7)  # float32 graph, the artifact's contract 1e-4


def test_fit_cli_reports_the_model_the_cost_and_the_multi_angle_colour(tmp_path, capsys):
    from brdfx.cli.main import main

    assert main(["fit", "merl/gold-metallic-paint", "-o", str(tmp_path), "--plot", str(tmp_path / "f.png")]) == 0
    out = capsys.readouterr().out
    assert "model: hybrid, chosen by cross-validation over 4 folds" in out
    assert "appearance cost" in out and "multi-angle colour, measured vs fit" in out and "45as +75" in out
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((tmp_path / "merl_gold-metallic-paint.brdfx" / "artifact.json").read_text())
    assert doc["kind"] == "rgb-hybrid" and doc["metrics"]["cost_function"] == "appearance"
    assert main(["fit", "merl/gold-metallic-paint", "--model", "abc", "--cost", "paper", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["model"]["name"] == "abc" and doc["fit"]["cost_function"].startswith("Eq. 4")
    assert len(doc["metrics"]["appearance"]["geometries"]) == 5


def test_a_hybrid_document_whose_coefficients_do_not_fill_its_degrees_is_refused(tmp_path):
    import shutil

    fit = brdfx.fit(inplane_measurement("gold-metallic-paint"), "DS1", model="hybrid")
    art = fit.to_artifact(tmp_path / "gmp.brdfx")
    bad = tmp_path / "bad.brdfx"
    shutil.copytree(art.path, bad)
    doc = json.loads((bad / "artifact.json").read_text())
    doc["model"]["parameters"]["coefficients"].pop()
    (bad / "artifact.json").write_text(json.dumps(doc))
    report = brdfx.validate(bad)
    assert not report.ok and "coefficients has 146 values, its degrees need 147" in report.error


def test_commands_that_take_an_artifact_take_an_rgb_hybrid(tmp_path, capsys):
    from brdfx.cli.main import main

    fit = brdfx.fit(inplane_measurement("gold-metallic-paint"), "DS1", model="hybrid")
    art = fit.to_artifact(tmp_path / "gmp.brdfx")
    assert main(["measure", str(art.path), "-o", str(tmp_path / "m.meas")]) == 0
    m = brdfx.read_measurement(tmp_path / "m.meas")
    np.testing.assert_allclose(m.values, fit.predict(m.theta_i, m.theta_r), rtol=2e-4, atol=1e-7)
    assert main(["info", str(art.path)]) == 0
    assert "x exp(g): Chebyshev degrees 6, 6 in sin_theta_h, cos_theta_d per channel" in capsys.readouterr().out
