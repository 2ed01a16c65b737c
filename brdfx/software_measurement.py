"""Software measurements: an artifact evaluated on a sampling plan, written like an instrument's file.

Objective B's aim is "the production of measurements": :func:`software_measurement` evaluates any
artifact (through :func:`brdfx.artifact.runtime.load`, i.e. onnxruntime on its graph) at a plan's in-plane pairs
and, for spectral models, at each wavelength, and returns a :class:`~brdfx.measurement.core.Measurement`
with provenance ``source: "software-measurement"`` naming the artifact's id. It then flows through
the rest of brdfx like a measured one.

Wavelengths: a spectral ABC is evaluated at its own bands; an MLP at 400-700 nm in 10 nm steps (the
instrument's grid; only the steps inside its trained range) unless others are asked for. Any wavelength
outside the model's trained range (``wavelength_range_nm`` in the artifact) is refused, never
extrapolated (the runtime enforces this);
an MLP is also not evaluated beyond the largest |theta| among the incident angles it was trained on.

Files (:func:`write_software_measurement`, chosen by the extension):

* ``.csv`` — the goniospectrophotometer CSV that :func:`brdfx.measurement.readers.read_gcms_csv` reads: ``#``
  metadata lines (``source``, ``artifact``, ``plan``, ...), the header ``sample,theta_i,theta_r,400,...``,
  one row of radiance factors beta = pi f per pair, and one Munsell N9 row per pair with
  beta_N9 = 0.79 (a Lambertian of that reflectance), so that the reader's Eq. 13,
  f = 0.79/pi * beta/beta_N9, returns f. RGB models are written in the plain CSV layout
  (``theta_i,theta_r,r,g,b``) instead, as the instrument layout is spectral.
* ``.meas`` — brdfx's measurement document, which also keeps the provenance exactly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from brdfx.timestamps import utc_now
from brdfx.errors import InputError
from brdfx.fileio import atomic_write_text
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement, spectral_channel_names
from brdfx.model.plans import Plan
from brdfx.measurement.plan_file import get_plan
from brdfx import __version__
from brdfx.artifact.format import RGB_KINDS
from brdfx.artifact.runtime import load
from brdfx.measurement.readers import GCMS_STEP_NM, GCMS_WAVELENGTH_RANGE_NM, REFERENCE_WHITE_ID, REFERENCE_WHITE_REFLECTANCE


def _spectral_grid(artifact, wavelengths_nm: np.ndarray | None) -> np.ndarray | None:
    if artifact.kind in RGB_KINDS:
        if wavelengths_nm is not None:
            raise InputError(f"{artifact.path}: an RGB {artifact.kind} artifact has no wavelengths to evaluate")
        return None
    if wavelengths_nm is not None:
        return np.asarray(wavelengths_nm, dtype=np.float64).reshape(-1)
    if artifact.kind == "spectral-abc":
        return np.asarray(artifact.abc_parameters().wavelengths_nm, dtype=np.float64)
    lo, hi = artifact.document["model"]["wavelength_range_nm"]
    grid = DEFAULT_WAVELENGTHS_NM[(DEFAULT_WAVELENGTHS_NM >= lo - 1e-9) & (DEFAULT_WAVELENGTHS_NM <= hi + 1e-9)]
    if grid.size == 0:
        raise InputError(f"{artifact.path}: no 10 nm band of 400-700 nm lies in the model's {lo:g}-{hi:g} nm; "
                         f"give --wavelengths")
    return grid.copy()


def _check_trained_angles(artifact, plan: Plan) -> None:
    """An MLP is not extrapolated in angle: |theta_i|, |theta_r| <= the largest |theta_i| it was
    trained or tested on (the split recorded in the artifact)."""
    from brdfx.artifact.runtime import trained_angle_limit

    limit = trained_angle_limit(artifact)
    if limit is None:
        return
    worst = float(max(np.abs(plan.theta_i).max(), np.abs(plan.theta_r).max()))
    if worst > limit + 1e-9:
        raise InputError(f"{artifact.path}: plan {plan.name} reaches {worst:g}°, beyond the ±{limit:g}° the MLP "
                         f"was trained on (no extrapolation in angle)")


def software_measurement(artifact_path: str | os.PathLike, plan: str | Plan = "DS1", *,
                         wavelengths_nm: np.ndarray | None = None) -> Measurement:
    """The artifact's BRDF on ``plan``'s pairs (and wavelengths) as a Measurement (see the module doc)."""

    model = load(artifact_path)
    art = model.artifact
    plan = get_plan(plan) if isinstance(plan, str) else plan
    waves = _spectral_grid(art, wavelengths_nm)
    ti, tr = plan.theta_i, plan.theta_r
    if art.kind == "mlp":
        _check_trained_angles(art, plan)
    if waves is None:
        values = model.evaluate_inplane(ti, tr)
    else:
        c = len(waves)
        values = model.evaluate_inplane(np.repeat(ti, c), np.repeat(tr, c), np.tile(waves, len(ti)))
        values = values.reshape(len(ti), c)
    values = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise InputError(f"{art.path}: the model gives non-finite values on plan {plan.name}")
    if np.any(values < 0):
        raise InputError(f"{art.path}: the model gives negative BRDF values on plan {plan.name}")
    source = art.provenance
    band = "" if waves is None else f" at {len(waves)} wavelengths {waves[0]:g}-{waves[-1]:g} nm"
    provenance = {
        "source": "software-measurement",
        "simulated": True,
        "sample": {"id": art.name, "description": f"software measurement by the {art.kind} artifact {art.id}"},
        "plan": plan.name,
        "created": utc_now(),
        "processing": [f"artifact {art.id} ({art.kind}, {art.name!r}) evaluated with onnxruntime on plan "
                       f"{plan.name} ({len(plan)} pairs){band}"],
        "notes": f"artifact id {art.id}; the artifact's data source: {source.get('source', 'unknown')}"
                 + (f" ({source['sample']['id']})" if isinstance(source.get("sample"), dict)
                    and "id" in source["sample"] else ""),
        "software": {"name": "brdfx", "version": __version__},
    }
    return Measurement(theta_i=ti, theta_r=tr, values=values, wavelengths_nm=waves,
                       name=art.name, provenance=provenance)


def _float(x: float) -> str:
    return repr(float(x))


def gcms_csv_text(measurement: Measurement) -> str:
    """The goniospectrophotometer CSV of a spectral measurement (radiance factors and N9 rows)."""
    waves = measurement.wavelengths_nm
    lo, hi = GCMS_WAVELENGTH_RANGE_NM
    if (waves is None or waves[0] > lo or waves[-1] < hi or len(waves) < 2
            or not np.allclose(np.diff(waves), GCMS_STEP_NM)):
        raise InputError(f"measurement {measurement.name!r}: the goniospectrophotometer CSV needs {lo:g}-{hi:g} nm "
                         f"at {GCMS_STEP_NM:g} nm steps (write .meas or choose --layout plain)")
    sample = measurement.name.replace(",", " ").strip() or "sample"
    if sample.upper() == REFERENCE_WHITE_ID:
        sample = f"{sample}-sample"
    prov = measurement.provenance
    meta = {"source": prov.get("source", ""), "description": prov.get("sample", {}).get("description", ""),
            "plan": prov.get("plan", ""), "date": prov.get("created", ""), "notes": prov.get("notes", ""),
            "reference_reflectance": f"{REFERENCE_WHITE_REFLECTANCE:g}"}
    lines = [f"# {k}: {v}" for k, v in meta.items() if v]
    lines.append(",".join(["sample", "theta_i", "theta_r", *(f"{w:g}" for w in waves)]))
    white = ",".join(_float(REFERENCE_WHITE_REFLECTANCE) for _ in waves)
    beta = np.pi * measurement.values
    for a, b, row in zip(measurement.theta_i, measurement.theta_r, beta):
        lines.append(f"{sample},{a:g},{b:g}," + ",".join(_float(v) for v in row))
    for a, b in zip(measurement.theta_i, measurement.theta_r):
        lines.append(f"{REFERENCE_WHITE_ID},{a:g},{b:g},{white}")
    return "\n".join(lines) + "\n"


def plain_csv_text(measurement: Measurement) -> str:
    """The plain CSV of :func:`brdfx.measurement.readers.read_plain_csv`: BRDF values in 1/sr."""
    columns = ["r", "g", "b"] if not measurement.is_spectral else list(spectral_channel_names(measurement.wavelengths_nm))
    lines = [f"# sample: {measurement.name}", f"# source: {measurement.provenance.get('source', '')}",
             f"# notes: {measurement.provenance.get('notes', '')}", ",".join(["theta_i", "theta_r", *columns])]
    for a, b, row in zip(measurement.theta_i, measurement.theta_r, measurement.values):
        lines.append(f"{a:g},{b:g}," + ",".join(_float(v) for v in row))
    return "\n".join(lines) + "\n"


LAYOUTS = ("gcms", "plain")


def write_software_measurement(measurement: Measurement, path: str | os.PathLike, layout: str = "gcms") -> Path:
    """Write ``.meas`` (document) or ``.csv`` (``layout`` gcms, or plain; RGB is always plain)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".meas":
        return measurement.save(path)
    if suffix != ".csv":
        raise InputError(f"{path}: write a .csv (instrument layout) or a .meas document")
    if layout not in LAYOUTS:
        raise InputError(f"unknown CSV layout {layout!r} (known: {', '.join(LAYOUTS)})")
    if layout == "gcms" and measurement.is_spectral:
        return atomic_write_text(path, gcms_csv_text(measurement))
    return atomic_write_text(path, plain_csv_text(measurement))
