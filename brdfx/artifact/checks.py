"""The checks of a loaded artifact's graph and model, after its document, paths and hashes
(:func:`brdfx.artifact.document.load_artifact`): what ``brdfx validate`` and ``brdfx.load`` add.

In order: the graph policy (:mod:`brdfx.artifact.graph_policy`, before any onnxruntime session exists),
the ONNX checker with ``full_check``, opset, the graph's inputs and outputs against the signature, its
``metadata_props`` against the document, a replay of the reference pairs in onnxruntime within the
document's tolerance, and the graph against an independent float64 evaluation of the document's model
(:mod:`brdfx.artifact.independent`). :func:`checked_before` / :func:`remember_checked` let ``brdfx.load``
run them once per content (document + graph + brdfx version).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from brdfx import __version__
from brdfx.artifact.document import dump_json, metadata_of, parse_onnx, reference_arrays, sha256
from brdfx.artifact.format import OPSET
from brdfx.artifact.graph_policy import check_graph_policy
from brdfx.artifact.independent import check_independent
from brdfx.errors import BrdfxError, GraphRunError, InvalidArtifactError, as_invalid_artifact
from brdfx.fileio import atomic_write_bytes
from brdfx.pipeline import cache_root


def check_graph(artifact) -> list[str]:
    """ONNX-level checks of a loaded artifact; returns the names of the checks passed."""
    import onnx

    source = str(artifact.path)
    model = parse_onnx(artifact.onnx_bytes, source)  # the onnx parser's view, external data refused again
    check_graph_policy(model, artifact.kind, len(artifact.document["reference"]["outputs"]["f"]), source)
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
    return ["graph-policy", "onnx-checker", "opset", "signature", "metadata"]


def replay(model) -> list[str]:
    """Replay the reference pairs of a :class:`brdfx.artifact.runtime.Model`; returns the checks passed."""
    doc = model.artifact.document
    source = str(model.artifact.path)
    ref = doc["reference"]
    try:
        inputs = reference_arrays(ref["inputs"], source)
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
    return ["replay"]


def check_contents(artifact, open_model: Callable) -> tuple[list[str], object]:
    """Every check above on ``artifact``; ``open_model(artifact)`` gives the
    :class:`brdfx.artifact.runtime.Model` the replay runs on (opened only after the graph policy).
    Returns the names of the checks passed and the model; InvalidArtifactError otherwise."""
    with as_invalid_artifact():
        checks = check_graph(artifact)
        model = open_model(artifact)
        checks += replay(model)
        checks += check_independent(model, parse_onnx(artifact.onnx_bytes, str(artifact.path)))
    return checks, model


_CHECKED: set[str] = set()
"""Content keys of the artifacts that passed every check in this process."""


def _content_key(artifact) -> str:
    return sha256(f"brdfx {__version__}\n{dump_json(artifact.document)}".encode() + artifact.onnx_bytes)


def _marker(key: str):
    return cache_root() / "validated" / key


def checked_before(artifact) -> bool:
    """True if this content passed :func:`check_contents` in this process or (an empty file
    ``$BRDFX_CACHE/validated/<key>``) in an earlier one."""
    key = _content_key(artifact)
    return key in _CHECKED or _marker(key).is_file()


def remember_checked(artifact) -> None:
    """Record that this content passed :func:`check_contents` (an unwritable cache only costs a later
    process the checks again)."""
    key = _content_key(artifact)
    _CHECKED.add(key)
    try:
        _marker(key).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(_marker(key), b"")
    except (OSError, BrdfxError):
        pass
