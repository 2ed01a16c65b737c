"""The fit cache (issue 9): a key that covers the input's content, every option and the fitting code."""

import shutil

import pytest

import brdfx.pipeline as pipeline
from brdfx.materials import load as load_material


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BRDFX_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _entries(cache):
    return sorted(p.name for p in (cache / "artifacts").iterdir())


@pytest.fixture
def meas_file(tmp_path):
    path = tmp_path / "sample.meas"
    load_material("merl/nylon").save(path)
    return path


def test_the_same_input_hits_the_cache(cache, meas_file, caplog):
    first = pipeline.material_artifact(str(meas_file))
    caplog.clear()
    again = pipeline.material_artifact(str(meas_file))
    assert again.id == first.id and _entries(cache) == [first.path.name]
    assert "fitting" not in caplog.text


def test_a_changed_file_misses_the_cache(cache, meas_file, tmp_path):
    first = pipeline.material_artifact(str(meas_file))
    m = load_material(str(meas_file))
    m.subset(m.theta_i != 0).save(meas_file)  # same name, other content
    second = pipeline.material_artifact(str(meas_file))
    assert second.path != first.path and len(_entries(cache)) == 2


def test_a_changed_option_misses_the_cache(cache):
    a = pipeline.material_artifact("merl/nylon")
    b = pipeline.material_artifact("merl/nylon", plan="DS4")
    assert a.path != b.path and b.document["metrics"]["plan"] == "DS4"


def test_a_changed_fit_version_misses_the_cache(cache, monkeypatch):
    a = pipeline.material_artifact("merl/nylon")
    monkeypatch.setattr(pipeline, "FIT_VERSION", "another-fitting-code")
    b = pipeline.material_artifact("merl/nylon")
    assert a.path != b.path and len(_entries(cache)) == 2


def test_fit_version_hashes_the_fitting_code(tmp_path, monkeypatch):
    """Editing a file the fit depends on changes FIT_VERSION (checked on a copy of the package)."""
    copy = tmp_path / "pkg"
    shutil.copytree(pipeline._PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(pipeline, "_PACKAGE", copy)
    pipeline._fit_version.cache_clear()
    before = pipeline._fit_version()
    fitting = copy / "fitting" / "abc.py"
    fitting.write_text(fitting.read_text() + "\n# a change\n")
    pipeline._fit_version.cache_clear()
    after = pipeline._fit_version()
    pipeline._fit_version.cache_clear()
    assert before != after


def test_the_cache_lives_in_the_platform_cache_dir_unless_overridden(monkeypatch):
    import platformdirs

    monkeypatch.delenv("BRDFX_CACHE")
    assert pipeline.cache_root() == __import__("pathlib").Path(platformdirs.user_cache_dir("brdfx"))
