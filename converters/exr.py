"""Spectral OpenEXR tables of a spectral model (the layout of Fichet, Pacanowski, Wilkie, JCGT 2021).

Two float32 tables, each with one reflective channel ``T.<lambda>nm`` per wavelength (comma decimal,
e.g. ``T.550,000000nm``), an ``R, G, B`` preview (linear sRGB of the spectrum by Eq. 2, CIE A,
:func:`brdfx.model.colour.spectral_to_linear_srgb`, as a cached matrix) and ``spectralLayoutVersion = "1.0"``. Values are
the BRDF in 1/sr (not a reflectance), evaluated in one batch through onnxruntime
(:func:`brdfx.artifact.runtime.load`).

* ``<stem>_inplane.exr``: x = theta_r, y = theta_i, both -60..60 deg at 1 deg (121 x 121; the range the
  instruments measure), signed in-plane angles of :mod:`brdfx.model.geometry` (mirror at theta_r = theta_i).
  Any spectral model (spectral ABC or MLP).
* ``<stem>_isotropic.exr``: x = theta_d (0..89 deg, linear, 1 deg), y = theta_h on MERL's mapping
  theta_h = 90 deg (j / 90)^2, j = 0..89, which puts most rows near the specular peak; Rusinkiewicz
  half/difference angles with phi_h = 0 and phi_d = 90 deg. A renderer looks up (theta_h, theta_d) and
  ignores phi_d: for the ABC model the lobe S and Fresnel F depend on theta_h and theta_d only, and phi_d
  enters only through G and 1/((n.l)(n.v)); phi_d = 90 deg is MERL's symmetric slice (n.l = n.v). A
  phi_d axis would multiply the table (90 x 90 x 180 x 31 floats, 180 MB) for what is a small
  correction, so it is left out. Needs a model with the direction signature (the spectral ABC).

The header records each axis (name, start, step, count, units, mapping), the angle convention, the units,
the artifact id and the provenance (JSON).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from brdfx.cache import srgb_matrix
from brdfx.model.geometry import directions_from_half_diff
from brdfx.errors import InputError
from brdfx.artifact.runtime import Model
from brdfx.converters import Written

log = logging.getLogger(__name__)

REQUIRES: tuple[str, ...] = ("artifact",)
LAYOUT_VERSION = "1.0"
INPLANE_RANGE_DEG = 60.0
ISO_COUNT = 90
PHI_D_DEG = 90.0
"""The isotropic table's difference azimuth: MERL's symmetric slice (n.l = n.v)."""
ANGLE_CONVENTION = ("signed in-plane polar angles in degrees; shading frame n = +z, "
                    "l = (-sin theta_i, 0, cos theta_i), v = (sin theta_r, 0, cos theta_r); mirror theta_r = theta_i")


def channel_name(wavelength_nm: float) -> str:
    """``T.550,000000nm``: a reflective spectral channel of the Fichet et al. layout."""
    return "T." + f"{wavelength_nm:.6f}".replace(".", ",") + "nm"


def inplane_axes() -> np.ndarray:
    return np.arange(-INPLANE_RANGE_DEG, INPLANE_RANGE_DEG + 0.5, 1.0)


def isotropic_axes() -> tuple[np.ndarray, np.ndarray]:
    """(theta_h on MERL's square-root mapping, theta_d linear), degrees."""
    j = np.arange(ISO_COUNT, dtype=np.float64)
    return 90.0 * (j / ISO_COUNT) ** 2, j * (90.0 / ISO_COUNT)


def bake_inplane(model, wavelengths_nm: np.ndarray) -> np.ndarray:
    """f [121 (theta_i), 121 (theta_r), L] through onnxruntime, one batch."""
    a = inplane_axes()
    ti, tr = np.meshgrid(a, a, indexing="ij")
    n, L = ti.size, len(wavelengths_nm)
    f = model.evaluate_inplane(np.repeat(ti.reshape(-1), L), np.repeat(tr.reshape(-1), L),
                               np.tile(wavelengths_nm, n))
    return f.reshape(len(a), len(a), L)


def bake_isotropic(model, wavelengths_nm: np.ndarray) -> np.ndarray:
    """f [90 (theta_h), 90 (theta_d), L] at phi_d = 90 deg through onnxruntime, one batch."""
    th, td = isotropic_axes()
    TH, TD = np.meshgrid(th, td, indexing="ij")
    wi, wo = directions_from_half_diff(np.radians(TH.reshape(-1)), np.radians(TD.reshape(-1)), np.radians(PHI_D_DEG))
    n, L = wi.shape[0], len(wavelengths_nm)
    f = model.evaluate_directions(np.repeat(wi, L, axis=0), np.repeat(wo, L, axis=0), np.tile(wavelengths_nm, n))
    return f.reshape(len(th), len(td), L)


def _axis_attributes(prefix: str, name: str, start: float, step: float | None, count: int, mapping: str) -> dict:
    d = {f"brdfx.{prefix}Axis": name, f"brdfx.{prefix}AxisStart": float(start), f"brdfx.{prefix}AxisCount": int(count),
         f"brdfx.{prefix}AxisUnits": "deg", f"brdfx.{prefix}AxisMapping": mapping}
    if step is not None:
        d[f"brdfx.{prefix}AxisStep"] = float(step)
    return d


def write_table(path: Path, table: np.ndarray, wavelengths_nm: np.ndarray, attributes: dict) -> None:
    """Write ``table`` [H, W, L] as T.* channels plus an R, G, B preview, float32, with header ``attributes``."""
    import OpenImageIO as oiio


    h, w, L = table.shape
    rgb = (table.reshape(-1, L) @ srgb_matrix(wavelengths_nm)).reshape(h, w, 3)
    pixels = np.ascontiguousarray(np.concatenate([rgb, table], axis=2), dtype=np.float32)
    spec = oiio.ImageSpec(w, h, 3 + L, oiio.FLOAT)
    spec.channelnames = ("R", "G", "B", *(channel_name(x) for x in wavelengths_nm))
    spec.attribute("compression", "zip")
    spec.attribute("spectralLayoutVersion", LAYOUT_VERSION)
    for key, value in attributes.items():
        spec.attribute(key, value)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec) or not out.write_image(pixels) or not out.close():
        raise InputError(f"{path}: cannot write the EXR ({oiio.geterror() or (out.geterror() if out else '')})")


def _common_attributes(artifact, table: str) -> dict:
    return {"brdfx.table": table, "brdfx.units": "1/sr", "brdfx.spectrumType": "reflective (T channels; BRDF in 1/sr)",
            "brdfx.rgbPreview": "linear sRGB (IEC 61966-2-1) of the spectrum by Eq. 2, CIE 1931 2 deg, illuminant A",
            "brdfx.angleConvention": ANGLE_CONVENTION, "brdfx.artifactId": artifact.id,
            "brdfx.artifactKind": artifact.kind, "brdfx.provenance": json.dumps(artifact.provenance, sort_keys=True)}


def write(job, staging: Path, refs: Mapping[str, str]) -> Written:
    """Write the in-plane table and (direction-signature models) the isotropic table into ``staging``;
    publishes ``exr_inplane`` and ``exr_isotropic``."""
    job.require_spectral()
    artifact = job.spectral
    model = Model(artifact)
    wl = artifact.band_wavelengths_nm
    a = inplane_axes()
    name = f"{job.stem}_inplane.exr"
    attrs = _common_attributes(artifact, "inplane")
    attrs.update(_axis_attributes("x", "theta_r", a[0], 1.0, len(a), "linear"))
    attrs.update(_axis_attributes("y", "theta_i", a[0], 1.0, len(a), "linear"))
    write_table(staging / name, bake_inplane(model, wl), wl, attrs)
    published = {"exr_inplane": name}
    if artifact.signature != "direction":
        log.warning("%s has the in-plane signature; no isotropic table", artifact.name)
        return Written(list(published.values()), published)
    name = f"{job.stem}_isotropic.exr"
    attrs = _common_attributes(artifact, "isotropic")
    attrs.update(_axis_attributes("x", "theta_d", 0.0, 90.0 / ISO_COUNT, ISO_COUNT, "linear"))
    attrs.update(_axis_attributes("y", "theta_h", 0.0, None, ISO_COUNT, "merl: theta_h = 90 deg (j/90)^2"))
    attrs["brdfx.phiD"] = PHI_D_DEG
    write_table(staging / name, bake_isotropic(model, wl), wl, attrs)
    published["exr_isotropic"] = name
    return Written(list(published.values()), published)
