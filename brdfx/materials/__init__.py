"""Built-in materials and the resolution of a material argument (a name or a file).

Sources, each in its own module:

* ``gold``, ``gonio``, ``cn``, ``mag``: simulated stand-ins for the paper's four packaging prints
  (:mod:`brdfx.materials.simulated`), spectral, on DS1 geometry.
* ``merl/<name>``: in-plane RGB data of the 100 MERL materials queried from the Neural-BRDF networks
  (:mod:`brdfx.materials.merl_nbrdf`), on DS1 geometry.
* ``loew2012/<name>``: the published ABC fits of the same materials (:mod:`brdfx.materials.loew2012`), as
  parameter sets, not measurements.

A file argument is read by :func:`brdfx.measurement.readers.read_measurement` (``.meas``, instrument CSV, plain
CSV, MERL ``.binary``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from brdfx.errors import InputError

SIMULATED = ("gold", "gonio", "cn", "mag")


@dataclass(frozen=True)
class MaterialInfo:
    name: str
    kind: str  # "measurement" or "parameters"
    description: str
    source: str


def list_materials() -> list[MaterialInfo]:
    """Every built-in material with a one-line description and its source."""
    import brdfx.materials.merl_nbrdf as merl
    import brdfx.materials.loew2012 as published
    import brdfx.materials.simulated as simulated

    return simulated.catalogue() + merl.catalogue() + published.catalogue()


def load_measurement(arg: str):
    """A :class:`~brdfx.measurement.core.Measurement` for a built-in material name or a measurement file."""
    if arg in SIMULATED:
        from brdfx.materials.simulated import simulate

        return simulate(arg)
    if arg.startswith("merl/"):
        from brdfx.materials.merl_nbrdf import inplane_measurement

        return inplane_measurement(arg.split("/", 1)[1])
    if arg.startswith("loew2012/"):
        raise InputError(f"{arg} is a published parameter set, not a measurement "
                         f"(use 'brdfx export {arg} --format artifact', or fit merl/{arg.split('/', 1)[1]})")
    if Path(arg).exists() or Path(arg).suffix:
        from brdfx.measurement.readers import read_measurement

        return read_measurement(arg)
    raise InputError(f"unknown material {arg!r} (see 'brdfx materials'; or give a measurement file)")


def load_parameters(arg: str):
    """Published ABC parameters for ``loew2012/<name>``."""
    if not arg.startswith("loew2012/"):
        raise InputError(f"{arg!r} is not a published parameter set (loew2012/<name>)")
    from brdfx.materials.loew2012 import loew2012_parameters

    return loew2012_parameters(arg.split("/", 1)[1])
