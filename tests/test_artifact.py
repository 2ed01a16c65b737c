"""Artifact files: writing, loading, runtime evaluation, versioning, migration and hostile input."""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

import brdfx
import brdfx.model.abc as abc_model
import brdfx.artifact.document as artifact
import brdfx.materials.loew2012 as published
import brdfx.artifact.runtime as runtime
from brdfx.artifact.format import SCHEMA_VERSION
from brdfx.errors import BrdfxError, InputError, InvalidArtifactError

import mlp_graph

FIXTURES = Path(__file__).parent / "fixtures" / "artifacts"
PROVENANCE = {"source": "published", "citation": published.CITATION, "sample": {"id": "alum-bronze"}}


@pytest.fixture(scope="module")
def abc_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("abc") / "alum-bronze.brdfx"
    return artifact.write_abc_artifact(published.loew2012_parameters("alum-bronze"), out, name="alum-bronze",
                                       metrics={"rrmse": {"overall": 0.12, "by_theta_i": {"30": 0.1}}},
                                       provenance=PROVENANCE)


def copy(src, tmp_path, name="copy.brdfx"):
    dst = tmp_path / name
    shutil.copytree(src, dst)
    return dst


def rewrite(path, edit):
    doc = json.loads((path / "artifact.json").read_text())
    edit(doc)
    (path / "artifact.json").write_text(json.dumps(doc))


def test_write_and_load_abc_artifact(abc_dir):
    art = artifact.load_artifact(abc_dir)
    params = published.loew2012_parameters("alum-bronze")
    assert art.kind == "abc" and art.signature == "direction" and art.name == "alum-bronze"
    assert art.provenance == PROVENANCE
    assert art.metrics["rrmse"]["overall"] == 0.12
    assert art.abc_parameters().to_dict() == params.to_dict()
    assert sorted(p.name for p in abc_dir.iterdir()) == ["artifact.json", "model.onnx"]
    assert not [p for p in abc_dir.parent.iterdir() if p.name.startswith(".")]  # no temp dirs left
    doc = art.document
    assert doc["schema_version"] == SCHEMA_VERSION and doc["id"].startswith("sha256:")
    assert doc["signature"]["inputs"] == [{"name": "wi", "dtype": "float32", "shape": ["N", 3]},
                                          {"name": "wo", "dtype": "float32", "shape": ["N", 3]}]
    assert doc["signature"]["outputs"] == [{"name": "f", "dtype": "float32", "shape": ["N", 3]}]
    assert doc["onnx"]["sha256"] == artifact.sha256((abc_dir / "model.onnx").read_bytes())
    props = {p.key: p.value for p in onnx.load(str(abc_dir / "model.onnx")).metadata_props}
    assert props["brdfx.artifact_id"] == doc["id"] and props["brdfx.schema_version"] == "1.0.0"
    assert props["brdfx.kind"] == "abc" and json.loads(props["brdfx.provenance"])["source"] == "published"
    # the reference pairs were computed by onnxruntime and agree with the float64 model
    ref = doc["reference"]
    expected = abc_model.evaluate(params, np.array(ref["inputs"]["wi"]), np.array(ref["inputs"]["wo"]))
    np.testing.assert_allclose(ref["outputs"]["f"], expected, rtol=1e-4)
    assert np.count_nonzero(np.array(ref["outputs"]["f"]) == 0) >= 3  # below-horizon pairs included


def test_runtime_evaluates_like_the_float64_model(abc_dir):
    model = brdfx.load(abc_dir)
    params = published.loew2012_parameters("alum-bronze")
    ti, tr = np.meshgrid(np.arange(-80, 81, 5.0), np.arange(-80, 81, 5.0))
    f = model.evaluate_inplane(ti.ravel(), tr.ravel())
    np.testing.assert_allclose(f, abc_model.evaluate_inplane(params, ti.ravel(), tr.ravel()), rtol=1e-4)
    from brdfx.model.geometry import inplane_directions

    l, v = inplane_directions([30.0], [30.0])
    np.testing.assert_allclose(model.evaluate_directions(l, v), model.evaluate_inplane(30, 30))
    with pytest.raises(BrdfxError, match="takes no wavelength"):
        model.evaluate_directions(l, v, wavelength_nm=550)
    with pytest.raises(BrdfxError, match="shape"):
        model.evaluate(wi=np.zeros((2, 2)), wo=np.zeros((2, 2)))


@pytest.mark.parametrize("threads, n", [(2, 2 * runtime.CHUNK_ROWS + 123), (2, runtime.SPLIT_ROWS - 1),
                                        (2, runtime.SPLIT_ROWS + 1), (3, 10_001), (1, runtime.CHUNK_ROWS + 1)])
def test_batches_run_in_chunks_on_every_thread(abc_dir, threads, n, monkeypatch):
    model = brdfx.load(abc_dir, threads=threads)
    chunks, sessions = [], set()
    run, run_into = model._run, model._run_into
    monkeypatch.setattr(model, "_run", lambda feed, rows: chunks.append(rows) or sessions.add(0) or run(feed, rows))
    monkeypatch.setattr(model, "_run_into", lambda session, binding, chunk, part: chunks.append(len(part)) or
                        sessions.add(id(session)) or run_into(session, binding, chunk, part))
    rng = np.random.default_rng(5)
    wi, wo = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    f = model.evaluate_directions(wi, wo)
    assert f.shape == (n, 3) and f.dtype == np.float32
    whole = artifact.run_session(model.session, {"wi": wi, "wo": wo})  # one session.run over the batch
    np.testing.assert_allclose(f, whole, rtol=1e-6)  # a chunk's SIMD tail may round its last rows differently
    # as many chunks per thread from SPLIT_ROWS rows up, none larger than CHUNK_ROWS
    assert sum(chunks) == n and max(chunks) <= runtime.CHUNK_ROWS
    parts = 1 if n < runtime.SPLIT_ROWS else threads
    assert len(chunks) == parts * -(-n // (parts * runtime.CHUNK_ROWS))
    assert len(sessions) == parts  # a session for each thread


@pytest.mark.parametrize("n", [100, 3 * runtime.CHUNK_ROWS + 7])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_float32_batches_with_a_non_finite_value_are_refused_in_one_piece_or_in_chunks(abc_dir, n, bad):
    model = brdfx.load(abc_dir, threads=2)
    wi = np.tile(np.float32([0.0, 0.0, 1.0]), (n, 1))
    wo = wi.copy()
    wo[n - 2, 1] = bad  # in the last chunk of the second thread's part
    with pytest.raises(BrdfxError, match=f"input wo holds {bad:g} \\(finite float32 numbers needed\\)"):
        model.evaluate_directions(wi, wo)


def test_spectral_artifact_refuses_wavelengths_outside_its_table(tmp_path):
    wl = np.arange(400.0, 701.0, 10.0)
    params = abc_model.ABCParameters(kd=np.linspace(0.05, 0.4, 31), A=np.linspace(3, 1, 31), B=2e4, C=0.9, eta=1.5,
                                     channels=tuple(f"{w:g}nm" for w in wl), wavelengths_nm=wl)
    out = artifact.write_abc_artifact(params, tmp_path / "s.brdfx", name="s")
    model = runtime.load(out)
    assert model.artifact.kind == "spectral-abc"
    assert model.artifact.document["signature"]["inputs"][2] == {"name": "wavelength_nm", "dtype": "float32", "shape": ["N"]}
    f = model.evaluate_inplane([30, 30], [30, 40], [555, 700])
    full = abc_model.evaluate_inplane(params, [30, 30], [30, 40])
    np.testing.assert_allclose(f[:, 0], [0.5 * (full[0, 15] + full[0, 16]), full[1, 30]], rtol=1e-4)
    with pytest.raises(BrdfxError, match="outside the model's 400-700 nm"):
        model.evaluate_inplane(30, 30, 399)
    with pytest.raises(BrdfxError, match="needs wavelength_nm"):
        model.evaluate_inplane(30, 30)


def test_rows_broadcast_between_angles_directions_and_wavelengths(tmp_path):
    """A single geometry pairs with N wavelengths and vice versa; other length mismatches are BrdfxError."""
    wl = np.arange(400.0, 701.0, 10.0)
    params = abc_model.ABCParameters(kd=np.linspace(0.05, 0.4, 31), A=np.linspace(3, 1, 31), B=2e4, C=0.9, eta=1.5,
                                     channels=tuple(f"{w:g}nm" for w in wl), wavelengths_nm=wl)
    model = runtime.load(artifact.write_abc_artifact(params, tmp_path / "s.brdfx", name="s"))
    spectrum = model.evaluate_inplane(30, 30, [400, 550, 700])
    full = abc_model.evaluate_inplane(params, [30], [30])[0]
    np.testing.assert_allclose(spectrum[:, 0], full[[0, 15, 30]], rtol=1e-4)
    np.testing.assert_allclose(model.evaluate_directions([[0, 0, 1]], [[0.6, 0, 0.8]], [400, 550, 700])[:, 0],
                               abc_model.evaluate(params, [[0, 0, 1]], [[0.6, 0, 0.8]])[0, [0, 15, 30]], rtol=1e-4)
    for call in (lambda: model.evaluate_inplane([30, 40], 30, [400, 550, 700]),
                 lambda: model.evaluate_inplane([30, 40], [30, 40, 50], 500),
                 lambda: model.evaluate_directions([[0, 0, 1]] * 2, [[0, 0, 1]] * 3, 500)):
        with pytest.raises(BrdfxError, match="cannot be paired"):
            call()
    mlp = brdfx.load(artifact.write_artifact(tmp_path / "m.brdfx", name="m", kind="mlp", onnx_bytes=mlp_graph.mlp_bytes(),
                                             signature="in-plane", model=mlp_graph.MODEL, metrics={},
                                             provenance={"source": "simulated"}))
    np.testing.assert_allclose(mlp.evaluate_inplane(30, 20, [500, 600]), mlp_graph.mlp_numpy(30, 20, [500, 600]), rtol=1e-5)
    with pytest.raises(BrdfxError, match="cannot be paired"):
        mlp.evaluate_inplane([30, 40], [20, 30, 40], [500, 600])


def test_generic_write_artifact_in_plane_signature(tmp_path):
    out = artifact.write_artifact(tmp_path / "m.brdfx", name="mlp-test", kind="mlp", onnx_bytes=mlp_graph.mlp_bytes(),
                                  signature="in-plane", model=mlp_graph.MODEL, metrics={"rrmse": 0.05},
                                  provenance={"source": "simulated"}, extra_files={"loss.csv": b"epoch,loss\n0,1\n"})
    model = brdfx.load(out)
    assert model.artifact.signature == "in-plane"
    np.testing.assert_allclose(model.evaluate_inplane([30, 40], [20, 40], [500, 600]),
                               mlp_graph.mlp_numpy([30, 40], [20, 40], [500, 600]), rtol=1e-5)
    with pytest.raises(BrdfxError, match="outside"):
        model.evaluate_inplane(30, 30, 800)
    with pytest.raises(BrdfxError, match="takes angles"):
        model.evaluate_directions([[0, 0, 1]], [[0, 0, 1]])
    doc = model.artifact.document
    assert doc["files"][0]["name"] == "loss.csv" and len(doc["reference"]["inputs"]["theta_i_deg"]) >= 5
    (out / "loss.csv").write_bytes(b"tampered")
    with pytest.raises(BrdfxError, match="loss.csv does not match"):
        artifact.load_artifact(out)


def test_write_refuses_bad_graphs_and_non_artifact_targets(tmp_path):
    params = published.loew2012_parameters("alum-bronze")
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.tex").write_text("x")
    with pytest.raises(BrdfxError, match="not a brdfx artifact; refusing"):
        artifact.write_abc_artifact(params, tmp_path / "precious", name="x")
    assert (tmp_path / "precious" / "thesis.tex").read_text() == "x"
    with pytest.raises(BrdfxError, match="not an ONNX model"):
        artifact.write_artifact(tmp_path / "bad.brdfx", name="x", kind="mlp", onnx_bytes=b"garbage",
                                signature="in-plane", model=mlp_graph.MODEL, metrics={}, provenance={})
    with pytest.raises(BrdfxError, match="does not match the mlp-artifact schema"):
        artifact.write_artifact(tmp_path / "bad.brdfx", name="x", kind="mlp", onnx_bytes=mlp_graph.mlp_bytes(),
                                signature="in-plane", model={"layers": 3}, metrics={}, provenance={})
    assert not (tmp_path / "bad.brdfx").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["precious"]


def test_overwriting_an_artifact_replaces_it(abc_dir, tmp_path):
    target = copy(abc_dir, tmp_path)
    params = published.loew2012_parameters("chrome-steel")
    artifact.write_abc_artifact(params, target, name="chrome-steel")
    assert artifact.load_artifact(target).abc_parameters().to_dict() == params.to_dict()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy.brdfx"]


# -- versions -----------------------------------------------------------------------------------------------

def test_current_version_fixture_still_loads():
    art = artifact.load_artifact(FIXTURES / "v1.0.0" / "alum-bronze.brdfx")
    assert art.abc_parameters().to_dict() == published.loew2012_parameters("alum-bronze").to_dict()


@pytest.mark.parametrize("version,message", [("1.1.0", "newer than this brdfx reads"),
                                             ("1.0.1", "newer than this brdfx reads \\(1.0.0\\); upgrade brdfx"),
                                             ("2.0.0", "newer than this brdfx reads"),
                                             ("0.9.0", "older major; run 'brdfx migrate"),
                                             ("one", "not a semantic version")])
def test_reader_version_policy(abc_dir, tmp_path, version, message):
    target = copy(abc_dir, tmp_path)
    rewrite(target, lambda d: d.update(schema_version=version))
    with pytest.raises(BrdfxError, match=message):
        artifact.load_artifact(target)


def test_migrate_previous_version_fixture(tmp_path):
    old = FIXTURES / "v0.9.0" / "alum-bronze.brdfx"
    with pytest.raises(BrdfxError, match="run 'brdfx migrate'"):
        artifact.load_artifact(old)
    new = artifact.migrate_artifact(old, tmp_path / "new.brdfx")
    art = artifact.load_artifact(new)
    old_doc = json.loads((old / "artifact.json").read_text())
    assert art.document["migrated_from"] == "0.9.0"
    assert art.document["model"]["parameters"] == old_doc["params"]
    assert art.provenance == old_doc["provenance"]
    assert art.document["reference"]["outputs"] == old_doc["reference"]["outputs"]
    with pytest.raises(BrdfxError, match="nothing to migrate"):
        artifact.migrate_artifact(new, tmp_path / "again.brdfx")


# -- hostile and broken artifacts ---------------------------------------------------------------------------

def _truncate(p):
    data = (p / "model.onnx").read_bytes()
    (p / "model.onnx").write_bytes(data[: len(data) // 2])
    rewrite(p, lambda d: d["onnx"].update(sha256=artifact.sha256(data[: len(data) // 2])))


def _not_onnx(p):
    (p / "model.onnx").write_bytes(b"\x00\xffnot a protobuf at all" * 10)
    rewrite(p, lambda d: d["onnx"].update(sha256=artifact.sha256((p / "model.onnx").read_bytes())))


def _external_data(p):
    model = onnx.load_model_from_string((p / "model.onnx").read_bytes())
    tensor = model.graph.initializer[0]
    tensor.ClearField("raw_data")
    tensor.ClearField("float_data")
    tensor.data_location = onnx.TensorProto.EXTERNAL
    entry = tensor.external_data.add()
    entry.key, entry.value = "location", "/etc/passwd"
    data = model.SerializeToString()
    (p / "model.onnx").write_bytes(data)
    rewrite(p, lambda d: d["onnx"].update(sha256=artifact.sha256(data)))


def _symlinked_model(p):
    outside = p.parent / "outside.onnx"
    shutil.copy(p / "model.onnx", outside)
    (p / "model.onnx").unlink()
    os.symlink(outside, p / "model.onnx")


def _symlinked_document(p):
    outside = p.parent / "outside.json"
    shutil.copy(p / "artifact.json", outside)
    (p / "artifact.json").unlink()
    os.symlink(outside, p / "artifact.json")


HOSTILE = {
    "truncated onnx": (_truncate, "not an ONNX model"),
    "not onnx": (_not_onnx, "not an ONNX model"),
    "hash mismatch": (lambda p: (p / "model.onnx").write_bytes((p / "model.onnx").read_bytes() + b"\x00"),
                      "does not match its SHA-256"),
    "json array": (lambda p: (p / "artifact.json").write_text("[1, 2]"), "a JSON list, not an object"),
    "json garbage": (lambda p: (p / "artifact.json").write_text("{\"kind\": "), "not valid JSON"),
    "huge number": (lambda p: (p / "artifact.json").write_text(
        (p / "artifact.json").read_text().replace('"B": ', '"B": 1e400, "x": ', 1)), "out of the float range"),
    "NaN": (lambda p: (p / "artifact.json").write_text(
        (p / "artifact.json").read_text().replace('"B": ', '"B": NaN, "x": ', 1)), "non-finite number NaN"),
    "huge integer": (lambda p: (p / "artifact.json").write_text(
        (p / "artifact.json").read_text().replace('"B": ', '"B": ' + "9" * 5000 + ', "x": ', 1)), "unusable JSON"),
    "deep nesting": (lambda p: (p / "artifact.json").write_text("[" * 100000 + "]" * 100000), "nested 100000 levels deep"),
    "not UTF-8": (lambda p: (p / "artifact.json").write_bytes(b'{"name": "\xff"}'), "not UTF-8"),
    "wrong type": (lambda p: rewrite(p, lambda d: d["model"]["parameters"].update(B="big")), "schema"),
    "external data": (_external_data, "references external data"),
    "absolute path": (lambda p: rewrite(p, lambda d: d["onnx"].update(file="/etc/passwd")), "onnx/file"),
    "parent path": (lambda p: rewrite(p, lambda d: d["onnx"].update(file="../model.onnx")), "onnx/file"),
    "dot-dot name": (lambda p: rewrite(p, lambda d: d["onnx"].update(file="..")), "onnx/file"),
    "symlinked model": (_symlinked_model, "symbolic link"),
    "symlinked document": (_symlinked_document, "symbolic link"),
    "missing model": (lambda p: (p / "model.onnx").unlink(), "model.onnx is missing"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_artifacts_are_refused_with_one_line(abc_dir, tmp_path, case):
    target = copy(abc_dir, tmp_path)
    corrupt, message = HOSTILE[case]
    corrupt(target)
    with pytest.raises(BrdfxError, match=message) as info:
        brdfx.load(target)
    assert "\n" not in str(info.value) and isinstance(info.value, InvalidArtifactError)


@pytest.mark.parametrize("name,message", [("/etc/passwd", "is a path"), ("../model.onnx", "is a path"),
                                          ("..", "not a plain file name"), ("a\\b", "is a path")])
def test_contained_file_refuses_paths_even_without_the_schema(tmp_path, name, message):
    with pytest.raises(BrdfxError, match=message):
        artifact.contained_file(tmp_path, name, "doc")


def test_unusable_paths(tmp_path):
    with pytest.raises(BrdfxError, match="no such file") as info:
        artifact.load_artifact(tmp_path / "missing.brdfx")
    assert isinstance(info.value, InputError)
    (tmp_path / "empty.brdfx").mkdir()
    with pytest.raises(BrdfxError, match="artifact.json is missing") as info:
        artifact.load_artifact(tmp_path / "empty.brdfx")
    assert isinstance(info.value, InputError)


def test_a_folder_or_fifo_in_place_of_the_graph_is_named_as_such(abc_dir, tmp_path):
    """Never read (a FIFO would block): refused as 'not a regular file', not reported as missing."""
    for i, make in enumerate((os.mkdir, os.mkfifo)):
        bad = copy(abc_dir, tmp_path, f"bad{i}.brdfx")
        (bad / "model.onnx").unlink()
        make(bad / "model.onnx")
        with pytest.raises(BrdfxError, match="model.onnx is not a regular file") as info:
            artifact.load_artifact(bad)
        assert isinstance(info.value, InvalidArtifactError)


def test_a_graph_that_fails_inside_onnxruntime_is_one_line_invalid(abc_dir, tmp_path, capsys):
    """A re-hashed graph that onnxruntime would load but that fails at run time (here a broadcast only N = 2
    satisfies; a hostile one may ask for terabytes): the graph policy's strict shape inference at N = 1
    refuses it before any session exists: validate says invalid (1), eval and export refuse (2), one line each."""
    import hashlib

    from brdfx.cli.main import main

    bad = copy(abc_dir, tmp_path)
    model = onnx.load(bad / "model.onnx")
    for node in model.graph.node:
        node.output[:] = ["f0" if o == "f" else o for o in node.output]
    model.graph.initializer.append(numpy_helper.from_array(np.zeros((2, 3), np.float32), "pad"))
    model.graph.node.append(helper.make_node("Add", ["f0", "pad"], ["f"]))
    data = model.SerializeToString()
    (bad / "model.onnx").write_bytes(data)
    rewrite(bad, lambda d: d["onnx"].update(sha256=hashlib.sha256(data).hexdigest(), size_bytes=len(data)))
    three = ["--theta-i", "10,20,30", "--theta-r", "10,20,30"]
    message = "breaks the graph policy (shapes): strict shape inference at N = 1 fails"
    for args, code in ((["validate", str(bad)], 1), (["eval", str(bad), *three], 2),
                       (["export", str(bad), "--format", "artifact", "-o", str(tmp_path / "o")], 2)):
        assert main(args) == code
        out = capsys.readouterr()
        lines = (out.out + out.err).strip().splitlines()
        assert len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "o").exists()


def _with_external_tensor_in_subgraph() -> bytes:
    """A real ONNX graph whose If branch holds a Constant tensor stored externally (../secret.bin)."""
    tensor = numpy_helper.from_array(np.array([1.0], np.float32), "c")
    tensor.ClearField("raw_data")
    tensor.data_location = onnx.TensorProto.EXTERNAL
    entry = tensor.external_data.add()
    entry.key, entry.value = "location", "../secret.bin"
    branch = helper.make_graph([helper.make_node("Constant", [], ["y"], value=tensor)], "then", [],
                               [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    other = helper.make_graph([helper.make_node("Constant", [], ["z"], value_floats=[2.0])], "else", [],
                              [helper.make_tensor_value_info("z", TensorProto.FLOAT, [1])])
    graph = helper.make_graph([helper.make_node("If", ["cond"], ["f"], then_branch=branch, else_branch=other)], "g",
                              [helper.make_tensor_value_info("cond", TensorProto.BOOL, [])],
                              [helper.make_tensor_value_info("f", TensorProto.FLOAT, [1])])
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], ir_version=8).SerializeToString()


def test_protobuf_scan_agrees_with_the_onnx_parser():
    nested = _with_external_tensor_in_subgraph()
    with pytest.raises(BrdfxError, match="external data"):
        artifact.parse_onnx(nested, "m")
    with pytest.raises(BrdfxError, match="external data"):
        artifact.scan_onnx(nested, "m")
    good = (FIXTURES / "v1.0.0" / "alum-bronze.brdfx" / "model.onnx").read_bytes()
    props = {p.key: p.value for p in onnx.load_model_from_string(good).metadata_props}
    assert artifact.scan_onnx(good, "m") == props and props["brdfx.kind"] == "abc"
    assert artifact.scan_onnx(mlp_graph.mlp_bytes(), "m") == {}
    for bad in (b"", b"\x00" * 40, b"\xff" * 40, good[:-3], good[: len(good) // 3], b"{\"json\": 1}"):
        with pytest.raises(BrdfxError, match="not an ONNX model"):
            artifact.scan_onnx(bad, "m")


def test_any_truncation_is_a_one_line_error(abc_dir, tmp_path):
    data = (abc_dir / "model.onnx").read_bytes()
    target = copy(abc_dir, tmp_path)
    for cut in np.linspace(1, len(data) - 1, 25).astype(int):
        (target / "model.onnx").write_bytes(data[:cut])
        rewrite(target, lambda d: d["onnx"].update(sha256=artifact.sha256(data[:cut])))
        with pytest.raises(BrdfxError) as info:
            brdfx.load(target)
        assert "\n" not in str(info.value) and isinstance(info.value, InvalidArtifactError)
