"""MaterialX export: the document validates, GLSL/OSL/MDL generate, the GLSL compiles, and the GLSL ABC
closure (compiled unchanged with a C++ harness) agrees with brdfx.model.abc.evaluate."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import MaterialX as mx
from MaterialX import PyMaterialXGenGlsl as mx_glsl
from MaterialX import PyMaterialXGenMdl as mx_mdl
from MaterialX import PyMaterialXGenOsl as mx_osl
from MaterialX import PyMaterialXGenShader as mx_gen
from mtlx_codegen import assert_compiles, generate, load_document

from brdfx.model.abc import ABCParameters, evaluate
from brdfx.converters import lobe_fit
from brdfx.converters.mtlx import GLSL_FILE, glsl_source, material_document
from brdfx.materials.loew2012 import loew2012_parameters

ROOT = Path(__file__).resolve().parents[1]
SHIM = Path(__file__).resolve().parent / "glsl_shim"
PROVENANCE = {"source": "acquired", "instrument": {"serial_number": "SN \"7\" <&>"}, "processing": ["Eq. 13"]}
GOLD_LIKE = ABCParameters(kd=[0.0767, 0.0521, 0.0146], A=[4.45, 3.15, 1.53], B=131.2, C=1.78, eta=129.8)


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mtlx")
    doc, _ = material_document(loew2012_parameters("gold-metallic-paint"), "gold-metallic-paint",
                               artifact_ref="gold.brdfx/model.onnx", artifact_id="test-id", provenance=PROVENANCE)
    mx.writeToXmlFile(doc, str(out / "gold.mtlx"))
    (out / GLSL_FILE).write_text(glsl_source())
    return out / "gold.mtlx"


@pytest.fixture(scope="module")
def loaded(written):
    return load_document(written)


def test_document_validates_and_holds_both_materials(loaded):
    ok, message = loaded.validate()
    assert ok, message
    names = sorted(m.getName() for m in loaded.getMaterialNodes())
    assert names == ["M_gold_metallic_paint_abc", "M_gold_metallic_paint_openpbr"]
    abc = loaded.getNode("abc_gold_metallic_paint")
    assert abc.getCategory() == "abc_bsdf"
    assert abc.getInputValue("k") == pytest.approx(1 / np.pi)
    assert [i.getName() for i in loaded.getNodeDef("ND_abc_bsdf").getInputs()] == ["kd", "A", "B", "C", "eta", "k",
                                                                                      "normal"]
    mat = loaded.getNode("M_gold_metallic_paint_abc")
    assert mat.getAttribute("brdfx_artifact") == "gold.brdfx/model.onnx"
    import json

    assert json.loads(mat.getAttribute("brdfx_provenance")) == PROVENANCE  # survives XML escaping


@pytest.mark.parametrize("generator", [mx_osl.OslShaderGenerator, mx_mdl.MdlShaderGenerator],
                         ids=["osl", "mdl"])
def test_osl_and_mdl_generate_through_the_nodegraph_fallback(loaded, written, generator):
    code = generate(loaded, generator, written.parent)
    assert set(code) == {"M_gold_metallic_paint_abc", "M_gold_metallic_paint_openpbr"}
    abc = code["M_gold_metallic_paint_abc"][1]
    assert "mx_abc_eval" not in abc  # other targets use NG_abc_bsdf, built from standard pbrlib nodes
    assert "dielectric" in abc


@pytest.mark.skipif(shutil.which("glslangValidator") is None, reason="glslangValidator (glslang-tools) not installed")
@pytest.mark.parametrize("environment", ["SPECULAR_ENVIRONMENT_FIS", "SPECULAR_ENVIRONMENT_PREFILTER"])
def test_generated_glsl_compiles_with_glslang(loaded, written, tmp_path, environment):
    """Both environment methods whose uniforms the ABC node's image-based lighting samples compile. (The third,
    NONE, does not compile MaterialX 1.39's own mx_surface_transmission either: no u_refractionTwoSided.)"""
    code = generate(loaded, mx_glsl.GlslShaderGenerator, written.parent,
                     getattr(mx_gen.HwSpecularEnvironmentMethod, environment))
    assert "mx_abc_eval(" in code["M_gold_metallic_paint_abc"][1]
    assert_compiles(code, tmp_path)


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    if shutil.which("g++") is None:
        pytest.skip("g++ not installed")
    exe = tmp_path_factory.mktemp("harness") / "abc_harness"
    r = subprocess.run(["g++", "-std=c++17", "-O1", "-Wall", f"-I{SHIM}", f"-I{ROOT / 'converters/glsl'}",
                        str(SHIM / "harness.cpp"), "-o", str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _run_harness(exe: Path, p: ABCParameters, l: np.ndarray, v: np.ndarray,
                 samples: int = 1024) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, reflection response, indirect response under a uniform white environment) per direction pair."""
    from brdfx.model.abc import CONVENTIONS

    head = " ".join(f"{x:.9g}" for x in [*p.kd, *p.A, p.B, p.C, p.eta, CONVENTIONS[p.convention]])
    rows = "\n".join(" ".join(f"{x:.9g}" for x in row) for row in np.concatenate([l, v], axis=1))
    r = subprocess.run([str(exe), str(samples)], input=head + "\n" + rows + "\n", capture_output=True, text=True,
                       check=True)
    out = np.loadtxt(r.stdout.splitlines(), ndmin=2)
    return out[:, :3], out[:, 3:6], out[:, 6:]


def _directions(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random directions over the whole hemisphere pair plus in-plane pairs at and near the mirror."""
    rng = np.random.default_rng(seed)

    def hemi(k):
        w = rng.normal(size=(k, 3))
        w[:, 2] = np.abs(w[:, 2]) + 0.02
        return w / np.linalg.norm(w, axis=1, keepdims=True)

    from brdfx.model.geometry import inplane_directions

    ti = rng.uniform(-80, 80, n // 2)
    li, vi = inplane_directions(ti, ti + rng.normal(0, 1.0, n // 2))
    return np.concatenate([hemi(n - n // 2), li]), np.concatenate([hemi(n - n // 2), vi])


@pytest.mark.parametrize("params", [GOLD_LIKE, loew2012_parameters("gold-metallic-paint"),
                                    loew2012_parameters("blue-acrylic"), loew2012_parameters("chrome")],
                         ids=["chitnis2024", "loew-gold", "loew-acrylic", "loew-chrome"])
def test_glsl_abc_agrees_with_numpy_model(harness, params):
    l, v = _directions(3000, seed=7)
    f_glsl, response, _ = _run_harness(harness, params, l, v, samples=1)
    l32, v32 = l.astype(np.float32).astype(np.float64), v.astype(np.float32).astype(np.float64)
    f_ref = evaluate(params, l32 / np.linalg.norm(l32, axis=1, keepdims=True),
                     v32 / np.linalg.norm(v32, axis=1, keepdims=True))
    np.testing.assert_allclose(f_glsl, f_ref, rtol=2e-3, atol=1e-6)
    assert np.median(np.abs(f_glsl - f_ref) / np.maximum(f_ref, 1e-6)) < 1e-5  # float precision, not a formula slip
    np.testing.assert_allclose(response, f_ref * np.maximum(l32[:, 2:3], 0.0), rtol=2e-3, atol=1e-6)


SHARP = [ABCParameters(kd=[0.1, 0.05, 0.0], A=[1.0, 2.0, 4.0], B=1e7, C=0.3, eta=1.5),
         ABCParameters(kd=[0.0, 0.0, 0.0], A=[100.0, 80.0, 60.0], B=1e7, C=1.0, eta=8.0, convention="loew2012"),
         ABCParameters(kd=[0.2, 0.2, 0.2], A=[3e4, 2e4, 1e4], B=1e6, C=2.5, eta=1.4),
         ABCParameters(kd=[0.0, 0.1, 0.0], A=[0.3, 0.3, 0.3], B=1.0, C=3.0, eta=1.5)]


@pytest.mark.parametrize("params", SHARP + [GOLD_LIKE, loew2012_parameters("blue-acrylic")],
                         ids=["B1e7-C0.3", "B1e7-C1-loew", "B1e6-C2.5", "B1-C3", "gold-like", "loew-acrylic"])
def test_glsl_environment_response_is_the_abc_albedo(harness, params):
    """The indirect closure, compiled unchanged, under the shim's uniform white environment returns the ABC
    model's directional albedo (numpy quadrature of brdfx.model.abc.evaluate) for lobes up to B = 1e7, by
    sampling the lobe itself: 256 samples per view, as a MaterialX viewer would set them."""
    from abc_albedo import directional_albedo

    mu = np.array([1.0, 0.9, 0.7, 0.5, 0.3, 0.15])
    v = np.stack([np.sqrt(1.0 - mu ** 2), np.zeros_like(mu), mu], axis=1)
    _, _, env = _run_harness(harness, params, v, v, samples=256)
    np.testing.assert_allclose(env, directional_albedo(params, mu), rtol=0.02, atol=1e-5)


def test_harness_detects_a_wrong_convention(harness):
    """The comparison can fail: the same parameters under the other convention differ by pi on the lobe."""
    p = loew2012_parameters("chrome")
    l, v = _directions(200, seed=3)
    f_glsl, _, _ = _run_harness(harness, p, l, v, samples=1)
    wrong = evaluate(ABCParameters(p.kd, p.A, p.B, p.C, p.eta, convention="chitnis2024"), l, v)
    assert not np.allclose(f_glsl, wrong, rtol=1e-2)


def test_openpbr_fallback_is_the_fitted_surface_and_its_error_is_reported(loaded):
    fit = lobe_fit.fit_surface(GOLD_LIKE)
    assert 0.0 < fit.roughness < 1.0 and fit.metallic > 0.5  # a conductor-like lobe (eta ~ 130) is a metal
    np.testing.assert_allclose(fit.albedo_fit, fit.albedo_abc, rtol=0.03)
    pbr = loaded.getNode("SR_gold_metallic_paint_openpbr")
    written = lobe_fit.fit_surface(loew2012_parameters("gold-metallic-paint"))
    for name, value in lobe_fit.openpbr_inputs(written).items():
        got = pbr.getInputValue(name)
        np.testing.assert_allclose(tuple(got) if isinstance(got, mx.Color3) else got, value, rtol=1e-6)
    mat = loaded.getNode("M_gold_metallic_paint_openpbr")
    assert "disk-mean albedo" in mat.getDocString() and "relative RMSE (Eq. 5)" in mat.getDocString()


def _evaluate_nodegraph(doc, interface: dict) -> dict:
    """Evaluate the float/colour arithmetic of NG_abc_bsdf for given interface values (a tiny interpreter)."""
    ng = doc.getNodeGraph("NG_abc_bsdf")
    ops = {"add": np.add, "divide": np.divide, "power": np.power, "subtract": np.subtract, "multiply": np.multiply,
           "min": np.minimum, "max": np.maximum, "sqrt": np.sqrt, "ln": np.log, "exp": np.exp, "absval": np.abs,
           "clamp": np.clip, "ifgreater": lambda a, b, x, y: x if a > b else y,
           "combine2": lambda a, b: np.array([a, b])}
    order = {"clamp": ["in", "low", "high"], "ifgreater": ["value1", "value2", "in1", "in2"]}
    cache: dict = {}

    def value(node, name):
        inp = node.getInput(name)
        if inp.getInterfaceName():
            return interface[inp.getInterfaceName()]
        if inp.getNodeName():
            return evaluate_node(ng.getNode(inp.getNodeName()))
        v = inp.getValue()
        return np.asarray(tuple(v), dtype=float) if isinstance(v, mx.Color3) else v

    def evaluate_node(node):
        if node.getName() not in cache:
            names = order.get(node.getCategory(), ["in"] if node.getInput("in") else ["in1", "in2"])
            with np.errstate(divide="ignore", invalid="ignore"):
                cache[node.getName()] = ops[node.getCategory()](*(value(node, n) for n in names))
        return cache[node.getName()]

    for node in ng.getNodes():
        if node.getType() != "BSDF":
            evaluate_node(node)
    return cache


@pytest.mark.parametrize("params", [GOLD_LIKE, loew2012_parameters("gold-metallic-paint"),
                                    loew2012_parameters("nylon"), *SHARP],
                         ids=["chitnis2024", "loew-gold", "loew-nylon", "B1e7-C0.3", "B1e7-C1-loew", "B1e6-C2.5",
                              "B1-C3"])
def test_nodegraph_fallback_computes_the_documented_lobes(loaded, params):
    from scipy.integrate import quad

    from brdfx.converters.mtlx import nodegraph_lobes
    from brdfx.model.abc import CONVENTIONS

    k = CONVENTIONS[params.convention]
    values = _evaluate_nodegraph(loaded, {"A": np.asarray(params.A), "B": params.B, "C": params.C, "k": k})
    core, tail = nodegraph_lobes(params)
    total = core.specular + tail.specular
    for name, lobe in (("core", core), ("tail", tail)):
        assert values[f"alpha_{name}"] == pytest.approx(lobe.roughness ** 2, rel=1e-7)  # constants to 10 digits
        np.testing.assert_allclose(values[f"roughness_{name}"], [lobe.roughness ** 2] * 2, rtol=1e-7)
        # the tail is I1 - alpha_c^2 / 2: its rounding is relative to the total
        np.testing.assert_allclose(values[f"tint_{name}"], lobe.specular, rtol=1e-7, atol=1e-6 * total.max())
    # the two tints carry the lobe's microfacet normalisation 8 pi k A I1, I1 = int (1 + B u)^-C (1 - u) du,
    # here by quadrature in ln u
    i1 = quad(lambda s: np.exp(s) * (1.0 - np.exp(s)) * (1.0 + params.B * np.exp(s)) ** -params.C,
              np.log(1e-6 / params.B), 0.0, limit=200, epsrel=1e-10)[0]
    np.testing.assert_allclose(total, 8.0 * np.pi * k * params.A * i1, rtol=1e-4)
    # where the core is not all of it, it has the ABC lobe's peak height at normal incidence
    from brdfx.converters.lobe_fit import evaluate_preview
    from brdfx.model.geometry import inplane_directions

    l, v = inplane_directions([0.0], [0.0])
    if np.any(tail.specular > 0) and core.roughness ** 2 > 0.001:
        np.testing.assert_allclose(evaluate_preview(core, l, v) - params.kd / np.pi,
                                   evaluate(params, l, v) - params.kd / np.pi, rtol=0.02)
    ng = loaded.getNodeGraph("NG_abc_bsdf")
    for name in ("core", "tail"):
        node = ng.getNode(name)
        assert node.getInput("tint").getNodeName() == f"tint_{name}"
        assert node.getInput("ior").getInterfaceName() == "eta"
        assert node.getInput("roughness").getNodeName() == f"roughness_{name}"
    assert ng.getNode("diffuse").getInput("color").getInterfaceName() == "kd"


def test_parameters_are_written_with_full_precision(loaded):
    p = loew2012_parameters("gold-metallic-paint")
    abc = loaded.getNode("abc_gold_metallic_paint")
    assert abc.getInputValue("B") == pytest.approx(p.B, rel=1e-7)
    np.testing.assert_allclose(tuple(abc.getInputValue("A")), p.A, rtol=1e-7)
