"""The ABC model against an independent high-precision transcription of its defining formulas."""

import mpmath as mp
import numpy as np
import pytest

from brdfx.model.abc import ABCParameters, evaluate, evaluate_inplane
from brdfx.materials.loew2012 import loew2012_parameters

mp.mp.dps = 50


def reference_abc(p: ABCParameters, l, v, channel: int) -> float:
    """The reference-data README's formula, term by term, in 50-digit arithmetic."""
    l = [mp.mpf(float(x)) for x in l]
    v = [mp.mpf(float(x)) for x in v]
    if l[2] <= 0 or v[2] <= 0:
        return 0.0
    H = [a + b for a, b in zip(l, v)]
    n = mp.sqrt(sum(x * x for x in H))
    h = [x / n for x in H]
    nh, nl, nv = h[2], l[2], v[2]
    vh = sum(a * b for a, b in zip(v, h))
    c = min(max(vh, mp.mpf(0)), mp.mpf(1))
    eta = mp.mpf(p.eta)
    g = mp.sqrt(eta ** 2 + c ** 2 - 1)
    F = mp.mpf("0.5") * ((g - c) / (g + c)) ** 2 * (1 + ((c * (g + c) - 1) / (c * (g - c) + 1)) ** 2)
    G = min(mp.mpf(1), 2 * nh * nl / vh, 2 * nh * nv / vh)
    D = mp.mpf(p.A[channel]) / (1 + mp.mpf(p.B) * (1 - nh)) ** mp.mpf(p.C)
    k = 1 / mp.pi if p.convention == "loew2012" else mp.mpf(1)
    return float(mp.mpf(p.kd[channel]) / mp.pi + k * F * D * G / (nl * nv))


def random_hemisphere(rng, n):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v


@pytest.mark.parametrize("material", ["gold-metallic-paint", "tungsten-carbide", "blue-acrylic", "aluminium"])
def test_published_fits_evaluate_exactly_as_their_convention(material):
    p = loew2012_parameters(material)
    rng = np.random.default_rng(1)
    l, v = random_hemisphere(rng, 40), random_hemisphere(rng, 40)
    f = evaluate(p, l, v)
    for k in range(len(l)):
        for c in range(3):
            assert f[k, c] == pytest.approx(reference_abc(p, l[k], v[k], c), rel=1e-10, abs=1e-300)


def test_paper_convention_differs_by_pi_on_the_specular_term_only():
    p = loew2012_parameters("gold-metallic-paint")
    q = ABCParameters(p.kd, p.A, p.B, p.C, p.eta, convention="chitnis2024")
    ti, tr = np.array([-30.0, -30.0]), np.array([-30.0, 40.0])
    diffuse = p.kd / np.pi
    spec_p = evaluate_inplane(p, ti, tr) - diffuse
    spec_q = evaluate_inplane(q, ti, tr) - diffuse
    np.testing.assert_allclose(spec_q, np.pi * spec_p, rtol=1e-12)


def test_near_specular_has_no_cancellation_with_huge_B():
    p = ABCParameters([0.0] * 3, [1.0] * 3, B=3.0e6, C=1.1, eta=1.5, convention="chitnis2024")
    base = np.radians(35.0)
    for offset in (0.0, 1e-9, 1e-7, 1e-6, 1e-4):
        l = np.array([[-np.sin(base), 0.0, np.cos(base)]])
        t = base + offset
        v = np.array([[np.sin(t) * np.cos(0.3), np.sin(t) * np.sin(0.3) * 0 + 1e-7, np.cos(t)]])
        v /= np.linalg.norm(v)
        assert evaluate(p, l, v)[0, 0] == pytest.approx(reference_abc(p, l[0], v[0], 0), rel=1e-9)


def test_zero_below_the_horizon_and_inplane_mirror_peak():
    p = loew2012_parameters("tungsten-carbide")
    l = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, -0.8]])
    v = np.array([[0.0, 0.6, -0.8], [0.0, 0.0, 1.0]])
    assert np.all(evaluate(p, l, v) == 0.0)
    tr = np.arange(-60.0, 61.0)
    f = evaluate_inplane(p, np.full_like(tr, 20.0), tr)[:, 0]
    assert tr[np.argmax(f)] == 20.0  # the mirror direction is theta_r = theta_i


def test_parameters_round_trip_through_dict():
    p = loew2012_parameters("blue-acrylic")
    q = ABCParameters.from_dict(p.to_dict())
    assert q.to_dict() == p.to_dict()
