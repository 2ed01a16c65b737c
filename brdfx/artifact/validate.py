"""``brdfx validate``: every check an artifact (or a ``.meas`` measurement) must pass, with a report.

For an artifact directory, in order: the document (finite-number JSON object, schema version, size,
the kind's schema, array lengths tied together), contained file names and the graph's SHA-256
(:func:`brdfx.artifact.document.load_artifact`), then the graph policy, ONNX checks, replay and the
independent float64 model of :func:`brdfx.artifact.checks.check_contents`.

Exit codes: 0 valid, 1 invalid (readable but failing a check), 2 unusable input (missing path, not an
artifact or measurement).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from brdfx.errors import BrdfxError, InputError, InvalidArtifactError
from brdfx.artifact.checks import check_contents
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


def validated_artifact(path: str | Path, checks: list[str] | None = None):
    """The :class:`brdfx.artifact.document.Artifact` at ``path`` after every check of ``brdfx validate`` (the
    names of the checks passed are appended to ``checks``); BrdfxError (exit code 1 when invalid) otherwise.

    Converters and the renderer take a user's artifact through this, so files are never made from an
    artifact whose graph, parameters and reference pairs disagree.
    """

    checks = [] if checks is None else checks
    artifact = load_artifact(path)
    checks += ["json", "schema", "paths", "sha256"]
    checks += check_contents(artifact, Model)[0]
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


def validate_document(path: Path) -> Report:
    """A JSON document on its own (e.g. ``schemas/examples/*/*/*.json``): a measurement document as a ``.meas``
    file, an artifact document as an ``artifact.json`` (finite JSON, version, kind, schema) without a graph."""
    from brdfx.artifact.document import check_document, read_limited
    from brdfx.artifact.format import MAX_DOCUMENT_BYTES
    from brdfx.errors import as_invalid_artifact
    from brdfx.jsonio import parse_object

    with as_invalid_artifact():
        raw = read_limited(path, MAX_DOCUMENT_BYTES, str(path))
        try:
            doc = parse_object(raw.decode("utf-8"), str(path))
        except UnicodeDecodeError:
            raise InputError(f"{path}: not UTF-8 text") from None
        if doc.get("kind") == "measurement":
            return validate_measurement(path)
        if "type" in doc and "kind" not in doc:  # one record (line) of an acquisition journal
            from brdfx.documents import check_schema

            check_schema(doc, "journal-record", str(path))
            return Report(str(path), kind="journal record", checks=["json", "schema"])
        check_document(doc, str(path))
    return Report(str(path), kind=f"{doc['kind']} document", checks=["json", "version", "schema"])


def artifact_root(path: str | Path) -> Path:
    """``path``, or its folder when it names ``artifact.json``/``model.onnx`` inside an artifact."""
    path = Path(path)
    if path.name in (DOCUMENT_FILE, MODEL_FILE) and (path.parent / DOCUMENT_FILE).exists():
        return path.parent
    return path


def validate_path(path: str | Path) -> Report:
    """Validate an artifact directory (or a file inside one), a ``.meas`` file or a JSON document; never raises
    for bad input."""
    start = time.perf_counter()
    path = artifact_root(path)
    try:
        if path.is_file() and path.suffix == ".meas":
            report = validate_measurement(path)
        elif not path.exists():
            raise InputError(f"{path}: no such file or directory")
        elif path.is_file() and path.suffix.lower() == ".json":
            report = validate_document(path)
        elif path.is_file():
            raise InputError(f"{path}: not an artifact directory, a .meas measurement or a JSON document")
        else:
            report = validate_artifact(path)
    except BrdfxError as exc:
        status = "invalid" if isinstance(exc, InvalidArtifactError) else "unusable"
        report = Report(str(path), status=status, error=str(exc))
    report.seconds = time.perf_counter() - start
    return report
