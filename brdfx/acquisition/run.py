"""A measurement run: execute a sampling plan on an instrument and produce a Measurement.

The run takes a dark reading (lamp shutter closed), a reference-white reading (the Munsell N9 tile at
45°/0°, the geometry of the paper's GCMS white), then one reading per plan pair (theta_i, theta_r) on the
sample, all at one integration time. Each reading is resampled to the measurement's wavelength bands
(:class:`brdfx.acquisition.instrument.BandResampler`) and appended to the journal (:mod:`brdfx.acquisition.journal`) before the
next one starts. At the end Eq. 13 (:func:`brdfx.acquisition.instrument.brdf_from_counts`) turns the band counts into
the BRDF, the raw band counts are kept in ``Measurement.raw``, and the provenance records the
instrument as the device reported it, the plan, the sample, the operator and the start and end times.

A run stopped by a disconnect, timeout or Ctrl-C leaves its journal; ``resume=True`` checks that the
same device (serial number, description, noise model of a simulated one), plan, settings, sample and
operator are in use and continues with the first reading not on disk, so the result equals an
uninterrupted run's. An existing output file is never replaced unless ``overwrite=True`` (or the run
is a resumed one, whose journal is the output's own), and a bad output path is refused before the
first reading.
"""

from __future__ import annotations

import json

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from brdfx.timestamps import utc_now
from brdfx.errors import BrdfxError, InputError, RunInterrupted
from brdfx.acquisition.instrument import EQ13, N9_REFLECTANCE, BandResampler, Instrument, brdf_from_counts
from brdfx.acquisition.journal import Journal, JournalState, journal_path, read_journal
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.model.plans import Plan
from brdfx import __version__

WHITE_GEOMETRY_DEG = (45.0, 0.0)


@dataclass
class RunResult:
    measurement: Measurement
    readings_taken: int  # in this session (a resumed run took fewer)
    seconds: float



def _header(instrument: Instrument, plan: Plan, device: str, grid: np.ndarray, sample_id: str | None,
            operator: str | None) -> dict:
    return {
        "device": device,
        "serial_number": instrument.serial_number,
        "plan": plan.name,
        "pairs": plan.pairs().tolist(),
        "wavelengths_nm": grid.tolist(),
        "pixel_wavelengths_nm": np.asarray(instrument.spectrometer.wavelengths_nm).tolist(),
        "integration_time_us": int(instrument.spectrometer.integration_time_us),
        "sample_id": sample_id,
        "operator": operator,
        "simulated": instrument.simulated,
        "noise_seed": instrument.noise_seed,
        "instrument": instrument.provenance(),
        "started": utc_now(),
    }


def check_output(output: Path, *, resume: bool, overwrite: bool) -> None:
    """Refuse, before the first reading, an output the run cannot write or must not replace."""
    folder = output.parent
    if not folder.exists():
        raise InputError(f"{output}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise InputError(f"{output}: {folder} is not a folder")
    if output.is_dir():
        raise InputError(f"{output}: is a folder; give the measurement a file name, e.g. {output / 'gold.meas'}")
    if output.exists() and not (resume or overwrite):
        raise InputError(f"{output}: exists (an earlier measurement?); choose another output or pass "
                         f"--overwrite to replace it")


def _check_resumable(state: JournalState, fresh: dict, path: Path) -> None:
    old = state.header
    for key, what in (("serial_number", "device serial"), ("plan", "plan"), ("pairs", "plan pairs"),
                      ("wavelengths_nm", "wavelength grid"), ("integration_time_us", "integration time"),
                      ("pixel_wavelengths_nm", "spectrometer calibration")):
        if old.get(key) != fresh[key]:
            shown = "" if key in ("pairs", "wavelengths_nm", "pixel_wavelengths_nm") else \
                f" ({old.get(key)} in the journal, {fresh[key]} now)"
            raise InputError(f"{path}: cannot resume with a different {what}{shown}")
    for key, what in (("sample_id", "sample id"), ("operator", "operator")):
        if fresh[key] is not None and old.get(key) != fresh[key]:
            raise InputError(f"{path}: cannot resume with a different {what} ({old.get(key)} in the journal, "
                             f"{fresh[key]} now)")
    before, now = old.get("instrument", {}), json.loads(json.dumps(fresh["instrument"]))
    if before.get("noise_model") != now.get("noise_model"):
        raise InputError(f"{path}: cannot resume with a different noise model ('{before.get('noise_model')}' in "
                         f"the journal, '{now.get('noise_model')}' now: give the same --seed)")
    changed = sorted(key for key in before.keys() | now.keys() if before.get(key) != now.get(key))
    if changed:
        raise InputError(f"{path}: cannot resume: the instrument describes itself differently now "
                         f"({', '.join(changed)})")


def _read(instrument: Instrument, journal: Journal, resampler: BandResampler, record: dict) -> dict:
    counts = instrument.spectrometer.read_counts()
    record = {**record, "time": utc_now(), "pixels": counts.tolist(), "bands": resampler(counts).tolist()}
    if counts.max() >= getattr(instrument.spectrometer, "full_scale", np.inf):
        record["saturated"] = True
    journal.append(record)
    return record


def run_acquisition(instrument: Instrument, plan: Plan, output: str | Path, *, device: str,
                    sample_id: str | None = None, operator: str | None = None, resume: bool = False,
                    overwrite: bool = False, wavelengths_nm: np.ndarray = DEFAULT_WAVELENGTHS_NM,
                    progress: Callable[[int, int], None] | None = None) -> RunResult:
    """Execute ``plan`` on ``instrument`` and save the Measurement atomically to ``output``.

    ``sample_id`` and ``operator`` of a resumed run come from the journal (given, they must match);
    an existing ``output`` is replaced only with ``overwrite`` or ``resume``. ``progress(done, total)`` is
    called once before the first reading of this session and after each reading.
    """
    output = Path(output)
    check_output(output, resume=resume, overwrite=overwrite)
    path = journal_path(output)
    grid = np.asarray(wavelengths_nm, dtype=np.float64)
    resampler = BandResampler(instrument.spectrometer.wavelengths_nm, grid)
    fresh = _header(instrument, plan, device, grid, sample_id, operator)
    if resume:
        state = read_journal(path)
        _check_resumable(state, fresh, path)
        journal = Journal(path)
    else:
        if path.exists() and not read_journal(path).complete:
            raise InputError(f"{path}: an interrupted run's journal is here; continue it with --resume "
                             f"or delete it to start again")
        journal = Journal(path, fresh)
        state = JournalState(header={"type": "header", **fresh})
    total = len(plan) + 2
    done = (state.dark is not None) + (state.white is not None) + len(state.samples)
    start = time.perf_counter()
    taken = 0
    report = progress or (lambda done, total: None)
    try:
        report(done, total)
        if state.dark is None:
            instrument.goniometer.select("dark")
            state.dark = _read(instrument, journal, resampler, {"type": "dark"})
            taken += 1
            report(done + taken, total)
        if state.white is None:
            instrument.goniometer.move_to(*WHITE_GEOMETRY_DEG)
            instrument.goniometer.select("white")
            state.white = _read(instrument, journal, resampler, {"type": "white", "theta_i": WHITE_GEOMETRY_DEG[0],
                                                                  "theta_r": WHITE_GEOMETRY_DEG[1]})
            taken += 1
            report(done + taken, total)
        if len(state.samples) < len(plan):
            instrument.goniometer.select("sample")
        for index in range(len(state.samples), len(plan)):
            ti, tr = (float(x) for x in plan.pairs()[index])
            instrument.goniometer.move_to(ti, tr)
            state.samples.append(_read(instrument, journal, resampler,
                                       {"type": "sample", "index": index, "theta_i": ti, "theta_r": tr}))
            taken += 1
            report(done + taken, total)
        if not state.complete:
            state.finished = utc_now()
            journal.append({"type": "end", "time": state.finished})
    except KeyboardInterrupt:
        done = (state.dark is not None) + (state.white is not None) + len(state.samples)
        raise RunInterrupted(f"interrupted after {done} of {total} readings; journal {path} kept "
                             f"(continue with --resume)", done, total) from None
    except BrdfxError as exc:
        done = (state.dark is not None) + (state.white is not None) + len(state.samples)
        raise RunInterrupted(f"{exc} after {done} of {total} readings; journal {path} kept "
                             f"(continue with --resume)", done, total, cause=exc) from None
    finally:
        journal.close()
    measurement = measurement_from_journal(state, name=state.header["sample_id"] or output.stem,
                                           finished=state.finished or utc_now())
    measurement.save(output)
    return RunResult(measurement, taken, time.perf_counter() - start)


def measurement_from_journal(state: JournalState, *, name: str, finished: str) -> Measurement:
    """Eq. 13 over a complete journal's band counts, with the raw counts and the run's provenance."""
    h = state.header
    dark = np.array(state.dark["bands"])
    white = np.array(state.white["bands"])
    sample = np.array([r["bands"] for r in state.samples])
    f = brdf_from_counts(sample, dark, white, N9_REFLECTANCE)
    grid = np.array(h["wavelengths_nm"])
    sample_desc = {"id": h["sample_id"] or name}
    if h["simulated"]:
        sample_desc["description"] = (f"simulated material measured by a virtual instrument "
                                      f"({h['device']}), not a real sample")
    provenance = {
        "source": "acquired",
        "simulated": bool(h["simulated"]),
        "sample": sample_desc,
        "instrument": h["instrument"],
        "plan": h["plan"],
        "started": h["started"],
        "finished": finished,
        "processing": [
            f"dark reading (shutter closed) and Munsell N9 white at {WHITE_GEOMETRY_DEG[0]:g}/"
            f"{WHITE_GEOMETRY_DEG[1]:g}, then {len(sample)} sample readings at "
            f"{h['integration_time_us']} µs",
            f"detector pixels averaged into {len(grid)} bands {grid[0]:g}-{grid[-1]:g} nm",
            EQ13,
        ],
        "software": {"name": "brdfx", "version": __version__},
    }
    if h["operator"]:
        provenance["operator"] = h["operator"]
    saturated = [r for r in [state.dark, state.white, *state.samples] if r.get("saturated")]
    if saturated:
        provenance["notes"] = (f"{len(saturated)} readings reached the detector's full scale (saturated); "
                               f"repeat with a shorter integration time")
    reference_white = {
        "name": "Munsell N9" + (" (simulated)" if h["simulated"] else ""),
        "reflectance": N9_REFLECTANCE,
        "theta_i_deg": [state.white["theta_i"]],
        "theta_r_deg": [state.white["theta_r"]],
        "values": [(white - dark).tolist()],
        "equation": EQ13,
    }
    raw = {
        "units": "counts",
        "description": "band means of the detector counts (dark not subtracted), one row per plan pair",
        "integration_time_us": h["integration_time_us"],
        "serial_number": h["serial_number"],
        "dark": dark.tolist(),
        "white": white.tolist(),
        "sample": sample.tolist(),
    }
    pairs = np.array(h["pairs"], dtype=np.float64).reshape(-1, 2)
    return Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=f, wavelengths_nm=grid, name=name,
                       provenance=provenance, reference_white=reference_white, raw=raw)
