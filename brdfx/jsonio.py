"""The one JSON reader of every brdfx document (``.meas``, ``artifact.json``, acquisition journal records).

It refuses, with one line naming the source, what Python's ``json`` would accept or crash on:
``NaN``/``Infinity`` tokens and numbers beyond the float range (``1e400``), integers of more than
:data:`MAX_INTEGER_DIGITS` digits (``int()`` raises past 4300 digits, numpy overflows far earlier),
and nesting deeper than :data:`MAX_DEPTH` (found by a linear scan before parsing, so the parser never
recurses that deep).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

from brdfx.errors import InputError

MAX_DEPTH = 48
"""Deepest nesting of arrays and objects a document may have (brdfx writes at most about 8)."""
MAX_INTEGER_DIGITS = 30

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = np.zeros(256, dtype=np.int8)
_BRACKETS[[ord("["), ord("{")]] = 1
_BRACKETS[[ord("]"), ord("}")]] = -1


def _refuse_constant(token: str):
    raise ValueError(f"non-finite number {token}")


def _finite_float(token: str) -> float:
    value = float(token)
    if not math.isfinite(value):
        raise ValueError(f"number {token[:40]} is out of the float range")
    return value


def _bounded_int(token: str) -> int:
    digits = len(token.lstrip("-"))
    if digits > MAX_INTEGER_DIGITS:
        raise ValueError(f"an integer of {digits} digits (at most {MAX_INTEGER_DIGITS})")
    return int(token)


def nesting_depth(text: str) -> int:
    """The deepest nesting of ``[``/``{`` in JSON ``text`` (brackets inside strings are not counted)."""
    outside = _STRING.sub('""', text)
    steps = _BRACKETS[np.frombuffer(outside.encode("utf-8", "replace"), dtype=np.uint8)]
    return int(np.cumsum(steps, dtype=np.int64).max(initial=0))


def parse_json(text: str, source: str) -> object:
    """The value of JSON ``text``: finite numbers, bounded integers and nesting; one-line InputErrors."""
    depth = nesting_depth(text)
    if depth > MAX_DEPTH:
        raise InputError(f"{source}: JSON nested {depth} levels deep (at most {MAX_DEPTH})")
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float, parse_int=_bounded_int)
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{source}: unusable JSON ({str(exc)[:120] or exc.__class__.__name__})") from None


def parse_object(text: str, source: str) -> dict:
    """:func:`parse_json` of a document that must be a JSON object."""
    doc = parse_json(text, source)
    if not isinstance(doc, dict):
        raise InputError(f"{source}: the document is a JSON {type(doc).__name__}, not an object")
    return doc
