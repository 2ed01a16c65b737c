"""Software measurements (`brdfx measure`) and `brdfx train` end to end: artifacts, files read back, refusals."""

import json

import numpy as np
import pytest

import brdfx.fitting.mlp as mlp
from brdfx.model.abc import ABCParameters, evaluate_inplane
from brdfx.artifact.document import load_artifact, write_abc_artifact, write_artifact
from brdfx.cli.main import main
from brdfx.measurement.readers import read_measurement
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement, spectral_channel_names
from brdfx.measurement.plan_file import get_plan
from brdfx.artifact.runtime import load
from brdfx.software_measurement import software_measurement

LAM = DEFAULT_WAVELENGTHS_NM


def spectral_params():
    return ABCParameters(kd=0.1 + 0.2 * np.exp(-((LAM - 600) / 60) ** 2), A=0.3 + 0.4 * (LAM - 400) / 300,
                         B=300.0, C=0.8, eta=1.6, channels=spectral_channel_names(LAM), wavelengths_nm=LAM)


@pytest.fixture(scope="module")
def mlp_artifact(tmp_path_factory):
    p = get_plan("DS1")
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(spectral_params(), p.theta_i, p.theta_r),
                    wavelengths_nm=LAM, name="synthetic", provenance={"source": "simulated", "simulated": True})
    trained = mlp.train_mlp(m, mlp.TrainingConfig(epochs=2, batch_size=2048))
    out = tmp_path_factory.mktemp("art") / "synthetic-mlp.brdfx"
    return write_artifact(out, name="synthetic-mlp", kind="mlp", onnx_bytes=trained.onnx_bytes(),
                          signature="in-plane", model=trained.model_dict(), metrics=trained.loss_metrics(),
                          provenance=m.provenance), trained


def test_mlp_software_measurement_round_trips_through_the_instrument_csv(mlp_artifact, tmp_path, capsys):
    path, trained = mlp_artifact
    out = tmp_path / "virtual.csv"
    assert main(["measure", str(path), "--plan", "DS2", "-o", str(out)]) == 0
    assert "169 pairs x 31 wavelengths" in capsys.readouterr().out
    assert out.read_text().splitlines()[0] == "# source: software-measurement"
    back = read_measurement(out)
    plan = get_plan("DS2")
    assert back.provenance["format"] == "gcms-csv"
    np.testing.assert_array_equal(back.theta_i, plan.theta_i)
    np.testing.assert_array_equal(back.wavelengths_nm, LAM)
    # the CSV holds beta = pi f and N9 rows; the importer's Eq. 13 gives f back
    direct = trained.predict_grid(plan.theta_i, plan.theta_r, LAM)
    np.testing.assert_allclose(back.values, direct, rtol=2e-6, atol=1e-7)
    assert load_artifact(path).id in back.provenance["notes"]


def test_meas_output_keeps_the_software_measurement_provenance(mlp_artifact, tmp_path):
    path, _ = mlp_artifact
    m = software_measurement(path, "DS4")
    m.save(tmp_path / "v.meas")
    back = Measurement.load(tmp_path / "v.meas")
    assert back.provenance["source"] == "software-measurement" and back.provenance["plan"] == "DS4"
    assert load_artifact(path).id in back.provenance["processing"][0]
    np.testing.assert_array_equal(back.values, m.values)


def test_spectral_abc_software_measurement_equals_the_float64_model(tmp_path):
    params = spectral_params()
    art = write_abc_artifact(params, tmp_path / "s.brdfx", name="s",
                             provenance={"source": "simulated", "simulated": True})
    m = software_measurement(art, "DS3")
    plan = get_plan("DS3")
    np.testing.assert_allclose(m.values, evaluate_inplane(params, plan.theta_i, plan.theta_r), rtol=2e-5, atol=1e-7)


def test_rgb_abc_writes_the_plain_layout(tmp_path):
    params = ABCParameters(kd=[0.1, 0.2, 0.3], A=[1.0, 2.0, 3.0], B=500.0, C=0.7, eta=1.5)
    art = write_abc_artifact(params, tmp_path / "rgb.brdfx", name="rgb", provenance={"source": "published"})
    assert main(["measure", str(art), "--plan", "DS4", "-o", str(tmp_path / "rgb.csv")]) == 0
    back = read_measurement(tmp_path / "rgb.csv")
    assert back.channels == ("R", "G", "B")
    np.testing.assert_allclose(back.values, evaluate_inplane(params, back.theta_i, back.theta_r), rtol=2e-5)


def test_wavelengths_outside_the_trained_range_are_refused(mlp_artifact, tmp_path, capsys):
    path, _ = mlp_artifact
    for spec in ("380:700:10", "400:720:10"):
        assert main(["measure", str(path), "--wavelengths", spec, "-o", str(tmp_path / "x.csv")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "outside the model's 400-700 nm" in err
    with pytest.raises(Exception, match="outside"):
        load(path).evaluate_inplane([0.0], [0.0], [750.0])
    assert not (tmp_path / "x.csv").exists()


def test_an_mlp_trained_on_fewer_bands_is_measured_on_the_10nm_grid_inside_its_range(tmp_path):
    p = get_plan("DS1")
    lam = np.arange(420.0, 681.0, 20.0)
    params = spectral_params()
    keep = np.isin(LAM, lam)
    narrow = ABCParameters(kd=params.kd[keep], A=params.A[keep], B=params.B, C=params.C, eta=params.eta,
                           channels=spectral_channel_names(lam), wavelengths_nm=lam)
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(narrow, p.theta_i, p.theta_r), wavelengths_nm=lam,
                    name="narrow", provenance={"source": "simulated", "simulated": True})
    trained = mlp.train_mlp(m, mlp.TrainingConfig(epochs=1, batch_size=4096))
    path = write_artifact(tmp_path / "narrow-mlp.brdfx", name="narrow-mlp", kind="mlp",
                          onnx_bytes=trained.onnx_bytes(), signature="in-plane", model=trained.model_dict(),
                          metrics=trained.loss_metrics(), provenance=m.provenance)
    v = software_measurement(path, "DS4")
    np.testing.assert_array_equal(v.wavelengths_nm, np.arange(420.0, 681.0, 10.0))


def test_angles_beyond_the_trained_ones_are_refused(mlp_artifact, tmp_path, capsys):
    path, _ = mlp_artifact
    plan = tmp_path / "wide.csv"
    plan.write_text("theta_i,theta_r\n0,0\n70,70\n")
    assert main(["measure", str(path), "--plan", str(plan), "-o", str(tmp_path / "y.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "beyond the ±60°" in err


def test_train_command_writes_a_valid_artifact_figures_and_json(tmp_path, capsys):
    out = tmp_path / "gold-mlp"
    assert main(["train", "gold", "--epochs", "2", "--batch-size", "2048", "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    art = load_artifact(out / "gold-mlp.brdfx")
    assert art.kind == "mlp" and art.signature == "in-plane"
    assert art.document["model"]["training"]["epochs"] == 2
    for png in ("fig10_curves.png", "fig11_rrmse.png", "training.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = summary["scores"]["mlp"]
    assert set(s["glossy_by_wavelength"]) == {f"{w:g}" for w in LAM}
    assert s["glossy_matrix"]["theta_i_deg"] == list(mlp.TABLE2_TEST_INCIDENT_DEG)
    # the Fig. 11 matrix entries are Eq. 5 recomputed here from the artifact itself
    from brdfx.materials import load as load_material
    from brdfx.model.metrics import relative_rmse
    from brdfx.model.plans import glossy_mask

    m = load_material("gold")
    rows = (m.theta_i == -50) & glossy_mask(m.theta_i, m.theta_r)
    pred = load(out / "gold-mlp.brdfx").evaluate_inplane(m.theta_i[rows], m.theta_r[rows], np.full(rows.sum(), 500.0))
    k = list(LAM).index(500.0)
    assert s["glossy_matrix"]["values"][0][k] == pytest.approx(relative_rmse(pred[:, 0], m.values[rows, k]), rel=1e-4)
    assert main(["validate", str(out / "gold-mlp.brdfx")]) == 0


def test_compare_abc_recovers_an_abc_material_and_exports_it(tmp_path, capsys):
    """Data made by a spectral ABC: the spectral ABC fitted to the training angles predicts the test
    angles almost exactly (an independent check of the comparison), and its artifact validates."""
    p = get_plan("DS1")
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(spectral_params(), p.theta_i, p.theta_r),
                    wavelengths_nm=LAM, name="abcmat", provenance={"source": "simulated", "simulated": True})
    m.save(tmp_path / "abcmat.meas")
    out = tmp_path / "cmp"
    assert main(["train", str(tmp_path / "abcmat.meas"), "--epochs", "1", "--batch-size", "4096",
                 "--compare-abc", "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    abc = summary["scores"]["spectral-abc"]
    assert abc["glossy_overall"] < 1e-3 and abc["all_overall"] < 1e-3
    assert summary["scores"]["mlp"]["glossy_overall"] > abc["glossy_overall"]
    assert (out / "compare_abc_mlp.png").is_file()
    assert load_artifact(out / "abcmat-spectral-abc.brdfx").kind == "spectral-abc"
    assert main(["validate", str(out / "abcmat-spectral-abc.brdfx")]) == 0


def test_reduced_data_study_rows():
    from brdfx.fitting.spectral import REDUCED_SUBSETS, reduced_data_study

    p = get_plan("DS1")
    m = Measurement(p.theta_i, p.theta_r, evaluate_inplane(spectral_params(), p.theta_i, p.theta_r),
                    wavelengths_nm=LAM, name="abcmat")
    subsets = {k: REDUCED_SUBSETS[k] for k in ("theta_i every 30°", "DS4 pairs")}
    rows = reduced_data_study(m, mlp.TrainingConfig(epochs=1, batch_size=4096), subsets=subsets)
    assert [r["subset"] for r in rows] == list(subsets)
    assert rows[0]["train_incident_angles_deg"] == [-60.0, -30.0, 0.0, 30.0, 60.0]
    assert rows[1]["n_pairs"] == 6 and rows[1]["train_incident_angles_deg"] == [30.0]
    for r in rows:
        assert r["spectral-abc"]["glossy_median"] < 1e-2 and "glossy_median" in r["mlp"]


@pytest.mark.parametrize("name, hint", [("gold", "brdfx train gold"), ("merl/nylon", "brdfx fit merl/nylon -o"),
                                        ("loew2012/nylon", "brdfx export loew2012/nylon --format artifact")])
def test_a_material_name_instead_of_an_artifact_says_how_to_make_one(name, hint, tmp_path, capsys):
    assert main(["measure", name, "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "takes an artifact folder, not a material" in err and hint in err, err
    assert list(tmp_path.iterdir()) == []
