"""Everyday use (issue 11): one output policy, unique default names, ``info``, honest fit reports, the
smaller defects, and the speed-ups that must not change a bit of the outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from brdfx.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
V1 = ROOT / "tests" / "fixtures" / "artifacts" / "v1.0.0" / "alum-bronze.brdfx"
V0 = ROOT / "tests" / "fixtures" / "artifacts" / "v0.9.0" / "alum-bronze.brdfx"


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


SYNTHETIC = """
import numpy as np
from brdfx.measurement.core import Measurement
from brdfx.model.abc import ABCParameters, evaluate_inplane
from brdfx.measurement.plan_file import get_plan

def synthetic():
    lam = np.arange(400.0, 701.0, 50.0)
    params = ABCParameters(kd=0.1 + 0.1 * (lam - 400) / 300, A=0.5 + 0.0 * lam, B=300.0, C=0.8, eta=1.6,
                           channels=tuple(f"{w:g}nm" for w in lam), wavelengths_nm=lam)
    p = get_plan("DS1")
    return Measurement(p.theta_i, p.theta_r, evaluate_inplane(params, p.theta_i, p.theta_r), wavelengths_nm=lam,
                       name="synthetic", provenance={"source": "simulated", "simulated": True})
"""
"""A spectral ABC material on DS1 at 7 wavelengths (as source, so a fresh interpreter can run it too)."""


def synthetic():
    scope: dict = {}
    exec(SYNTHETIC, scope)
    return scope["synthetic"]()


@pytest.fixture(scope="module")
def mlp_artifact(tmp_path_factory):
    """A small spectral MLP artifact (trained 1 epoch on the synthetic material), via MLPResult.to_artifact."""
    import brdfx.fitting.mlp as mlp

    result = mlp.train_mlp(synthetic(), mlp.TrainingConfig(epochs=1, batch_size=2048))
    return result, result.to_artifact(tmp_path_factory.mktemp("mlp") / "synthetic-mlp.brdfx").path


# -- one output policy --------------------------------------------------------------------------------

@pytest.mark.parametrize("command, output", [
    (["fit", "merl/nylon", "--plan", "DS4", "-o", "fits"], "fits/merl_nylon-DS4.brdfx"),
    (["measure", str(V1), "--plan", "DS4", "-o", "m.csv"], "m.csv"),
    (["migrate", str(V0), "-o", "new.brdfx"], "new.brdfx"),
    (["eval", str(V1), "--theta-i", "30", "--theta-r", "30", "-o", "e.csv"], "e.csv"),
    (["render", str(V1), "-o", "r.png", "--size", "16", "--renderer", "quick"], "r.png"),
    (["acquire", "--device", "sim:gold", "--plan", "DS4", "-o", "g.meas", "--delay-scale", "0", "--no-plot"],
     "g.meas"),
    (["export", str(V1), "--format", "artifact", "-o", "ex"], "ex/alum-bronze.brdfx"),
])
def test_every_writing_command_refuses_an_existing_output_in_one_line_naming_force(work, capsys, command, output):
    assert main(command) == 0
    before = {p: p.stat().st_mtime_ns for p in work.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main(command) == 2
    line = _err_line(capsys)
    assert f"{output}: already exists" in line and "--force" in line
    assert {p: p.stat().st_mtime_ns for p in work.rglob("*") if p.is_file()} == before  # nothing written
    assert main(command + ["--force"]) == 0
    assert (work / output).exists()


def test_force_replaces_only_what_the_command_writes_and_keeps_other_files(work, capsys):
    args = ["study", "ablation", "merl/nylon", "--plans", "DS4", "-o", "abl"]
    assert main(args) == 0
    (work / "abl" / "notes.txt").write_text("mine")
    old = (work / "abl" / "ablation.csv").stat().st_mtime_ns
    capsys.readouterr()
    assert main(args) == 2
    assert "abl/fit-merl_nylon.png: already exists" in _err_line(capsys)
    assert main(args + ["--force"]) == 0
    assert (work / "abl" / "notes.txt").read_text() == "mine"
    assert (work / "abl" / "ablation.csv").stat().st_mtime_ns != old
    assert not [p for p in work.iterdir() if p.name.startswith(".")]  # no staging folder left


def test_write_into_is_all_or_nothing(tmp_path):
    from brdfx.errors import InputError
    from brdfx.fileio import write_into

    out = tmp_path / "out"
    out.mkdir()
    (out / "b.txt").write_text("old b")
    (out / "keep.txt").write_text("mine")

    def build(tmp: Path) -> str:
        (tmp / "a.txt").write_text("a")
        (tmp / "b.txt").write_text("b")
        return "built"

    with pytest.raises(InputError, match="b.txt: already exists .*--force"):
        write_into(out, build, force=False)
    assert sorted(p.name for p in out.iterdir()) == ["b.txt", "keep.txt"]
    assert write_into(out, build, force=True) == "built"
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "a", "b.txt": "b", "keep.txt": "mine"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# -- unique, predictable names ------------------------------------------------------------------------

def test_default_names_carry_the_source_plan_and_convention():
    from brdfx.cli.commands.fit import artifact_name
    from brdfx.cli.commands.train import _output_name
    from brdfx.fileio import file_stem
    from brdfx.pipeline import output_stem

    assert output_stem("merl/gold-metallic-paint") == "merl_gold-metallic-paint"
    assert output_stem("loew2012/gold-metallic-paint") == "loew2012_gold-metallic-paint"
    assert output_stem("gold") == "gold" and output_stem("data/my sample.csv") == "my_sample"
    assert artifact_name("gold", None, "chitnis2024", False) == "gold"
    assert artifact_name("gold", "DS4", "chitnis2024", False) == "gold-DS4"
    assert artifact_name("merl/nylon", "DS2", "loew2012", True) == "merl_nylon-DS2-loew2012-spectral"
    assert artifact_name("gold", "plans/my plan.csv", "chitnis2024", False) == "gold-my_plan"
    assert _output_name("gold") == "gold-mlp"
    assert _output_name("virtual.csv") == "virtual-mlp"  # the file, whatever its measurement is called
    assert _output_name("gold-mlp.meas") == "gold-mlp"  # never -mlp-mlp
    assert file_stem("../a b/ü.") == "a_b" and file_stem("...") == "material"


def test_merl_and_loew2012_exports_of_one_name_go_to_different_folders(work, capsys):
    assert main(["export", "loew2012/gold-metallic-paint", "--format", "artifact"]) == 0
    assert main(["export", "merl/gold-metallic-paint", "--format", "artifact"]) == 0
    assert sorted(p.name for p in (work / "out").iterdir()) == ["loew2012_gold-metallic-paint",
                                                                "merl_gold-metallic-paint"]


def test_one_file_stem_sanitiser():
    sources = [p for p in (ROOT / "brdfx").rglob("*.py")] + [p for p in (ROOT / "converters").rglob("*.py")]
    hits = [p for p in sources if 'A-Za-z0-9_.-]+", "_"' in p.read_text() or 'in "-_."' in p.read_text()]
    assert [p.relative_to(ROOT).as_posix() for p in hits] == ["brdfx/fileio.py"]


# -- info -----------------------------------------------------------------------------------------------

def test_info_shows_the_model_provenance_and_sorted_metrics(work, capsys):
    # the paper's Eq. 4 on DS4: eta runs to its bound, which info must report
    assert main(["fit", "gold", "--plan", "DS4", "--cost", "paper", "-o", "fits"]) == 0
    capsys.readouterr()
    art = work / "fits" / "gold-DS4-paper.brdfx"
    assert main(["info", str(art)]) == 0
    out = capsys.readouterr().out
    doc = json.loads((art / "artifact.json").read_text())
    assert "abc artifact 'gold-DS4-paper'" in out.splitlines()[0]
    assert f"id {doc['id']}, schema 1.0.0, created {doc['created']}" in out
    assert "kd_R" in out and "± 1σ" in out and "eta" in out and "note: eta at its upper bound: F = 1" in out
    assert "multi-angle colour, all samples vs fit" in out and "45as +25" in out
    assert "source: simulated" in out and "plan: DS1" in out
    assert "glossy_rrmse_by_incidence" not in out and len(out.splitlines()) < 40
    assert main(["info", "-v", str(art)]) == 0
    verbose = capsys.readouterr().out
    block = verbose[verbose.index("glossy_rrmse_by_incidence:"):].splitlines()[1:26]
    angles = [float(line.split(":")[0]) for line in block]
    assert angles == sorted(angles) and angles[0] == -60 and angles[-1] == 60
    assert main(["info", "--json", str(art)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {info[k] for k in ("kind", "name", "schema_version")} == {"abc", "gold-DS4-paper", "1.0.0"}
    assert info["model"]["parameters"]["B"] == doc["model"]["parameters"]["B"]
    assert info["model"]["uncertainties"]["B"] > 0 and info["provenance"] == doc["provenance"]
    assert list(info["metrics"]["all_samples"]["glossy_rrmse_by_incidence"])[:3] == ["-60", "-55", "-50"]


def test_info_on_an_mlp_shows_the_network_and_its_ranges(mlp_artifact, capsys):
    _, art = mlp_artifact
    assert main(["info", str(art)]) == 0
    out = capsys.readouterr().out
    assert "network: 3 x 10 x 10 x 10 x 1 (tanh" in out and "271 weights" in out
    assert "trained on 400-700 nm and θi -60..60°" in out


# -- honest fit reports -----------------------------------------------------------------------------------

def test_a_sparse_fit_that_does_not_describe_the_material_is_not_called_converged(capsys):
    # Eq. 4 (the paper's cost) on DS4's six pairs: the prior decides B, C, eta and kd_R is free
    assert main(["fit", "merl/tungsten-carbide", "--plan", "DS4", "--cost", "paper"]) == 0
    out = capsys.readouterr().out
    assert "converged: NO" in out and "converged: yes" not in out
    assert "the prior was needed" in out and "the data cannot determine kd_R" in out
    assert main(["fit", "merl/tungsten-carbide", "--plan", "DS4", "--cost", "paper", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["converged"] is False and len(doc["warnings"]) == 4 and doc["fit"]["success"] is True
    # the report names the error on all samples, as the JSON of the same fit has it (no digits of this
    # ill-conditioned fit recorded on one machine); above ALL_SAMPLES_WARNING (100 %) is what the warning means
    from brdfx.cli.commands.fit import ALL_SAMPLES_WARNING

    every = doc["metrics"]["all_samples"]
    assert every["n_samples"] == 909 and every["glossy_rrmse"] > ALL_SAMPLES_WARNING
    assert f"on all 909 samples the glossy error is {every['glossy_rrmse']:.3g}:" in out
    assert main(["fit", "gold"]) == 0
    out = capsys.readouterr().out
    assert "converged: yes, the data determine the fit" in out and "warning" not in out
    angles = [float(a.split("°")[0]) for a in out.split("θi")[1:]]
    assert angles == sorted(angles)


# -- smaller defects ----------------------------------------------------------------------------------------

def test_quick_render_refuses_a_jpg_name_instead_of_writing_png_bytes_into_it(work, capsys):
    assert main(["render", str(V1), "-o", "x.png", "--size", "16", "--renderer", "quick"]) == 0
    assert (work / "x.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(["render", str(V1), "-o", "x.jpg", "--size", "16", "--renderer", "quick"]) == 2
    assert "x.jpg: --renderer quick writes PNG only" in _err_line(capsys)
    assert not (work / "x.jpg").exists()


def test_eval_and_measure_agree_on_an_mlp_beyond_its_trained_angles(mlp_artifact, capsys):
    _, art = mlp_artifact
    assert main(["eval", str(art), "--theta-i", "70", "--theta-r", "70", "--wavelength", "500"]) == 2
    assert "70° is beyond the ±60° the MLP was trained on" in _err_line(capsys)
    assert main(["eval", str(art), "--theta-i", "60", "--theta-r", "-60", "--wavelength", "500"]) == 0
    capsys.readouterr()
    assert main(["eval", str(art), "--wi", "0,0,1", "--wo", "0,0,1"]) == 2
    line = _err_line(capsys)
    assert "--theta-i/--theta-r" in line and "evaluate_inplane" not in line


def test_help_for_every_option_and_honest_duration_hints(capsys):
    for command, option in (("materials", "--kind"), ("study", "--convention"), ("train", "--compare-abc")):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        block = text[text.index(option):].split("\n  -")[0]
        assert len(block.split()) > 4, block  # the option and its help, not the option alone
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = capsys.readouterr().out
    assert "minutes" not in text and "(long)" not in text and "about 7 s" in text


def test_material_names_suggest_and_artifacts_are_explained(capsys):
    assert main(["fit", "nylon"]) == 2
    assert "did you mean 'merl/nylon'?" in _err_line(capsys)
    assert main(["fit", str(V1)]) == 2
    line = _err_line(capsys)
    assert "is an artifact (a fitted model), not a measurement" in line and f"brdfx measure {V1}" in line


def test_validate_checks_the_schema_example_documents(capsys):
    examples = ROOT / "schemas" / "examples"
    valid = sorted(examples.glob("*/valid/*.json"))
    invalid = sorted(examples.glob("*/invalid/*.json"))
    assert len(valid) >= 6 and len(invalid) >= 20
    assert main(["validate", *map(str, valid)]) == 0
    assert capsys.readouterr().out.count("valid ") == len(valid)
    for path in invalid:
        assert main(["validate", str(path)]) == 1, path
    capsys.readouterr()


def test_progress_bars_stay_out_of_logs_and_the_journal_goes_after_success(work):
    run = subprocess.run([str(Path(sys.executable).with_name("brdfx")), "acquire", "--device", "sim:gold", "--plan",
                          "DS4", "-o", "g.meas", "--no-plot"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "\r" not in run.stderr and "reading/s" not in run.stderr  # stderr is a pipe here, not a terminal
    assert (work / "g.meas").is_file() and not (work / "g.meas.journal").exists()


def test_no_nanobind_leak_lines_at_the_end_of_a_test_run(tmp_path):
    """colour-science (its OpenImageIO binding), OpenImageIO and torch in one pytest process, as the suite has."""
    (tmp_path / "conftest.py").write_text((ROOT / "tests" / "conftest.py").read_text())
    (tmp_path / "test_leak.py").write_text(
        "def test_all_three():\n    import colour, OpenImageIO, torch\n    assert colour and OpenImageIO and torch\n")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "leaked" not in run.stdout + run.stderr


# -- fast, and bit-identical --------------------------------------------------------------------------------

def test_cached_eq2_matrices_give_the_bits_colour_science_gives(tmp_path, monkeypatch):
    from brdfx import cache
    from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM
    from brdfx.model import colour as eq2

    monkeypatch.setenv("BRDFX_CACHE", str(tmp_path))
    first = cache.eq2_matrices(DEFAULT_WAVELENGTHS_NM)  # computed with colour-science, written to the cache
    assert list((tmp_path / "derived").glob("eq2-matrices-*.json"))
    again = cache.eq2_matrices(DEFAULT_WAVELENGTHS_NM)  # read back from the JSON file
    exact = eq2.eq2_matrices(DEFAULT_WAVELENGTHS_NM)
    for a, b, c in zip(first, again, exact):
        assert np.array_equal(a, c) and np.array_equal(b, c)
    f = np.random.default_rng(1).uniform(0, 2, (50, len(DEFAULT_WAVELENGTHS_NM)))
    assert np.array_equal(eq2.spectral_to_linear_srgb(f, DEFAULT_WAVELENGTHS_NM, matrices=again),
                          eq2.spectral_to_linear_srgb(f, DEFAULT_WAVELENGTHS_NM))


def test_fit_gold_does_not_import_colour_science_once_the_matrices_are_cached(tmp_path):
    code = ("import sys; from brdfx.cli.main import main; main(['fit', 'gold', '--json']); "
            "print('colour' in sys.modules, file=sys.stderr)")
    env = {**os.environ, "BRDFX_CACHE": str(tmp_path / "cache")}  # a fresh, empty cache, then the filled one
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
            for _ in range(2)]
    assert all(run.returncode == 0 for run in runs), [run.stderr for run in runs]
    # the first run computes the Eq. 2 matrices with colour-science (the reference), the second reads them back
    assert runs[0].stderr.strip().endswith("True"), runs[0].stderr
    assert runs[1].stderr.strip().endswith("False"), runs[1].stderr
    # bit-identical, not approximately equal: the cached matrices are colour-science's bits, so the same fit on
    # the same machine (same BLAS, same thread count) gives the same parameters; no constant recorded on one CPU
    first, second = (json.loads(run.stdout) for run in runs)
    assert second["parameters"] == first["parameters"]
    assert second["fit"]["cost"] == first["fit"]["cost"]


def test_the_mlp_graph_equals_torch_onnx_export(mlp_artifact):
    """onnx.helper's graph against the torch.onnx.export (dynamo) graph of the same network: the oracle."""
    import logging
    import warnings

    import onnxruntime as ort
    import torch

    from brdfx.fitting.mlp import INPUT_NAMES, OUTPUT_NAME

    result, _ = mlp_artifact
    example = tuple(torch.tensor([0.0, 10.0, -30.0]) + d for d in (0.0, 5.0, 500.0))
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(result.network, example, dynamo=True, opset_version=18,
                                    input_names=list(INPUT_NAMES), output_names=[OUTPUT_NAME],
                                    dynamic_shapes={n: {0: torch.export.Dim("N", min=1)} for n in INPUT_NAMES})
    rng = np.random.default_rng(0)
    n = 5000
    feeds = {"theta_i_deg": rng.uniform(-60, 60, n), "theta_r_deg": rng.uniform(-60, 60, n),
             "wavelength_nm": rng.uniform(400, 700, n)}
    feeds = {k: v.astype(np.float32) for k, v in feeds.items()}
    ours = ort.InferenceSession(result.onnx_bytes(), providers=["CPUExecutionProvider"]).run(None, feeds)[0]
    oracle = ort.InferenceSession(program.model_proto.SerializeToString(),
                                  providers=["CPUExecutionProvider"]).run(None, feeds)[0]
    assert ours.shape == (n, 1)
    np.testing.assert_allclose(ours, oracle, rtol=2e-6, atol=1e-9)
    np.testing.assert_allclose(ours[:, 0], result.predict(*feeds.values()), rtol=2e-6, atol=1e-9)


def test_adam_without_torch_optim_gives_bit_identical_weights(monkeypatch):
    """The fused kernel called directly against torch.optim.Adam(fused=True) + ExponentialLR, the oracle;
    and training no longer imports torch._dynamo."""
    import torch

    import brdfx.fitting.mlp as mlp

    code = SYNTHETIC + ("import sys; import brdfx.fitting.mlp as mlp\n"
                        "mlp.train_mlp(synthetic(), mlp.TrainingConfig(epochs=1, batch_size=4096))\n"
                        "print('torch._dynamo' in sys.modules, 'torch._inductor' in sys.modules)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.stdout.split() == ["False", "False"], run.stderr

    config = mlp.TrainingConfig(epochs=3, batch_size=1024)
    ours = mlp.train_mlp(synthetic(), config)

    class TorchAdam:
        def __init__(self, params, lr):
            self.opt = torch.optim.Adam(params, lr=lr, fused=True)
            self.sched = torch.optim.lr_scheduler.ExponentialLR(self.opt, gamma=config.lr_decay)

        lr = property(lambda self: self.opt.param_groups[0]["lr"], lambda self, value: self.sched.step())
        zero_grad = property(lambda self: self.opt.zero_grad)
        step = property(lambda self: self.opt.step)

    monkeypatch.setattr(mlp, "_FusedAdam", TorchAdam)
    oracle = mlp.train_mlp(synthetic(), config)
    assert ours.history == oracle.history
    for a, b in zip(ours.network.state_dict().values(), oracle.network.state_dict().values()):
        assert torch.equal(a, b)
