"""The fallback surface fit's fast numerics (converters/lobe_fit.py) against straightforward references:
the colour solve against scipy's bounded least squares, the dielectric albedo (a Fresnel table) against
the quadrature with brdfx.model.abc.fresnel over every sample, the albedo cost against its definition
written out per view, the lobe shape's half grid against the whole grid."""

import numpy as np
import pytest
from scipy.optimize import least_squares

import brdfx.materials.loew2012 as published
from brdfx.converters import lobe_fit
from brdfx.model.abc import evaluate, fresnel
from brdfx.model.geometry import inplane_directions
from brdfx.model.metrics import eq4_weights


@pytest.mark.parametrize("name", ["gold-metallic-paint", "blue-acrylic", "white-fabric"])
def test_colour_solve_agrees_with_scipy_bounded_least_squares(name):
    params = published.loew2012_parameters(name)
    ti, tr = lobe_fit._fit_grid()
    l, v = inplane_directions(ti, tr)
    geo = lobe_fit._Geometry.of(l, v)
    cos_i = np.cos(np.radians(ti))
    sqrt_w, target = np.sqrt(eq4_weights(tr)), np.log1p(cos_i[:, None] * evaluate(params, l, v))
    roughness = [0.05, 0.3, 0.8]
    a = cos_i * lobe_fit._basis(params.eta, 1.0, geo)[0]
    b = np.stack([cos_i * lobe_fit._basis(params.eta, r, geo)[1] for r in roughness])
    coef, cost = lobe_fit._solve(a, b, sqrt_w, target)
    for i in range(len(roughness)):
        total = 0.0
        for ch in range(target.shape[1]):
            ref = least_squares(lambda x: sqrt_w * (np.log1p(a * x[0] + b[i] * x[1]) - target[:, ch]), [0.5, 1.0],
                                bounds=([0.0, 0.0], [1.0, np.inf]), method="trf", xtol=1e-14, ftol=1e-14, gtol=1e-14)
            np.testing.assert_allclose(coef[i, :, ch], ref.x, rtol=1e-5, atol=1e-8)
            total += 2.0 * ref.cost
        assert cost[i] == pytest.approx(total, rel=1e-9)


@pytest.mark.parametrize("roughness", [0.01, 0.3, 1.0])
def test_dielectric_albedo_is_the_quadrature_of_the_model_fresnel(roughness):
    mu, w = lobe_fit.view_cosines()
    vh, kernel = lobe_fit._ggx_kernel(max(roughness, 1e-3) ** 4, mu)
    ggx = lobe_fit._GGXAlbedo.of(roughness, mu)
    for ior in (lobe_fit.IOR_MIN, 1.5, lobe_fit.IOR_MAX):
        ref = (kernel * fresnel(vh, ior)).sum(axis=1) * ggx.compensation(np.asarray(float(fresnel(mu, ior) @ w)))
        np.testing.assert_allclose(ggx.dielectric(ior), ref, rtol=3e-5)  # the Fresnel table's interpolation


def test_albedo_cost_is_its_definition_per_view():
    params = published.loew2012_parameters("purple-paint")
    mu, w = lobe_fit.view_cosines()
    kd, lobe = lobe_fit.abc_albedo(params, mu)
    ggx = lobe_fit._GGXAlbedo.of(0.25, mu)
    metal = ggx.metal(lobe_fit.COLOR_GRID)
    cost = lobe_fit._AlbedoCost(metal, w, kd, lobe)
    for m, ior in ((0.0, 1.5), (0.37, 1.2), (1.0, 2.4)):
        e_d = ggx.dielectric(ior)
        base = (1.0 - m) * lobe_fit.COLOR_GRID[None] * (1.0 - e_d)[:, None]  # [K, G]
        spec = m * metal + (1.0 - m) * e_d[:, None]
        total, colours = 0.0, []
        for ch in range(3):
            error = base + spec - kd[ch] - lobe[:, ch:ch + 1]
            per_colour = (w @ (error ** 2 + lobe_fit.SPLIT_WEIGHT * ((base - kd[ch]) ** 2 + (spec - lobe[:, ch:ch + 1]) ** 2))
                          + lobe_fit.MEAN_WEIGHT * (w @ error) ** 2) / max(float(w @ (kd[ch] + lobe[:, ch]) ** 2), 1e-12)
            total += per_colour.min()
            colours.append(lobe_fit.COLOR_GRID[np.argmin(per_colour)])
        got, got_colours = cost(m, e_d)
        assert got[0] == pytest.approx(total, rel=1e-10) and list(got_colours[0]) == colours


def test_best_costs_of_many_metalnesses_equal_the_cost_of_each():
    params = published.loew2012_parameters("gold-metallic-paint")
    mu, w = lobe_fit.view_cosines()
    kd, lobe = lobe_fit.abc_albedo(params, mu)
    ggx = lobe_fit._GGXAlbedo.of(0.15, mu)
    cost = lobe_fit._AlbedoCost(ggx.metal(lobe_fit.COLOR_GRID), w, kd, lobe)
    e_d = ggx.dielectric(1.6)
    many = cost.best_costs(lobe_fit.METALLIC_GRID, e_d)
    np.testing.assert_allclose(many, cost(lobe_fit.METALLIC_GRID, e_d)[0], rtol=1e-12)


def test_lobe_shape_on_the_half_grid_is_the_fit_over_the_whole_grid():
    params = published.loew2012_parameters("blue-acrylic")
    ti, tr = lobe_fit._fit_grid()
    half_ti, half_tr = lobe_fit._half_fit_grid()
    l, v = inplane_directions(ti, tr)
    hl, hv = inplane_directions(half_ti, half_tr)
    cos_i, half_cos = np.cos(np.radians(ti)), np.cos(np.radians(half_ti))
    whole = np.sum(eq4_weights(tr)[:, None] * np.log1p(cos_i[:, None] * evaluate(params, l, v)) ** 2)
    half = np.sum((2.0 * eq4_weights(half_tr))[:, None]
                  * np.log1p(half_cos[:, None] * evaluate(params, hl, hv)) ** 2)
    assert half == pytest.approx(whole, rel=1e-12)
    assert len(half_ti) < len(ti) / 2
