"""The per-material steps of a batch, each calling the library functions its ``brdfx`` command uses.

Every task takes a material's source and a staging folder, writes its files there and returns the
fields of its results row: ``eq5`` (the Eq. 5 relative RMSE in the glossy region that the step measured,
or None), ``de00`` (the mean multi-angle ΔE00 at the trade's geometries, :mod:`brdfx.model.appearance`, or
None), ``files`` (names in the folder) and ``artifact`` (the direction-signature artifact to show, or None).

* ``fit``: the default fit :func:`brdfx.fitting.objective_a.fit` (``brdfx fit``: the ABC or the hybrid,
  appearance cost; ``model`` and ``cost`` options as there), written as its artifact, plus ``fit.json``;
  Eq. 5 and ΔE00 on the fitted samples.
* ``export``: :func:`brdfx.converters.export` (``brdfx export``; the fit is cached as there); Eq. 5 of
  the artifact's fit.
* ``train``: :func:`brdfx.fitting.mlp.train_mlp` on Table 2's split (``brdfx train``), the MLP artifact; Eq. 5
  median over the test incident angles and wavelengths (:func:`brdfx.fitting.spectral.score_summary`).
* ``validate``: :func:`brdfx.artifact.validate.validate_path` (``brdfx validate``); Eq. 5 of the artifact's fit.

:func:`run_material` wraps a task for a Dask worker: BLAS and OpenMP pinned to one thread
(threadpoolctl), the steps' status lines on stderr are dropped (the batch has its own progress), a
failure becomes a failed row with its one-line error, and the folder is renamed into
place with ``record.json`` only when complete, so a killed worker leaves nothing that counts as done.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import time
import uuid
from pathlib import Path

from brdfx.artifact.document import load_artifact, write_artifact
from brdfx.artifact.runtime import Model
from brdfx.artifact.validate import validate_path
from brdfx.batch.sources import Material
from brdfx.converters import export as export_files
from brdfx.errors import BrdfxError, InputError, naming
from brdfx.fitting.objective_a import fit as fit_model
from brdfx.fitting.mlp import TrainingConfig, require_spectral, table2_split, train_mlp
from brdfx.fitting.spectral import score_summary, spectral_scores
from brdfx.materials import load as load_material
from brdfx.measurement.plan_file import get_plan
from brdfx.render.quick import resolve_artifact, sphere_radiance, tone_map, write_png

RECORD_FILE = "record.json"
THUMBNAIL_FILE = "thumbnail.png"
THUMBNAIL_SIZE = 96


def _de00(metrics: dict) -> float | None:
    appearance = metrics.get("appearance") or (metrics.get("all_samples") or {}).get("appearance")
    return appearance["delta_e00_mean"] if appearance else None


def fit(material: Material, folder: Path, options: dict) -> dict:
    plan = get_plan(options["plan"]) if options.get("plan") else None
    measurement = load_material(material.source)
    with naming(material.source if Path(material.source).exists() else None):
        result = fit_model(measurement, plan, convention=options.get("convention", "chitnis2024"),
                           spectral=bool(options.get("spectral")), model=options.get("model", "auto"),
                           cost=options.get("cost", "appearance"))
    doc = {**result.abc.to_dict(), "model": {"name": result.model, "kind": result.kind, "selection": result.selection},
           "metrics": result.metrics}
    path = result.to_artifact(folder / f"{material.stem}.brdfx", name=material.stem).path
    (folder / "fit.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return {"eq5": result.metrics.get("glossy_rrmse"), "de00": _de00(result.metrics), "files": [path.name, "fit.json"],
            "artifact": path}


def export(material: Material, folder: Path, options: dict) -> dict:
    written = export_files(material.source, options.get("formats", ["artifact"]), folder, force=True)
    art = resolve_artifact(material.source)
    return {"eq5": art.document["metrics"].get("glossy_rrmse"), "de00": _de00(art.document["metrics"]),
            "files": sorted({p.relative_to(folder).parts[0] for p in written}), "artifact": art.path}


def train(material: Material, folder: Path, options: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    config = TrainingConfig(**{k: options[k] for k in ("gamma", "gamma_unit", "epochs", "seed", "batch_size")
                               if k in options})
    m = load_material(material.source)
    with naming(material.source if Path(material.source).exists() else None):
        require_spectral(m)
        split = table2_split(m)
        trained = train_mlp(m, config, split=split)
    scores = spectral_scores(split.test, trained.predict_measurement(split.test))
    metrics = {**trained.loss_metrics(), **score_summary(scores)}
    path = write_artifact(folder / f"{material.stem}-mlp.brdfx", name=f"{material.stem}-mlp", kind="mlp",
                          onnx_bytes=trained.onnx_bytes(), signature="in-plane", model=trained.model_dict(),
                          metrics=metrics, provenance=m.provenance)
    return {"eq5": metrics["test_glossy_rrmse_median"], "de00": None, "files": [path.name], "artifact": None}


def validate(material: Material, folder: Path, options: dict) -> dict:
    report = validate_path(material.source)
    (folder / "validate.json").write_text(json.dumps(report.to_dict(), indent=1) + "\n", encoding="utf-8")
    if not report.ok:
        raise InputError(report.error if report.error.startswith(report.path) else f"{report.path}: {report.error}")
    if Path(material.source).is_file():  # a .meas measurement
        return {"eq5": None, "de00": None, "files": ["validate.json"], "artifact": None}
    art = load_artifact(material.source)
    return {"eq5": art.document["metrics"].get("glossy_rrmse"), "de00": _de00(art.document["metrics"]),
            "files": ["validate.json"],
            "artifact": art.path if art.signature == "direction" else None}


TASKS = {"fit": fit, "export": export, "train": train, "validate": validate}
"""Task name -> the per-material step."""


def thumbnail(artifact_path: Path, out: Path) -> None:
    """The quick renderer's sphere (:mod:`brdfx.render.quick`) of a direction-signature artifact, single-threaded."""
    write_png(out, tone_map(sphere_radiance(Model(load_artifact(artifact_path), threads=1), THUMBNAIL_SIZE)))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text and isinstance(exc, BrdfxError) else f"{exc.__class__.__name__}: {text[0] if text else ''}"


def run_material(task: str, material: Material, folder: str, options: dict, thumbnails: bool = True) -> dict:
    """Run ``task`` on ``material`` into ``folder`` (final path); the results row (never raises for bad input).

    A folder that already holds a complete record (a retry after its worker died, or a duplicate) is not
    redone: its record is returned.
    """
    from threadpoolctl import threadpool_limits

    final = Path(folder)
    row = {"material": material.source, "name": material.stem, "task": task, "key": final.name,
           "status": "failed", "error": None, "eq5": None, "de00": None, "seconds": None, "output": str(final), "files": [],
           "thumbnail": None, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    done = read_record(final)
    if done is not None:
        return done
    staging = final.parent / f".{final.name}.{uuid.uuid4().hex[:8]}.tmp"
    start = time.perf_counter()
    try:
        staging.mkdir(parents=True)
        with threadpool_limits(limits=1), contextlib.redirect_stderr(io.StringIO()):  # the steps' status lines
            out = TASKS[task](material, staging, options)
            if thumbnails and out.get("artifact") is not None:
                thumbnail(out["artifact"], staging / THUMBNAIL_FILE)
                row["thumbnail"] = THUMBNAIL_FILE
        row.update(status="done", eq5=out["eq5"], de00=out["de00"], files=out["files"])
    except Exception as exc:  # per-material isolation: a bad file is a failed row, the batch carries on
        row["error"] = _one_line(exc)
    row["seconds"] = round(time.perf_counter() - start, 4)
    try:
        if row["status"] == "done":
            (staging / RECORD_FILE).write_text(json.dumps(row, indent=1) + "\n", encoding="utf-8")
            try:
                staging.rename(final)
            except OSError:  # another attempt finished first: keep its folder
                done = read_record(final)
                if done is None:
                    raise
                return done
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return row


def run_group(task: str, materials: list[Material], folders: list[str], options: dict,
              thumbnails: bool = True) -> list[dict]:
    """:func:`run_material` for several materials in turn (one Dask task, one scheduler round trip)."""
    return [run_material(task, m, f, options, thumbnails) for m, f in zip(materials, folders)]


def read_record(folder: Path) -> dict | None:
    """The record of a completed material folder, or None."""
    try:
        return json.loads((folder / RECORD_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
