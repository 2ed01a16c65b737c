"""Fuzz targets shared by ``tests/test_fuzz.py`` (bounded) and ``benchmarks/fuzz.py`` (a longer campaign).

Each target is a hypothesis strategy of damaged input and a function that feeds one example to brdfx
and checks the contract: the outcome is success (values finite and >= 0) or a one-line BrdfxError
(through the command line: exit 0, 1 or 2 and at most one stderr line), no warning, and no file is
left behind.
"""

import copy
import io
import json
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import onnx
from hypothesis import strategies as st
from onnx import helper

from brdfx.cli.main import main
from hostile import reseal

NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 40, 10 ** 40),
                    st.sampled_from([0, 1, -1, 1e-320, 1e39, 1e308, 90, 90.0001, -90, 100001]))
CELLS = st.one_of(NUMBERS.map(repr), st.sampled_from(["", " ", "nan", "inf", "-inf", "1_0", "x", "1e400", "\x00", "é",
                                                      "3" * 140000, '"', "#", "0x10"]))
JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), NUMBERS.filter(lambda x: not isinstance(x, float) or np.isfinite(x)),
              st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)


def cli(args: list) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``brdfx ARGS`` in this process, asserting the command-line contract."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught, redirect_stdout(out), redirect_stderr(err):
        warnings.simplefilter("always")
        code = main([str(a) for a in args])
    assert code in (0, 1, 2), (code, err.getvalue())
    assert "internal error" not in err.getvalue() and len(err.getvalue().strip().splitlines()) <= 1, err.getvalue()
    assert not caught, [str(w.message) for w in caught]
    return code, out.getvalue(), err.getvalue()


def unchanged_folder(folder: Path, run) -> None:
    before = sorted(p.name for p in folder.iterdir())
    run()
    assert sorted(p.name for p in folder.iterdir()) == before, "a file was left behind"


# -- readers ---------------------------------------------------------------------------------------

@st.composite
def plain_csv(draw) -> bytes:
    columns = draw(st.sampled_from([["r", "g", "b"], ["400nm", "410nm"], ["400nm", "500nm", "600nm"],
                                    ["100000nm", "100010nm"], ["r", "g"], ["410nm", "400nm"]]))
    header = ["theta_i", "theta_r"] + columns
    rows = draw(st.lists(st.lists(CELLS, min_size=len(header) - 1, max_size=len(header) + 1), min_size=1, max_size=5))
    meta = draw(st.sampled_from(["", "# sample: s\n", "# sample: " + "x" * 300 + "\n", "# notes: a: b\n"]))
    text = meta + ",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows)
    return text.encode("utf-8", "surrogatepass") if draw(st.booleans()) else text.encode("latin-1", "replace")


@st.composite
def gcms_csv(draw) -> bytes:
    waves = list(range(400, 701, 10))
    header = "sample,theta_i,theta_r," + ",".join(map(str, waves))
    rows = []
    for sample in draw(st.lists(st.sampled_from(["gold", "N9", "n9", ""]), min_size=1, max_size=4)):
        angles = draw(st.lists(CELLS, min_size=2, max_size=2))
        value = draw(CELLS)
        rows.append(",".join([sample, *angles] + [value] * len(waves)))
    return (header + "\n" + "\n".join(rows) + "\n").encode()


def check_measurement_file(folder: Path, name: str, data: bytes) -> None:
    """A measurement file read through ``brdfx info``: exit 0 (and then its values finite and >= 0) or 2."""
    from brdfx.materials import load as load_measurement

    path = folder / name
    path.write_bytes(data)
    try:
        unchanged_folder(folder, lambda: cli(["info", path]))
        try:
            m = load_measurement(str(path))
        except Exception as exc:  # refused: must be the one-line error the command line showed
            from brdfx.errors import BrdfxError

            assert isinstance(exc, BrdfxError) and "\n" not in str(exc), repr(exc)
            return
        assert np.all(np.isfinite(m.values)) and np.all(m.values >= 0)
    finally:
        path.unlink()


def mutated(document: object, draw) -> object:
    """``document`` with one value (found by a random path) replaced by a random JSON value."""
    doc = copy.deepcopy(document)
    parent, key = None, None
    node = doc
    for _ in range(draw(st.integers(0, 6))):
        if isinstance(node, dict) and node:
            parent, key = node, draw(st.sampled_from(sorted(node)))
        elif isinstance(node, list) and node:
            parent, key = node, draw(st.integers(0, len(node) - 1))
        else:
            break
        node = parent[key]
    value = draw(JSON_VALUES)
    if parent is None:
        return value
    if isinstance(parent, dict) and draw(st.booleans()):
        parent[draw(st.text(max_size=6))] = value
    else:
        parent[key] = value
    return doc


def check_meas(folder: Path, document: dict, draw) -> None:
    text = json.dumps(mutated(document, draw))
    check_measurement_file(folder, "m.meas", text.encode())


def check_journal(folder: Path, records: list, draw) -> None:
    from brdfx.acquisition.journal import read_journal
    from brdfx.errors import BrdfxError

    index = draw(st.integers(0, len(records) - 1))
    damaged = list(records)
    damaged[index] = mutated(records[index], draw)
    path = folder / "out.meas.journal"
    path.write_text("".join(json.dumps(r) + "\n" for r in damaged))
    try:
        unchanged_folder(folder, lambda: cli(["info", path]))
        try:
            read_journal(path)
        except BrdfxError as exc:
            assert "\n" not in str(exc)
    finally:
        path.unlink()


# -- artifacts -------------------------------------------------------------------------------------

def check_artifact_document(folder: Path, source: Path, draw) -> None:
    """A mutated artifact.json (graph untouched): validate gives valid, invalid or unusable on one line."""
    import shutil

    target = folder / source.name
    shutil.copytree(source, target)
    try:
        doc = json.loads((target / "artifact.json").read_text())
        (target / "artifact.json").write_text(json.dumps(mutated(doc, draw)))
        unchanged_folder(target, lambda: cli(["validate", target]))
    finally:
        shutil.rmtree(target)


SURGERY_OPS = ["Loop", "ConstantOfShape", "Range", "Add", "Mul", "Neg", "Identity", "Tile", "Expand", "Reshape",
               "RandomNormal", "Sqrt", "Split", "If", "Scan", "SequenceConstruct", "Gemm", "Where"]


def check_graph_surgery(folder: Path, source: Path, draw, eval_args: list) -> None:
    """A re-sealed graph with one surgery (an operator swapped, inputs rewired, a tensor's dims changed, a node
    dropped or its attributes removed): validate then ``eval ARTIFACT EVAL_ARGS``, each one line, exit 0/1/2."""
    import shutil

    target = folder / source.name
    shutil.copytree(source, target)
    try:
        model = onnx.load(target / "model.onnx")
        nodes = model.graph.node
        i = draw(st.integers(0, len(nodes) - 1))
        surgery = draw(st.sampled_from(["op", "rewire", "dims", "drop", "attributes", "append"]))
        if surgery == "op":
            nodes[i].op_type = draw(st.sampled_from(SURGERY_OPS))
        elif surgery == "rewire" and nodes[i].input:
            names = [o for n in nodes for o in n.output] + [t.name for t in model.graph.initializer]
            nodes[i].input[draw(st.integers(0, len(nodes[i].input) - 1))] = draw(st.sampled_from(names))
        elif surgery == "dims" and model.graph.initializer:
            tensor = model.graph.initializer[draw(st.integers(0, len(model.graph.initializer) - 1))]
            tensor.dims[:] = draw(st.lists(st.integers(0, 1 << 31), max_size=3))
        elif surgery == "drop":
            del nodes[i]
        elif surgery == "attributes":
            del nodes[i].attribute[:]
        else:
            out = nodes[i].output[0]
            nodes.append(helper.make_node(draw(st.sampled_from(SURGERY_OPS)), [out, out], [f"{out}_x"]))
        reseal(target, model)
        unchanged_folder(target, lambda: cli(["validate", target]))
        result = []
        unchanged_folder(target, lambda: result.append(cli(["eval", target, *eval_args])))
        code, out, _ = result[0]
        if code == 0:  # accepted: every f is finite and >= 0
            f = np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1, ndmin=2)[:, -1]
            assert np.all(np.isfinite(f)) and np.all(f >= 0), out
    finally:
        shutil.rmtree(target)
