"""The hybrid spectral model, its ONNX graph and artifact, and the model selection of ``brdfx train --model``."""

import json

import numpy as np
import pytest

import brdfx.fitting.hybrid as fitting_hybrid
import brdfx.model.hybrid as hybrid
from brdfx.artifact.document import _session, load_artifact, run_session, write_hybrid_artifact
from brdfx.artifact.onnx_hybrid import build_hybrid_graph
from brdfx.cli.main import main
from brdfx.errors import InputError
from brdfx.fitting.mlp import TABLE2_TEST_INCIDENT_DEG, Split, TrainingConfig, table2_split
from brdfx.fitting.selection import CV_FOLDS, cross_validate, cv_folds
from brdfx.fitting.spectral import fit_model, spectral_scores
from brdfx.materials import simulated
from brdfx.model.abc import evaluate_inplane
from brdfx.model.geometry import inplane_directions


@pytest.fixture(scope="module")
def split():
    return table2_split(simulated.simulate("colourtravel"))


@pytest.fixture(scope="module")
def fit(split):
    return fitting_hybrid.fit_hybrid(split.train)


def _unit(rng, n):
    d = rng.normal(size=(n, 3))
    d[:, 2] = np.abs(d[:, 2])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_fit_is_deterministic_and_learns_the_hue_shift(split, fit):
    again = fitting_hybrid.fit_hybrid(split.train, abc=fit.parameters.abc)
    assert np.array_equal(again.parameters.coefficients, fit.parameters.coefficients)
    assert fit.parameters.coefficients.shape == tuple(d + 1 for d in fitting_hybrid.DEGREES)
    test = split.test
    h = spectral_scores(test, fitting_hybrid.predict_measurement(fit.parameters, test))["glossy_median"]
    abc = spectral_scores(test, evaluate_inplane(fit.parameters.abc, test.theta_i, test.theta_r))["glossy_median"]
    assert h < 0.05 and abc > 3 * h  # the spectral ABC alone cannot follow the colour travel
    back = hybrid.HybridParameters.from_dict(json.loads(json.dumps(fit.parameters.to_dict())))
    np.testing.assert_array_equal(back.coefficients, fit.parameters.coefficients)


def test_onnx_graph_equals_the_float64_model(fit):
    """onnxruntime on the onnx.helper graph against :func:`brdfx.model.hybrid.evaluate` (float64) from the same
    float32 inputs: random directions over the hemisphere (features clamped) and the in-plane grid."""
    rng = np.random.default_rng(1)
    n = 4000
    ti, tr = np.meshgrid(np.arange(-60.0, 61.0, 2.0), np.arange(-60.0, 61.0, 2.0))
    l, v = inplane_directions(ti.reshape(-1), tr.reshape(-1))
    wi = np.vstack([_unit(rng, n), l]).astype(np.float32)
    wo = np.vstack([_unit(rng, n), v]).astype(np.float32)
    lam = rng.uniform(400.0, 700.0, len(wi)).astype(np.float32)
    got = run_session(_session(build_hybrid_graph(fit.parameters).SerializeToString()),
                      {"wi": wi, "wo": wo, "wavelength_nm": lam})
    ref = hybrid.evaluate(fit.parameters, wi.astype(np.float64), wo.astype(np.float64), lam.astype(np.float64))
    assert got.shape == ref.shape == (len(wi), 1)
    assert np.all(ref > 0)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=0)
    below = run_session(_session(build_hybrid_graph(fit.parameters).SerializeToString()),
                        {"wi": np.array([[0, 0, -1], [0.6, 0, 0.8]], np.float32),
                         "wo": np.array([[0, 0, 1], [-0.6, 0, -0.8]], np.float32),
                         "wavelength_nm": np.array([500, 500], np.float32)})
    assert np.array_equal(below, np.zeros((2, 1), np.float32))  # below the horizon and l = -v: exactly 0


def test_artifact_validates_measures_and_replays(fit, tmp_path, capsys):
    path = write_hybrid_artifact(fit, tmp_path / "ct-hybrid.brdfx", name="ct-hybrid",
                                 provenance=simulated.simulate("colourtravel").provenance)
    art = load_artifact(path)
    assert art.kind == "hybrid" and art.signature == "direction" and art.wavelength_range_nm == (400.0, 700.0)
    assert main(["validate", str(path)]) == 0
    assert "float64-model" in capsys.readouterr().out
    assert main(["measure", str(path), "--plan", "DS4", "-o", str(tmp_path / "v.meas")]) == 0
    from brdfx.measurement.core import Measurement

    virtual = Measurement.load(tmp_path / "v.meas")
    l, v = inplane_directions(virtual.theta_i, virtual.theta_r)
    c = len(virtual.wavelengths_nm)
    ref = hybrid.evaluate(fit.parameters, np.repeat(l, c, 0), np.repeat(v, c, 0),
                          np.tile(virtual.wavelengths_nm, len(l))).reshape(virtual.values.shape)
    np.testing.assert_allclose(virtual.values, ref, rtol=1e-5)


def test_cv_folds_never_touch_the_test_angles(split, monkeypatch):
    folds = cv_folds(split.train_angles)
    assert len(folds) == CV_FOLDS
    assert np.array_equal(np.sort(np.concatenate(folds)), np.sort(split.train_angles))
    assert not np.isin(np.concatenate(folds), TABLE2_TEST_INCIDENT_DEG).any()
    with pytest.raises(InputError, match="include test angles"):
        cv_folds(np.append(split.train_angles, -50.0))
    seen = []

    class Stub:
        seconds = 0.0

        def predict(self, m):
            return np.ones_like(m.values)

    def spy(name, inner, config):
        seen.append((inner.train.theta_i, inner.test.theta_i))
        return Stub()

    monkeypatch.setattr("brdfx.fitting.selection.fit_model", spy)
    cv = cross_validate(simulated.simulate("colourtravel"), models=("hybrid",))
    assert len(seen) == CV_FOLDS and len(cv.scores["hybrid"]) == CV_FOLDS
    for (train_ti, held_ti), fold in zip(seen, folds):
        used = np.concatenate([train_ti, held_ti])
        assert not np.isin(used, TABLE2_TEST_INCIDENT_DEG).any()
        assert set(np.unique(held_ti)) == set(fold) and not np.isin(train_ti, fold).any()


def test_seeded_mlp_run_through_model_selection_reproduces_its_weights(split):
    config = TrainingConfig(epochs=2, batch_size=2048, seed=4)
    small = Split(train=split.train.subset(np.isin(split.train.theta_i, [-30.0, 0.0, 30.0])), test=split.test)
    a, b = (fit_model("paper-mlp", small, config).model.network.state_dict() for _ in range(2))
    assert all(np.array_equal(a[k].numpy(), b[k].numpy()) for k in a)


def test_train_auto_chooses_within_ten_percent_of_the_best(tmp_path, capsys, split):
    """``brdfx train --model auto`` on colourtravel: the CV table, then the winner's artifact; its test score
    within 10 % of the best of the three models trained on the same angles."""
    out = tmp_path / "auto"
    assert main(["train", "colourtravel", "--model", "auto", "--epochs", "5", "-o", str(out)]) == 0  # a cheap MLP
    printed = capsys.readouterr().out
    assert "cross-validation over the training incident angles" in printed and "<- chosen" in printed
    summary = json.loads((out / "summary.json").read_text())
    chosen = summary["cross_validation"]["choice"]
    assert summary["model"] == chosen and (out / f"colourtravel-{chosen}.brdfx").is_dir()
    test = {name: spectral_scores(split.test, fit_model(name, split, TrainingConfig(epochs=5)).predict(split.test))
            ["glossy_median"]
            for name in ("paper-mlp", "spectral-abc", "hybrid")}
    assert summary["scores"][chosen]["glossy_median"] == pytest.approx(test[chosen], rel=1e-9)
    assert test[chosen] <= 1.1 * min(test.values())
