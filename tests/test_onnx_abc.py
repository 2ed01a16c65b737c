"""The ABC ONNX graph: ONNX checks, float32 precision against the float64 model, spectral interpolation."""

import importlib.util
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest

import brdfx.model.abc as abc_model

import brdfx.materials.loew2012 as published
from brdfx.artifact.format import IR_VERSION, OPSET
from brdfx.artifact.document import abc_float64
from brdfx.artifact.onnx_abc import build_abc_graph

ROOT = Path(__file__).resolve().parents[1]
RTOL = 1e-4


def _bench():
    spec = importlib.util.spec_from_file_location("bench_onnx", ROOT / "benchmarks" / "bench_onnx.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def session(model):
    return ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])


def run(model, **inputs):
    return session(model).run(["f"], {k: np.asarray(v, np.float32) for k, v in inputs.items()})[0]


def hard_directions(seed=0, n=20000):
    """Random hemisphere pairs plus grazing, back-facing, l = v, exact and 1e-6 rad off-specular pairs (float32)."""
    rng = np.random.default_rng(seed)

    def unit(v):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    def hemi(k):
        v = unit(rng.normal(size=(k, 3)))
        v[:, 2] = np.abs(v[:, 2])
        return v

    l, v = [hemi(n)], [hemi(n)]
    theta = rng.uniform(0, np.pi / 2 * 0.999, n)  # mirror pairs at any azimuth, with tiny perturbations
    phi = rng.uniform(0, 2 * np.pi, n)
    lm = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
    mirror = lm * [-1, -1, 1]
    l += [lm, lm, lm]
    for delta in (1e-6, 3e-6):
        t2 = theta + delta * rng.choice([-1, 1], n)
        v.append(np.stack([-np.sin(t2) * np.cos(phi), -np.sin(t2) * np.sin(phi), np.cos(t2)], axis=1))
    v.insert(1, mirror)
    grazing = hemi(n)
    grazing[:, 2] = rng.uniform(1e-6, 2e-3, n)
    l += [unit(grazing), lm[: n // 2], hemi(n)]
    v += [hemi(n), lm[: n // 2], -hemi(n)]  # grazing light, l = v, back-facing viewer
    l, v = np.concatenate(l), np.concatenate(v)
    return l.astype(np.float32), v.astype(np.float32)


def worst_relative_error(f, ref):
    zero = ref == 0
    assert np.all(f[zero] == 0), "f must be exactly 0 where the model is 0 (below the horizon)"
    return float(np.max(np.abs(f[~zero] - ref[~zero]) / np.abs(ref[~zero])))


def extreme_fits():
    names = published.material_names()
    fits = {n: published.loew2012_parameters(n) for n in names}
    picks = {max(names, key=lambda n: fits[n].B), max(names, key=lambda n: fits[n].C),
             max(names, key=lambda n: fits[n].eta), min(names, key=lambda n: fits[n].eta), "alum-bronze"}
    return sorted(picks)


def test_graph_passes_onnx_checks_both_conventions_and_spectral():
    rgb = published.loew2012_parameters("alum-bronze")
    chitnis = abc_model.ABCParameters(rgb.kd, rgb.A, rgb.B, rgb.C, rgb.eta, convention="chitnis2024")
    spectral = abc_model.ABCParameters(kd=np.linspace(0.1, 0.3, 31), A=np.linspace(1, 2, 31), B=1e3, C=0.8, eta=1.5,
                                       channels=tuple(f"{w}nm" for w in range(400, 701, 10)),
                                       wavelengths_nm=np.arange(400.0, 701.0, 10.0))
    for params in (rgb, chitnis, spectral):
        model = build_abc_graph(params)
        onnx.checker.check_model(model, full_check=True)
        inferred = onnx.shape_inference.infer_shapes(model, strict_mode=True, check_type=True)
        assert model.ir_version == IR_VERSION == 8 and [o.version for o in model.opset_import] == [OPSET] == [18]
        out = inferred.graph.output[0].type.tensor_type
        assert out.elem_type == onnx.TensorProto.FLOAT
        assert [d.dim_param or d.dim_value for d in out.shape.dim] == ["N", 1 if params is spectral else 3]
    l, v = hard_directions(n=2000)
    ratio = (run(build_abc_graph(chitnis), wi=l, wo=v) - chitnis.kd / np.pi) / \
            np.where(run(build_abc_graph(rgb), wi=l, wo=v) == 0, np.nan, run(build_abc_graph(rgb), wi=l, wo=v) - rgb.kd / np.pi)
    assert np.nanmedian(ratio) == pytest.approx(np.pi, rel=1e-4)


@pytest.mark.parametrize("name", extreme_fits())
def test_float32_graph_matches_float64_model(name):
    params = published.loew2012_parameters(name)
    l, v = hard_directions()
    f = run(build_abc_graph(params), wi=l, wo=v)
    ref = abc_model.evaluate(params, l.astype(np.float64), v.astype(np.float64))
    assert worst_relative_error(f, ref) < RTOL
    assert np.count_nonzero(ref == 0) > 10000  # the back-facing and grazing sets really are tested


def test_precision_test_can_fail_on_a_naive_graph():
    """A direct transcription (1 - n.h as 1 - Hz/|H| in float32) fails the same test at high B."""
    params = published.loew2012_parameters(max(published.material_names(),
                                               key=lambda n: published.loew2012_parameters(n).B))
    assert params.B > 3e6
    l, v = hard_directions()
    naive = run(_bench().naive_graph(params), wi=l, wo=v)
    ref = abc_model.evaluate(params, l.astype(np.float64), v.astype(np.float64))
    assert worst_relative_error(naive, ref) > 10 * RTOL


def test_inplane_mirror_and_below_horizon():
    params = published.loew2012_parameters("alum-bronze")
    from brdfx.model.geometry import inplane_directions

    l, v = inplane_directions([0, 30, 60, 89.9, 30, -30, 30], [0, 30, 60, 89.9, 95, -91, -90.5])
    f = run(build_abc_graph(params), wi=l, wo=v)
    assert np.all(f[4:] == 0)
    ref = abc_model.evaluate_inplane(params, [0, 30, 60, 89.9], [0, 30, 60, 89.9])
    np.testing.assert_allclose(f[:4], ref, rtol=RTOL)


def spectral_params():
    wl = np.array([400.0, 450.0, 520.0, 600.0, 700.0])  # non-uniform table
    return abc_model.ABCParameters(kd=[0.1, 0.3, 0.2, 0.05, 0.4], A=[2.0, 1.0, 3.0, 0.5, 1.5], B=5e4, C=0.7,
                                   eta=1.6, channels=tuple(f"{w:g}nm" for w in wl), wavelengths_nm=wl,
                                   convention="chitnis2024")


def test_spectral_graph_interpolates_linearly_between_tabulated_wavelengths():
    params = spectral_params()
    l, v = hard_directions(n=3000)
    rng = np.random.default_rng(3)
    lam = rng.uniform(400, 700, len(l)).astype(np.float32)
    lam[:5] = params.wavelengths_nm  # exactly on the knots
    f = run(build_abc_graph(params), wi=l, wo=v, wavelength_nm=lam)
    assert f.shape == (len(l), 1)
    ref = abc_float64(params, l.astype(np.float64), v.astype(np.float64), lam.astype(np.float64))
    assert worst_relative_error(f, ref) < RTOL
    # on a knot the spectral graph equals the float64 model's channel there
    on_knot = abc_model.evaluate(params, l[:5].astype(np.float64), v[:5].astype(np.float64))[np.arange(5), np.arange(5)]
    np.testing.assert_allclose(f[:5, 0], on_knot, rtol=RTOL)
    # independent check of the interpolation at a midpoint: the mean of the two neighbouring bands
    mid = run(build_abc_graph(params), wi=l[:50], wo=v[:50], wavelength_nm=np.full(50, 485.0))
    bands = abc_model.evaluate(params, l[:50].astype(np.float64), v[:50].astype(np.float64))
    np.testing.assert_allclose(mid[:, 0], 0.5 * (bands[:, 1] + bands[:, 2]), rtol=RTOL)


def test_spectral_graph_clamps_outside_the_table():
    """Documented behaviour: the graph clamps to the end wavelengths (brdfx.artifact.runtime refuses such input)."""
    params = spectral_params()
    l, v = hard_directions(n=200)
    model = build_abc_graph(params)
    n = len(l)
    below = run(model, wi=l, wo=v, wavelength_nm=np.full(n, 300.0))
    at_400 = run(model, wi=l, wo=v, wavelength_nm=np.full(n, 400.0))
    above = run(model, wi=l, wo=v, wavelength_nm=np.full(n, 900.0))
    at_700 = run(model, wi=l, wo=v, wavelength_nm=np.full(n, 700.0))
    np.testing.assert_array_equal(below, at_400)
    np.testing.assert_array_equal(above, at_700)


def test_grazing_mirror_pairs_never_give_negative_values():
    """At grazing mirror pairs (l ~ -v, n.l, n.v ~ 1e-5) float32 inputs are unit only to ~6e-8, so
    v.H = |v|^2 + l.v can come out negative; the graph clamps it (f >= kd/pi, finite) instead of f < 0."""
    rng = np.random.default_rng(3)
    n = 20000
    eps = 10.0 ** rng.uniform(-7, -3, n)  # n.l above the horizon
    phi = rng.uniform(0, 2 * np.pi, n)
    theta = np.pi / 2 - eps
    lm = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
    v = lm * [-1, -1, 1] + rng.normal(size=(n, 3)) * 1e-6
    v[:, 2] = np.abs(v[:, 2])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for name in (max(published.material_names(), key=lambda m: published.loew2012_parameters(m).B), "alum-bronze"):
        params = published.loew2012_parameters(name)
        f = run(build_abc_graph(params), wi=lm, wo=v)
        assert np.all(np.isfinite(f))
        assert np.all(f >= np.float32(params.kd / np.pi) * (1 - 1e-6)), name
