"""``brdfx validate``: every check an artifact (or a ``.meas`` measurement) must pass, with a report.

For an artifact directory, in order: the document (finite-number JSON object, schema version, the
kind's schema), contained file names and the graph's SHA-256 (:func:`brdfx.artifact.document.load_artifact`),
the ONNX checker with ``full_check`` (which includes strict shape inference), opset and
self-contained data, the graph's inputs and outputs against the signature, its ``metadata_props``
against the document, and a replay of the reference pairs in onnxruntime within the document's
tolerance (|f - f_ref| <= rtol |f_ref| + atol; brdfx writes rtol 1e-4, atol 1e-6 1/sr). ABC artifacts
also recompute the reference outputs with the float64 model of :mod:`brdfx.model.abc` from the
document's parameters, which proves the parameters describe the graph.

Exit codes: 0 valid, 1 invalid (readable but failing a check), 2 unusable input (missing path, not an
artifact or measurement).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from brdfx.errors import BrdfxError, InputError, InvalidArtifactError, GraphRunError, as_invalid_artifact
from brdfx.artifact.format import OPSET
from brdfx.artifact.document import metadata_of
from brdfx.artifact.document import parse_onnx
from brdfx.artifact.document import load_artifact
from brdfx.artifact.runtime import Model
from brdfx.measurement.core import Measurement
from brdfx.artifact.format import DOCUMENT_FILE, MODEL_FILE


@dataclass
class Report:
    """The outcome of validating one path."""

    path: str
    kind: str | None = None
    status: str = "valid"  # "valid", "invalid" (readable, fails a check) or "unusable" (not an artifact)
    error: str | None = None
    checks: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "valid"

    def to_dict(self) -> dict:
        return {"path": self.path, "valid": self.ok, "status": self.status, "kind": self.kind,
                "error": self.error, "checks": self.checks, "seconds": round(self.seconds, 4)}


def check_graph(artifact) -> list[str]:
    """ONNX-level checks of a loaded artifact; returns the names of the checks passed."""
    import onnx



    source = str(artifact.path)
    model = parse_onnx(artifact.onnx_bytes, source)  # the onnx parser's view, external data refused again
    try:
        onnx.checker.check_model(model, full_check=True)
    except Exception as exc:  # onnx raises ValidationError / InferenceError
        raise InvalidArtifactError(f"{source}: the ONNX checker refuses the graph: {str(exc).splitlines()[0][:200]}") from None
    if not any(o.domain in ("", "ai.onnx") and o.version == OPSET for o in model.opset_import):
        raise InvalidArtifactError(f"{source}: the graph does not use opset {OPSET}")
    signature = artifact.document["signature"]
    for role, declared, actual in (("input", signature["inputs"], model.graph.input),
                                   ("output", signature["outputs"], model.graph.output)):
        names = [v.name for v in actual if v.name not in {i.name for i in model.graph.initializer}]
        if names != [t["name"] for t in declared]:
            raise InvalidArtifactError(f"{source}: graph {role}s {names} differ from the signature's "
                             f"{[t['name'] for t in declared]}")
        for value, spec in zip([v for v in actual if v.name in names], declared):
            tensor = value.type.tensor_type
            if tensor.elem_type != onnx.TensorProto.FLOAT or len(tensor.shape.dim) != len(spec["shape"]):
                raise InvalidArtifactError(f"{source}: graph {role} {value.name} is not float32 of rank {len(spec['shape'])}")
            for dim, want in zip(tensor.shape.dim[1:], spec["shape"][1:]):
                if dim.dim_value != want:
                    raise InvalidArtifactError(f"{source}: graph {role} {value.name} has shape "
                                     f"{[d.dim_value or d.dim_param for d in tensor.shape.dim]}, "
                                     f"the signature says {spec['shape']}")
    props = {p.key: p.value for p in model.metadata_props}
    for key, value in metadata_of(artifact.document).items():
        if props.get(key) != value:
            raise InvalidArtifactError(f"{source}: the graph's metadata {key} = {props.get(key)!r:.80} differs from the "
                             f"document ({value!r:.80})")
    return ["onnx-checker", "opset", "signature", "metadata"]


def replay(model) -> list[str]:
    """Replay the reference pairs of a :class:`brdfx.artifact.runtime.Model`; returns the checks passed."""
    doc = model.artifact.document
    source = str(model.artifact.path)
    ref = doc["reference"]
    try:
        inputs = {k: np.asarray(v, dtype=np.float32) for k, v in ref["inputs"].items()}
        expected = np.asarray(ref["outputs"]["f"], dtype=np.float64)
        got = model.evaluate(**inputs).astype(np.float64)
    except GraphRunError as exc:
        raise InvalidArtifactError(str(exc)) from None
    except (ValueError, BrdfxError) as exc:
        raise InvalidArtifactError(f"{source}: the reference inputs do not fit the signature ({exc})") from None
    if got.shape != expected.shape:
        raise InvalidArtifactError(f"{source}: reference outputs have shape {list(expected.shape)}, the graph gives "
                         f"{list(got.shape)}")
    bad = ~(np.abs(got - expected) <= ref["rtol"] * np.abs(expected) + ref["atol"])
    if bad.any():
        row = int(np.argwhere(bad)[0, 0])
        raise InvalidArtifactError(f"{source}: reference pair {row} replays to {got[row].tolist()}, recorded "
                         f"{expected[row].tolist()}")
    checks = ["replay"]
    from brdfx.artifact.format import FLOAT64_KINDS

    if model.artifact.kind in FLOAT64_KINDS:
        from brdfx.artifact.document import check_against_float64

        try:
            check_against_float64(doc, got, source)
        except BrdfxError as exc:
            raise InvalidArtifactError(str(exc)) from None
        checks.append("float64-model")
    return checks


def validated_artifact(path: str | Path, checks: list[str] | None = None):
    """The :class:`brdfx.artifact.document.Artifact` at ``path`` after every check of ``brdfx validate`` (the
    names of the checks passed are appended to ``checks``); BrdfxError (exit code 1 when invalid) otherwise.

    Converters and the renderer take a user's artifact through this, so files are never made from an
    artifact whose graph, parameters and reference pairs disagree.
    """

    checks = [] if checks is None else checks
    artifact = load_artifact(path)
    checks += ["json", "schema", "paths", "sha256"]
    with as_invalid_artifact():
        checks += check_graph(artifact)
        checks += replay(Model(artifact))
    return artifact


def validate_artifact(path: Path) -> Report:
    report = Report(str(path))
    report.kind = validated_artifact(path, report.checks).kind
    return report


def validate_measurement(path: Path) -> Report:
    report = Report(str(path), kind="measurement")
    try:
        Measurement.load(path)
    except BrdfxError as exc:
        raise InvalidArtifactError(str(exc)) from None
    report.checks += ["json", "schema", "values"]
    return report


def artifact_root(path: str | Path) -> Path:
    """``path``, or its folder when it names ``artifact.json``/``model.onnx`` inside an artifact."""
    path = Path(path)
    if path.name in (DOCUMENT_FILE, MODEL_FILE) and (path.parent / DOCUMENT_FILE).exists():
        return path.parent
    return path


def validate_path(path: str | Path) -> Report:
    """Validate an artifact directory (or a file inside one) or a ``.meas`` file; never raises for bad input."""
    start = time.perf_counter()
    path = artifact_root(path)
    try:
        if path.is_file() and path.suffix == ".meas":
            report = validate_measurement(path)
        elif not path.exists():
            raise InputError(f"{path}: no such file or directory")
        elif path.is_file():
            raise InputError(f"{path}: not an artifact directory or a .meas measurement")
        else:
            report = validate_artifact(path)
    except BrdfxError as exc:
        status = "invalid" if isinstance(exc, InvalidArtifactError) else "unusable"
        report = Report(str(path), status=status, error=str(exc))
    report.seconds = time.perf_counter() - start
    return report
