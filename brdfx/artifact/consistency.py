"""Checks of an artifact document that JSON Schema cannot make: bounded size, and array lengths tied together.

:func:`check_size` runs before the schema check and bounds its work (jsonschema walks every value of a
document, so a document of millions of numbers took minutes); :func:`check_lengths` runs after it and
ties the channels, wavelengths, parameter tables, signature and reference pairs of one document
together, so that no later step meets arrays that do not fit each other.
"""

from __future__ import annotations

import math

from brdfx.errors import InvalidArtifactError

MAX_DOCUMENT_VALUES = 200_000
"""JSON values (numbers, strings, containers) an artifact document may hold; brdfx writes a few thousand."""
MAX_REFERENCE_ROWS = 4096
"""Reference pairs an artifact may record (the signature's N); brdfx writes about a dozen."""


def check_size(doc: object, source: str) -> None:
    """Refuse a document holding more than :data:`MAX_DOCUMENT_VALUES` JSON values (counted with an early exit)."""
    count, stack = 0, [doc]
    while stack:
        value = stack.pop()
        if isinstance(value, dict):
            value = list(value.values())
        if isinstance(value, list):
            count += len(value)
            if count > MAX_DOCUMENT_VALUES:
                raise InvalidArtifactError(f"{source}: the document holds more than {MAX_DOCUMENT_VALUES} values "
                                           f"(brdfx writes a few thousand)")
            stack.extend(v for v in value if isinstance(v, (dict, list)))


def _rows(value: object, width: int | None, what: str, source: str) -> int:
    """The length of a list of numbers (``width`` None) or of rows of ``width`` numbers."""
    if width is not None and any(not isinstance(row, list) or len(row) != width for row in value):
        raise InvalidArtifactError(f"{source}: {what} must be rows of {width} numbers")
    return len(value)


def _abc_lengths(p: dict, spectral: bool, where: str, source: str) -> int:
    """Channels of ABC parameters ``p`` with kd, A (and wavelengths) as many; returns the channel count."""
    n = len(p["channels"])
    for key in ("kd", "A") + (("wavelengths_nm",) if "wavelengths_nm" in p else ()):
        if len(p[key]) != n:
            raise InvalidArtifactError(f"{source}: {where}.{key} has {len(p[key])} values for {n} channels")
    wl = p.get("wavelengths_nm")
    if spectral and wl is None:
        raise InvalidArtifactError(f"{source}: a spectral model needs {where}.wavelengths_nm")
    if not spectral and wl is not None:
        raise InvalidArtifactError(f"{source}: an abc (RGB) artifact has no wavelengths_nm (spectral-abc has)")
    if wl is not None and any(b <= a for a, b in zip(wl, wl[1:])):
        raise InvalidArtifactError(f"{source}: {where}.wavelengths_nm must increase strictly")
    return n


def check_lengths(doc: dict, source: str) -> None:
    """Tie the document's arrays together (after the schema check, which fixed their types)."""
    kind = doc["kind"]
    outputs = doc["signature"]["outputs"][0]["shape"]
    channels = outputs[1] if len(outputs) == 2 else 1
    model = doc["model"]
    if kind in ("abc", "spectral-abc"):
        n = _abc_lengths(model["parameters"], kind == "spectral-abc", "model.parameters", source)
        if channels != (1 if kind == "spectral-abc" else n):
            raise InvalidArtifactError(f"{source}: the signature's f has {channels} channels, the parameters "
                                       f"{'give 1 (spectral)' if kind == 'spectral-abc' else f'have {n}'}")
    elif kind in ("hybrid", "rgb-hybrid"):
        p = model["parameters"]
        n = _abc_lengths(p["abc"], kind == "hybrid", "model.parameters.abc", source)
        if not len(p["features"]) == len(p["degrees"]) == len(p["ranges"]):
            raise InvalidArtifactError(f"{source}: model.parameters features, degrees and ranges differ in length")
        expected = 1 if kind == "hybrid" else n
        if channels != expected:
            raise InvalidArtifactError(f"{source}: the signature's f has {channels} channels, a {kind} gives {expected}")
        n_coef = math.prod(d + 1 for d in p["degrees"]) * (1 if kind == "hybrid" else n)
        if len(p["coefficients"]) != n_coef:
            raise InvalidArtifactError(f"{source}: model.parameters.coefficients has {len(p['coefficients'])} values, "
                                       f"its degrees need {n_coef}")
    else:
        layers = model["architecture"]["layers"]
        if layers[0] != 3 or layers[-1] != 1:
            raise InvalidArtifactError(f"{source}: model.architecture.layers must go from 3 inputs to 1 output")
    if "wavelength_range_nm" in model and not model["wavelength_range_nm"][0] < model["wavelength_range_nm"][1]:
        raise InvalidArtifactError(f"{source}: model.wavelength_range_nm must be [min, max] with min < max")
    ref = doc["reference"]
    names = [t["name"] for t in doc["signature"]["inputs"]]
    if sorted(ref["inputs"]) != sorted(names):
        raise InvalidArtifactError(f"{source}: reference.inputs are {sorted(ref['inputs'])}, the signature's "
                                   f"inputs {names}")
    lengths = {name: _rows(ref["inputs"][name], 3 if name in ("wi", "wo") else None, f"reference.inputs.{name}",
                           source) for name in names}
    lengths["f"] = _rows(ref["outputs"]["f"], channels, "reference.outputs.f", source)
    if len(set(lengths.values())) != 1:
        raise InvalidArtifactError(f"{source}: reference arrays of different lengths "
                                   f"({', '.join(f'{k} {v}' for k, v in lengths.items())})")
    if lengths["f"] > MAX_REFERENCE_ROWS:
        raise InvalidArtifactError(f"{source}: {lengths['f']} reference pairs, at most {MAX_REFERENCE_ROWS}")
