"""A shaded sphere from an artifact, evaluated through onnxruntime: the quickest look at a material.

An orthographic camera looks down -z at a unit sphere. Each pixel's normal n defines a shading frame
(n = +z, any tangent: the models are isotropic), and the artifact is evaluated for the light and view
directions in that frame (direction signature: ``wi``, ``wo`` per pixel, one batch):

    L_out = sum_k f(wi_k, wo) (n . wi_k)+ E_k  +  L_env a(wo),   a(wo) = int f(wi, wo) (n . wi) dwi

with a key directional light (upper left), a rim light from behind on the right, and a uniform
environment of radiance L_env, whose contribution is the directional albedo a(wo) (a function of
n . wo only, the models being isotropic). a is tabulated at 24 view angles by multiple-importance
sampling (balance heuristic) of cosine-weighted directions and GGX half vectors at four widths, so
sharp lobes are integrated as well as diffuse ones, with the same samples at every angle (smooth in
angle), and interpolated per pixel. Spectral models are evaluated at their wavelengths and converted
to linear sRGB by Eq. 2 (CIE A, as the measurements are). The image is tone-mapped (exposure, Reinhard
x / (1 + x)), sRGB-encoded and written as PNG.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from brdfx.cache import srgb_matrix
from brdfx.errors import BrdfxError, InputError

KEY_LIGHT = (np.array([-0.55, 0.6, 0.58]), 2.5)
FILL_LIGHTS = [(np.array([0.9, -0.35, -0.25]), 0.6)]
ENVIRONMENT_RADIANCE = 0.06
ALBEDO_ANGLES = 24
ALBEDO_SAMPLES = 256  # per strategy and view angle
GGX_ALPHAS = (0.003, 0.03, 0.15, 0.5)
BACKGROUND = np.array([0.012, 0.012, 0.015])
CHUNK = 1 << 20  # rows per onnxruntime call
EXPOSURE = 2.0


def _frames(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent and bitangent [N, 3] orthonormal to unit normals n [N, 3] (Duff et al. 2017)."""
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    s = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, s


def sphere_radiance(model, size: int = 256) -> np.ndarray:
    """Linear sRGB radiance [size, size, 3] of the lit sphere (background where no sphere)."""
    if model.artifact.signature != "direction":
        raise InputError(f"{model.artifact.path}: rendering needs a model with the direction signature "
                         f"(this {model.artifact.kind} artifact takes in-plane angles)")
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)
    inside = x * x + y * y < 1.0
    n = np.stack([x[inside], y[inside], np.sqrt(1.0 - x[inside] ** 2 - y[inside] ** 2)], axis=1)
    t, s = _frames(n)
    frame = np.stack([t, s, n], axis=1)  # rows: local x, y, z axes in world coordinates
    wo = frame @ np.array([0.0, 0.0, 1.0])
    lights = [KEY_LIGHT, *FILL_LIGHTS]
    wis = [frame @ (d / np.linalg.norm(d)) for d, _ in lights]
    wi = np.concatenate(wis)
    wo_all = np.tile(wo, (len(lights), 1))
    f = _evaluate_rgb(model, wi, wo_all).reshape(len(lights), len(n), 3)
    radiance = sum(f[k] * np.maximum(wis[k][:, 2:3], 0.0) * e for k, (_, e) in enumerate(lights))
    cos_table, albedo = directional_albedo(model)
    radiance = radiance + ENVIRONMENT_RADIANCE * np.stack(
        [np.interp(n[:, 2], cos_table, albedo[:, c]) for c in range(3)], axis=1)
    image = np.broadcast_to(BACKGROUND, (size, size, 3)).copy()
    image[inside] = radiance
    return image


def _ggx_pdf(alpha: float, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """Solid-angle pdf of wi when the half vector is drawn from D_GGX(h) (n.h) and wo is reflected."""
    h = wi + wo
    h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    nh = np.clip(h[..., 2], 0.0, 1.0)
    a2 = alpha * alpha
    D = a2 / (np.pi * (nh * nh * (a2 - 1.0) + 1.0) ** 2)
    return D * nh / (4.0 * np.maximum(np.sum(wo * h, axis=-1), 1e-12))


def directional_albedo(model, n_angles: int = ALBEDO_ANGLES) -> tuple[np.ndarray, np.ndarray]:
    """(cos theta_o [K], a [K, 3]): a(wo) = int f (n.wi) dwi by balance-heuristic MIS (see module doc)."""
    rng = np.random.default_rng(12345)
    m = ALBEDO_SAMPLES
    cos_o = np.linspace(0.02, 1.0, n_angles)
    wo = np.stack([np.sqrt(1.0 - cos_o ** 2), np.zeros_like(cos_o), cos_o], axis=1)[:, None, :]  # [K, 1, 3]
    u1, u2 = rng.random(m), rng.random(m)
    phi = 2.0 * np.pi * u2
    # cosine-weighted hemisphere
    r = np.sqrt(u1)
    cos_dirs = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - u1)], axis=1)
    samples = [np.broadcast_to(cos_dirs, (n_angles, m, 3))]
    # GGX half vectors reflected about each wo
    for alpha in GGX_ALPHAS:
        tan2 = alpha * alpha * u1 / (1.0 - u1)
        ct = 1.0 / np.sqrt(1.0 + tan2)
        st = np.sqrt(1.0 - ct * ct)
        h = np.stack([st * np.cos(phi), st * np.sin(phi), ct], axis=1)[None]  # [1, m, 3]
        samples.append(2.0 * np.sum(wo * h, axis=-1, keepdims=True) * h - wo)
    wi = np.concatenate(samples, axis=1)  # [K, S m, 3]
    wo_b = np.broadcast_to(wo, wi.shape)
    pdf = np.maximum(wi[..., 2], 0.0) / np.pi + sum(_ggx_pdf(a, wi, wo_b) for a in GGX_ALPHAS)
    above = wi[..., 2] > 0
    f = _evaluate_rgb(model, wi[above], wo_b[above])
    weight = np.zeros(wi.shape[:2])
    weight[above] = wi[above][:, 2] / pdf[above]
    contrib = np.zeros(wi.shape[:2] + (3,))
    contrib[above] = f * weight[above][:, None]
    return cos_o, contrib.sum(axis=1) / m


def _evaluate_rgb(model, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """Linear sRGB f [N, 3]: RGB models directly, spectral ones per wavelength then Eq. 2 (in chunks)."""
    if "wavelength_nm" not in model.input_names:
        return np.concatenate([model.evaluate_directions(wi[k:k + CHUNK], wo[k:k + CHUNK]).astype(np.float64)
                               for k in range(0, len(wi), CHUNK)])
    wl = model.artifact.band_wavelengths_nm
    M = srgb_matrix(wl)
    step = max(1, CHUNK // len(wl))
    out = []
    for k in range(0, len(wi), step):
        a, b = wi[k:k + step], wo[k:k + step]
        spectra = model.evaluate_directions(np.repeat(a, len(wl), axis=0), np.repeat(b, len(wl), axis=0),
                                            np.tile(wl, len(a))).reshape(len(a), len(wl))
        out.append(spectra.astype(np.float64) @ M)
    return np.concatenate(out)


def tone_map(radiance: np.ndarray, exposure: float = EXPOSURE) -> np.ndarray:
    """8-bit sRGB of linear radiance: exposure, Reinhard x / (1 + x), IEC 61966-2-1 encoding."""
    x = np.maximum(radiance * exposure, 0.0)
    x = x / (1.0 + x)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.clip(np.round(srgb * 255.0), 0, 255).astype(np.uint8)


def write_png(path: str | os.PathLike, pixels: np.ndarray) -> Path:
    """Write 8-bit RGB ``pixels`` [H, W, 3] as PNG atomically (temp file beside it, then rename)."""
    import tempfile

    import OpenImageIO as oiio

    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{path}: the folder {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        h, w, c = pixels.shape
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, oiio.ImageSpec(w, h, c, oiio.UINT8)) \
                or not out.write_image(np.ascontiguousarray(pixels)) or not out.close():
            raise InputError(f"{path}: cannot write the PNG ({oiio.geterror()})")
        os.chmod(tmp, 0o644)  # mkstemp made it private
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


def render(source: str, out_path: str | os.PathLike, size: int = 256) -> Path:
    """Render ``source`` (a material name, measurement file or artifact folder) to a PNG sphere."""
    from brdfx.artifact.runtime import Model

    if not 16 <= size <= 2048:
        raise InputError(f"--size {size}: choose 16..2048 pixels")
    model = Model(resolve_artifact(source))
    return write_png(out_path, tone_map(sphere_radiance(model, size)))


def resolve_artifact(source: str):
    """An artifact folder (after every check of ``brdfx validate``), or the (cached) RGB ABC artifact of a material name or file."""
    from brdfx.pipeline import material_artifact, names_an_artifact

    if names_an_artifact(source):
        from brdfx.artifact.validate import validated_artifact

        try:
            return validated_artifact(source)
        except BrdfxError as exc:
            raise InputError(str(exc)) from None
    return material_artifact(source)
