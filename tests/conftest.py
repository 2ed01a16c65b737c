"""Shared test set-up: the suite never reads or writes the user's ~/.cache/brdfx."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def private_cache(tmp_path_factory):
    """Point $BRDFX_CACHE (fits, derived results) at a folder of this test session."""
    mp = pytest.MonkeyPatch()
    mp.setenv("BRDFX_CACHE", str(tmp_path_factory.mktemp("brdfx-cache")))
    yield
    mp.undo()


INTERNAL_ERROR = "internal error"
"""What the command line prints for a bug (exit 3); bad input must always end in exit 1 or 2."""


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Fail any test whose captured output (a CLI run's stdout/stderr) reports an internal error."""
    outcome = yield
    report = outcome.get_result()
    if report.when == "call" and report.passed and INTERNAL_ERROR in report.capstdout + report.capstderr:
        report.outcome = "failed"
        report.longrepr = f"the test's output reports {INTERNAL_ERROR!r} (a bug, exit 3)"


@pytest.fixture(autouse=True)
def no_internal_error_in_capsys(monkeypatch):
    """The output a test reads through capsys/capfd is searched too (it never reaches the report)."""
    original = pytest.CaptureFixture.readouterr

    def readouterr(self):
        result = original(self)
        assert INTERNAL_ERROR not in str(result.out) + str(result.err), result.err
        return result

    monkeypatch.setattr(pytest.CaptureFixture, "readouterr", readouterr)


@pytest.fixture(scope="session")
def abc_dir(tmp_path_factory):
    """An RGB ABC artifact (the published gold metallic paint fit); tests copy it before changing it."""
    import brdfx.artifact.document as artifact
    import brdfx.materials.loew2012 as published

    return artifact.write_abc_artifact(published.loew2012_parameters("gold-metallic-paint"),
                                       tmp_path_factory.mktemp("v") / "gold.brdfx", name="gold-metallic-paint")


@pytest.fixture(scope="session")
def rgb_hybrid_dir(tmp_path_factory):
    """An RGB hybrid artifact (gold metallic paint's ABC fit times a degree-2 correction); tests copy it first."""
    import brdfx
    import brdfx.artifact.document as artifact
    from brdfx.fitting.hybrid import fit_rgb_hybrid

    m = brdfx.materials.load("merl/gold-metallic-paint")
    hybrid = fit_rgb_hybrid(m, brdfx.fit_abc(m).parameters, degrees=(2, 2))
    return artifact.write_rgb_hybrid_artifact(hybrid, tmp_path_factory.mktemp("h") / "gmp.brdfx", name="gmp")


@pytest.fixture(scope="session")
def spectral_dir(tmp_path_factory):
    """A spectral ABC artifact, 31 wavelengths 400-700 nm."""
    import numpy as np

    import brdfx.artifact.document as artifact
    import brdfx.model.abc as abc_model

    wl = np.arange(400.0, 701.0, 10.0)
    params = abc_model.ABCParameters(kd=np.linspace(0.05, 0.4, 31), A=np.linspace(3, 1, 31), B=2e4, C=0.9, eta=1.5,
                                     channels=tuple(f"{w:g}nm" for w in wl), wavelengths_nm=wl)
    return artifact.write_abc_artifact(params, tmp_path_factory.mktemp("s") / "s.brdfx", name="s")


@pytest.fixture(scope="session")
def mlp_dir(tmp_path_factory):
    """An MLP artifact whose graph is tests/mlp_graph.py's network."""
    import brdfx.artifact.document as artifact
    import mlp_graph

    return artifact.write_artifact(tmp_path_factory.mktemp("m") / "m.brdfx", name="m", kind="mlp",
                                   onnx_bytes=mlp_graph.mlp_bytes(), signature="in-plane", model=mlp_graph.MODEL,
                                   metrics={}, provenance={"source": "simulated"})


def pytest_unconfigure(config):
    """Silence ~20 lines of 'nanobind: leaked ...' at the end of the run at their source.

    colour-science's ``colour.io.image`` binds OpenImageIO's ``ImageSpec`` type as a module global when it is
    imported (OpenImageIO is a nanobind extension). With torch also loaded in the process, that binding
    outlives nanobind's exit-time check (which runs after module teardown), so nanobind reports OpenImageIO's
    types and functions as leaked although nothing leaks. Dropping that one global at the end of the session
    releases them in time; colour's OpenImageIO functions import ``ImageSpec`` again locally when called.
    """
    import sys

    image = sys.modules.get("colour.io.image")
    if image is not None:
        vars(image).pop("ImageSpec", None)
