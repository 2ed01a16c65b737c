"""``brdfx render --compare``: the paper's side-by-side renders, each panel labelled with its Eq. 5 error and
its multi-angle colour (swatches measured vs fit at 45° illumination, aspecular -15..75°, with the mean ΔE00).

* A material with data (``gold``, a measurement file, ...): its DS1-DS4 fits (Figs. 12 and 17).
* ``merl/<name>``: the reference (the material's Neural-BRDF network, :mod:`brdfx.mitsuba.nbrdf`) beside
  the DS1 fit and Löw et al.'s published fit ``loew2012/<name>`` (Fig. 5).

Every fit is evaluated on all of the material's samples (glossy Eq. 5 relative RMSE, as
:func:`brdfx.fitting.abc.fit_metrics` and the ablation study report it; a hybrid with its g,
:func:`model_metrics`). Panels share one scene, variant (spectral for spectral materials), spp and
exposure; the figure is one PNG (matplotlib, Agg).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import mitsuba as mi
import numpy as np

from brdfx.artifact.document import Artifact
from brdfx.artifact.format import HYBRID_KINDS
from brdfx.errors import InputError
from brdfx.fileio import atomic_write_bytes
from brdfx.fitting.abc import fit_metrics, prediction_metrics
from brdfx.fitting.hybrid import predict_measurement
from brdfx.materials import load as load_measurement
from brdfx.measurement.core import Measurement
from brdfx.model.hybrid import HybridParameters
from brdfx.model.hybrid import evaluate_inplane as hybrid_inplane
from brdfx.mitsuba.plugin import set_variant
from brdfx.mitsuba.scene import bsdf_dict, build_scene, check_options, encode_srgb, exposure, filmic, pick_variant, \
    render_scene
from brdfx.pipeline import material_artifact

PLANS = ("DS1", "DS2", "DS3", "DS4")


def model_metrics(artifact: Artifact, data: Measurement) -> dict:
    """The Eq. 4/5 metrics of the model an artifact renders (a hybrid's with its g, not its ABC part alone) on
    ``data``'s samples."""
    if artifact.kind not in HYBRID_KINDS:
        return fit_metrics(artifact.abc_parameters(), data)
    params = HybridParameters.from_dict(artifact.document["model"]["parameters"])
    pred = predict_measurement(params, data) if params.is_spectral else hybrid_inplane(params, data.theta_i,
                                                                                       data.theta_r)
    return prediction_metrics(pred, data)


def panels(material: str) -> tuple[list[tuple[str, dict, dict | None]], bool]:
    """([(label, bsdf dict, metrics on all samples or None)], spectral) for ``material``."""
    measurement = load_measurement(material)
    spectral = measurement.is_spectral
    data = measurement if spectral else measurement.to_rgb()

    def fitted(label: str, artifact) -> tuple[str, dict, dict | None]:
        return label, bsdf_dict(artifact.path), model_metrics(artifact, data)

    if material.startswith("merl/"):
        name = material.split("/", 1)[1]
        out = [("reference (Neural-BRDF)", {"type": "brdfx", "merl": name}, None),
               fitted("DS1 fit", material_artifact(material, plan="DS1")),
               fitted("Löw et al. 2012", material_artifact(f"loew2012/{name}"))]
        return out, False
    return [fitted(f"{p} fit", material_artifact(material, spectral=spectral, plan=p)) for p in PLANS], spectral


def figure(images: list[np.ndarray], labels: list[str], metrics: list[dict | None], title: str) -> bytes:
    """PNG bytes of the panels in one row with their labels, Eq. 5 errors and ΔE00, and under each fit its
    multi-angle swatches (measured above, fit below; :func:`brdfx.studies.figures.swatch_panel`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from brdfx.studies.figures import swatch_panel

    colour = [m.get("appearance") if m else None for m in metrics]
    rows = 2 if any(colour) else 1
    fig, axes = plt.subplots(rows, len(images), figsize=(2.8 * len(images), 3.2 + 1.3 * (rows - 1)),
                             facecolor="white", squeeze=False, gridspec_kw={"height_ratios": [3, 1][:rows]})
    for k, (image, label, m) in enumerate(zip(images, labels, metrics)):
        ax = axes[0, k]
        ax.imshow(image)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(label, fontsize=9)
        text = "reference data" if m is None else f"Eq. 5 glossy rel. RMSE {m['glossy_rrmse']:.3f}"
        if colour[k]:
            text += f"\nmulti-angle ΔE00 {colour[k]['delta_e00_mean']:.2f}"
        ax.set_xlabel(text, fontsize=8)
        if rows == 2:
            if colour[k]:
                swatch_panel(axes[1, k], colour[k], labels=("data", "fit"), compact=True)
            else:
                axes[1, k].axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def compare(material: str, out_path: str | os.PathLike, *, spp: int = 64, size: int = 256,
            variant: str | None = None, scene: str = "preview") -> Path:
    """Render ``material``'s comparison figure (see module doc) to ``out_path`` (PNG)."""
    check_options(spp, size, scene)
    path = Path(out_path)
    if path.suffix.lower() != ".png":
        raise InputError(f"{path}: --compare writes a .png figure")
    if not (path.parent if str(path.parent) else Path(".")).is_dir():
        raise InputError(f"{path}: the folder {path.parent} does not exist")
    entries, spectral = panels(material)
    set_variant(pick_variant(spectral, variant))
    scale = exposure(scene)
    images = [encode_srgb(filmic(render_scene(build_scene(scene, bsdf, size), spp)[..., :3] * scale))
              for _, bsdf, _ in entries]
    what = "Fig. 5: reference, DS1 fit, published fit" if material.startswith("merl/") else "Figs. 12/17: DS1-DS4 fits"
    return atomic_write_bytes(path, figure(images, [e[0] for e in entries], [e[2] for e in entries],
                                           f"{material} — {what} ({mi.variant()}, {spp} spp)"))
