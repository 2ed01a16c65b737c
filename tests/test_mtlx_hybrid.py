"""MaterialX export of an RGB hybrid (brdfx.model.hybrid: ABC x exp(g_k)): ND_abc_hybrid_bsdf carries exp(g) in its
GLSL. The document validates, GLSL/OSL/MDL generate, the GLSL compiles; the closure, compiled unchanged with a C++
harness, agrees with the float64 model and its albedo; and MaterialX's own GLSL renderer (PyMaterialXRenderGlsl
under xvfb-run) shows the hybrid's albedo integral under a white environment and the exact image f (n.l) under a
directional light, where the ABC-only node is measurably off. The nodegraph fallback (the ABC part) is reported as
omitting exp(g)."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import MaterialX as mx
from MaterialX import PyMaterialXGenGlsl as mx_glsl
from MaterialX import PyMaterialXGenMdl as mx_mdl
from MaterialX import PyMaterialXGenOsl as mx_osl
from MaterialX import PyMaterialXGenShader as mx_gen
from mtlx_codegen import assert_compiles, generate, load_document

import brdfx
from brdfx.converters import export
from brdfx.converters import mtlx as conv
from brdfx.errors import InputError
from brdfx.model import hybrid
from brdfx.model.abc import CONVENTIONS, ABCParameters

from mtlx_render import R_DISK, hybrid_directional_albedo, hybrid_disk_mean_albedo, pixel_normals, render_in_subprocess

ROOT = Path(__file__).resolve().parents[1]
SHIM = Path(__file__).resolve().parent / "glsl_shim"
MATERIALS = {"merl/gold-metallic-paint": "gold_metallic_paint", "merl/color-changing-paint1": "color_changing_paint1"}
"""The brief's example, and a MERL paint whose exp(g) moves the albedo by a quarter (the ABC alone is 22-34 % low)."""
LIGHT = (0.5, 0.3, 0.8)
"""Direction toward the directional light of the image test (about 36 deg from the view)."""
TOLERANCE = 0.10
"""As tests/test_mtlx_render.py allows the ABC node against the ABC albedo integral."""


@dataclass
class Exported:
    files: list[Path]
    mtlx: Path
    abc_only: Path  # the ABC part alone as a plain ND_abc_bsdf document (what the export wrote before)
    params: hybrid.HybridParameters
    report: list[str]

    @property
    def stem(self) -> str:
        return mx.createValidName(self.mtlx.stem)


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, Exported]:
    root = tmp_path_factory.mktemp("mtlx-hybrid")
    out = {}
    for name, stem in MATERIALS.items():
        fit = brdfx.fit(brdfx.materials.load(name), plan="DS1", model="hybrid")
        art = fit.to_artifact(root / f"{stem}.brdfx")
        assert art.kind == "rgb-hybrid"
        report: list[str] = []
        files = export(art, ["mtlx"], root / stem, report=report.append)
        mtlx = next(f for f in files if f.suffix == ".mtlx")
        params = hybrid.HybridParameters.from_dict(art.document["model"]["parameters"])
        doc, _ = conv.material_document(params.abc, mtlx.stem)
        (root / f"{stem}-abc").mkdir()
        abc_only = root / f"{stem}-abc" / mtlx.name
        mx.writeToXmlFile(doc, str(abc_only))
        (abc_only.parent / conv.GLSL_FILE).write_text(conv.glsl_source())
        out[name] = Exported(files, mtlx, abc_only, params, report)
    return out


# --- the document -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(MATERIALS))
def test_export_writes_the_hybrid_node_with_its_coefficients(exported, name):
    e = exported[name]
    assert sorted(f.name for f in e.files) == sorted(["artifact.json", "model.onnx", e.mtlx.name, conv.GLSL_FILE,
                                                      conv.HYBRID_GLSL_FILE])
    doc = load_document(e.mtlx)
    ok, message = doc.validate()
    assert ok, message
    assert sorted(m.getName() for m in doc.getMaterialNodes()) == [f"M_{e.stem}_hybrid", f"M_{e.stem}_openpbr"]
    names = [i.getName() for i in doc.getNodeDef("ND_abc_hybrid_bsdf").getInputs()]
    assert names == ["kd", "A", "B", "C", "eta", "k", "range_h", "range_d", "angle_limit",
                     *(f"c{a}{b}" for a in range(7) for b in range(7)), "normal"]
    node = doc.getNode(f"hybrid_{e.stem}")
    assert node.getCategory() == "abc_hybrid_bsdf"
    p = e.params
    assert node.getInputValue("B") == pytest.approx(p.abc.B, rel=1e-7)
    np.testing.assert_allclose(tuple(node.getInputValue("A")), p.abc.A, rtol=1e-7)
    np.testing.assert_allclose([tuple(node.getInputValue(r)) for r in ("range_h", "range_d")], p.ranges, rtol=1e-7)
    assert node.getInputValue("angle_limit") == pytest.approx(p.angle_limit_deg)
    written = np.array([[tuple(node.getInputValue(f"c{a}{b}")) for b in range(7)] for a in range(7)])
    np.testing.assert_allclose(written, p.coefficients, rtol=1e-7, atol=1e-12)  # degrees (6, 6): every input used
    assert doc.getNode(f"M_{e.stem}_hybrid").getAttribute("brdfx_artifact").endswith("model.onnx")


@pytest.mark.skipif(shutil.which("glslangValidator") is None, reason="glslangValidator (glslang-tools) not installed")
@pytest.mark.parametrize("environment", ["SPECULAR_ENVIRONMENT_FIS", "SPECULAR_ENVIRONMENT_PREFILTER"])
def test_generated_glsl_compiles_with_glslang(exported, tmp_path, environment):
    e = exported["merl/gold-metallic-paint"]
    code = generate(load_document(e.mtlx), mx_glsl.GlslShaderGenerator, e.mtlx.parent,
                     getattr(mx_gen.HwSpecularEnvironmentMethod, environment))
    pixel = code[f"M_{e.stem}_hybrid"][1]
    assert "mx_abc_hybrid_eval(" in pixel and pixel.count("float mx_abc_fresnel(") == 1  # included once
    assert_compiles(code, tmp_path)


@pytest.mark.skipif(shutil.which("glslangValidator") is None, reason="glslangValidator (glslang-tools) not installed")
def test_a_shader_with_both_nodes_compiles(exported, tmp_path):
    """mx_abc_bsdf.glsl arrives twice in a shader that mixes an abc_bsdf and an abc_hybrid_bsdf node (as ND_abc_bsdf's
    implementation and through the hybrid file's include): its include guard keeps one copy."""
    e = exported["merl/gold-metallic-paint"]
    doc = load_document(e.mtlx)
    mix = doc.addNode("mix", "both", "BSDF")
    mix.setConnectedNode("fg", doc.addNode("abc_bsdf", "plain", "BSDF"))
    mix.setConnectedNode("bg", doc.getNode(f"hybrid_{e.stem}"))
    surface = doc.addNode("surface", "SR_both", "surfaceshader")
    surface.setConnectedNode("bsdf", mix)
    doc.addMaterialNode("M_both", surface)
    _, pixel = generate(doc, mx_glsl.GlslShaderGenerator, e.mtlx.parent)["M_both"]
    assert pixel.count("float mx_abc_fresnel(") == 2 and pixel.count("#ifndef MX_ABC_BSDF_GLSL") == 2
    (tmp_path / "both.frag").write_text(pixel)
    r = subprocess.run(["glslangValidator", str(tmp_path / "both.frag")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:]


@pytest.mark.parametrize("generator", [mx_osl.OslShaderGenerator, mx_mdl.MdlShaderGenerator], ids=["osl", "mdl"])
def test_osl_and_mdl_generate_through_the_abc_nodegraph(exported, generator):
    e = exported["merl/gold-metallic-paint"]
    code = generate(load_document(e.mtlx), generator, e.mtlx.parent)[f"M_{e.stem}_hybrid"][1]
    assert "mx_abc_hybrid" not in code and "dielectric" in code  # NG_abc_hybrid_bsdf -> abc_bsdf -> NG_abc_bsdf


def test_report_and_doc_string_say_the_fallback_omits_exp_g(exported):
    """One export line per fallback states what it leaves out, with the disk-mean albedo against the hybrid's (the
    numbers of conv.nodegraph_albedo and conv.hybrid_disk_albedo); the material's doc string says the same."""
    for e in exported.values():
        line = next(x for x in e.report if x.startswith("nodegraph lobe vs the ABC lobe"))
        match = re.search(r"omits the hybrid's exp\(g\): disk-mean albedo (\S+) %, (\S+) %, (\S+) % against", line)
        assert match, line
        expected = conv.nodegraph_albedo(e.params.abc) / conv.hybrid_disk_albedo(e.params) - 1.0
        np.testing.assert_allclose([float(x) / 100.0 for x in match.groups()], expected, atol=6e-4)
        assert any("OpenPBR fallback (fitted to the ABC part) omits the hybrid's exp(g)" in x for x in e.report)
        doc = load_document(e.mtlx)
        assert match.group(0) in doc.getNode(f"M_{e.stem}_hybrid").getDocString()


def test_converter_albedo_is_the_test_quadrature(exported):
    """The converter's hybrid albedo (lobe measure + cosine quadrature) against tests/abc_albedo.py's quadrature of
    brdfx.model.hybrid.evaluate: two integrations of the same float64 model."""
    mu = np.array([1.0, 0.8, 0.5, 0.25, 0.1])
    for e in exported.values():
        np.testing.assert_allclose(conv.hybrid_albedo(e.params, mu), hybrid_directional_albedo(e.params, mu), rtol=1e-3)
        np.testing.assert_allclose(conv.hybrid_disk_albedo(e.params), hybrid_disk_mean_albedo(e.params, 1.0), rtol=1e-3)


def test_degrees_beyond_the_node_are_refused():
    abc = ABCParameters(kd=[0.1, 0.1, 0.1], A=[1.0, 1.0, 1.0], B=100.0, C=1.5, eta=1.5)
    params = hybrid.HybridParameters(abc, np.zeros((8, 3, 3)), ((0.0, 1.0), (0.0, 1.0)))
    with pytest.raises(InputError, match="degrees up to 6"):
        conv.material_document(params, "too-high")


# --- the GLSL, compiled unchanged with a C++ harness ----------------------------------------------------------

HARNESS = r"""
// Evaluates converters/glsl/mx_abc_hybrid_bsdf.glsl (included unchanged) on directions read from stdin.
// Input: "kd(3) A(3) B C eta k range_h(2) range_d(2) angle_limit c(7 x 7 x 3)", then lines "Lx Ly Lz Vx Vy Vz" (n = +z).
// Output per line: mx_abc_hybrid_eval f (3), the reflection closure's response (3), the indirect closure's response
// to the shim's uniform white environment at V (3: the directional albedo).
#include <cstdio>
#include <cstdlib>
#include "glsl.hpp"
#include "mx_abc_hybrid_bsdf.glsl"

static void closure(int type, vec3 L, vec3 V, vec3 N, const float* p, vec3 kd, vec3 A, vec2 rh, vec2 rd, const vec3* c,
                    BSDFData& out) {
    ClosureData cd{type, L, V, N, vec3(0.f), 1.f};
    mx_abc_hybrid_bsdf(cd, kd, A, p[6], p[7], p[8], p[9], rh, rd, p[14], %s, N, out);
}

int main(int argc, char** argv) {
    if (argc > 1) $envRadianceSamples = std::atoi(argv[1]);
    float p[15 + 147];
    for (float& x : p) if (std::scanf("%%f", &x) != 1) return 2;
    vec3 kd(p[0], p[1], p[2]), A(p[3], p[4], p[5]), N(0.f, 0.f, 1.f);
    vec2 rh(p[10], p[11]), rd(p[12], p[13]);
    vec3 c[49];
    for (int i = 0; i < 49; i++) c[i] = vec3(p[15 + 3 * i], p[16 + 3 * i], p[17 + 3 * i]);
    float l[3], v[3];
    while (std::scanf("%%f %%f %%f %%f %%f %%f", &l[0], &l[1], &l[2], &v[0], &v[1], &v[2]) == 6) {
        vec3 L(l[0], l[1], l[2]), V(v[0], v[1], v[2]);
        vec3 f = mx_abc_hybrid_eval(N, L, V, kd, A, p[6], p[7], p[8], p[9], rh, rd, p[14], c);
        BSDFData out{vec3(0.f), vec3(1.f)}, env{vec3(0.f), vec3(1.f)};
        closure(CLOSURE_TYPE_REFLECTION, L, V, N, p, kd, A, rh, rd, c, out);
        closure(CLOSURE_TYPE_INDIRECT, L, V, N, p, kd, A, rh, rd, c, env);
        std::printf("%%.9g %%.9g %%.9g %%.9g %%.9g %%.9g %%.9g %%.9g %%.9g\n", f.x, f.y, f.z, out.response.x,
                    out.response.y, out.response.z, env.response.x, env.response.y, env.response.z);
    }
    return 0;
}
""" % ", ".join(f"c[{i}]" for i in range(49))


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    if shutil.which("g++") is None:
        pytest.skip("g++ not installed")
    folder = tmp_path_factory.mktemp("hybrid-harness")
    (folder / "harness.cpp").write_text(HARNESS)
    exe = folder / "hybrid_harness"
    r = subprocess.run(["g++", "-std=c++17", "-O1", "-Wall", f"-I{SHIM}", f"-I{ROOT / 'converters/glsl'}",
                        str(folder / "harness.cpp"), "-o", str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _run_harness(exe: Path, p: hybrid.HybridParameters, l: np.ndarray, v: np.ndarray, samples: int = 1):
    """(f, reflection response, indirect response under a uniform white environment) per direction pair."""
    a = p.abc
    inputs = conv.hybrid_inputs(p)
    c = np.array([inputs[f"c{i}{j}"][1] for i in range(7) for j in range(7)])
    head = [*a.kd, *a.A, a.B, a.C, a.eta, CONVENTIONS[a.convention], *inputs["range_h"][1], *inputs["range_d"][1],
            float(inputs["angle_limit"][1]), *c.reshape(-1)]
    rows = "\n".join(" ".join(f"{x:.9g}" for x in row) for row in np.concatenate([l, v], axis=1))
    r = subprocess.run([str(exe), str(samples)], input=" ".join(f"{x:.9g}" for x in head) + "\n" + rows + "\n",
                       capture_output=True, text=True, check=True)
    out = np.loadtxt(r.stdout.splitlines(), ndmin=2)
    return out[:, :3], out[:, 3:6], out[:, 6:]


def _directions(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(2 * n, 3))
    w[:, 2] = np.abs(w[:, 2]) + 0.02
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    from brdfx.model.geometry import inplane_directions

    ti = rng.uniform(-70, 70, n)
    li, vi = inplane_directions(ti, ti + rng.normal(0, 2.0, n))
    return np.concatenate([w[:n], li]), np.concatenate([w[n:], vi])


def _synthetic() -> hybrid.HybridParameters:
    """Lower degrees (zero-padded on the node), no angle limit, a strong g: the paths the fits do not take."""
    rng = np.random.default_rng(5)
    abc = ABCParameters(kd=[0.2, 0.1, 0.05], A=[30.0, 20.0, 10.0], B=3e4, C=1.2, eta=1.6, convention="loew2012")
    return hybrid.HybridParameters(abc, rng.normal(0.0, 0.3, (4, 3, 3)), ((0.05, 0.7), (0.4, 0.98)))


@pytest.mark.parametrize("which", [*MATERIALS, "synthetic"])
def test_glsl_hybrid_agrees_with_the_float64_model(harness, exported, which):
    p = _synthetic() if which == "synthetic" else exported[which].params
    l, v = _directions(1500, seed=11)
    f_glsl, response, _ = _run_harness(harness, p, l, v)
    l32, v32 = (x.astype(np.float32).astype(np.float64) for x in (l, v))
    l32 /= np.linalg.norm(l32, axis=1, keepdims=True)
    v32 /= np.linalg.norm(v32, axis=1, keepdims=True)
    f_ref = hybrid.evaluate(p, l32, v32)
    np.testing.assert_allclose(f_glsl, f_ref, rtol=2e-3, atol=1e-6)
    assert np.median(np.abs(f_glsl - f_ref) / np.maximum(f_ref, 1e-6)) < 1e-5  # float precision, not a formula slip
    np.testing.assert_allclose(response, f_ref * np.maximum(l32[:, 2:3], 0.0), rtol=2e-3, atol=1e-6)
    # exp(g) is in it: the ABC part alone is a different function
    f_abc = hybrid.evaluate(hybrid.HybridParameters(p.abc, 0.0 * p.coefficients, p.ranges), l32, v32)
    assert np.median(np.abs(f_abc / np.maximum(f_ref, 1e-12) - 1.0)) > 0.02


@pytest.mark.parametrize("which", [*MATERIALS, "synthetic"])
def test_glsl_environment_response_is_the_hybrid_albedo(harness, exported, which):
    """The indirect closure under the shim's uniform white environment (256 samples per view, as a viewer sets
    them) returns the hybrid's directional albedo: tests/abc_albedo.py's quadrature of brdfx.model.hybrid.evaluate."""
    p = _synthetic() if which == "synthetic" else exported[which].params
    mu = np.array([1.0, 0.9, 0.7, 0.5, 0.3, 0.15])
    v = np.stack([np.sqrt(1.0 - mu ** 2), np.zeros_like(mu), mu], axis=1)
    _, _, env = _run_harness(harness, p, v, v, samples=256)
    np.testing.assert_allclose(env, hybrid_directional_albedo(p, mu), rtol=0.02, atol=1e-5)


# --- MaterialX's GLSL renderer ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rendered(exported) -> dict[str, dict[str, np.ndarray]]:
    """{material: {"hybrid" | "abc" | "hybrid@nodegraph" | "abc@nodegraph": disk-mean RGB, "hybrid@light" |
    "abc@light": image}} from one renderer process: the exported hybrid node and the ABC-only node of its ABC part."""
    paths = [p for e in exported.values() for p in (e.mtlx, e.abc_only)]
    wanted = [m for e in exported.values() for m in (f"M_{e.stem}_hybrid", f"M_{e.stem}_abc")]
    means = render_in_subprocess(paths, nodegraphs=True, light=LIGHT, materials=wanted)
    out = {}
    for name, e in exported.items():
        h, a = means[str(e.mtlx)], means[str(e.abc_only)]
        out[name] = {kind + suffix: np.asarray(src[f"M_{e.stem}_{kind}{suffix}"])
                     for kind, src in (("hybrid", h), ("abc", a)) for suffix in ("", "@nodegraph", "@light")}
    print({n: {k: v.round(4).tolist() for k, v in m.items() if "@light" not in k} for n, m in out.items()})
    return out


@pytest.fixture(scope="module")
def references(exported) -> dict[str, np.ndarray]:
    """The hybrid's albedo integral over the rendered disk (tests/abc_albedo.py's quadrature, float64 model)."""
    return {name: hybrid_disk_mean_albedo(e.params, R_DISK) for name, e in exported.items()}


@pytest.mark.parametrize("name", list(MATERIALS))
def test_hybrid_node_matches_the_hybrid_albedo_integral(rendered, references, name):
    err = rendered[name]["hybrid"] / references[name] - 1.0
    assert np.all(np.abs(err) < TOLERANCE), f"{name}: hybrid node off by {err}"


@pytest.mark.parametrize("name", list(MATERIALS))
def test_nodegraph_fallback_is_the_abc_part(rendered, references, exported, name):
    """What non-GLSL targets see (NG_abc_hybrid_bsdf, drawn through GLSL without the implementations) is exactly the
    ABC document's nodegraph, and off the hybrid's integral by about what the export reports (that number is over
    the whole disk, the render's over r < 0.95)."""
    np.testing.assert_allclose(rendered[name]["hybrid@nodegraph"], rendered[name]["abc@nodegraph"], rtol=1e-4)
    err = rendered[name]["hybrid@nodegraph"] / references[name] - 1.0
    reported = conv.nodegraph_albedo(exported[name].params.abc) / conv.hybrid_disk_albedo(exported[name].params) - 1.0
    assert np.all(np.sign(err) == np.sign(reported)) and np.all(np.abs(err - reported) < 0.12), (err, reported)


def _exact_image(params: hybrid.HybridParameters, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(f(l, v) (n.l) [size, size, 3] from the float64 model under LIGHT (irradiance 1), the view +z; the pixels
    compared: r < 0.9 (away from the silhouette) and n.l > 0.1)."""
    n, inside = pixel_normals(size)
    n = n.reshape(-1, 3)
    to_light = np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    t = np.cross([0.0, 1.0, 0.0], n)  # the model is isotropic: any tangent frame
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    local = [np.stack([t @ w, b @ w, n @ w], axis=1) for w in (to_light, np.array([0.0, 0.0, 1.0]))]
    nl = n @ to_light
    image = (hybrid.evaluate(params, *local) * np.maximum(nl, 0.0)[:, None]).reshape(size, size, 3)
    r2 = n[:, 0] ** 2 + n[:, 1] ** 2
    return image, (inside.reshape(-1) & (r2 < 0.81) & (nl > 0.1)).reshape(size, size)


@pytest.mark.parametrize("name", list(MATERIALS))
def test_directional_light_renders_the_exact_image(rendered, exported, name):
    """Under one directional light each pixel is f(l, v) (n.l) in its shading frame: the hybrid node matches the
    float64 model at every compared pixel (r < 0.9, n.l > 0.1: ~1400 of them, the highlight included) to float
    precision; the ABC-only node misses it by several percent (median) and over 10 % at some pixels."""
    image = rendered[name]["hybrid@light"]
    exact, compared = _exact_image(exported[name].params, image.shape[0])
    assert compared.sum() > 1000
    err = image[compared] / exact[compared] - 1.0
    assert np.max(np.abs(err)) < 0.01, f"{name}: hybrid node off the exact image by up to {np.max(np.abs(err))}"
    peak = np.unravel_index(np.argmax(np.where(compared, exact[..., 0], 0.0)), compared.shape)
    np.testing.assert_allclose(image[peak], exact[peak], rtol=1e-3)  # the highlight
    err_abc = rendered[name]["abc@light"][compared] / exact[compared] - 1.0
    assert np.median(np.abs(err_abc)) > 0.03 and np.max(np.abs(err_abc)) > TOLERANCE
