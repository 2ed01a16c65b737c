"""A measurement run: execute a sampling plan on an instrument and produce a Measurement.

The run takes a dark reading (lamp shutter closed), a reference-white reading (the Munsell N9 tile at
45°/0°, the geometry of the paper's GCMS white), then one reading per plan pair (theta_i, theta_r) on the
sample, all at one integration time. Each reading is resampled to the measurement's wavelength bands
(:class:`brdfx.acquisition.instrument.BandResampler`) and appended to the journal (:mod:`brdfx.acquisition.journal`) before the
next one starts. At the end Eq. 13 (:func:`brdfx.acquisition.instrument.brdf_from_counts`) turns the band counts into
the BRDF, the raw band counts are kept in ``Measurement.raw``, and the provenance records the
instrument as the device reported it, the plan, the sample, the operator and the start and end times.

An adaptive plan (:class:`brdfx.acquisition.design.AdaptiveRule`) chooses each pair from the readings before it:
the run converts them to RGB (Eq. 13, then Eq. 2) and asks the rule; every decision is journaled with
its reading and recorded in the provenance (``design``), and a resumed run replays the rule over the
journaled readings and refuses to continue if it would have chosen differently.

A run stopped by a disconnect, timeout or Ctrl-C leaves its journal (a complete run removes it); ``resume=True`` checks that the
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
from typing import Protocol

import numpy as np

from brdfx.timestamps import utc_now
from brdfx.errors import BrdfxError, InputError, RunInterrupted
from brdfx.fileio import refuse_existing
from brdfx.acquisition.instrument import EQ13, N9_REFLECTANCE, BandResampler, Instrument, brdf_from_counts
from brdfx.acquisition.journal import Journal, JournalState, journal_path, read_journal
from brdfx.measurement.core import DEFAULT_WAVELENGTHS_NM, Measurement
from brdfx.model.colour import spectral_to_linear_srgb
from brdfx.model.plans import Plan
from brdfx import __version__


class AdaptivePlan(Protocol):
    """What the run needs of an adaptive plan (:class:`brdfx.acquisition.design.AdaptiveRule`)."""

    budget: int
    predicted_rrmse: float | None

    def next(self, pairs: np.ndarray, values: np.ndarray):
        """The next reading's decision (``theta_i``, ``theta_r``, ``to_dict()``) after ``pairs`` gave RGB
        ``values``, or None to stop."""

    def describe(self) -> dict:
        """The plan's identity for the journal header and the provenance."""


WHITE_GEOMETRY_DEG = (45.0, 0.0)


@dataclass
class RunResult:
    measurement: Measurement
    readings_taken: int  # in this session (a resumed run took fewer)
    seconds: float


def _is_adaptive(plan) -> bool:
    return not isinstance(plan, Plan)


def plan_label(plan: Plan | AdaptivePlan) -> str:
    """The plan's name in the journal and the provenance (``adaptive:N`` for an adaptive rule)."""
    return f"adaptive:{plan.budget}" if _is_adaptive(plan) else plan.name


def _header(instrument: Instrument, plan: Plan | AdaptivePlan, device: str, grid: np.ndarray,
            sample_id: str | None, operator: str | None) -> dict:
    design = {"design": plan.describe()} if _is_adaptive(plan) else {}
    return {
        "device": device,
        "serial_number": instrument.serial_number,
        "plan": plan_label(plan),
        "pairs": [] if _is_adaptive(plan) else plan.pairs().tolist(),
        **design,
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
    if not (resume or overwrite):
        refuse_existing([output], force=False)


def _check_resumable(state: JournalState, fresh: dict, path: Path) -> None:
    old = state.header
    if json.loads(json.dumps(fresh.get("design"))) != old.get("design"):
        raise InputError(f"{path}: cannot resume with a different adaptive design (rule, prior, budget or target)")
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


def _rgb(state: JournalState) -> tuple[np.ndarray, np.ndarray]:
    """The sample readings so far as pairs [n, 2] and Eq. 13 + Eq. 2 RGB BRDF [n, 3]."""
    pairs = np.array([[r["theta_i"], r["theta_r"]] for r in state.samples], dtype=np.float64).reshape(-1, 2)
    if not state.samples:
        return pairs, np.zeros((0, 3))
    f = brdf_from_counts(np.array([r["bands"] for r in state.samples]), np.array(state.dark["bands"]),
                         np.array(state.white["bands"]), N9_REFLECTANCE)
    return pairs, np.maximum(spectral_to_linear_srgb(f, np.array(state.header["wavelengths_nm"])), 0.0)


def _replay(rule: AdaptivePlan, state: JournalState, path: Path) -> None:
    """Run the rule over the journaled readings; refuse a journal whose pairs it would not choose."""
    pairs, rgb = _rgb(state)
    for k, rec in enumerate(state.samples):
        d = rule.next(pairs[:k], rgb[:k])
        if d is None or (d.theta_i, d.theta_r) != (rec["theta_i"], rec["theta_r"]):
            chose = "to stop" if d is None else f"theta_i={d.theta_i:g}, theta_r={d.theta_r:g}"
            raise InputError(f"{path}: cannot resume: reading {k} of the journal is at theta_i={rec['theta_i']:g}, "
                             f"theta_r={rec['theta_r']:g}, but the adaptive rule now chooses {chose}")


def _next_pair(plan: Plan | AdaptivePlan, state: JournalState) -> tuple[float, float, dict] | None:
    index = len(state.samples)
    if not _is_adaptive(plan):
        return None if index >= len(plan) else (*(float(x) for x in plan.pairs()[index]), {})
    d = plan.next(*_rgb(state))
    return None if d is None else (d.theta_i, d.theta_r, {"decision": d.to_dict()})


def run_acquisition(instrument: Instrument, plan: Plan | AdaptivePlan, output: str | Path, *, device: str,
                    sample_id: str | None = None, operator: str | None = None, resume: bool = False,
                    overwrite: bool = False, wavelengths_nm: np.ndarray = DEFAULT_WAVELENGTHS_NM,
                    progress: Callable[..., None] | None = None) -> RunResult:
    """Execute ``plan`` (fixed, or an adaptive rule) on ``instrument`` and save the Measurement atomically
    to ``output``.

    ``sample_id`` and ``operator`` of a resumed run come from the journal (given, they must match);
    an existing ``output`` is replaced only with ``overwrite`` or ``resume``. ``progress(done, total)`` is
    called once before the first reading of this session and after each reading; in an adaptive run
    with ``note=`` the current predicted glossy relative RMSE once the rule has refitted.
    """
    output = Path(output)
    check_output(output, resume=resume, overwrite=overwrite)
    path = journal_path(output)
    grid = np.asarray(wavelengths_nm, dtype=np.float64)
    resampler = BandResampler(instrument.spectrometer.wavelengths_nm, grid)
    state, journal = _open_journal(path, _header(instrument, plan, device, grid, sample_id, operator), resume)
    total = (plan.budget if _is_adaptive(plan) else len(plan)) + 2
    if _is_adaptive(plan):
        _replay(plan, state, path)
    start = time.perf_counter()
    try:
        taken = _take_readings(instrument, plan, state, journal, resampler, progress or (lambda done, total: None),
                               total)
        if not state.complete:
            _finish(state, plan, journal)
    except KeyboardInterrupt:
        raise RunInterrupted(f"interrupted after {_readings(state)} of {total} readings; journal {path} kept "
                             f"(continue with --resume)", _readings(state), total) from None
    except BrdfxError as exc:
        raise RunInterrupted(f"{exc} after {_readings(state)} of {total} readings; journal {path} kept "
                             f"(continue with --resume)", _readings(state), total, cause=exc) from None
    finally:
        journal.close()
    measurement = measurement_from_journal(state, name=state.header["sample_id"] or output.stem,
                                           finished=state.finished or utc_now())
    measurement.save(output)
    path.unlink(missing_ok=True)  # the measurement holds every reading now
    return RunResult(measurement, taken, time.perf_counter() - start)


def _open_journal(path: Path, fresh: dict, resume: bool) -> tuple[JournalState, Journal]:
    """The state so far and the journal to append to: a resumed run's (checked against ``fresh``) or a new one."""
    if resume:
        output = path.with_name(path.name[:-len(".journal")])
        if not path.exists() and output.exists():
            raise InputError(f"{output}: the run is complete (its journal was removed when it finished); "
                             f"nothing to resume")
        state = read_journal(path)
        _check_resumable(state, fresh, path)
        return state, Journal(path)
    if path.exists() and not read_journal(path).complete:
        raise InputError(f"{path}: an interrupted run's journal is here; continue it with --resume "
                         f"or delete it to start again")
    return JournalState(header={"type": "header", **fresh}), Journal(path, fresh)


def _readings(state: JournalState) -> int:
    return (state.dark is not None) + (state.white is not None) + len(state.samples)


def _take_readings(instrument: Instrument, plan: Plan | AdaptivePlan, state: JournalState, journal: Journal,
                   resampler: BandResampler, report: Callable[..., None], total: int) -> int:
    """Dark, white, then the plan's samples, each journaled before the next; returns the readings taken now."""
    done = _readings(state)
    taken = 0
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
    selected = False
    while not state.complete and (step := _next_pair(plan, state)) is not None:
        ti, tr, extra = step
        if not selected:
            instrument.goniometer.select("sample")
            selected = True
        instrument.goniometer.move_to(ti, tr)
        state.samples.append(_read(instrument, journal, resampler, {"type": "sample", "index": len(state.samples),
                                                                    "theta_i": ti, "theta_r": tr, **extra}))
        taken += 1
        if _is_adaptive(plan) and plan.predicted_rrmse is not None:
            report(done + taken, total, note=f"predicted glossy rel-RMSE {plan.predicted_rrmse:.3f}")
        else:
            report(done + taken, total)
    return taken


def _finish(state: JournalState, plan: Plan | AdaptivePlan, journal: Journal) -> None:
    """Close a completed run's journal with its end record (an adaptive run: why it stopped)."""
    state.finished = utc_now()
    state.end = {"type": "end", "time": state.finished}
    if _is_adaptive(plan):
        state.end["predicted_rrmse"] = plan.predicted_rrmse
        state.end["stopped"] = "budget" if len(state.samples) >= plan.budget else "target"
    journal.append(state.end)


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
    if "design" in h:
        end = state.end or {}
        provenance["design"] = {**h["design"], "decisions": [r["decision"] for r in state.samples],
                                "predicted_rrmse": end.get("predicted_rrmse"), "stopped": end.get("stopped")}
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
    pairs = np.array([[r["theta_i"], r["theta_r"]] for r in state.samples], dtype=np.float64).reshape(-1, 2)
    return Measurement(theta_i=pairs[:, 0], theta_r=pairs[:, 1], values=f, wavelengths_nm=grid, name=name,
                       provenance=provenance, reference_white=reference_white, raw=raw)
