"""MaterialX exports rendered by MaterialX's own GLSL renderer (PyMaterialXRenderGlsl under xvfb-run): a sphere
under a uniform white environment, whose disk mean must match the albedo integral of the artifact's model (numpy,
tests/abc_albedo.py; for an rgb-hybrid artifact, whose custom node is ND_abc_hybrid_bsdf, the hybrid's, see
tests/test_mtlx_hybrid.py) for gold, a MERL near-mirror coat (blue-acrylic, B ~ 1e6) and a MERL metal
(chrome-steel). The fallbacks (OpenPBR, the nodegraph) carry the ABC part and are held to its integral."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from abc_albedo import disk_mean_albedo
from brdfx.converters import export
from brdfx.converters.mtlx import GLSL_FILE, glsl_source, material_document
from brdfx.model.abc import ABCParameters
from brdfx.model.hybrid import HybridParameters
from mtlx_render import R_DISK, hybrid_disk_mean_albedo, render_in_subprocess

MATERIALS = {"gold": "gold", "merl/blue-acrylic": "blue_acrylic", "merl/chrome-steel": "chrome_steel"}


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, tuple[Path, np.ndarray, np.ndarray, str]]:
    """Each material exported as .mtlx: (path, the albedo integral of its artifact's model, that of its ABC (part),
    the custom node's material suffix); a white Lambertian through the ABC node; and a B = 1e7 lobe with a heavy
    tail (C = 0.3)."""
    root = tmp_path_factory.mktemp("mtlx-render")
    out = {}
    for name in MATERIALS:
        folder = root / name.replace("/", "_")
        files = export(name, ["mtlx"], folder)
        mtlx = next(f for f in files if f.suffix == ".mtlx")
        artifact = next(f for f in files if f.name == "artifact.json" and "spectral" not in f.parent.name)
        document = json.loads(artifact.read_text())
        parameters = document["model"]["parameters"]
        abc = disk_mean_albedo(ABCParameters.from_dict(parameters.get("abc", parameters)), R_DISK)
        if document["kind"] == "rgb-hybrid":  # ND_abc_hybrid_bsdf: the ABC times exp(g)
            out[name] = mtlx, hybrid_disk_mean_albedo(HybridParameters.from_dict(parameters), R_DISK), abc, "hybrid"
        else:
            out[name] = mtlx, abc, abc, "abc"
    import MaterialX as mx

    for name, params in (("white", ABCParameters(kd=[1.0, 1.0, 1.0], A=[0.0, 0.0, 0.0], B=1e6, C=0.5, eta=1.5)),
                         ("sharp", ABCParameters(kd=[0.1, 0.05, 0.0], A=[1.0, 2.0, 4.0], B=1e7, C=0.3, eta=1.5))):
        doc, _ = material_document(params, name)
        (root / name).mkdir()
        mx.writeToXmlFile(doc, str(root / name / f"{name}.mtlx"))
        (root / name / GLSL_FILE).write_text(glsl_source())
        albedo = disk_mean_albedo(params, R_DISK)
        out[name] = root / name / f"{name}.mtlx", albedo, albedo, "abc"
    return out


@pytest.fixture(scope="module")
def rendered(exported) -> dict[str, dict[str, np.ndarray]]:
    """{material: {"abc" | "openpbr" | "nodegraph": disk-mean RGB}}, from one renderer process ("abc": the custom
    node, ND_abc_bsdf or ND_abc_hybrid_bsdf)."""
    means = render_in_subprocess([p for p, *_ in exported.values()], nodegraphs=True)
    out = {}
    for name, (path, _, _, kind) in exported.items():
        m, stem = means[str(path)], MATERIALS.get(name, name)
        out[name] = {"abc": np.asarray(m[f"M_{stem}_{kind}"]), "openpbr": np.asarray(m[f"M_{stem}_openpbr"]),
                     "nodegraph": np.asarray(m[f"M_{stem}_{kind}@nodegraph"])}
    print({n: {k: v.round(4).tolist() for k, v in m.items()} for n, m in out.items()})  # the README's numbers
    return out


def test_a_white_lambertian_renders_one(rendered, exported):
    """The pipeline is exact: kd = 1, A = 0 through the ABC node is the irradiance of radiance 1."""
    np.testing.assert_allclose(exported["white"][1], 1.0, atol=1e-12)
    assert exported["white"][3] == "abc"
    np.testing.assert_allclose(rendered["white"]["abc"], 1.0, atol=2e-3)
    np.testing.assert_allclose(rendered["white"]["nodegraph"], 1.0, atol=2e-3)


@pytest.mark.parametrize("name", [*MATERIALS, "sharp"])
def test_abc_node_matches_the_albedo_integral(rendered, exported, name):
    """The custom node (of an rgb-hybrid artifact: the hybrid node) against its model's albedo integral."""
    err = rendered[name]["abc"] / exported[name][1] - 1.0
    assert np.all(np.abs(err) < 0.10), f"{name}: {exported[name][3]} node off by {err}"


HEAVY_TAILED_STAND_INS = ("merl/blue-acrylic", "merl/chrome-steel")
"""Their default (appearance-cost) ABC lobes have heavy tails (C 0.89 and 1.31, B ~ 5e5 and 3e5) that one GGX
lobe fitted by converters/lobe_fit.py does not follow in MaterialX's renderer: 11-13 % off (issue 22). Strict:
the test fails once the stand-in is fixed, so the mark comes off then."""


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(
    strict=True, reason="issue 22: one GGX lobe cannot hold a heavy ABC tail")) if n in HEAVY_TAILED_STAND_INS else n
    for n in MATERIALS])
def test_openpbr_fallback_matches_the_albedo_integral(rendered, exported, name):
    """The fallback surface of converters/lobe_fit.py (fitted to the ABC albedo over view angles and the lobe; of an
    rgb-hybrid, to its ABC part)."""
    err = rendered[name]["openpbr"] / exported[name][2] - 1.0
    assert np.all(np.abs(err) < 0.10), f"{name}: OpenPBR fallback off by {err}"


@pytest.mark.parametrize("name", list(MATERIALS))
def test_nodegraph_fallback_keeps_the_albedo(rendered, exported, name):
    """NG_abc_bsdf (what OSL, MDL, ... render), drawn here through GLSL without the custom implementation: two
    GGX lobes carrying the ABC lobe's microfacet normalisation (measured: gold +4 %, blue-acrylic -14 % in red,
    chrome-steel 0 %; the peak-matched single lobe it replaces lost blue-acrylic's whole lobe). Of an rgb-hybrid's
    node, NG_abc_hybrid_bsdf, the ABC part alone: against the ABC part's integral."""
    err = rendered[name]["nodegraph"] / exported[name][2] - 1.0
    assert np.all(np.abs(err) < 0.20), f"{name}: nodegraph off by {err}"
