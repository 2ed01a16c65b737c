"""Artifacts: a fitted or trained material model as a versioned JSON document plus its ONNX graph.

An artifact is a directory ``<name>.brdfx/`` holding

* ``artifact.json``: the document (schema ``schemas/<kind>-artifact.schema.json``): schema version,
  kind, the model (ABC parameters and convention, or the MLP's architecture and training), units, the
  evaluation signature, the ONNX file's name and SHA-256, fit metrics, the source measurement's
  provenance (unchanged), reference input -> output pairs, creation time, brdfx version and an id;
* ``model.onnx``: the graph (opset :data:`OPSET`, ``ir_version`` :data:`IR_VERSION`, float32, dynamic
  batch), whose ``metadata_props`` repeat the id, schema version, kind, name and signature.

Two evaluation signatures are shared by every kind (:data:`SIGNATURES`): ``direction`` (``wi``, ``wo``
[N, 3] (+ ``wavelength_nm`` [N] for spectral models) -> ``f`` [N, C]) and ``in-plane`` (``theta_i_deg``,
``theta_r_deg``, ``wavelength_nm`` [N] -> ``f`` [N, 1]). Reference pairs are computed by onnxruntime
when the artifact is written (and, for ABC kinds, checked against the float64 model of
:mod:`brdfx.model.abc`); any runtime replays them within :data:`REPLAY_RTOL` / :data:`REPLAY_ATOL`.

Readers trust nothing in a document: JSON must be an object of finite numbers
(:func:`brdfx.jsonio.parse_object`) of bounded size whose array lengths fit together
(:mod:`brdfx.artifact.consistency`), every file name is a plain name inside the artifact folder (no
absolute paths, ``..``, or symlinks), the graph may not reference external data, and the hash must
match. A graph is written only inside the graph policy (:mod:`brdfx.artifact.graph_policy`). Versions follow semver: a reader accepts its own
and older minor versions of its major, refuses newer ones, and older majors go through
:func:`migrate_artifact` (``brdfx migrate``).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from brdfx.timestamps import utc_now
from brdfx.errors import InputError, GraphRunError, as_invalid_artifact
from brdfx.artifact.format import (DOCUMENT_FILE, FLOAT64_KINDS, FLOAT64_RTOL, IR_VERSION, KINDS, MAX_DOCUMENT_BYTES,
                                   MAX_MODEL_BYTES, METADATA_PREFIX, MODEL_FILE, OPSET, REPLAY_ATOL, REPLAY_RTOL,
                                   HYBRID_KINDS, SCHEMA_VERSION, SPECTRAL_DIRECTION_KINDS, default_reference_inputs, schema_name,
                                   signature_spec)
from brdfx.fileio import check_folder_replaceable, write_folder
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM
from brdfx import __version__
from brdfx.documents import check_schema, check_schema_version, semantic_version
from brdfx.model.abc import ABCParameters
from brdfx.model.abc import evaluate_tabulated as abc_float64  # the float64 reference of the ABC graphs
from brdfx.artifact.onnx_abc import build_abc_graph
from brdfx.documents import schema_errors
from brdfx.artifact.consistency import MAX_REFERENCE_ROWS, check_lengths, check_size
from brdfx.artifact.graph_policy import check_graph_policy
from brdfx.jsonio import parse_object

# -- JSON ------------------------------------------------------------------------------------------

def dump_json(doc: dict) -> str:
    """Canonical JSON text (sorted keys, no NaN) of a document."""
    return json.dumps(doc, indent=1, sort_keys=True, allow_nan=False, ensure_ascii=False) + "\n"


def check_version(doc: dict, source: str) -> None:
    """The schema-version policy of :func:`brdfx.documents.check_schema_version` (a newer patch is refused
    here, more clearly than the schema's ``schema_version`` const would)."""
    if "schema_version" not in doc:
        hint = " (a pre-1.0 artifact? run 'brdfx migrate')" if "format_version" in doc else ""
        raise InputError(f"{source}: no schema_version{hint}")
    check_schema_version(doc["schema_version"], SCHEMA_VERSION, source,
                         older_major=f"; run 'brdfx migrate {source} -o NEW' first")


# -- paths -----------------------------------------------------------------------------------------

def contained_file(folder: Path, name: object, source: str) -> Path:
    """``folder/name`` for a plain file name inside ``folder``; refuses absolute paths, '..', symlinks."""
    if not isinstance(name, str) or not name or name in (".", ".."):
        raise InputError(f"{source}: file name {str(name)[:80]!r} is not a plain file name")
    if "/" in name or "\\" in name or "\x00" in name or os.path.isabs(name) or ":" in name:
        raise InputError(f"{source}: file name {name[:80]!r} is a path; only plain names inside the artifact are allowed")
    path = folder / name
    if path.is_symlink():
        raise InputError(f"{source}: {name} is a symbolic link; artifacts may not point outside themselves")
    if path.resolve().parent != folder.resolve():
        raise InputError(f"{source}: {name} escapes the artifact folder")
    return path


def read_limited(path: Path, limit: int, source: str) -> bytes:
    """The bytes of a regular file no larger than ``limit``; one-line errors otherwise."""
    try:
        if path.is_symlink():
            raise InputError(f"{source}: {path.name} is a symbolic link; artifacts may not point outside themselves")
        if not path.is_file():
            raise InputError(f"{source}: {path.name} " + ("is not a regular file" if path.exists() else "is missing"))
        size = path.stat().st_size
        if size > limit:
            raise InputError(f"{source}: {path.name} is {size} bytes, more than the {limit} allowed")
        return path.read_bytes()
    except OSError as exc:
        raise InputError(f"{source}: cannot read {path.name} ({exc.strerror or exc})") from None


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# -- ONNX ------------------------------------------------------------------------------------------

def parse_onnx(data: bytes, source: str):
    """An ``onnx.ModelProto`` from bytes; refuses unparsable data and external-data references."""
    import onnx

    try:
        model = onnx.load_model_from_string(data)
    except Exception as exc:  # protobuf raises DecodeError or RuntimeError on garbage
        raise InputError(f"{source}: not an ONNX model ({exc.__class__.__name__})") from None
    if not model.HasField("graph") or not model.graph.output:
        raise InputError(f"{source}: not an ONNX model (no graph)")
    for tensor in _all_tensors(model):
        if tensor.data_location == onnx.TensorProto.EXTERNAL or len(tensor.external_data):
            raise InputError(f"{source}: tensor {tensor.name[:60]!r} references external data; "
                             f"artifacts must be self-contained")
    return model


def _all_tensors(model):
    """Every TensorProto in a model: initializers, sparse initializers, constant attributes, subgraphs."""
    import onnx

    def graph_tensors(graph):
        yield from graph.initializer
        for sparse in graph.sparse_initializer:
            yield sparse.values
            yield sparse.indices
        for node in graph.node:
            yield from node_tensors(node)

    def node_tensors(node):
        for attr in node.attribute:
            if attr.type == onnx.AttributeProto.TENSOR:
                yield attr.t
            elif attr.type == onnx.AttributeProto.TENSORS:
                yield from attr.tensors
            elif attr.type == onnx.AttributeProto.SPARSE_TENSOR:
                yield attr.sparse_tensor.values
            elif attr.type == onnx.AttributeProto.GRAPH:
                yield from graph_tensors(attr.g)
            elif attr.type == onnx.AttributeProto.GRAPHS:
                for g in attr.graphs:
                    yield from graph_tensors(g)

    yield from graph_tensors(model.graph)
    for function in model.functions:
        for node in function.node:
            yield from node_tensors(node)


# Protobuf scan of an ONNX file without importing onnx (whose import costs ~1 s here): for each message
# kind, the length-delimited fields that hold sub-messages which may contain TensorProtos.
_ONNX_SUBMESSAGES = {
    "model": {7: "graph", 20: "training", 25: "function"},        # ModelProto
    "training": {1: "graph", 2: "graph"},                         # TrainingInfoProto
    "graph": {1: "node", 5: "tensor", 15: "sparse"},              # GraphProto
    "function": {7: "node"},                                      # FunctionProto
    "node": {5: "attribute"},                                     # NodeProto
    "attribute": {5: "tensor", 6: "graph", 10: "tensor", 11: "graph", 22: "sparse", 23: "sparse"},
    "sparse": {1: "tensor", 2: "tensor"},                         # SparseTensorProto
    "tensor": {},                                                 # TensorProto
}
_TENSOR_EXTERNAL_DATA, _TENSOR_DATA_LOCATION, _EXTERNAL, _MODEL_METADATA_PROPS = 13, 14, 1, 14


def _varint(data: bytes, pos: int, end: int, source: str) -> tuple[int, int]:
    value = shift = 0
    while True:
        if pos >= end or shift > 63:
            raise InputError(f"{source}: not an ONNX model (truncated or malformed protobuf)")
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, pos


def scan_onnx(data: bytes, source: str) -> dict[str, str]:
    """The ``metadata_props`` of an ONNX protobuf; refuses bytes that are not a well-formed ONNX protobuf
    with a graph, or whose tensors (initializers, constants, subgraphs, functions) reference external
    data. :func:`parse_onnx`'s checks without importing ``onnx``; onnxruntime then parses the graph."""
    stack = [("model", 0, len(data), 0)]
    has_graph = False
    metadata = {}
    while stack:
        kind, pos, end, depth = stack.pop()
        if depth > 64:
            raise InputError(f"{source}: ONNX graph nested too deeply")
        while pos < end:
            key, pos = _varint(data, pos, end, source)
            field, wire = key >> 3, key & 7
            if field == 0:
                raise InputError(f"{source}: not an ONNX model (malformed protobuf)")
            if wire == 0:
                value, pos = _varint(data, pos, end, source)
                if kind == "tensor" and field == _TENSOR_DATA_LOCATION and value == _EXTERNAL:
                    raise InputError(f"{source}: a tensor references external data; artifacts must be self-contained")
            elif wire in (1, 5):
                pos += 8 if wire == 1 else 4
            elif wire == 2:
                length, pos = _varint(data, pos, end, source)
                if pos + length > end:
                    raise InputError(f"{source}: not an ONNX model (truncated or malformed protobuf)")
                if kind == "tensor" and field == _TENSOR_EXTERNAL_DATA:
                    raise InputError(f"{source}: a tensor references external data; artifacts must be self-contained")
                if kind == "model" and field == _MODEL_METADATA_PROPS:
                    key_value = _string_entry(data, pos, pos + length, source)
                    metadata[key_value[0]] = key_value[1]
                sub = _ONNX_SUBMESSAGES[kind].get(field)
                if sub:
                    has_graph |= kind == "model" and field == 7
                    stack.append((sub, pos, pos + length, depth + 1))
                pos += length
            else:
                raise InputError(f"{source}: not an ONNX model (protobuf wire type {wire})")
            if pos > end:
                raise InputError(f"{source}: not an ONNX model (truncated or malformed protobuf)")
    if not has_graph:
        raise InputError(f"{source}: not an ONNX model (no graph)")
    return metadata


def _string_entry(data: bytes, pos: int, end: int, source: str) -> tuple[str, str]:
    """(key, value) of a StringStringEntryProto."""
    out = ["", ""]
    while pos < end:
        key, pos = _varint(data, pos, end, source)
        if key & 7 != 2:
            raise InputError(f"{source}: not an ONNX model (malformed metadata_props)")
        length, pos = _varint(data, pos, end, source)
        if key >> 3 in (1, 2):
            try:
                out[(key >> 3) - 1] = data[pos:pos + length].decode("utf-8")
            except UnicodeDecodeError:
                raise InputError(f"{source}: not an ONNX model (metadata_props are not UTF-8)") from None
        pos += length
    return out[0], out[1]


def metadata_of(document: dict) -> dict[str, str]:
    """The ``metadata_props`` an artifact's graph carries (self-description of the graph alone)."""
    return {
        METADATA_PREFIX + "artifact_id": document["id"],
        METADATA_PREFIX + "schema_version": document["schema_version"],
        METADATA_PREFIX + "kind": document["kind"],
        METADATA_PREFIX + "name": document["name"],
        METADATA_PREFIX + "signature": document["signature"]["name"],
        METADATA_PREFIX + "provenance": json.dumps(document.get("provenance") or {}, sort_keys=True,
                                                   ensure_ascii=False),
    }


def with_metadata(model, props: dict[str, str]) -> bytes:
    """Serialized ``model`` with brdfx metadata_props replaced by ``props``; other props kept."""
    kept = [(p.key, p.value) for p in model.metadata_props if not p.key.startswith(METADATA_PREFIX)]
    del model.metadata_props[:]
    for key, value in kept + sorted(props.items()):
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    return model.SerializeToString()


def run_session(session, inputs: dict[str, np.ndarray], source: str = "") -> np.ndarray:
    """Run an onnxruntime session on float32 inputs; the output ``f`` as float32.

    A failure inside onnxruntime is a one-line :class:`GraphRunError` naming ``source``.
    """
    feed = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in inputs.items()}
    try:
        f = session.run(["f"], feed)[0]
    except Exception as exc:  # onnxruntime's Fail / RuntimeException / InvalidArgument
        first = " ".join(str(exc).split())
        first = first if len(first) <= 300 else f"{first[:120]} ... {first[-170:]}"
        raise GraphRunError(f"{source + ': ' if source else ''}onnxruntime cannot evaluate the graph: {first}") from None
    if not isinstance(f, np.ndarray) or f.dtype != np.float32:
        raise GraphRunError(f"{source + ': ' if source else ''}the graph's output f is not a float32 tensor")
    return f


def reference_arrays(inputs: dict, source: str) -> dict[str, np.ndarray]:
    """Reference inputs as contiguous float32 arrays of one length, finite in float32; one-line errors."""
    out = {}
    for name, value in inputs.items():
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{source}: reference input {name} is not a rectangular array of numbers") from None
        if array.ndim not in (1, 2) or not np.all(np.abs(array) <= np.finfo(np.float32).max):
            raise InputError(f"{source}: reference input {name} must be a list or table of finite float32 numbers")
        out[name] = np.ascontiguousarray(array, dtype=np.float32)
    lengths = {len(v) for v in out.values()}
    if len(lengths) != 1 or not 0 < lengths.pop() <= MAX_REFERENCE_ROWS:
        raise InputError(f"{source}: reference inputs must have one length, 1 to {MAX_REFERENCE_ROWS} rows")
    return out


# -- writing ---------------------------------------------------------------------------------------


def write_artifact(out_dir: str | os.PathLike, *, name: str, kind: str, onnx_bytes: bytes, signature: str,
                   model: dict, metrics: dict, provenance: dict,
                   reference_inputs: dict[str, np.ndarray] | None = None,
                   extra_files: dict[str, bytes] | None = None, migrated_from: str | None = None) -> Path:
    """Write the artifact directory ``out_dir`` (atomically) and return its path.

    Embeds the id, schema version, kind, name, signature and the provenance (unchanged) into the graph's
    ``metadata_props``, hashes the graph, runs onnxruntime on ``reference_inputs`` (a default set for
    the signature when None) to record reference pairs, validates the document against its schema and
    the graph with the ONNX checker (the one check of a new graph), and writes both files into a temp dir
    beside ``out_dir`` that is renamed into place. An existing artifact at ``out_dir`` is replaced; any
    other existing path refuses. ``migrated_from`` records the schema version of the artifact this one
    was migrated from.
    """
    import onnx

    out_dir = Path(out_dir)
    source = str(out_dir)
    if kind not in KINDS:
        raise InputError(f"{source}: unknown artifact kind {kind!r} (known: {', '.join(KINDS)})")
    check_folder_replaceable(out_dir, marker=DOCUMENT_FILE, what="a brdfx artifact")
    parsed = _parse_new_graph(onnx_bytes, source)
    extra_files = _checked_extra_files(extra_files, out_dir, source)
    document = _new_document(parsed, onnx_bytes, name=name, kind=kind, signature=signature, model=model,
                             metrics=metrics, provenance=provenance)
    if reference_inputs is None:
        reference_inputs = _default_references(signature, kind, model)
    reference_inputs = reference_arrays(reference_inputs, source)
    check_graph_policy(parsed, kind, len(next(iter(reference_inputs.values()))), source)
    final_bytes = with_metadata(parsed, metadata_of(document))
    onnx.checker.check_model(onnx.load_model_from_string(final_bytes), full_check=True)
    outputs = _record_references(document, final_bytes, reference_inputs, source)
    document["onnx"] = {"file": MODEL_FILE, "sha256": sha256(final_bytes), "opset": OPSET,
                        "ir_version": int(parsed.ir_version), "size_bytes": len(final_bytes)}
    if migrated_from:
        document["migrated_from"] = migrated_from
    if extra_files:
        document["files"] = [{"name": n, "sha256": sha256(b), "size_bytes": len(b)} for n, b in sorted(extra_files.items())]
    check_schema(document, schema_name(kind), source)
    check_lengths(document, source)
    if kind in FLOAT64_KINDS:
        check_against_float64(document, outputs, source)
    write_folder(out_dir, lambda tmp: _write_files(tmp, document, final_bytes, extra_files),
                 marker=DOCUMENT_FILE, what="a brdfx artifact")
    return out_dir


def _parse_new_graph(onnx_bytes: bytes, source: str):
    parsed = parse_onnx(onnx_bytes, f"{source}: ONNX graph")
    if parsed.ir_version > IR_VERSION + 2 or not any(o.domain in ("", "ai.onnx") and o.version == OPSET
                                                      for o in parsed.opset_import):
        opsets = ", ".join(f"{o.domain or 'ai.onnx'}:{o.version}" for o in parsed.opset_import)
        raise InputError(f"{source}: the graph must use opset {OPSET} (found {opsets})")
    return parsed


def _checked_extra_files(extra_files: dict[str, bytes] | None, out_dir: Path, source: str) -> dict[str, bytes]:
    extra_files = dict(extra_files or {})
    for extra in extra_files:
        if extra in (DOCUMENT_FILE, MODEL_FILE):
            raise InputError(f"{source}: extra file {extra!r} clashes with the artifact's own files")
        contained_file(out_dir, extra, source)
    return extra_files


def _new_document(parsed, onnx_bytes: bytes, *, name: str, kind: str, signature: str, model: dict,
                  metrics: dict, provenance: dict) -> dict:
    """The document's identity and content; the id hashes the graph with kind, name, model and signature."""
    document = {
        "schema_version": SCHEMA_VERSION,
        "kind": kind,
        "id": "",
        "name": name,
        "created": utc_now(),
        "brdfx_version": __version__,
        "units": {"f": "1/sr", "wavelength": "nm", "angle": "deg"},
        "signature": signature_spec(signature, _output_channels(parsed), spectral=kind in SPECTRAL_DIRECTION_KINDS),
        "model": model,
        "metrics": metrics,
        "provenance": provenance,
    }
    document["id"] = "sha256:" + sha256(onnx_bytes + dump_json({k: document[k] for k in
                                                                  ("kind", "name", "model", "signature")}).encode())[:32]
    return document


def _default_references(signature: str, kind: str, model: dict) -> dict[str, np.ndarray]:
    wavelengths = model.get("parameters", {}).get("wavelengths_nm") if kind != "mlp" else None
    wl_range = np.asarray(wavelengths) if wavelengths else (
        np.asarray(model["wavelength_range_nm"]) if "wavelength_range_nm" in model else None)
    return default_reference_inputs(signature, wl_range)


def _record_references(document: dict, graph: bytes, inputs: dict[str, np.ndarray], source: str) -> np.ndarray:
    """Run onnxruntime on the reference inputs (float32, :func:`reference_arrays`) and record the pairs any
    runtime must replay."""
    outputs = run_session(_session(graph), inputs, source)
    if not np.all(np.isfinite(outputs)) or np.any(outputs < 0):
        raise InputError(f"{source}: the graph gives non-finite or negative values on the reference inputs")
    document["reference"] = {
        "inputs": {k: v.tolist() for k, v in inputs.items()},
        "outputs": {"f": outputs.astype(np.float64).tolist()},
        "rtol": REPLAY_RTOL, "atol": REPLAY_ATOL,
    }
    return outputs


def _write_files(tmp: Path, document: dict, graph: bytes, extra_files: dict[str, bytes]) -> None:
    (tmp / MODEL_FILE).write_bytes(graph)
    for extra, data in extra_files.items():
        (tmp / extra).write_bytes(data)
    (tmp / DOCUMENT_FILE).write_text(dump_json(document), encoding="utf-8")
    for entry in tmp.iterdir():
        with open(entry, "rb") as fh:
            os.fsync(fh.fileno())


def _output_channels(model) -> int:
    """C of the output ``f`` [N, C] (1 when the graph does not say)."""
    for out in model.graph.output:
        if out.name == "f":
            dims = out.type.tensor_type.shape.dim
            return int(dims[1].dim_value) if len(dims) == 2 and dims[1].dim_value > 0 else 1
    raise InputError("ONNX graph: no output named 'f'")


SESSION_MEMORY_BYTES = 1 << 30
"""The most memory onnxruntime may allocate for artifact sessions in one process (a shared, capped arena)."""
_capped_arena = False


def _session(onnx_bytes: bytes, threads: int | None = None):
    """An onnxruntime CPU session over in-memory bytes (never a path, so nothing beside it is read).

    The process-wide CPU arena is capped at :data:`SESSION_MEMORY_BYTES`: a graph that needs more fails
    in ``run`` with one line instead of exhausting the machine. Callers check the graph policy first
    (:func:`brdfx.artifact.graph_policy.check_graph_policy`). The graph runs as written (brdfx writes
    its graphs already in the form onnxruntime runs fastest; its rewrites moved the ABC graph's rows
    back to [N, 1] columns): measured on 2 cores, 5-8 % faster for the ABC graph and no slower for the
    MLP. The memory pattern (one arena block per run, planned once per batch shape) lets two threads
    run chunks without contending for the shared arena at every intermediate (``benchmarks/bench_onnx.py``).
    """
    import onnxruntime as ort

    global _capped_arena
    if not _capped_arena:
        memory = ort.OrtMemoryInfo("Cpu", ort.OrtAllocatorType.ORT_ARENA_ALLOCATOR, 0, ort.OrtMemType.DEFAULT)
        ort.create_and_register_allocator(memory, ort.OrtArenaCfg(SESSION_MEMORY_BYTES, 1, -1, -1))
        _capped_arena = True
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    options.log_severity_level = 4  # fatal only: failures reach the user once, as a one-line BrdfxError
    options.enable_mem_pattern = True
    options.add_session_config_entry("session.use_env_allocators", "1")
    if threads:
        options.intra_op_num_threads = threads
    try:
        return ort.InferenceSession(onnx_bytes, options, providers=["CPUExecutionProvider"])
    except Exception as exc:
        raise InputError(f"onnxruntime cannot load the graph: {str(exc).splitlines()[0][:200]}") from None


def float64_model(document: dict, wi: np.ndarray, wo: np.ndarray, wavelength_nm: np.ndarray | None = None
                  ) -> tuple[np.ndarray, str]:
    """f [N, C] of a :data:`~brdfx.artifact.format.FLOAT64_KINDS` document's model in float64 (the ABC of
    :mod:`brdfx.model.abc`, or the hybrid of :mod:`brdfx.model.hybrid`) and the model's name; NaN or inf
    where the parameters overflow (no warning)."""
    with np.errstate(all="ignore"):
        if document["kind"] in HYBRID_KINDS:
            from brdfx.model.hybrid import HybridParameters, evaluate

            return (evaluate(HybridParameters.from_dict(document["model"]["parameters"]), wi, wo, wavelength_nm),
                    document["kind"])
        return abc_float64(ABCParameters.from_dict(document["model"]["parameters"]), wi, wo, wavelength_nm), "ABC"


def check_against_float64(document: dict, outputs: np.ndarray, source: str) -> None:
    """:data:`~brdfx.artifact.format.FLOAT64_KINDS`: the recorded onnxruntime outputs match the float64 model
    (:func:`float64_model`) within FLOAT64_RTOL."""
    inputs = {k: np.asarray(v, dtype=np.float64) for k, v in document["reference"]["inputs"].items()}
    expected, what = float64_model(document, inputs["wi"], inputs["wo"], inputs.get("wavelength_nm"))
    if not np.all(np.isfinite(expected)):
        raise InputError(f"{source}: the {what} parameters give non-finite f on the reference inputs")
    with np.errstate(all="ignore"):
        bad = ~(np.abs(outputs - expected) <= FLOAT64_RTOL * np.abs(expected) + 1e-30)
    if bad.any():
        row = int(np.argwhere(bad)[0, 0])
        raise InputError(f"{source}: the ONNX graph differs from the float64 {what} model at reference pair {row} "
                         f"({outputs[row].tolist()} vs {expected[row].tolist()})")


def write_abc_artifact(params, out_dir: str | os.PathLike, *, name: str, metrics: dict | None = None,
                       provenance: dict | None = None) -> Path:
    """Write an ABC artifact: kind ``abc`` for RGB parameters, ``spectral-abc`` when wavelengths are set."""
    spectral = params.wavelengths_nm is not None
    model = {"equation": "Eq. 3 (ABC: Eqs. 8-10), f in 1/sr", "parameters": params.to_dict()}
    return write_artifact(out_dir, name=name, kind="spectral-abc" if spectral else "abc",
                          onnx_bytes=build_abc_graph(params).SerializeToString(), signature="direction",
                          model=model, metrics=metrics or {}, provenance=provenance or {})


def write_hybrid_artifact(fit, out_dir: str | os.PathLike, *, name: str, metrics: dict | None = None,
                          provenance: dict | None = None) -> Path:
    """Write a hybrid artifact (kind ``hybrid``, direction signature) of a :class:`brdfx.fitting.hybrid.HybridFit`."""
    from brdfx.artifact.onnx_hybrid import build_hybrid_graph

    return write_artifact(out_dir, name=name, kind="hybrid",
                          onnx_bytes=build_hybrid_graph(fit.parameters).SerializeToString(), signature="direction",
                          model=fit.model_dict(), metrics=metrics or {}, provenance=provenance or {})


def write_rgb_hybrid_artifact(fit, out_dir: str | os.PathLike, *, name: str, metrics: dict | None = None,
                              provenance: dict | None = None) -> Path:
    """Write an RGB hybrid artifact (kind ``rgb-hybrid``, direction signature) of a
    :class:`brdfx.fitting.hybrid.RGBHybridFit`."""
    from brdfx.artifact.onnx_hybrid import build_rgb_hybrid_graph

    model = {"equation": "f_k = f_ABC,k(l, v) * exp(g_k(sin theta_h, cos theta_d)); f_ABC: Eq. 3 (Eqs. 8-10); g_k: "
                         "tensor Chebyshev polynomials of the clamped features mapped to [-1, 1]",
             "parameters": fit.parameters.to_dict(), "training": fit.training_dict()}
    return write_artifact(out_dir, name=name, kind="rgb-hybrid",
                          onnx_bytes=build_rgb_hybrid_graph(fit.parameters).SerializeToString(), signature="direction",
                          model=model, metrics=metrics or {}, provenance=provenance or {})


# -- reading ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Artifact:
    """A loaded, checked artifact (schema, version, paths, hash, no external data)."""

    path: Path
    document: dict
    onnx_bytes: bytes

    @property
    def onnx_path(self) -> Path:
        return self.path / self.document["onnx"]["file"]

    @property
    def kind(self) -> str:
        return self.document["kind"]

    @property
    def signature(self) -> str:
        return self.document["signature"]["name"]

    @property
    def id(self) -> str:
        return self.document["id"]

    @property
    def name(self) -> str:
        return self.document["name"]

    @property
    def provenance(self) -> dict:
        return self.document["provenance"]

    @property
    def metrics(self) -> dict:
        return self.document["metrics"]

    @property
    def wavelength_range_nm(self) -> tuple[float, float] | None:
        """The wavelengths the model is defined on (spectral kinds), else None."""
        if self.kind == "spectral-abc":
            wl = self.document["model"]["parameters"]["wavelengths_nm"]
            return float(wl[0]), float(wl[-1])
        if self.kind in ("mlp", "hybrid") and "wavelength_range_nm" in self.document["model"]:
            lo, hi = self.document["model"]["wavelength_range_nm"]
            return float(lo), float(hi)
        return None

    @property
    def band_wavelengths_nm(self) -> np.ndarray:
        """The wavelengths a spectral artifact is tabulated at: its own bands, or the default 10 nm bands
        of :data:`brdfx.measurement.core.DEFAULT_WAVELENGTHS_NM` inside its range (an MLP)."""
        if self.kind == "spectral-abc":
            return np.asarray(self.document["model"]["parameters"]["wavelengths_nm"], dtype=np.float64)
        lo, hi = self.wavelength_range_nm
        return DEFAULT_WAVELENGTHS_NM[(DEFAULT_WAVELENGTHS_NM >= lo) & (DEFAULT_WAVELENGTHS_NM <= hi)]

    def abc_parameters(self):
        """The :class:`~brdfx.model.abc.ABCParameters` of an ABC artifact (of a hybrid: its ABC part)."""
        if self.kind not in FLOAT64_KINDS:
            raise InputError(f"{self.path}: a {self.kind} artifact has no ABC parameters")

        parameters = self.document["model"]["parameters"]
        return ABCParameters.from_dict(parameters["abc"] if self.kind in HYBRID_KINDS else parameters)


def read_document(path: Path) -> dict:
    """The parsed ``artifact.json`` of an artifact directory (no schema check yet)."""
    source = str(path)
    if not path.exists():
        raise InputError(f"{source}: no such file or directory")
    if not path.is_dir():
        raise InputError(f"{source}: not an artifact directory (expected a folder holding {DOCUMENT_FILE})")
    doc_path = path / DOCUMENT_FILE
    if not doc_path.exists() and not doc_path.is_symlink():
        raise InputError(f"{source}: not an artifact ({DOCUMENT_FILE} is missing)")
    with as_invalid_artifact():
        contained_file(path, DOCUMENT_FILE, source)
        raw = read_limited(doc_path, MAX_DOCUMENT_BYTES, source)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{source}: {DOCUMENT_FILE} is not UTF-8 text") from None
        return parse_object(text, f"{source}/{DOCUMENT_FILE}")


def check_document(doc: dict, source: str) -> None:
    """Version, kind, size, schema and tied array lengths of an artifact document (invalid when it fails)."""
    check_version(doc, source)
    kind = doc.get("kind")
    if kind not in KINDS:
        raise InputError(f"{source}: unknown artifact kind {str(kind)[:40]!r}")
    check_size(doc, source)
    errors = schema_errors(doc, schema_name(kind))
    if errors:
        more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
        raise InputError(f"{source}: does not match the {schema_name(kind)} schema: {errors[0]}{more}")
    check_lengths(doc, source)


def load_artifact(path: str | os.PathLike) -> Artifact:
    """Load and check an artifact directory: document schema, contained paths, hashes, a self-contained
    graph whose ``metadata_props`` match the document."""
    path = Path(path)
    doc = read_document(path)
    with as_invalid_artifact():
        return _load_checked(path, doc)


def _load_checked(path: Path, doc: dict) -> Artifact:
    source = str(path)
    check_document(doc, source)
    onnx_path = contained_file(path, doc["onnx"]["file"], source)
    data = read_limited(onnx_path, MAX_MODEL_BYTES, source)
    if sha256(data) != doc["onnx"]["sha256"]:
        raise InputError(f"{source}: {onnx_path.name} does not match its SHA-256 in {DOCUMENT_FILE}")
    for entry in doc.get("files", []):
        extra = read_limited(contained_file(path, entry["name"], source), MAX_MODEL_BYTES, source)
        if sha256(extra) != entry["sha256"]:
            raise InputError(f"{source}: {entry['name']} does not match its SHA-256 in {DOCUMENT_FILE}")
    props = scan_onnx(data, f"{source}/{onnx_path.name}")
    for key, value in metadata_of(doc).items():
        if props.get(key) != value:
            raise InputError(f"{source}: the graph's metadata {key} = {str(props.get(key))[:80]!r} differs from "
                             f"the document ({value[:80]!r})")
    return Artifact(path=path, document=doc, onnx_bytes=data)


# -- versions and migration ------------------------------------------------------------------------

def _from_0_9(doc: dict, source: str) -> dict:
    """0.9.0 (the pre-release layout) -> 1.0.0 fields: ``format_version`` became ``schema_version``,
    ``params`` moved to ``model.parameters``, ``onnx_file``/``onnx_sha256`` became the ``onnx`` record."""
    try:
        return {"name": doc["name"], "kind": doc["kind"], "signature": doc["signature"]["name"],
                "model": {"equation": "Eq. 3 (ABC: Eqs. 8-10), f in 1/sr", "parameters": doc["params"]},
                "metrics": doc.get("metrics", {}), "provenance": doc.get("provenance", {}),
                "file": doc["onnx_file"], "sha256": doc["onnx_sha256"],
                "reference_inputs": doc["reference"]["inputs"]}
    except (KeyError, TypeError) as exc:
        raise InputError(f"{source}: not a 0.9.0 artifact (missing {exc})") from None


MIGRATIONS = {"0.9": _from_0_9}
"""Older (major.minor) -> a function giving the parts a current artifact is written from."""


def migrate_artifact(old: str | os.PathLike, new: str | os.PathLike) -> Path:
    """Rewrite an artifact of an older schema version as a current one at ``new``.

    The graph's computation is kept byte for byte apart from its brdfx ``metadata_props``; the model,
    metrics and provenance are carried over unchanged; reference outputs are recomputed by onnxruntime
    on the old reference inputs (and, for ABC kinds, checked against the float64 model). A current
    artifact is refused (nothing to migrate).
    """
    old = Path(old)
    source = str(old)
    doc = read_document(old)
    version = str(doc.get("schema_version", doc.get("format_version", "")))
    major, minor, _ = semantic_version(version, source)
    if (major, minor) == semantic_version(SCHEMA_VERSION, "brdfx")[:2]:
        raise InputError(f"{source}: already at schema version {version}; nothing to migrate")
    step = MIGRATIONS.get(f"{major}.{minor}")
    if step is None:
        raise InputError(f"{source}: no migration from schema version {version} "
                         f"(known: {', '.join(MIGRATIONS)})")
    parts = step(doc, source)
    data = read_limited(contained_file(old, parts["file"], source), MAX_MODEL_BYTES, source)
    if sha256(data) != parts["sha256"]:
        raise InputError(f"{source}: {parts['file']} does not match its SHA-256; refusing to migrate")
    if not isinstance(parts["reference_inputs"], dict) or not parts["reference_inputs"]:
        raise InputError(f"{source}: reference.inputs must be an object of arrays")
    inputs = reference_arrays(parts["reference_inputs"], source)
    return write_artifact(new, name=parts["name"], kind=parts["kind"], onnx_bytes=data,
                          signature=parts["signature"], model=parts["model"], metrics=parts["metrics"],
                          provenance=parts["provenance"], reference_inputs=inputs,
                          migrated_from=version)
