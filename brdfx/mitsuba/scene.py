"""Mitsuba scenes for a brdfx material, rendered to a tone-mapped PNG/JPEG and a linear EXR.

* ``preview``: the material on a sphere resting on a grey checkerboard plane, under Mitsuba's
  ``sunsky`` emitter (Hosek-Wilkie sky and sun, made in code; nothing is read from disk), seen by a
  perspective camera, path traced (``path``, 6 bounces).
* ``sphere``: a unit sphere seen orthographically under a uniform white environment (``constant``,
  radiance 1): every pixel shows the directional albedo a(wo) = int f (n.wi) dwi at its n.wo, so the
  image is an exact check of evaluation plus sampling against a numpy integral.

Exposure: the preview is exposed so that a white Lambertian under the same sky (its radiance E/pi,
rendered once per variant) maps to :data:`WHITE_LEVEL`; the sphere scene has exposure 1. Tone mapping
is the ACES filmic fit of Narkowicz (2015) per channel, then IEC 61966-2-1 sRGB encoding. The EXR
holds the linear radiance before exposure.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np
from PIL import Image

from brdfx.artifact.document import Artifact
from brdfx.errors import InputError
from brdfx.fileio import atomic_write_bytes
from brdfx.materials import SIMULATED
from brdfx.mitsuba.plugin import set_variant
from brdfx.mitsuba.bsdf import check_variant, open_artifact
from brdfx.pipeline import material_artifact, names_an_artifact

SCENES = ("preview", "sphere")
IMAGE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}
WHITE_LEVEL = 0.9
"""Exposed radiance of a white Lambertian in the preview (before the filmic curve)."""
SUN_DIRECTION = (-0.6, 0.55, 0.6)
"""Toward the sun (world, y up): behind the camera on its left, 33° above the horizon."""
PREVIEW_DEPTH = 6
WAVEFRONT_LANES = 1 << 21


def bsdf_dict(artifact_path: str | os.PathLike, backend: str | None = None) -> dict:
    """The ``brdfx`` BSDF of an artifact folder as a ``mi.load_dict`` entry."""
    d = {"type": "brdfx", "filename": str(artifact_path)}
    if backend:
        d["backend"] = backend
    return d


def sphere_scene(bsdf: dict, size: int, *, film: dict | None = None) -> dict:
    """An orthographic view of a unit sphere under a uniform environment of radiance 1 (see module doc)."""
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "sensor": {"type": "orthographic",
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": film or {"type": "hdrfilm", "width": size, "height": size, "pixel_format": "rgb",
                                    "rfilter": {"type": "box"}}},
        "emitter": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
        "shape": {"type": "sphere", "radius": 1.0, "bsdf": bsdf},
    }


def preview_scene(bsdf: dict, size: int) -> dict:
    """A sphere on a checkerboard plane under a sun and sky, perspective camera (see module doc)."""
    T = mi.ScalarTransform4f
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": PREVIEW_DEPTH},
        "sensor": {"type": "perspective", "fov": 30.0,
                   "to_world": T().look_at(origin=[0.0, 2.6, 6.4], target=[0.0, 1.25, 0.0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": size, "height": size, "pixel_format": "rgb",
                            "rfilter": {"type": "gaussian"}}},
        "sky": sunsky(),
        "object": {"type": "sphere", "center": [0.0, 1.0, 0.0], "radius": 1.0, "bsdf": bsdf},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(1000.0),
                  "bsdf": {"type": "diffuse", "reflectance": {
                      "type": "checkerboard", "color0": 0.18, "color1": 0.42,
                      "to_uv": T().scale([1000.0, 1000.0, 1.0])}}},
    }


def sunsky() -> dict:
    """Mitsuba's sun and sky (its +z up turned to the scene's +y), sun toward :data:`SUN_DIRECTION`."""
    return {"type": "sunsky", "turbidity": 3.0, "sun_direction": list(SUN_DIRECTION),
            "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90)}


def white_level_radiance() -> float:
    """Mean radiance of a white Lambertian floor under :func:`sunsky` (E/pi), for the exposure."""
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "direct"},
        "sensor": {"type": "perspective", "fov": 5.0,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 3, 0.01], target=[0, 0, 0], up=[0, 0, -1]),
                   "film": {"type": "hdrfilm", "width": 8, "height": 8, "pixel_format": "rgb"}},
        "sky": sunsky(),
        "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(10.0),
                  "bsdf": {"type": "diffuse", "reflectance": 1.0}},
    })
    image = np.asarray(mi.render(scene, spp=256), dtype=np.float64)
    return float(image.mean())


def render_scene(scene: dict, spp: int, seed: int = 0) -> np.ndarray:
    """Linear radiance [H, W, C] of a scene dict (float64).

    In wavefront mode (symbolic loops off, as the onnx backend needs) every path's state is held in
    memory, so the samples are taken in passes of at most :data:`WAVEFRONT_LANES` paths and averaged.
    """
    loaded = mi.load_dict(scene, parallel=False)  # on this thread, where an onnx BSDF sets wavefront mode
    film = loaded.sensors()[0].film().crop_size()
    per_pass = spp
    if not dr.flag(dr.JitFlag.SymbolicLoops):
        per_pass = max(1, min(spp, WAVEFRONT_LANES // int(film[0] * film[1])))
    total, done = 0.0, 0
    while done < spp:
        n = min(per_pass, spp - done)
        total = total + n * np.asarray(mi.render(loaded, spp=n, seed=seed + done), dtype=np.float64)
        done += n
    return total / spp


def filmic(x: np.ndarray) -> np.ndarray:
    """ACES filmic approximation (Narkowicz 2015), [0, inf) -> [0, 1]."""
    x = np.maximum(x, 0.0)
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """8-bit IEC 61966-2-1 sRGB of values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)


def check_image_path(path: str | os.PathLike) -> Path:
    """``path`` if its suffix names a format brdfx writes (PNG, JPEG); a one-line error otherwise."""
    path = Path(path)
    if path.suffix.lower() not in IMAGE_FORMATS:
        raise InputError(f"{path}: write .png or .jpg (the linear image goes to {path.with_suffix('.exr').name})")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{path}: the folder {folder} does not exist")
    return path


def encode_image(pixels: np.ndarray, fmt: str) -> bytes:
    """PNG or JPEG bytes of 8-bit RGB pixels [H, W, 3] (Pillow)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels), "RGB").save(buf, format=fmt, **({"quality": 92} if fmt == "JPEG" else {}))
    return buf.getvalue()


def exr_bytes(linear: np.ndarray) -> bytes:
    """A float32 RGB OpenEXR of ``linear`` [H, W, 3] (mi.Bitmap)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "image.exr"
        mi.Bitmap(np.ascontiguousarray(linear[..., :3], dtype=np.float32)).write(str(path))
        return path.read_bytes()


def write_outputs(linear: np.ndarray, out_path: str | os.PathLike, scale: float) -> list[Path]:
    """The image at ``out_path`` (linear x ``scale``, filmic, sRGB) and the linear EXR beside it; returns both."""
    path = check_image_path(out_path)
    pixels = encode_srgb(filmic(linear[..., :3] * scale))
    exr = exr_bytes(linear)
    return [atomic_write_bytes(path, encode_image(pixels, IMAGE_FORMATS[path.suffix.lower()])),
            atomic_write_bytes(path.with_suffix(".exr"), exr)]


def source_artifact(source: str, spectral: bool | None = None) -> Artifact:
    """The artifact of ``source``: an artifact folder as it is, or the (cached) ABC fit of a material name or
    measurement file, per band when ``spectral`` and the data are spectral (None: for the simulated prints)."""
    if names_an_artifact(source):
        return open_artifact(source)[0]
    if spectral or (spectral is None and source in SIMULATED):
        try:
            return material_artifact(source, spectral=True)
        except InputError:  # RGB data only: a spectral variant upsamples the RGB fit
            pass
    return material_artifact(source)


def pick_variant(spectral: bool, variant: str | None = None) -> str:
    """``variant``, else llvm_ad_spectral / llvm_ad_rgb (scalar_* where Dr.Jit has no LLVM backend)."""
    if variant:
        return variant
    jit = "llvm_ad" if dr.has_backend(dr.JitBackend.LLVM) else "scalar"
    return f"{jit}_{'spectral' if spectral else 'rgb'}"


def exposure(scene: str) -> float:
    """The exposure of ``scene``'s linear image (see module doc)."""
    return WHITE_LEVEL / white_level_radiance() if scene == "preview" else 1.0


def build_scene(scene: str, bsdf: dict, size: int) -> dict:
    """The scene dict named ``scene`` (one of :data:`SCENES`) around ``bsdf``."""
    return preview_scene(bsdf, size) if scene == "preview" else sphere_scene(bsdf, size)


def check_options(spp: int, size: int, scene: str = "preview") -> None:
    """One-line errors for options out of range."""
    if scene not in SCENES:
        raise InputError(f"--scene {scene}: choose {' or '.join(SCENES)}")
    if not 1 <= spp <= 65536:
        raise InputError(f"--spp {spp}: choose 1..65536 samples per pixel")
    if not 16 <= size <= 4096:
        raise InputError(f"--size {size}: choose 16..4096 pixels")


def render(source: str, out_path: str | os.PathLike, *, spp: int = 64, size: int = 256, variant: str | None = None,
           scene: str = "preview", backend: str | None = None) -> list[Path]:
    """Render ``source`` (material name, measurement file or artifact folder) in a Mitsuba scene; returns the
    image and EXR written. The variant defaults to spectral for spectral artifacts."""
    check_options(spp, size, scene)
    check_image_path(out_path)
    spectral = None if variant is None else "spectral" in variant
    artifact = source_artifact(source, spectral)
    chosen = pick_variant(artifact.wavelength_range_nm is not None, variant)
    check_variant(artifact, open_artifact(artifact.path, backend)[1], chosen)  # refused before Mitsuba starts
    set_variant(chosen)
    linear = render_scene(build_scene(scene, bsdf_dict(artifact.path, backend), size), spp)
    return write_outputs(linear, out_path, exposure(scene))
