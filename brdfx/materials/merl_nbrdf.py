"""MERL materials through the Neural-BRDF networks (Sztrajman et al. 2021), queried in-plane (Section 3.2).

The 33 MB MERL ``.binary`` tables are not shipped; the networks fitted to them (``data/
merl_nbrdf_weights.npz``, source and licence in ``data/SOURCES.md``) reproduce each material's measured
reflectance closely and stand in for them. A network maps the Rusinkiewicz half/difference vectors
x = [h (rotated to phi_h = 0), d] to RGB in MERL's scale (1/sr):

    y = exp(relu(relu(x W1 + b1) W2 + b2) W3 + b3) - 1

In-plane queries follow Section 3.2: the incident and reflected directions lie in one plane (azimuths 0°
and 180°), at the signed angles of :mod:`brdfx.model.geometry`, over DS1's pairs (-60..60°).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import numpy as np

from brdfx.errors import InputError
from brdfx.model.geometry import half_diff_vectors
from brdfx.materials.info import MaterialInfo
from brdfx import __version__
from brdfx.model.geometry import inplane_directions
from brdfx.measurement.core import Measurement
from brdfx.measurement.plan_file import get_plan

CITATION = ("Sztrajman, Rainer, Ritschel, Weyrich, 'Neural BRDF Representation and Importance Sampling', "
            "CGF 40(6) 2021 (github.com/asztr/Neural-BRDF, MIT), fitted to the MERL BRDF database "
            "(Matusik et al. 2003, CC-BY-SA-4.0)")


@lru_cache(maxsize=1)
def _weights() -> dict[str, np.ndarray]:
    with resources.files("brdfx").joinpath("data/merl_nbrdf_weights.npz").open("rb") as fh:
        z = np.load(fh)
        return {k: z[k] for k in z.files}


def material_names() -> list[str]:
    return [str(n) for n in _weights()["materials"]]


def nbrdf_evaluate(name: str, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """RGB BRDF [N, 3] (1/sr, MERL scale) of MERL material ``name`` at directions l, v [N, 3]; 0 below the horizon."""
    w = _weights()
    if f"{name}/W1" not in w:
        raise InputError(f"no MERL material named {name!r} (see 'brdfx materials')")
    hr, d = half_diff_vectors(l, v)
    x = np.concatenate([hr, d], axis=-1)
    a = np.maximum(x @ w[f"{name}/W1"] + w[f"{name}/b1"], 0.0)
    a = np.maximum(a @ w[f"{name}/W2"] + w[f"{name}/b2"], 0.0)
    y = np.exp(a @ w[f"{name}/W3"] + w[f"{name}/b3"]) - 1.0
    above = (np.asarray(l)[..., 2] > 0) & (np.asarray(v)[..., 2] > 0)
    return np.where(above[..., None], np.maximum(y, 0.0), 0.0)


def inplane_measurement(name: str, plan: str = "DS1"):
    """The in-plane RGB 'measurement' of MERL material ``name`` on a plan's pairs (Section 3.2)."""

    p = get_plan(plan)
    l, v = inplane_directions(p.theta_i, p.theta_r)
    values = nbrdf_evaluate(name, l, v)
    return Measurement(
        theta_i=p.theta_i, theta_r=p.theta_r, values=values, name=f"merl/{name}",
        provenance={"source": "reference", "sample": {"id": f"merl/{name}", "description": f"MERL {name}"},
                    "instrument": {"name": "Neural-BRDF network fitted to the MERL measurement"},
                    "plan": p.name, "citation": CITATION,
                    "software": {"name": "brdfx", "version": __version__}})


def catalogue():
    return [MaterialInfo(f"merl/{n}", "measurement", f"MERL {n}, in-plane RGB from its Neural-BRDF network",
                         CITATION) for n in material_names()]
