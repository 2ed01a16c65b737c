"""USD export through Blender itself: Blender 5.0's USD importer (the ``bpy`` wheel, in its own venv
``.venv-blender`` that scripts/test.sh installs) reads the exported ``.usda``, Cycles renders its material
on a smooth sphere under a uniform white world through an orthographic camera, and the disk mean must
match the ABC model's directional albedo integrated over the same disk (Eq. 3, a brute-force half-vector
quadrature here, independent of the converter's fit) within 15 % per channel."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from brdfx.model.abc import ABCParameters, evaluate
from brdfx.converters import export
from brdfx.pipeline import material_artifact

ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "examples" / "blender" / "render_usd_sphere.py"
BLENDER_PYTHON = Path(os.environ.get("BRDFX_BLENDER_PYTHON", ROOT / ".venv-blender" / "bin" / "python"))
SIZE, SAMPLES = 96, 64
DISK = 0.97  # pixel centres within this radius lie wholly on the sphere
TOLERANCE = 0.15
MATERIALS = ["gold", "merl/blue-acrylic", "merl/chrome-steel"]  # a coloured conductor-like lobe, a dielectric
# with a near-mirror coat (B ~ 1e6), a metal


def abc_directional_albedo(params, mu: np.ndarray) -> np.ndarray:
    """a(mu) [K, 3] = int f (n.l) dl, on a dense (theta_h, phi_h) grid (dl = 4 (v.h) dh), nodes packed
    towards the mirror direction as theta_h = 90 deg t^4."""
    t = (np.arange(2000) + 0.5) / 2000
    th = 0.5 * np.pi * t ** 4
    dth = 0.5 * np.pi * 4 * t ** 3 / 2000
    ph = (np.arange(180) + 0.5) / 180 * np.pi  # half the circle; the integrand is symmetric in phi
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    h = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], axis=-1).reshape(-1, 3)
    dh = (np.sin(TH) * dth[:, None] * (2 * np.pi / 180)).reshape(-1)  # x2 for the other half circle
    out = []
    for m in mu:
        v = np.array([np.sqrt(1 - m * m), 0.0, m])
        vh = h @ v
        l = 2 * vh[:, None] * h - v
        f = evaluate(params, l, np.broadcast_to(v, l.shape))
        out.append(((f * np.maximum(l[:, 2:3], 0) * (4 * np.maximum(vh, 0))[:, None]) * dh[:, None]).sum(axis=0))
    return np.array(out)


def _disk() -> tuple[np.ndarray, np.ndarray]:
    c = (np.arange(SIZE) + 0.5) / SIZE * 2 - 1
    x, y = np.meshgrid(c, c)
    r2 = x * x + y * y
    return r2 < DISK ** 2, r2 >= 1.03 ** 2  # (outside: clear of the pixels the silhouette crosses)


@pytest.fixture(scope="module")
def blender() -> Path:
    assert BLENDER_PYTHON.is_file(), (f"{BLENDER_PYTHON}: no Blender Python (scripts/test.sh installs bpy==5.0.1 "
                                      f"into .venv-blender)")
    return BLENDER_PYTHON


@pytest.fixture(scope="module", params=MATERIALS)
def rendered(request, blender, tmp_path_factory):
    out = tmp_path_factory.mktemp("blender")
    files = export(request.param, ["usd"], out / "export", preview_scene=True)
    usda = next(p for p in files if p.suffix == ".usda")
    material = usda.stem.replace("-", "_")
    proc = subprocess.run([str(blender), str(DRIVER), str(usda), material, str(out / "sphere.exr"),
                           "--size", str(SIZE), "--samples", str(SAMPLES)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    params = material_artifact(request.param).abc_parameters()  # the export's own fit, from the cache
    return request.param, np.load(out / "sphere.npy"), report, params, usda


def test_disk_mean_matches_the_abc_albedo_integral(rendered):
    name, pixels, _, params, _ = rendered
    inside, outside = _disk()
    np.testing.assert_allclose(pixels[outside][:, :3], 1.0, atol=1e-3)  # the world: radiance 1, Standard view
    c = (np.arange(SIZE) + 0.5) / SIZE * 2 - 1
    x, y = np.meshgrid(c, c)
    mu_px = np.sqrt(1.0 - (x * x + y * y)[inside])
    mu = np.linspace(mu_px.min(), 1.0, 24)
    a = abc_directional_albedo(params, mu)
    reference = np.stack([np.interp(mu_px, mu, a[:, k]) for k in range(3)], axis=1).mean(axis=0)
    measured = pixels[inside][:, :3].mean(axis=0)
    error = measured / reference - 1.0
    print(f"{name}: Blender disk mean {np.round(measured, 4)}, ABC albedo {np.round(reference, 4)}, "
          f"error {np.round(100 * error, 1)} %")
    assert np.all(np.abs(error) < TOLERANCE), (name, measured, reference)


def test_importer_maps_the_metallic_workflow_and_binds_the_preview_mesh(rendered):
    from pxr import Usd, UsdShade

    name, _, report, _, usda = rendered
    stage = Usd.Stage.Open(str(usda))
    shader = UsdShade.Material(stage.GetPrimAtPath(f"/{usda.stem.replace('-', '_')}/Looks/"
                                                   f"{usda.stem.replace('-', '_')}")).ComputeSurfaceSource()[0]
    principled = report["principled"]
    for usd_input, blender_input in (("metallic", "Metallic"), ("roughness", "Roughness"), ("ior", "IOR")):
        assert principled[blender_input] == pytest.approx(shader.GetInput(usd_input).Get(), rel=1e-5), name
    np.testing.assert_allclose(principled["Base Color"], shader.GetInput("diffuseColor").Get(), rtol=1e-5)
    sphere = report["imported_objects"]["Sphere"]
    assert sphere == {"type": "MESH", "materials": [usda.stem.replace("-", "_")]}


def test_the_reference_integral_is_exact_for_lambert():
    p = ABCParameters(kd=[0.5, 0.3, 0.1], A=[0.0, 0.0, 0.0], B=1.0, C=1.0, eta=1.5)
    np.testing.assert_allclose(abc_directional_albedo(p, np.array([0.2, 0.7, 1.0])), [[0.5, 0.3, 0.1]] * 3,
                               rtol=2e-3)


@pytest.mark.parametrize("B, C", [(6.5e4, 1.9), (1e6, 0.76), (1e7, 3.0)])
def test_the_converters_albedo_quadrature_agrees_with_the_reference(B, C):
    """brdfx.converters.lobe_fit.abc_albedo (Gauss-Legendre in the lobe's own measure), which the fit
    matches, against the brute-force reference, for sharp lobes up to B = 1e7 and both conventions."""
    from brdfx.converters.lobe_fit import abc_albedo

    mu = np.array([0.15, 0.5, 0.95])
    for convention in ("chitnis2024", "loew2012"):
        p = ABCParameters(kd=[0.02, 0.03, 0.04], A=[400.0, 300.0, 200.0], B=B, C=C, eta=1.5, convention=convention)
        kd, lobe = abc_albedo(p, mu)
        np.testing.assert_allclose(kd + lobe, abc_directional_albedo(p, mu), rtol=2e-3)
