"""The spectral MLP (Section 4.2): architecture, Eq. 6, Table 2 split, determinism, ONNX export, bad input."""

import math

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

import brdfx.fitting.mlp as mlp
from brdfx.model.abc import ABCParameters, evaluate_inplane
from brdfx.artifact.format import IR_VERSION, OPSET
from brdfx.cli.main import main
from brdfx.errors import BrdfxError
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement, spectral_channel_names
from brdfx.measurement.plan_file import get_plan

FAST = mlp.TrainingConfig(epochs=3, batch_size=1024)


def synthetic(name="synthetic", plan="DS1", scale_test=1.0):
    """A spectral ABC material (kd and A vary with wavelength) sampled on a plan."""
    lam = DEFAULT_WAVELENGTHS_NM
    params = ABCParameters(kd=0.1 + 0.2 * np.exp(-((lam - 600) / 60) ** 2), A=0.3 + 0.4 * (lam - 400) / 300,
                           B=300.0, C=0.8, eta=1.6, channels=spectral_channel_names(lam), wavelengths_nm=lam)
    p = get_plan(plan)
    values = evaluate_inplane(params, p.theta_i, p.theta_r)
    values[np.isin(p.theta_i, mlp.TABLE2_TEST_INCIDENT_DEG)] *= scale_test
    return Measurement(p.theta_i, p.theta_r, values, wavelengths_nm=lam, name=name)


@pytest.fixture(scope="module")
def trained():
    return mlp.train_mlp(synthetic(), FAST)


@pytest.fixture(scope="module")
def onnx_bytes(trained):
    return trained.onnx_bytes()


def test_architecture_three_hidden_layers_of_ten_and_nonnegative_output():
    net = mlp.build_network(output_scale=2.0, seed=0)
    linear = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(3, 10), (10, 10), (10, 10), (10, 1)]
    assert sum(p.numel() for p in net.parameters()) == 3 * 10 + 10 + 2 * (10 * 10 + 10) + 10 + 1
    ti = torch.linspace(-60, 60, 50)
    out = net(ti, -ti, torch.linspace(400, 700, 50))
    assert out.shape == (50, 1) and bool((out >= 0).all())
    # the normalisation maps the plan limits and the spectral range to [-1, 1]
    x = net.normalise(torch.tensor([-60.0, 60.0]), torch.tensor([60.0, -60.0]), torch.tensor([400.0, 700.0]))
    assert torch.equal(x, torch.tensor([[-1.0, 1.0, -1.0], [1.0, -1.0, 1.0]]))


def test_eq6_loss_matches_a_hand_computation():
    ti = np.array([10.0, 10.0, -30.0, 45.0])
    tr = np.array([10.0, 11.0, -25.0, 0.0])
    f_mea = np.array([2.0, 1.5, 0.3, 0.05])
    f_pred = np.array([1.0, 1.0, 0.1, 0.5])
    gamma = 3.0
    hand = sum(math.exp(-gamma * abs(a - b)) * (m - p) ** 2 for a, b, m, p in zip(ti, tr, f_mea, f_pred)) / 4
    # weights at 0 and 1 degree from the mirror direction: 1 and e^-3
    w = mlp.eq6_weights(ti, tr, gamma, "deg")
    assert w[0] == 1.0 and w[1] == pytest.approx(math.exp(-3.0), rel=1e-15)
    assert mlp.eq6_weights([0.0], [1.0], 3.0, "rad")[0] == pytest.approx(math.exp(-3.0 * math.pi / 180), rel=1e-15)
    loss = mlp.eq6_loss(torch.tensor(f_pred), torch.tensor(f_mea), torch.tensor(w))
    assert float(loss) == pytest.approx(hand, rel=1e-14)
    assert hand == pytest.approx((1.0 + 0.25 * math.exp(-3) + 0.04 * math.exp(-15) + 0.2025 * math.exp(-135)) / 4,
                                 rel=1e-12)
    assert float(mlp.eq6_loss(torch.tensor(f_pred), torch.tensor(f_mea), torch.tensor(mlp.eq6_weights(ti, tr, 0.0, "deg")))) == \
        pytest.approx(np.mean((f_mea - f_pred) ** 2), rel=1e-14)


def test_table2_split_and_training_never_see_test_angles():
    m = synthetic()
    split = mlp.table2_split(m)
    assert split.test_angles.tolist() == list(mlp.TABLE2_TEST_INCIDENT_DEG)
    expected_train = [a for a in range(-60, 61, 5) if a not in mlp.TABLE2_TEST_INCIDENT_DEG]
    assert split.train_angles.tolist() == expected_train and len(expected_train) == 17
    assert not np.isin(split.train.theta_i, mlp.TABLE2_TEST_INCIDENT_DEG).any()
    assert len(split.train) + len(split.test) == len(m)
    # changing the test-angle data changes the test loss but not one bit of the training trajectory
    a = mlp.train_mlp(m, FAST)
    b = mlp.train_mlp(synthetic(scale_test=3.0), FAST)
    assert [h["train_loss"] for h in a.history] == [h["train_loss"] for h in b.history]
    assert [h["test_loss"] for h in a.history] != [h["test_loss"] for h in b.history]
    assert a.n_train_samples == len(split.train) * 31


def test_same_seed_gives_identical_weights_and_another_seed_does_not(trained):
    again = mlp.train_mlp(synthetic(), FAST)
    for (k, v), (k2, v2) in zip(trained.network.state_dict().items(), again.network.state_dict().items()):
        assert k == k2 and torch.equal(v, v2)
    other = mlp.train_mlp(synthetic(), mlp.TrainingConfig(epochs=3, batch_size=1024, seed=1))
    assert not torch.equal(other.network.layers[0].weight, trained.network.layers[0].weight)


def test_short_training_reduces_the_loss_and_keeps_the_best_test_epoch(trained):
    m = synthetic()
    split = mlp.table2_split(m)
    ti, tr, lam, f = mlp.flatten_samples(split.train)
    untrained = mlp.build_network(float(split.train.values.max()), seed=0)
    with torch.no_grad():
        pred0 = untrained(*(torch.as_tensor(a.astype(np.float32)) for a in (ti, tr, lam)))[:, 0].numpy()
    w = mlp.eq6_weights(ti, tr, 3.0, FAST.gamma_unit)
    loss0 = float(np.mean(w * (f - pred0) ** 2))
    assert trained.history[-1]["train_loss"] < 0.5 * loss0
    best = min(trained.history, key=lambda h: h["test_loss"])
    assert trained.best_epoch == best["epoch"]
    # the kept weights are those of the best epoch: recompute its test loss from the network
    tt, tr2, tl, tf = mlp.flatten_samples(split.test)
    pred = trained.predict(tt, tr2, tl)
    loss = float(np.mean(mlp.eq6_weights(tt, tr2, 3.0, FAST.gamma_unit) * (tf - pred) ** 2))
    assert loss == pytest.approx(best["test_loss"], rel=1e-4)


def test_onnx_export_is_checked_opset_18_and_matches_torch(trained, onnx_bytes):
    model = onnx.load_model_from_string(onnx_bytes)
    onnx.checker.check_model(model, full_check=True)
    assert model.ir_version == IR_VERSION
    assert {o.domain or "ai.onnx": o.version for o in model.opset_import}.get("ai.onnx") == OPSET
    assert [i.name for i in model.graph.input] == ["theta_i_deg", "theta_r_deg", "wavelength_nm"]
    assert [o.name for o in model.graph.output] == ["f"]
    session = ort.InferenceSession(onnx_bytes, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    for n in (1, 7, 5000):
        feed = {"theta_i_deg": rng.uniform(-60, 60, n).astype(np.float32),
                "theta_r_deg": rng.uniform(-60, 60, n).astype(np.float32),
                "wavelength_nm": rng.uniform(400, 700, n).astype(np.float32)}
        out = session.run(None, feed)[0]
        assert out.shape == (n, 1) and out.dtype == np.float32
        ref = trained.predict(feed["theta_i_deg"], feed["theta_r_deg"], feed["wavelength_nm"])
        np.testing.assert_allclose(out[:, 0], ref, rtol=2e-6, atol=1e-7)


def test_model_dict_records_the_trained_range_and_split(trained):
    d = trained.model_dict()
    assert d["wavelength_range_nm"] == [400.0, 700.0]
    assert d["architecture"]["layers"] == [3, 10, 10, 10, 1]
    assert d["training"]["split"]["test_incident_angles_deg"] == list(mlp.TABLE2_TEST_INCIDENT_DEG)
    assert d["training"]["gamma"] == 3.0 and d["training"]["epochs"] == 3


# -- bad input ------------------------------------------------------------------------------------

def _one_line_error(capsys, argv, text):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and text in err, err


def test_rgb_measurement_is_refused(tmp_path, capsys):
    path = tmp_path / "rgb.meas"
    synthetic().to_rgb().save(path)
    _one_line_error(capsys, ["train", str(path), "-o", str(tmp_path / "out")], f"{path}: ")  # names the file
    _one_line_error(capsys, ["train", str(path), "-o", str(tmp_path / "out")], "needs spectral values")
    assert not (tmp_path / "out").exists()


def test_no_training_or_no_test_angles_is_refused(tmp_path, capsys):
    m = synthetic()
    only_test = m.subset(np.isin(m.theta_i, mlp.TABLE2_TEST_INCIDENT_DEG))
    only_train = m.subset(~np.isin(m.theta_i, mlp.TABLE2_TEST_INCIDENT_DEG))
    with pytest.raises(BrdfxError, match="nothing is left to train on"):
        mlp.table2_split(only_test)
    path = tmp_path / "train-only.meas"
    only_train.save(path)
    _one_line_error(capsys, ["train", str(path), "-o", str(tmp_path / "o")], f"{path}: ")
    _one_line_error(capsys, ["train", str(path), "-o", str(tmp_path / "o")], "nothing to test on")


@pytest.mark.parametrize("scale, message", [(0.0, "every training value is 0"),
                                            (1e300, "float32"), (1e-300, "float32")])
def test_values_the_float32_network_cannot_hold_are_refused_before_training(scale, message):
    import warnings

    m = synthetic()
    m = Measurement(m.theta_i, m.theta_r, m.values * scale, wavelengths_nm=m.wavelengths_nm, name="scaled")
    epochs = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(BrdfxError, match=message):
            mlp.train_mlp(m, mlp.TrainingConfig(epochs=1), on_epoch=epochs.append)
    assert epochs == []


def test_unwritable_output_is_refused_before_training(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    assert main(["train", "gold", "-o", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and "training" not in err, err  # refused before any epoch (no progress bar)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_non_finite_input_and_bad_options_are_refused(tmp_path, capsys):
    csv = tmp_path / "nan.csv"
    csv.write_text("theta_i,theta_r,400nm,410nm\n0,0,0.1,0.2\n10,10,nan,0.2\n")
    _one_line_error(capsys, ["train", str(csv)], "finite")
    _one_line_error(capsys, ["train", "gold", "--gamma", "nan"], "gamma")
    _one_line_error(capsys, ["train", "gold", "--epochs", "0"], "epochs")


def test_gamma_sweep_example_runs(capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "mlp_gamma_sweep.py"
    spec = importlib.util.spec_from_file_location("mlp_gamma_sweep", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--materials", "gold", "--gammas", "3", "--epochs", "1"])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and lines[1].split()[:3] == ["gold", "3", "1"]


def test_default_eq6_reads_the_angle_difference_in_radians():
    assert mlp.TrainingConfig().gamma == 3.0 and mlp.TrainingConfig().gamma_unit == "rad"
    assert mlp.eq6_weights([30.0], [37.0], 3.0, "rad")[0] == pytest.approx(math.exp(-3.0 * math.radians(7.0)))
