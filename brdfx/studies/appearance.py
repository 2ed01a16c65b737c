"""The appearance study: how fits of a MERL material look, rendered and in multi-angle colour, against the
material's full 3D reference (its Neural-BRDF network, :func:`brdfx.materials.merl_nbrdf.nbrdf_evaluate`).

The in-plane metrics (Eq. 4/5) score a fit on the samples it could be fitted to; this study asks what a viewer
or a colour instrument would see over every direction. It follows DESIGN.md's conventions:

* **Exact photographs** ("Exact photographs as references"): a unit sphere seen orthographically along -z, S x S
  pixels, under one directional light of irradiance E = 1 at a time. Per pixel, with normal n and a shading
  frame built from n (any tangent: the models are isotropic), the radiance is f(wi, wo) (n . wi)+ E, so each
  image is exact, with no Monte Carlo noise, and tests the look (highlight shape and colour). :data:`LIGHTS`:
  near the camera, 45° to the side and grazing (80° from the view axis).
* **Image metrics** per light against the reference image, over the sphere's pixels: HDR-FLIP (Andersson et
  al., Eurographics 2021; NVIDIA's ``flip-evaluator`` >= 1.7, whose automatic exposures accept the black
  background) on the linear radiance at its default 67 pixels per degree, and the log-radiance RMSE
  sqrt(mean((ln(eps + L_fit) - ln(eps + L_ref))^2)) over pixels and channels, with eps = :data:`LOG_FLOOR` x
  the reference image's mean radiance, so black (unlit) pixels do not dominate. A fit's score is the mean over
  the three lights.
* **Multi-angle colour** (ASTM E2194 / E2539, DIN 6175-2; :mod:`brdfx.model.appearance`): CIELAB of the
  reflectance factor pi f at illumination 45°, aspecular angles -15°..75°, and the mean CIEDE2000 of each fit
  against the reference over those geometries.

The study is generic in what it compares: a fit is any callable ``(l [N, 3], v [N, 3]) -> f [N, 3]`` (1/sr,
linear sRGB, shading frame n = +z), an :data:`Evaluator`. :func:`default_fits` is the one place that knows
ABC parameters: the DS1-DS4 fits and Löw et al.'s published fit (``loew2012``); :func:`appearance_study`
takes further fits per material (``extra_fits``). :func:`write_appearance` writes ``appearance.md``/``.csv``
(one row per material and fit, and per-fit medians with "closer than loew2012" counts), ``appearance.json``
(every number, per light) and ``appearance-<name>.png`` per material, all at once (:func:`brdfx.fileio.write_into`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from brdfx.errors import InputError
from brdfx.fileio import write_into
from brdfx.model.appearance import (ASPECULAR_DEG, display_srgb, multi_angle_comparison, multi_angle_geometries,
                                    rgb_lab)
from brdfx.model.geometry import inplane_directions
from brdfx.pipeline import material_stem
from brdfx.render.quick import _frames, tone_map
from brdfx.studies.ablation import PUBLISHED, _pyplot, rows_to_csv, rows_to_markdown

Evaluator = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A BRDF: unit light and view directions l, v [N, 3] in the shading frame (n = +z) -> f [N, 3], 1/sr."""

DEFAULT_SIZE = 128
PLANS = ("DS1", "DS2", "DS3", "DS4")
PAPER_FIT = "DS1-paper"
"""The label of the paper's Eq. 4 ABC fit of DS1."""
REFERENCE = "reference"
LIGHTS: dict[str, tuple[float, float, float]] = {
    "near": (0.15, 0.15, 1.0),                                   # beside the camera
    "side-45": (np.sin(np.radians(45.0)), 0.0, np.cos(np.radians(45.0))),
    "grazing-80": (np.sin(np.radians(80.0)), 0.0, np.cos(np.radians(80.0))),
}
"""World directions toward the lights (normalised when used); the camera looks along -z."""
IRRADIANCE = 1.0
LOG_FLOOR = 1e-3
"""eps of the log-radiance RMSE, relative to the reference image's mean radiance over the sphere."""
FLIP_VARIANT = "HDR-FLIP (flip-evaluator, linear radiance, default 67 pixels per degree)"
TABLE_COLUMNS = ("material", "fit", "flip_mean", "log_rmse_mean", "delta_e00_mean")
SUMMARY_COLUMNS = ("fit", "median_flip", "median_log_rmse", "median_delta_e00", f"flip_closer_than_{PUBLISHED}",
                   f"log_rmse_closer_than_{PUBLISHED}", f"delta_e00_closer_than_{PUBLISHED}")
FILES = ("appearance.csv", "appearance.md", "appearance.json")


# -- the scene: a sphere's pixels under the lights ------------------------------------------------------

@dataclass(frozen=True)
class Scene:
    """The sphere's pixels and, in each pixel's shading frame, the directions toward each light and the camera."""

    mask: np.ndarray                # [S, S] bool: the pixels on the sphere
    wi: np.ndarray                  # [K, P, 3] toward light k
    wo: np.ndarray                  # [P, 3] toward the camera
    lights: dict[str, np.ndarray]   # light name -> unit world direction toward it


def scene(size: int = DEFAULT_SIZE, lights: Mapping[str, tuple[float, float, float]] = LIGHTS) -> Scene:
    """The unit sphere seen orthographically along -z at ``size`` x ``size`` pixels, under ``lights``."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)
    mask = x * x + y * y < 1.0
    n = np.stack([x[mask], y[mask], np.sqrt(1.0 - x[mask] ** 2 - y[mask] ** 2)], axis=1)
    frame = np.stack([*_frames(n), n], axis=1)           # rows: the local x, y, z axes in world coordinates
    d = np.array(list(lights.values()), dtype=np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return Scene(mask, np.einsum("pij,kj->kpi", frame, d), frame @ np.array([0.0, 0.0, 1.0]), dict(zip(lights, d)))


def render(evaluate: Evaluator, sc: Scene) -> np.ndarray:
    """Linear radiance [K, S, S, 3] of the sphere under each light (0 off the sphere): f(wi, wo) (n . wi)+ E,
    all pixels of all lights in one call of ``evaluate``."""
    k, p = sc.wi.shape[:2]
    f = np.asarray(evaluate(sc.wi.reshape(-1, 3), np.tile(sc.wo, (k, 1))), dtype=np.float64).reshape(k, p, 3)
    images = np.zeros((k, *sc.mask.shape, 3))
    images[:, sc.mask] = f * np.maximum(sc.wi[..., 2:3], 0.0) * IRRADIANCE
    return images


# -- metrics ------------------------------------------------------------------------------------------

def log_floor(reference: np.ndarray, mask: np.ndarray) -> float:
    """eps of :func:`log_rmse`: :data:`LOG_FLOOR` x the mean radiance of ``reference`` [S, S, 3] over ``mask``."""
    return LOG_FLOOR * float(reference[mask].mean())


def log_rmse(test: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Log-radiance RMSE of images [S, S, 3] over the pixels of ``mask`` and the channels (eps: :func:`log_floor`)."""
    eps = log_floor(reference, mask)
    return float(np.sqrt(np.mean((np.log(eps + test[mask]) - np.log(eps + reference[mask])) ** 2)))


def flip_error(test: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Mean HDR-FLIP error over the pixels of ``mask`` between linear-radiance images [S, S, 3] (0 = identical)."""
    if not np.any(reference > 0):
        raise ValueError("HDR-FLIP needs a reference image that is not black")
    import flip_evaluator

    error, _, _ = flip_evaluator.evaluate(np.ascontiguousarray(reference, dtype=np.float32),
                                          np.ascontiguousarray(test, dtype=np.float32), "HDR",
                                          applyMagma=False, computeMeanError=False)
    return float(np.asarray(error)[..., 0][mask].mean())


def multi_angle_values(evaluate: Evaluator) -> np.ndarray:
    """f [G, 3] at the multi-angle geometries (illumination 45°, :data:`ASPECULAR_DEG`; in-plane convention)."""
    l, v = inplane_directions(*multi_angle_geometries())
    return np.asarray(evaluate(l, v), dtype=np.float64)


# -- fits and the comparison --------------------------------------------------------------------------

def check_arguments(materials: list[str], size: int = DEFAULT_SIZE) -> None:
    """One-line :class:`~brdfx.errors.InputError` unless every material is a ``merl/<name>`` (the materials with a
    full 3D reference) and ``size`` is 16..2048 pixels."""
    from brdfx.materials.merl_nbrdf import material_names

    if not materials:
        raise InputError("study appearance: name at least one MERL material (e.g. merl/gold-metallic-paint)")
    known = set(material_names())
    for m in materials:
        if not m.startswith("merl/"):
            raise InputError(f"study appearance: {m!r} is not a MERL material (merl/<name>): the study needs the "
                             f"full 3D reference, which exists for MERL only")
        if m.split("/", 1)[1] not in known:
            raise InputError(f"no MERL material named {m.split('/', 1)[1]!r} (see 'brdfx materials')")
    if not 16 <= size <= 2048:
        raise InputError(f"--size {size}: choose 16..2048 pixels")


def reference_evaluator(material: str) -> Evaluator:
    """The full 3D reference of ``merl/<name>``: its Neural-BRDF network."""
    from brdfx.materials.merl_nbrdf import nbrdf_evaluate

    name = material.split("/", 1)[1]
    return lambda l, v: nbrdf_evaluate(name, l, v)


def default_fits(material: str) -> dict[str, Evaluator]:
    """The fits of ``merl/<name>``: brdfx's default fit (:func:`brdfx.fitting.objective_a.fit`: the ABC or the
    hybrid, appearance cost) of each plan DS1-DS4 to its in-plane data, the paper's Eq. 4 ABC fit of DS1
    (``DS1-paper``), and Löw et al.'s published full-data fit (``loew2012``)."""
    from brdfx.fitting.abc import fit_abc
    from brdfx.fitting.objective_a import fit
    from brdfx.materials import load
    from brdfx.materials.loew2012 import loew2012_parameters
    from brdfx.model.abc import evaluate

    def evaluator(params) -> Evaluator:
        return lambda l, v: evaluate(params, l, v)

    measurement = load(material)
    fits: dict[str, Evaluator] = {plan: fit(measurement, plan).evaluate for plan in PLANS}
    fits[PAPER_FIT] = evaluator(fit_abc(measurement, "DS1", cost="paper").parameters)
    fits[PUBLISHED] = evaluator(loew2012_parameters(material.split("/", 1)[1]))
    return fits


@dataclass
class FitScores:
    """One fit's scores against the reference: per light, and the multi-angle colour comparison."""

    flip: dict[str, float]          # light -> mean HDR-FLIP over the sphere
    log_rmse: dict[str, float]      # light -> log-radiance RMSE
    multi_angle: dict               # brdfx.model.appearance.multi_angle_comparison

    @property
    def flip_mean(self) -> float:
        return float(np.mean(list(self.flip.values())))

    @property
    def log_rmse_mean(self) -> float:
        return float(np.mean(list(self.log_rmse.values())))

    @property
    def delta_e00_mean(self) -> float:
        return self.multi_angle["delta_e00_mean"]

    def to_dict(self) -> dict:
        return {"flip": self.flip, "flip_mean": self.flip_mean, "log_rmse": self.log_rmse,
                "log_rmse_mean": self.log_rmse_mean, "delta_e00_mean": self.delta_e00_mean,
                "multi_angle": self.multi_angle}


@dataclass
class AppearanceComparison:
    """A material's reference and fits: images [K, S, S, 3] (linear radiance; ``REFERENCE`` first) and scores."""

    material: str
    scene: Scene
    images: dict[str, np.ndarray]
    scores: dict[str, FitScores]
    log_floors: dict[str, float]    # light -> eps of the log-radiance RMSE


def compare(material: str, reference: Evaluator, fits: Mapping[str, Evaluator], *, size: int = DEFAULT_SIZE,
            lights: Mapping[str, tuple[float, float, float]] = LIGHTS,
            progress: Callable[[str], None] | None = None) -> AppearanceComparison:
    """Render ``reference`` and each of ``fits`` under every light and score each fit against the reference:
    HDR-FLIP and log-radiance RMSE per light, mean ΔE00 of the multi-angle colour (``material`` labels it)."""
    emit = progress or (lambda line: None)
    sc = scene(size, lights)
    ref = render(reference, sc)
    ref_colour = multi_angle_values(reference)
    images, scores = {REFERENCE: ref}, {}
    for label, evaluate in fits.items():
        images[label] = render(evaluate, sc)
        s = FitScores({name: flip_error(images[label][k], ref[k], sc.mask) for k, name in enumerate(sc.lights)},
                      {name: log_rmse(images[label][k], ref[k], sc.mask) for k, name in enumerate(sc.lights)},
                      multi_angle_comparison(ref_colour, multi_angle_values(evaluate), rgb_lab))
        scores[label] = s
        emit(f"{material} {label}: HDR-FLIP {s.flip_mean:.4f}, log-RMSE {s.log_rmse_mean:.3f}, "
             f"ΔE00 {s.delta_e00_mean:.2f} (mean of {len(sc.lights)} lights; {len(ASPECULAR_DEG)} geometries)")
    return AppearanceComparison(material, sc, images, scores,
                                {name: log_floor(ref[k], sc.mask) for k, name in enumerate(sc.lights)})


def appearance_study(materials: list[str], *, size: int = DEFAULT_SIZE,
                     extra_fits: Callable[[str], Mapping[str, Evaluator]] | None = None,
                     progress: Callable[[str], None] | None = None) -> list[AppearanceComparison]:
    """For each ``merl/<name>``: :func:`default_fits` (plus ``extra_fits(material)``, e.g. another model kind)
    against the Neural-BRDF reference (:func:`compare`)."""
    check_arguments(materials, size)
    emit = progress or (lambda line: None)
    out = []
    for k, material in enumerate(materials, start=1):
        fits = default_fits(material)
        fits.update(extra_fits(material) if extra_fits else {})
        out.append(compare(material, reference_evaluator(material), fits, size=size,
                           progress=lambda line, k=k: emit(f"[{k}/{len(materials)}] {line}")))
    return out


# -- tables -------------------------------------------------------------------------------------------

def table_rows(studies: list[AppearanceComparison]) -> list[dict]:
    """One row per (material, fit): the means over the lights (FLIP, log-RMSE) and over the geometries (ΔE00),
    the maximum ΔE00, and each light's FLIP and log-RMSE (``flip_<light>``, ``log_rmse_<light>``)."""
    return [{"material": st.material, "fit": label, "flip_mean": s.flip_mean, "log_rmse_mean": s.log_rmse_mean,
             "delta_e00_mean": s.delta_e00_mean, "delta_e00_max": s.multi_angle["delta_e00_max"],
             **{f"flip_{n}": v for n, v in s.flip.items()}, **{f"log_rmse_{n}": v for n, v in s.log_rmse.items()}}
            for st in studies for label, s in st.scores.items()]


def csv_columns(studies: list[AppearanceComparison]) -> tuple[str, ...]:
    """The columns of ``appearance.csv``: :data:`TABLE_COLUMNS`, the maximum ΔE00, then per light."""
    lights = studies[0].scene.lights
    return (*TABLE_COLUMNS, "delta_e00_max", *(f"flip_{n}" for n in lights), *(f"log_rmse_{n}" for n in lights))


def summary_rows(studies: list[AppearanceComparison]) -> list[dict]:
    """Per fit: the medians over materials, and for how many materials it is closer to the reference than the
    published ``loew2012`` fit (lower FLIP, log-RMSE, ΔE00)."""
    rows = table_rows(studies)
    labels = list(dict.fromkeys(r["fit"] for r in rows))
    published = {r["material"]: r for r in rows if r["fit"] == PUBLISHED}
    out = []
    for label in labels:
        mine = [r for r in rows if r["fit"] == label]
        row = {"fit": label, **{f"median_{m}": float(np.median([r[f"{m}_mean"] for r in mine]))
                                 for m in ("flip", "log_rmse", "delta_e00")}}
        for m in ("flip", "log_rmse", "delta_e00"):
            pairs = [(r, published[r["material"]]) for r in mine if r["material"] in published]
            closer = sum(r[f"{m}_mean"] < p[f"{m}_mean"] for r, p in pairs)
            row[f"{m}_closer_than_{PUBLISHED}"] = None if label == PUBLISHED or not pairs else f"{closer}/{len(pairs)}"
        out.append(row)
    return out


def markdown(studies: list[AppearanceComparison]) -> str:
    """``appearance.md``: what was compared, the table, and the per-fit summary."""
    sc = studies[0].scene
    return ("# Appearance of the fits against the full 3D reference (Neural-BRDF network)\n\n"
            f"Exact sphere images ({sc.mask.shape[0]}x{sc.mask.shape[1]}, orthographic, one directional light of "
            f"irradiance {IRRADIANCE:g} at a time: {', '.join(sc.lights)}): {FLIP_VARIANT} and log-radiance RMSE (eps = {LOG_FLOOR:g} x the reference's "
            "mean radiance), each the mean over the lights; multi-angle colour (ASTM E2194 / E2539: illumination "
            f"45°, aspecular {', '.join(f'{g:g}°' for g in ASPECULAR_DEG)}): mean CIEDE2000.\n\n"
            + rows_to_markdown(table_rows(studies), TABLE_COLUMNS)
            + f"\n## Summary over {len(studies)} materials\n\nMedians over materials; closer than {PUBLISHED}: "
              "materials where the fit's score is lower than the published fit's.\n\n"
            + rows_to_markdown(summary_rows(studies), SUMMARY_COLUMNS))


# -- figures ------------------------------------------------------------------------------------------

def _exposure(reference: np.ndarray) -> float:
    """One exposure per material: the reference's 90th-percentile lit radiance maps to 1 (0.5 after Reinhard)."""
    lit = reference.mean(axis=-1)
    lit = lit[lit > 0]
    return 1.0 / float(np.percentile(lit, 90)) if lit.size else 1.0


def figure(study: AppearanceComparison, path: str | os.PathLike) -> None:
    """``appearance-<name>.png``: rows = lights, columns = the reference then each fit (tone-mapped, titled with
    its scores), and a strip of multi-angle colour swatches (reference and each fit per geometry)."""
    plt = _pyplot()
    labels = list(study.images)
    lights = study.scene.lights
    exposure = _exposure(study.images[REFERENCE])
    cols = len(labels)
    fig = plt.figure(figsize=(2.1 * cols, 2.2 * len(lights) + 0.35 * cols + 1.6))
    grid = fig.add_gridspec(len(lights) + 1, cols, height_ratios=[2.2] * len(lights) + [0.35 * cols + 0.6])
    for j, label in enumerate(labels):
        s = study.scores.get(label)
        for k, light in enumerate(lights):
            ax = fig.add_subplot(grid[k, j])
            ax.imshow(tone_map(study.images[label][k], exposure), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(f"light: {light}", fontsize=9)
            if s is not None:
                ax.set_xlabel(f"FLIP {s.flip[light]:.3f} · log-RMSE {s.log_rmse[light]:.2f}", fontsize=7)
            if k == 0:
                ax.set_title(f"{label}\n(Neural-BRDF)\n" if s is None else
                             f"{label}\nFLIP {s.flip_mean:.3f} · log-RMSE {s.log_rmse_mean:.2f}\n"
                             f"ΔE00 {s.delta_e00_mean:.2f}", fontsize=8)
    geometries = [study.scores[label].multi_angle["geometries"] for label in labels[1:]]
    labs = np.array([[g["lab_reference"] for g in geometries[0]], *([g["lab_fit"] for g in gs] for gs in geometries)])
    ax = fig.add_subplot(grid[len(lights), :])
    swatches = display_srgb(labs, separate_axis=1)
    ax.imshow(swatches, aspect="auto", interpolation="nearest")
    ink = np.where(swatches.mean(axis=-1) > 0.6, "black", "white")
    for c, g in enumerate(geometries[0]):
        ax.text(c, 0, f"L* {g['lab_reference'][0]:.0f}", ha="center", va="center", fontsize=7, color=ink[0, c])
        for r, gs in enumerate(geometries, start=1):
            ax.text(c, r, f"ΔE {gs[c]['delta_e00']:.1f}", ha="center", va="center", fontsize=7, color=ink[r, c])
    ax.set_xticks(range(len(geometries[0])), [f"γ = {g['aspecular_deg']:g}°" for g in geometries[0]], fontsize=8)
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_title("multi-angle colour (illumination 45°, ASTM E2194 / E2539); a column brighter than white is "
                 "scaled down as a whole", fontsize=8)
    fig.suptitle(f"{study.material}: exact sphere images (orthographic, one light of irradiance 1; exposure "
                 f"{exposure:.3g}, Reinhard) vs the Neural-BRDF reference", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the output folder --------------------------------------------------------------------------------

def figure_name(material: str) -> str:
    """``appearance-<name>.png`` for ``merl/<name>``."""
    return f"appearance-{material_stem(material)}.png"


def appearance_files(materials: list[str]) -> list[str]:
    """The files :func:`write_appearance` writes for ``materials``."""
    return [*FILES, *(figure_name(m) for m in materials)]


def write_appearance(studies: list[AppearanceComparison], out_dir: str | os.PathLike, *,
                     force: bool = False) -> Path:
    """Write ``appearance.csv``, ``.md``, ``.json`` and one ``appearance-<name>.png`` per material into
    ``out_dir`` (:func:`brdfx.fileio.write_into`: existing ones only with ``force``, other files kept)."""
    rows, columns = table_rows(studies), csv_columns(studies)
    sc = studies[0].scene
    doc = {"study": "appearance", "reference": "Neural-BRDF network of the MERL material", "size": sc.mask.shape[0],
           "lights": {n: d.tolist() for n, d in sc.lights.items()},
           "irradiance": IRRADIANCE, "flip": FLIP_VARIANT, "log_floor_relative": LOG_FLOOR,
           "aspecular_deg": list(ASPECULAR_DEG),
           "materials": [{"material": st.material, "log_floors": st.log_floors,
                          "fits": {label: s.to_dict() for label, s in st.scores.items()}} for st in studies],
           "summary": summary_rows(studies)}

    def build(tmp: Path) -> None:
        (tmp / "appearance.csv").write_text(rows_to_csv(rows, columns), encoding="utf-8")
        (tmp / "appearance.md").write_text(markdown(studies), encoding="utf-8")
        (tmp / "appearance.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        for st in studies:
            figure(st, tmp / figure_name(st.material))

    write_into(out_dir, build, force=force)
    return Path(out_dir)
