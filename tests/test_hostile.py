"""Hostile and damaged input (issue 12): each failure class of the fuzz campaign, through the real command
line. Every case ends in exit 1 (validate: invalid) or 2 (unusable), one line on stderr naming the
problem, no RuntimeWarning, nothing written -- never an internal error."""

import json
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

import brdfx
import brdfx.artifact.document as artifact
from brdfx.acquisition.instrument import brdf_from_counts
from brdfx.acquisition.journal import read_journal
from brdfx.errors import BrdfxError

from hostile import const, constant_of_shape_bomb, loop_bomb, renamed_output, reseal, run_cli, then_f

FIXTURES = Path(__file__).parent / "fixtures" / "artifacts"
JOURNAL_EXAMPLES = Path(__file__).resolve().parents[1] / "schemas" / "examples" / "journal-record" / "valid"


def copy_of(src: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(src, tmp_path / src.name))


def edit_doc(path: Path, edit) -> Path:
    doc = json.loads((path / "artifact.json").read_text())
    edit(doc)
    (path / "artifact.json").write_text(json.dumps(doc))
    return path


def refused(args, capsys, code: int, message: str) -> str:
    """Run ``brdfx ARGS``: exit ``code``, one line on stderr holding ``message``, no warning."""
    got, out, err, caught = run_cli(args, capsys)
    lines = (out + err).strip().splitlines()
    assert got == code and len(lines) == 1 and message in lines[0], (got, out, err)
    assert "internal error" not in err and not caught, caught
    return lines[0]


def invalid_everywhere(path: Path, tmp_path: Path, capsys, message: str) -> None:
    """validate says invalid (1); eval, export and brdfx.load refuse (2 / BrdfxError); nothing is written."""
    refused(["validate", path], capsys, 1, message)
    args = ["--theta-i", "30", "--theta-r", "30"] + (["--wavelength", "500"] if "s.brdfx" in str(path) or
                                                     "m.brdfx" in str(path) else [])
    refused(["eval", path, *args], capsys, 2, message)
    if "m.brdfx" not in str(path):
        refused(["export", path, "--format", "usd", "-o", tmp_path / "out"], capsys, 2, message)
        assert not (tmp_path / "out").exists()
    with pytest.raises(BrdfxError, match=re.escape(message)):
        brdfx.load(path)


# -- 1. hostile graphs are bounded by the graph policy ----------------------------------------------

def _mul(path, value):
    return then_f(renamed_output(path), [helper.make_node("Mul", ["f0", "k"], ["f"])], (const("k", value),))


GRAPH_SURGERIES = {
    "loop bomb": (lambda p: loop_bomb(p, scan=False), "(ops): operator 'Loop'"),
    "loop scan output": (lambda p: loop_bomb(p, scan=True), "(ops): operator 'Loop'"),
    "ConstantOfShape of 2^30 floats": (constant_of_shape_bomb, "(ops): operator 'ConstantOfShape'"),
    "Range of 10^9": (lambda p: then_f(renamed_output(p), [
        helper.make_node("Range", ["zero", "top", "one"], ["r"]), helper.make_node("ReduceSum", ["r"], ["t"], keepdims=0),
        helper.make_node("Mul", ["t", "zero"], ["z"]), helper.make_node("Add", ["f0", "z"], ["f"])],
        (const("zero", 0.0), const("top", 1e9), const("one", 1.0))), "(ops): operator 'Range'"),
    "sequence output": (lambda p: _sequence_output(p), "(ops): operator 'SequenceConstruct'"),
    "8 MB initialiser": (lambda p: then_f(renamed_output(p), [
        helper.make_node("ReduceSum", ["pad"], ["t"], keepdims=0), helper.make_node("Add", ["f0", "t"], ["f"])],
        (const("pad", np.zeros(1 << 21)),)), "(constants): constant 'pad' holds 2097152 elements"),
    "N x N intermediate": (lambda p: then_f(renamed_output(p), [
        helper.make_node("Gemm", ["f0", "f0"], ["nn"], transB=1),
        helper.make_node("ReduceSum", ["nn", "axes"], ["s"], keepdims=1), helper.make_node("Mul", ["s", "zero"], ["z"]),
        helper.make_node("Add", ["f0", "z"], ["f"])], (const("axes", [1], np.int64), const("zero", 0.0))),
        "(shapes): tensor 'nn' grows faster than the batch"),
    "2000 nodes": (lambda p: then_f(renamed_output(p), [
        helper.make_node("Add", [f"a{i}", "zero"], [f"a{i + 1}" if i < 1999 else "f"]) for i in range(2000)]
        + [helper.make_node("Add", ["f0", "zero"], ["a0"])], (const("zero", 0.0),)), "(nodes): 2"),
    "8 G multiply-adds per row": (lambda p: then_f(renamed_output(p), [
        helper.make_node("Gemm", ["f0", "w1"], ["h0"])]
        + [helper.make_node("MatMul", [f"h{i}", "w2"], [f"h{i + 1}"]) for i in range(8)]
        + [helper.make_node("ReduceSum", ["h8", "axes"], ["s"], keepdims=1), helper.make_node("Mul", ["s", "zero"], ["z"]),
           helper.make_node("Add", ["f0", "z"], ["f"])],
        (const("w1", np.zeros((3, 1024))), const("w2", np.zeros((1024, 1024))), const("axes", [1], np.int64),
         const("zero", 0.0))), "(work): about 8"),
    "broadcast only N = 2 satisfies": (lambda p: then_f(renamed_output(p), [helper.make_node("Add", ["f0", "pad"], ["f"])],
                                                        (const("pad", np.zeros((2, 3))),)),
                                       "(shapes): strict shape inference at N = 1 fails"),
}


def _sequence_output(path: Path) -> onnx.ModelProto:
    model = then_f(renamed_output(path), [helper.make_node("SequenceConstruct", ["f0"], ["f"])])
    del model.graph.output[:]
    model.graph.output.append(helper.make_tensor_sequence_value_info("f", TensorProto.FLOAT, ["N", 3]))
    return model


@pytest.mark.parametrize("case", sorted(GRAPH_SURGERIES))
def test_graphs_outside_the_policy_are_invalid_before_any_session(abc_dir, tmp_path, capsys, case):
    surgery, message = GRAPH_SURGERIES[case]
    bad = copy_of(abc_dir, tmp_path)
    reseal(bad, surgery(bad))
    invalid_everywhere(bad, tmp_path, capsys, "breaks the graph policy " + message)


@pytest.mark.parametrize("bomb", ["loop", "constant-of-shape"])
def test_validate_of_a_bomb_is_bounded_in_time_and_memory(abc_dir, tmp_path, bomb):
    """In a subprocess limited to 500 MB of address space: the report comes within 5 s."""
    bad = copy_of(abc_dir, tmp_path)
    reseal(bad, loop_bomb(bad, scan=True) if bomb == "loop" else constant_of_shape_bomb(bad))

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (500 << 20, 500 << 20))

    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "brdfx", "validate", str(bad), "--format", "json"], capture_output=True,
                         text=True, timeout=60, preexec_fn=limit)
    wall = time.perf_counter() - start
    report = json.loads(run.stdout)["reports"][0]
    assert run.returncode == 1 and report["status"] == "invalid" and "graph policy" in report["error"], run.stderr
    assert report["seconds"] < 5.0 and wall < 30, (report["seconds"], wall)


def test_session_memory_is_capped(abc_dir):
    """The process-wide arena refuses more than SESSION_MEMORY_BYTES: a one-line GraphRunError, not a crash."""
    model = brdfx.load(abc_dir)
    n = artifact.SESSION_MEMORY_BYTES // 12 + 1  # a [N, 3] float32 input alone is over the cap
    with pytest.raises(BrdfxError, match="onnxruntime cannot evaluate the graph"):
        artifact.run_session(model.session, {"wi": np.zeros((n, 3), np.float32), "wo": np.zeros((n, 3), np.float32)})


# -- 2. complete, independent validation -----------------------------------------------------------

def _nan_below(path, theta_i_deg):
    """f = f0 - 0 exp(-10 (theta_i + 70)): NaN (0 x inf in float32) for theta_i < -70, so not on the references."""
    return then_f(renamed_output(path), [
        helper.make_node("Sub", ["theta_i_deg", "at"], ["a"]), helper.make_node("Mul", ["a", "minus_ten"], ["b"]),
        helper.make_node("Exp", ["b"], ["c"]), helper.make_node("Mul", ["c", "zero"], ["d"]),
        helper.make_node("Unsqueeze", ["d", "axis1"], ["e"]), helper.make_node("Sub", ["f0", "e"], ["f"])],
        (const("at", theta_i_deg), const("minus_ten", -10.0), const("zero", 0.0), const("axis1", [1], np.int64)))


@pytest.mark.parametrize("surgery,message", [
    (lambda p: _mul(p, -1.0), "the graph gives f = [-"),
    (lambda p: _nan_below(p, -70.0), "the graph gives f = [nan] at probe"),
    (lambda p: _mul(p, 1.01), "differs from the float64 MLP model of the document"),
], ids=["minus f", "NaN", "scaled"])
def test_mlp_graphs_that_disagree_with_their_weights_are_invalid(mlp_dir, tmp_path, capsys, surgery, message):
    bad = copy_of(mlp_dir, tmp_path)
    reseal(bad, surgery(bad), recompute_references=True)  # the replay alone would pass
    invalid_everywhere(bad, tmp_path, capsys, message)


def test_the_mlp_document_must_describe_the_graph(mlp_dir, tmp_path, capsys):
    """The weights come from the graph, the architecture and normalisation from the document: they must agree."""
    bad = edit_doc(copy_of(mlp_dir, tmp_path), lambda d: d["model"]["architecture"].update(layers=[3, 10, 10, 1]))
    refused(["validate", bad], capsys, 1, "initialiser 'layers.4.weight' has shape [10, 10], the architecture")
    bad = edit_doc(copy_of(mlp_dir, tmp_path / "b"),
                   lambda d: d["model"]["architecture"]["input_normalisation"].update(offset=[0, 0, 560]))
    refused(["validate", bad], capsys, 1, "differs from the float64 MLP model of the document")


def test_abc_graph_giving_negative_f_is_invalid(abc_dir, tmp_path, capsys):
    bad = copy_of(abc_dir, tmp_path)
    reseal(bad, _mul(bad, -1.0), recompute_references=True)
    invalid_everywhere(bad, tmp_path, capsys, "the graph gives f = [-")


def test_parameters_giving_non_finite_f_are_invalid_and_export_does_not_crash(abc_dir, tmp_path, capsys):
    bad = edit_doc(copy_of(abc_dir, tmp_path), lambda d: d["model"]["parameters"].update(C=-1e300))
    invalid_everywhere(bad, tmp_path, capsys, "non-finite f")


@pytest.mark.parametrize("edit,message", [
    (lambda d: d["model"]["parameters"]["wavelengths_nm"].append(710.0), "wavelengths_nm has 32 values for 31 channels"),
    (lambda d: d["model"]["parameters"].update(kd=d["model"]["parameters"]["kd"][:-1]), "kd has 30 values"),
    (lambda d: d["reference"]["inputs"]["wi"].append([0, 0, 1]), "reference arrays of different lengths"),
    (lambda d: d["reference"]["inputs"]["wi"][0].append(1.0), "reference.inputs.wi must be rows of 3 numbers"),
    (lambda d: d["reference"]["inputs"]["wavelength_nm"].__setitem__(0, 1e39), "finite float32"),
], ids=["wavelengths one longer", "kd one shorter", "ragged references", "wide wi row", "reference input 1e39"])
def test_array_lengths_are_tied_together(spectral_dir, tmp_path, capsys, edit, message):
    refused(["validate", edit_doc(copy_of(spectral_dir, tmp_path), edit)], capsys, 1, message)


def test_five_channels_where_the_graph_gives_three(abc_dir, tmp_path, capsys):
    def five(d):
        p = d["model"]["parameters"]
        p.update(channels=list("RGBUV"), kd=p["kd"] + [0.1, 0.1], A=p["A"] + [1.0, 1.0])
        d["signature"]["outputs"][0]["shape"] = ["N", 5]
    refused(["validate", edit_doc(copy_of(abc_dir, tmp_path), five)], capsys, 1, "reference.outputs.f must be rows of 5")
    bad = edit_doc(copy_of(abc_dir, tmp_path / "b"), lambda d: d["model"]["parameters"].update(channels=list("RGBUV")))
    refused(["validate", bad], capsys, 1, "model.parameters.kd has 3 values for 5 channels")


def test_a_document_of_millions_of_numbers_is_refused_fast(abc_dir, tmp_path, capsys):
    doc = json.loads((abc_dir / "artifact.json").read_text())
    for big, message in ((20000, "bytes, more than the 4194304 allowed"), (2500, "holds more than 200000 values")):
        target = tmp_path / str(big) / "gold.brdfx"
        shutil.copytree(abc_dir, target)
        ref = doc["reference"]["inputs"]
        padded = dict(doc, reference=dict(doc["reference"], inputs={k: v * big for k, v in ref.items()}))
        (target / "artifact.json").write_text(json.dumps(padded))
        start = time.perf_counter()
        refused(["validate", target], capsys, 1, message)
        assert time.perf_counter() - start < 3.0


def test_migrate_refuses_ragged_reference_arrays(tmp_path, capsys):
    old = copy_of(FIXTURES / "v0.9.0" / "alum-bronze.brdfx", tmp_path)
    edit_doc(old, lambda d: d["reference"]["inputs"]["wi"][0].append(5.0))
    refused(["migrate", old, "-o", tmp_path / "new.brdfx"], capsys, 2, "reference input wi is not a rectangular array")
    edit_doc(old, lambda d: d["reference"]["inputs"].update(wi="x"))
    refused(["migrate", old, "-o", tmp_path / "new.brdfx"], capsys, 2, "reference input wi")
    assert not (tmp_path / "new.brdfx").exists()


def test_migrate_refuses_parameters_or_graphs_that_do_not_fit(tmp_path, capsys):
    old = copy_of(FIXTURES / "v0.9.0" / "alum-bronze.brdfx", tmp_path)

    def five(d):
        d["params"].update(channels=list("RGBUV"), kd=d["params"]["kd"] + [0.1, 0.1], A=d["params"]["A"] + [1.0, 1.0])
    edit_doc(old, five)
    refused(["migrate", old, "-o", tmp_path / "new.brdfx"], capsys, 2, "the signature's f has 3 channels, the "
                                                                      "parameters have 5")
    old = copy_of(FIXTURES / "v0.9.0" / "alum-bronze.brdfx", tmp_path / "b")
    data = _sequence_output(old).SerializeToString()
    (old / "model.onnx").write_bytes(data)
    edit_doc(old, lambda d: d.update(onnx_sha256=artifact.sha256(data)))
    refused(["migrate", old, "-o", tmp_path / "new.brdfx"], capsys, 2, "operator 'SequenceConstruct'")
    assert not (tmp_path / "new.brdfx").exists()


# -- 3. eval refuses non-finite input and angles beyond ±90° ----------------------------------------

@pytest.mark.parametrize("rows,message", [
    ("theta_i,theta_r\nnan,30\n", "column theta_i: 'nan' (finite numbers needed)"),
    ("theta_i,theta_r\n30,inf\n", "column theta_r: 'inf' (finite numbers needed)"),
    ("theta_i,theta_r\n1e39,30\n", "theta_i_deg = 1e+39 is not a signed in-plane angle within ±90°"),
    ("theta_i,theta_r\n95,30\n", "theta_i_deg = 95 is not a signed in-plane angle"),
    ("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\nnan,0,1,0,0,1\n", "'nan' (finite numbers needed)"),
    ("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n1e39,0,1,0,0,1\n", "has length 1e+39; directions are unit vectors"),
    ("theta_i,theta_r\n" + "3" * 140000 + ",30\n", "field larger than field limit"),
], ids=["nan", "inf", "1e39", "95", "nan direction", "1e39 direction", "long field"])
def test_eval_refuses_non_finite_inputs(abc_dir, tmp_path, capsys, rows, message):
    (tmp_path / "in.csv").write_text(rows)
    refused(["eval", abc_dir, "--input", tmp_path / "in.csv"], capsys, 2, message)


def test_eval_and_load_refuse_what_validate_refuses_and_repeat_loads_are_cheap(abc_dir, tmp_path, capsys):
    refused(["eval", abc_dir, "--theta-i", "1e39", "--theta-r", "30"], capsys, 2, "within ±90°")
    refused(["eval", abc_dir, "--wi", "nan,0,1", "--wo", "0,0,1"], capsys, 2, "expected 3 numbers")
    model = brdfx.load(abc_dir)
    with pytest.raises(BrdfxError, match="finite float32"):
        model.evaluate_directions([[1e39, 0, 1]], [[0, 0, 1]])
    start = time.perf_counter()
    for _ in range(5):
        brdfx.load(abc_dir)
    assert (time.perf_counter() - start) / 5 < 0.1  # the graph checks ran once for this content


# -- 4. readers: one JSON reader, CSV and decoding errors, the .meas schema ------------------------

def _meas(tmp_path, text: str) -> Path:
    path = tmp_path / "m.meas"
    path.write_text(text)
    return path


MEAS = {
    "huge integer": ('{"kind": "measurement", "theta_i_deg": [' + "9" * 5000 + "]}", "an integer of 5000 digits"),
    "deep nesting": ("[" * 100000 + "]" * 100000, "JSON nested 100000 levels deep"),
    "NaN token": ('{"kind": "measurement", "values": [[NaN]]}', "non-finite number NaN"),
    "a list": ("[1, 2]", "not a brdfx measurement document"),
}


@pytest.mark.parametrize("case", sorted(MEAS))
def test_meas_documents(tmp_path, capsys, case):
    text, message = MEAS[case]
    path = _meas(tmp_path, text)
    refused(["info", path], capsys, 2, message)
    refused(["validate", path], capsys, 1, message)


def test_plain_csv_wavelengths_agree_with_the_meas_schema(tmp_path, capsys):
    path = tmp_path / "far.csv"
    path.write_text("theta_i,theta_r,100000nm,100010nm\n10,20,0.1,0.2\n")
    refused(["info", path], capsys, 2, "column '100010nm': wavelengths must be in (0, 100000] nm")
    path.write_text("# sample: " + "x" * 300 + "\ntheta_i,theta_r,r,g,b\n10,20,0.1,0.2,0.3\n")
    refused(["info", path], capsys, 2, "does not match the measurement schema: name")


def test_gcms_reference_white_of_1e_320_is_one_line_without_warnings(tmp_path, capsys):
    bands = ",".join(str(w) for w in range(400, 701, 10))
    rows = ["sample,theta_i,theta_r," + bands, "gold,30,30," + ",".join(["0.5"] * 31),
            "N9,30,30," + ",".join(["1e-320"] * 31)]
    (tmp_path / "g.csv").write_text("\n".join(rows) + "\n")
    refused(["info", tmp_path / "g.csv"], capsys, 2, "Eq. 13 overflows")


@pytest.mark.parametrize("data,message", [(b"theta_i,theta_r\n10,\xff20\n", "not UTF-8 text (byte 0xff"),
                                          (b"theta_i,theta_r\n10," + b"2" * 140000 + b"\n", "field larger than field limit")],
                         ids=["not UTF-8", "long field"])
def test_plan_files(tmp_path, capsys, data, message):
    (tmp_path / "plan.csv").write_bytes(data)
    refused(["plan", "show", tmp_path / "plan.csv"], capsys, 2, message)


def _journal(tmp_path: Path, edit=lambda records: None) -> Path:
    header = json.loads((JOURNAL_EXAMPLES / "header.json").read_text())
    reading = {"time": "t", "pixels": [100.0, 101.0], "bands": [10.0, 11.0, 12.0]}
    records = [header, {"type": "dark", **reading}, {"type": "white", "theta_i": 0, "theta_r": 45, **reading},
               {"type": "sample", "index": 0, "theta_i": 30, "theta_r": 30, **reading}]
    edit(records)
    path = tmp_path / "out.meas.journal"
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in records))
    return path


JOURNALS = {
    "non-object record": (lambda r: r.append([1, 2]), "line 5: a JSON list, not a journal record"),
    "instrument not a dict": (lambda r: r[0].update(instrument="x"), "instrument: 'x' is not of type 'object'"),
    "missing sample_id": (lambda r: r[0].pop("sample_id"), "'sample_id' is a required property"),
    "nested bands": (lambda r: r[1].update(bands=[[1, 2]] * 3), "bands/0: [1, 2] is not of type 'number'"),
    "string bands": (lambda r: r[2].update(bands="12"), "bands: '12' is not of type 'array'"),
    "short bands": (lambda r: r[3].update(bands=[1.0]), "1 bands, the header's grid has 3"),
    "bands of bad numbers": (lambda r: r[3].update(bands=[1.0, 2.0, "x"]), "bands must be a list of finite numbers"),
    "integration time a string": (lambda r: r[0].update(integration_time_us="fast"), "integration_time_us"),
    "plan pairs not pairs": (lambda r: r[0].update(pairs=[[1, 2], [3]]), "pairs must be [theta_i, theta_r] pairs"),
    "huge integer": (lambda r: r.append('{"type": "end", "time": ' + "9" * 5000 + "}"), "an integer of 5000 digits"),
    "deep nesting": (lambda r: r.append("[" * 5000 + "]" * 5000), "JSON nested 5000 levels deep"),
    "Infinity": (lambda r: r.append('{"type": "dark", "time": "t", "pixels": [1], "bands": [Infinity, 1, 1]}'),
                 "non-finite number Infinity"),
    "sample beyond the plan": (lambda r: r.extend([{**r[3], "index": 1}, {**r[3], "index": 2}]),
                               "record 6 ('sample') is out of order"),
    "sample without a plan": (lambda r: r.__setitem__(3, {**r[3], "index": "0"}), "index: '0' is not of type 'integer'"),
}


@pytest.mark.parametrize("case", sorted(JOURNALS))
def test_damaged_journals(tmp_path, capsys, case):
    edit, message = JOURNALS[case]
    refused(["info", _journal(tmp_path, edit)], capsys, 2, message)
    with pytest.raises(BrdfxError, match="journal|line"):
        read_journal(tmp_path / "out.meas.journal")


def test_an_intact_journal_reads(tmp_path, capsys):
    code, out, err, caught = run_cli(["info", _journal(tmp_path)], capsys)
    assert code == 0 and "3 of 4 readings" in out and "interrupted" in out and not err and not caught


def test_eq13_from_extreme_counts_gives_inf_without_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = brdf_from_counts(np.array([[1e308, 1.0]]), np.array([-1e308, 0.0]), np.array([1e-300, 1.0]))
    assert not np.isfinite(f[0, 0])  # refused by the Measurement built from it


def test_the_documented_allowlists_are_the_policy():
    """The README and every artifact schema's description list exactly the operators the policy allows."""
    from brdfx.artifact.graph_policy import ALLOWED_OPS

    root = Path(__file__).resolve().parents[1]
    readme = root.joinpath("README.md").read_text()
    for kind, ops in ALLOWED_OPS.items():
        listed = json.loads((root / "schemas" / f"{kind}-artifact.schema.json").read_text())["description"]
        assert listed.endswith(f"operators allowed: {' '.join(sorted(ops))}."), kind
        assert f": {' '.join(sorted(ops))}" in readme, kind
