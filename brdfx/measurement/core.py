"""In-plane BRDF measurements: the object every importer, simulator and instrument produces.

A :class:`Measurement` holds N in-plane samples (signed angles theta_i, theta_r in degrees, the
convention of :mod:`brdfx.model.geometry`) with values [N, C] in 1/sr, where the C channels are either
wavelengths (spectral; 400-700 nm at 10 nm by default) or linear sRGB ``R, G, B``. It carries an
optional reference-white record (the Munsell N9 of Eq. 13), the raw readings an instrument took, and
structured provenance. On disk it is one JSON document (``.meas``) validated by
``schemas/measurement.schema.json``; floats are written with Python's shortest round-trip repr, so
load(save(m)) == m exactly.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from brdfx.cache import eq2_matrices
from brdfx.errors import BrdfxError, InputError
from brdfx.fileio import atomic_write_text, read_text
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.documents import check_schema, check_schema_version
from brdfx.jsonio import parse_json

SCHEMA_VERSION = "1.0.0"
DEFAULT_WAVELENGTHS_NM = np.arange(400.0, 701.0, 10.0)
RGB_CHANNELS = ("R", "G", "B")
MAX_WAVELENGTH_NM = 100_000.0
"""The longest wavelength a measurement may have (``schemas/common.schema.json``'s wavelength_nm)."""


def spectral_channel_names(wavelengths_nm: np.ndarray) -> tuple[str, ...]:
    """Channel labels ``400nm``, ``410nm``, ... for a wavelength grid."""
    return tuple(f"{w:g}nm" for w in wavelengths_nm)


@dataclass(frozen=True)
class Measurement:
    """In-plane samples of a BRDF (1/sr) with their wavelengths or RGB channels and provenance."""

    theta_i: np.ndarray
    theta_r: np.ndarray
    values: np.ndarray
    wavelengths_nm: np.ndarray | None = None
    name: str = "measurement"
    provenance: dict = field(default_factory=dict)
    reference_white: dict | None = None
    raw: dict | None = None
    units: str = "1/sr"

    def __post_init__(self) -> None:
        ti = np.asarray(self.theta_i, dtype=np.float64).reshape(-1)
        tr = np.asarray(self.theta_r, dtype=np.float64).reshape(-1)
        vals = np.asarray(self.values, dtype=np.float64)
        if vals.ndim == 1:
            vals = vals[:, None]
        object.__setattr__(self, "theta_i", ti)
        object.__setattr__(self, "theta_r", tr)
        object.__setattr__(self, "values", vals)
        if self.wavelengths_nm is not None:
            object.__setattr__(self, "wavelengths_nm", np.asarray(self.wavelengths_nm, dtype=np.float64).reshape(-1))
        self._check()

    def _check(self) -> None:
        where = f"measurement {self.name!r}"
        n = len(self.theta_i)
        if n == 0:
            raise InputError(f"{where}: no samples")
        if len(self.theta_r) != n or self.values.shape[0] != n:
            raise InputError(f"{where}: theta_i, theta_r and values have different lengths")
        if self.values.shape[1] != len(self.channels):
            raise InputError(
                f"{where}: {self.values.shape[1]} value columns but {len(self.channels)} channels")
        for label, arr in (("theta_i", self.theta_i), ("theta_r", self.theta_r), ("values", self.values)):
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{where}: {label} contains NaN or infinite values")
        if np.any(np.abs(self.theta_i) > 90) or np.any(np.abs(self.theta_r) > 90):
            raise InputError(f"{where}: angles beyond ±90° (signed in-plane angles in degrees expected)")
        if np.any(self.values < 0):
            row = int(np.argwhere(self.values < 0)[0, 0])
            raise InputError(f"{where}: negative BRDF value at theta_i={self.theta_i[row]:g}, theta_r={self.theta_r[row]:g}")
        pairs = np.stack([self.theta_i, self.theta_r], axis=1)
        uniq, counts = np.unique(pairs, axis=0, return_counts=True)
        if np.any(counts > 1):
            ti, tr = uniq[np.argmax(counts > 1)]
            raise InputError(f"{where}: duplicate sample at theta_i={ti:g}, theta_r={tr:g}")
        if self.wavelengths_nm is not None:
            w = self.wavelengths_nm
            if not np.all((w > 0) & (w <= MAX_WAVELENGTH_NM)) or np.any(np.diff(w) <= 0):
                raise InputError(f"{where}: wavelengths must be in (0, {MAX_WAVELENGTH_NM:g}] nm and strictly increasing")

    # -- views -----------------------------------------------------------------------------------
    @property
    def is_spectral(self) -> bool:
        return self.wavelengths_nm is not None

    @property
    def channels(self) -> tuple[str, ...]:
        return spectral_channel_names(self.wavelengths_nm) if self.is_spectral else RGB_CHANNELS

    @property
    def incident_angles(self) -> np.ndarray:
        return np.unique(self.theta_i)

    def __len__(self) -> int:
        return len(self.theta_i)

    def __repr__(self) -> str:
        bands = (f"{len(self.channels)} bands {self.wavelengths_nm[0]:g}-{self.wavelengths_nm[-1]:g} nm"
                 if self.is_spectral else "RGB")
        return f"Measurement({self.name!r}, {len(self)} samples, {bands}, {self.units})"

    def subset(self, mask: np.ndarray) -> "Measurement":
        """The samples where ``mask`` is true (raw readings are not carried into a subset)."""
        mask = np.asarray(mask, dtype=bool)
        if not mask.any():
            raise InputError(f"measurement {self.name!r}: the selection keeps no samples")
        return replace(self, theta_i=self.theta_i[mask], theta_r=self.theta_r[mask],
                       values=self.values[mask], raw=None)

    def to_rgb(self, illuminant: str = "A") -> "Measurement":
        """Linear sRGB BRDF via Eq. 2 (see :mod:`brdfx.model.colour`); an RGB measurement is returned as is."""
        if not self.is_spectral:
            return self

        rgb = spectral_to_linear_srgb(self.values, self.wavelengths_nm, illuminant,
                                      matrices=eq2_matrices(self.wavelengths_nm, illuminant))
        prov = dict(self.provenance)
        prov["colour"] = {"method": "Eq. 2, CIE 1931 2°, XYZ -> linear sRGB (Bradford)", "illuminant": illuminant}
        return replace(self, values=np.maximum(rgb, 0.0), wavelengths_nm=None, provenance=prov, raw=None)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Measurement):
            return NotImplemented
        return self.to_document() == other.to_document()

    # -- documents -------------------------------------------------------------------------------
    def to_document(self) -> dict:
        doc = {
            "schema_version": SCHEMA_VERSION,
            "kind": "measurement",
            "name": self.name,
            "units": self.units,
            "angle_convention": "signed-inplane-deg",
            "channels": list(self.channels),
            "wavelengths_nm": None if self.wavelengths_nm is None else self.wavelengths_nm.tolist(),
            "theta_i_deg": self.theta_i.tolist(),
            "theta_r_deg": self.theta_r.tolist(),
            "values": self.values.tolist(),
            "reference_white": self.reference_white,
            "provenance": self.provenance,
        }
        if self.raw is not None:
            doc["raw"] = self.raw
        return doc

    @classmethod
    def from_document(cls, doc: dict, source: str = "document") -> "Measurement":
        if not isinstance(doc, dict) or doc.get("kind") != "measurement":
            raise InputError(f"{source}: not a brdfx measurement document")

        if "schema_version" in doc:
            check_schema_version(doc["schema_version"], SCHEMA_VERSION, source, what="measurement ")
        check_schema(_structure_view(doc), "measurement", source)
        arrays = {}
        for key in ("theta_i_deg", "theta_r_deg", "values"):
            try:
                arrays[key] = np.array(doc[key], dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(f"{source}: {key} must be a rectangular array of numbers") from None
        if arrays["values"].ndim != 2:
            raise InputError(f"{source}: values must be a [samples][channels] array")
        try:
            return cls(
                theta_i=arrays["theta_i_deg"], theta_r=arrays["theta_r_deg"], values=arrays["values"],
                wavelengths_nm=doc["wavelengths_nm"], name=doc["name"], provenance=doc["provenance"],
                reference_white=doc.get("reference_white"), raw=doc.get("raw"), units=doc["units"],
            )
        except BrdfxError as exc:
            raise InputError(f"{source}: {exc}") from None

    def checked(self, source: str) -> "Measurement":
        """This measurement, if its ``.meas`` document passes the measurement schema (so what a reader accepts
        brdfx's own reader reads back); a one-line InputError naming ``source`` otherwise."""
        check_schema(_structure_view(self.to_document()), "measurement", source)
        return self

    def save(self, path: str | os.PathLike) -> Path:
        """Write the ``.meas`` JSON document atomically."""
        return atomic_write_text(path, json.dumps(self.to_document(), separators=(",", ":")) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Measurement":
        return cls.from_document(parse_json(read_text(path, "the measurement"), str(path)), str(path))


def _structure_view(doc: dict) -> dict:
    """``doc`` with its per-sample arrays cut to one row for the JSON Schema check.

    jsonschema walks every number (seconds for 909 x 31 values); the schema checks the document's
    structure and types on the first row, and numpy checks every value (finite, non-negative, angle
    range, rectangular) when the Measurement is built.
    """
    view = dict(doc)
    for key in ("theta_i_deg", "theta_r_deg", "values"):
        if isinstance(view.get(key), list):
            view[key] = view[key][:1]
    white = view.get("reference_white")
    if isinstance(white, dict):
        white = dict(white)
        for key in ("theta_i_deg", "theta_r_deg", "values"):
            if isinstance(white.get(key), list):
                white[key] = white[key][:1]
        view["reference_white"] = white
    if isinstance(view.get("raw"), dict):
        view["raw"] = {}
    return view

