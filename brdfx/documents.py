"""JSON documents brdfx reads and writes (measurements, artifacts): offline JSON Schema validation against
the schemas shipped in ``schemas/`` (draft 2020-12).

Every schema is registered under its ``$id`` in a local :mod:`referencing` registry, so a ``$ref`` is
resolved from the installed files and never fetched. A document is checked first by ``jsonschema-rs``
(Rust, ~25x faster: 0.26 ms for an artifact document); only one it does not accept goes to Python's
``jsonschema``, whose verdict and messages are the ones reported.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

from brdfx.errors import InputError


@lru_cache(maxsize=None)
def _schemas() -> dict[str, dict]:
    """Schema name (file stem without ``.schema``) -> schema document."""
    out = {}
    for entry in resources.files("brdfx.schemas").iterdir():
        if entry.name.endswith(".schema.json"):
            out[entry.name[: -len(".schema.json")]] = json.loads(entry.read_text(encoding="utf-8"))
    return out


@lru_cache(maxsize=None)
def _registry():
    from referencing import Registry, Resource

    return Registry().with_resources(
        (schema["$id"], Resource.from_contents(schema)) for schema in _schemas().values())


def inlined(schema: dict) -> dict:
    """``schema`` with every ``$ref`` replaced by the schema it names (from the local registry), so that a
    validation looks nothing up: a check of an artifact took ~11 ms, most of it resolving the ``$ref`` of
    every number. A reference met again inside its own expansion (a recursive definition) stays a ``$ref``,
    to ``#/$defs/<n>`` of the result; siblings of a ``$ref`` are kept beside it in an ``allOf``."""
    from urllib.parse import urljoin

    resolver = _registry().resolver()
    recursive: dict[str, str] = {}
    defs: dict[str, object] = {}

    def expand(node: object, base: str, open_refs: tuple[str, ...]) -> object:
        if isinstance(node, list):
            return [expand(x, base, open_refs) for x in node]
        if not isinstance(node, dict):
            return node
        base = urljoin(base, node["$id"]) if isinstance(node.get("$id"), str) else base
        out = {k: expand(v, base, open_refs) for k, v in node.items()
               if k not in ("$ref", "$id", "$schema", "$defs")}
        if "$ref" not in node:
            return out
        uri = urljoin(base, node["$ref"])
        if uri in open_refs or uri in recursive:
            target = {"$ref": f"#/$defs/{recursive.setdefault(uri, str(len(recursive)))}"}
            if uri not in open_refs and recursive[uri] not in defs:
                defs[recursive[uri]] = expand(resolver.lookup(uri).contents, uri.split("#")[0], (*open_refs, uri))
        else:
            target = expand(resolver.lookup(uri).contents, uri.split("#")[0], (*open_refs, uri))
            if uri in recursive:  # met inside its own expansion: the expansion is the definition
                defs[recursive[uri]] = target
                target = {"$ref": f"#/$defs/{recursive[uri]}"}
        if not out:
            return target
        return {**out, "allOf": [target, *out.get("allOf", [])]}

    flat = expand(schema, schema.get("$id", ""), ())
    return {"$schema": schema["$schema"], **flat, **({"$defs": defs} if defs else {})}


@lru_cache(maxsize=None)
def validator(name: str):
    """A draft 2020-12 validator for schema ``name`` (e.g. ``measurement``), its references resolved from the
    local registry once (:func:`inlined`)."""
    from jsonschema import Draft202012Validator

    try:
        schema = _schemas()[name]
    except KeyError:
        raise InputError(f"no schema named {name!r}") from None
    return Draft202012Validator(inlined(schema))


@lru_cache(maxsize=None)
def _fast_validator(name: str):
    """The ``jsonschema-rs`` validator of schema ``name`` (inlined, so it needs no registry)."""
    import jsonschema_rs

    return jsonschema_rs.Draft202012Validator(inlined(_schemas()[name]))


def _fast_accepts(doc: object, name: str) -> bool:
    """True when ``jsonschema-rs`` finds ``doc`` valid; False when it does not, or cannot take a value (a
    numpy scalar, say): then the reference validator decides."""
    try:
        return bool(_fast_validator(name).is_valid(doc))
    except Exception:  # noqa: BLE001 - any refusal by the fast pass leaves the verdict to jsonschema
        return False


def schema_errors(doc: object, name: str) -> list[str]:
    """Every validation error of ``doc`` against schema ``name``, as 'path: message' lines."""
    if name not in _schemas():
        raise InputError(f"no schema named {name!r}")
    if _fast_accepts(doc, name):  # (jsonschema itself is imported only for a document that fails here)
        return []
    errors = sorted(validator(name).iter_errors(doc), key=lambda e: list(e.absolute_path))
    return [f"{'/'.join(str(p) for p in e.absolute_path) or '(document)'}: {e.message[:200]}" for e in errors]


def check_schema(doc: object, name: str, source: str) -> None:
    """Raise a one-line BrdfxError naming ``source`` if ``doc`` does not validate against ``name``."""
    errors = schema_errors(doc, name)
    if errors:
        more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
        raise InputError(f"{source}: does not match the {name} schema: {errors[0]}{more}")


def check_schema_version(version: object, current: str, source: str, *, what: str = "",
                         older_major: str = "") -> None:
    """The one schema-version policy of every document: this reader's major with an equal or older
    minor and patch is read; a newer version (a newer patch too) asks for an upgrade of brdfx; an older
    major is refused with ``older_major`` (e.g. how to migrate). ``what`` prefixes the message."""
    found, mine = semantic_version(version, source), semantic_version(current, "brdfx")
    if found[0] > mine[0] or (found[0] == mine[0] and found[1:] > mine[1:]):
        raise InputError(f"{source}: {what}schema version {version} is newer than this brdfx reads ({current}); "
                         f"upgrade brdfx")
    if found[0] < mine[0]:
        raise InputError(f"{source}: {what}schema version {version} is an older major{older_major}")


def semantic_version(version: object, source: str) -> tuple[int, int, int]:
    """(major, minor, patch) of a ``schema_version`` string; a one-line error for anything else."""
    try:
        major, minor, patch = (int(x) for x in str(version).split("."))
        return major, minor, patch
    except ValueError:
        raise InputError(f"{source}: schema_version {str(version)[:40]!r} is not a semantic version") from None
