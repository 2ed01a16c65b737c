"""Published ABC parameter sets: Löw et al. (2012) fits of the 100 MERL materials.

The table ships as ``brdfx/data/loew2012_abc_params.csv`` (source and licence in ``data/SOURCES.md``)
and evaluates in the ``loew2012`` convention of :mod:`brdfx.model.abc` (specular term divided by pi).
"""

from __future__ import annotations

import csv
from functools import lru_cache
from importlib import resources

from brdfx.model.abc import ABCParameters
from brdfx.errors import InputError
from brdfx.materials.info import MaterialInfo

CITATION = ("Löw, Kronander, Ynnerman, Unger, 'BRDF models for accurate and efficient rendering of glossy "
            "surfaces', ACM TOG 31 (2012); parameters by J. Kronander, via github.com/jdupuy/dj_brdf "
            "(commit 94cb16a), public domain")


@lru_cache(maxsize=1)
def _table() -> dict[str, ABCParameters]:
    text = resources.files("brdfx").joinpath("data/loew2012_abc_params.csv").read_text(encoding="utf-8")
    out = {}
    for row in csv.DictReader(text.splitlines()):
        out[row["material"]] = ABCParameters(
            kd=[float(row[k]) for k in ("kd_r", "kd_g", "kd_b")],
            A=[float(row[k]) for k in ("A_r", "A_g", "A_b")],
            B=float(row["B"]), C=float(row["C"]), eta=float(row["ior"]), convention="loew2012")
    return out


def material_names() -> list[str]:
    return sorted(_table())


def loew2012_parameters(name: str) -> ABCParameters:
    """The published ABC fit of MERL material ``name``."""
    try:
        return _table()[name]
    except KeyError:
        raise InputError(f"no published loew2012 fit named {name!r} (see 'brdfx materials')") from None


def catalogue():
    return [MaterialInfo(f"loew2012/{n}", "parameters", f"published ABC fit of MERL {n} (loew2012 convention)",
                         CITATION) for n in material_names()]
