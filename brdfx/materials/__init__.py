"""Built-in materials and the resolution of a material argument (a name or a file).

Sources, each in its own module:

* ``gold``, ``gonio``, ``cn``, ``mag``: simulated stand-ins for the paper's four packaging prints, and
  ``thinfilm``, ``colourtravel``, ``pearl``: simulated goniochromatic finishes
  (:mod:`brdfx.materials.simulated`), spectral, on DS1 geometry.
* ``merl/<name>``: in-plane RGB data of the 100 MERL materials queried from the Neural-BRDF networks
  (:mod:`brdfx.materials.merl_nbrdf`), on DS1 geometry.
* ``loew2012/<name>``: the published ABC fits of the same materials (:mod:`brdfx.materials.loew2012`), as
  parameter sets, not measurements.

A file argument is read by :func:`brdfx.measurement.readers.read_measurement` (``.meas``, instrument CSV, plain
CSV, MERL ``.binary``).
"""

from __future__ import annotations

from pathlib import Path

from brdfx.errors import InputError
from brdfx.materials import loew2012, merl_nbrdf, simulated
from brdfx.materials.info import MaterialInfo
from brdfx.measurement.core import Measurement
from brdfx.measurement.readers import read_measurement
from brdfx.model.abc import ABCParameters

SIMULATED = simulated.MATERIALS

__all__ = ["MaterialInfo", "SIMULATED", "list_materials", "load", "load_parameters"]


def list_materials() -> list[MaterialInfo]:
    """Every built-in material with a one-line description and its source."""
    return simulated.catalogue() + merl_nbrdf.catalogue() + loew2012.catalogue()


def load(arg: str) -> Measurement:
    """The :class:`~brdfx.measurement.core.Measurement` of a built-in material name or a measurement file.

    Examples
    --------
    >>> import brdfx
    >>> m = brdfx.materials.load("gold")
    >>> len(m), m.channels[0], m.provenance["simulated"]
    (909, '400nm', True)
    """
    if arg in SIMULATED:
        return simulated.simulate(arg)
    if arg.startswith("merl/"):
        return merl_nbrdf.inplane_measurement(arg.split("/", 1)[1])
    if arg.startswith("loew2012/"):
        raise InputError(f"{arg} is a published parameter set, not a measurement "
                         f"(use 'brdfx export {arg} --format artifact', or fit merl/{arg.split('/', 1)[1]})")
    if (Path(arg) / "artifact.json").is_file() or Path(arg).name == "artifact.json":
        folder = Path(arg) if Path(arg).is_dir() else Path(arg).parent
        raise InputError(f"{arg}: is an artifact (a fitted model), not a measurement; make a software measurement "
                         f"from it with 'brdfx measure {folder} --plan DS1 -o m.csv', or see 'brdfx info {folder}'")
    if Path(arg).exists() or Path(arg).suffix:
        return read_measurement(arg)
    raise InputError(f"unknown material {arg!r}{_did_you_mean(arg)} (see 'brdfx materials'; or give a "
                     f"measurement file)")


def _did_you_mean(arg: str) -> str:
    """``; did you mean 'merl/nylon'?`` for a near or unprefixed built-in name, else ''."""
    import difflib

    from brdfx.materials.merl_nbrdf import material_names

    names = [*SIMULATED, *(f"merl/{n}" for n in material_names())]
    by_base = {n.rsplit("/", 1)[-1]: n for n in reversed(names)}
    close = difflib.get_close_matches(arg.rsplit("/", 1)[-1], list(by_base), n=1, cutoff=0.75)
    return f"; did you mean {by_base[close[0]]!r}?" if close else ""


def load_parameters(arg: str) -> ABCParameters:
    """Published ABC parameters for ``loew2012/<name>``."""
    if not arg.startswith("loew2012/"):
        raise InputError(f"{arg!r} is not a published parameter set (loew2012/<name>)")
    return loew2012.loew2012_parameters(arg.split("/", 1)[1])
