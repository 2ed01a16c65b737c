import csv
import json

import numpy as np
import pytest

import brdfx.studies.ablation as study
from brdfx.model.abc import evaluate_inplane
from brdfx.cli.main import main
from brdfx.materials.merl_nbrdf import inplane_measurement
from brdfx.model.metrics import eq4_cost, glossy_rrmse_by_incidence
from brdfx.materials.loew2012 import loew2012_parameters


@pytest.fixture(scope="module")
def nylon_study():
    return study.ablation(["merl/nylon"], ("DS1", "DS3", "DS4"), progress=None)


def test_ablation_evaluates_every_fit_on_all_ds1_samples(nylon_study):
    (st,) = nylon_study
    assert [f.label for f in st.fits] == ["DS1", "DS3", "DS4", "loew2012"]
    m = inplane_measurement("nylon")
    for f in st.fits:
        assert f.evaluation["n_samples"] == len(m) == 909
        pred = evaluate_inplane(f.parameters, m.theta_i, m.theta_r)
        want = glossy_rrmse_by_incidence(m.theta_i, m.theta_r, pred, m.values)
        assert f.evaluation["glossy_rrmse"] == pytest.approx(want["overall"], rel=1e-12)
        assert f.evaluation["cost"] == pytest.approx(eq4_cost(m.theta_i, m.theta_r, pred, m.values), rel=1e-12)
        assert len(f.evaluation["glossy_rrmse_by_incidence"]) == 25
    pub = st.fits[-1]
    assert pub.fit is None and pub.parameters.B == loew2012_parameters("nylon").B


def test_write_ablation_writes_readable_figures_and_tables(nylon_study, tmp_path):
    import matplotlib.image

    out = study.write_ablation(nylon_study, tmp_path / "abl")
    names = sorted(p.name for p in out.iterdir())
    assert names == ["ablation.csv", "ablation.md", "delta-e00-boxplots.png", "fit-merl_nylon.png",
                     "rrmse-boxplots.png", "rrmse-vs-incidence.png", "study.json"]
    for png in out.glob("*.png"):
        img = matplotlib.image.imread(png)
        assert img.shape[0] > 200 and img.shape[1] > 300 and img.std() > 0.01   # not blank
    rows = list(csv.DictReader((out / "ablation.csv").open()))
    assert [r["fit"] for r in rows] == ["DS1", "DS3", "DS4", "loew2012"]
    assert float(rows[0]["glossy_rrmse"]) == pytest.approx(nylon_study[0].fits[0].evaluation["glossy_rrmse"])
    want = nylon_study[0].fits[0].evaluation["appearance"]["delta_e00_mean"]
    assert float(rows[0]["delta_e00_mean"]) == pytest.approx(want, rel=1e-3) and want > 0
    doc = json.loads((out / "study.json").read_text())
    assert doc["study"] == "ablation" and len(doc["fits"]) == 4


def test_compare_with_published_counts_its_rows():
    summary = study.compare_with_published(["chrome", "nylon", "pvc"], progress=None)
    assert summary["n_materials"] == 3 and summary["converged"] == 3
    rows = summary["rows"]
    assert summary["rrmse_at_least_as_good"] == sum(r["fit_rrmse"] <= r["published_rrmse"] for r in rows)
    assert summary["cost_at_least_as_good"] == 3       # Eq. 4 is what the fit minimises
    m = inplane_measurement("pvc")
    pub = evaluate_inplane(loew2012_parameters("pvc"), m.theta_i, m.theta_r)
    want = glossy_rrmse_by_incidence(m.theta_i, m.theta_r, pub, m.values)["overall"]
    assert rows[2]["published_rrmse"] == pytest.approx(want, rel=1e-12)
    assert summary["median_fit_rrmse"] == pytest.approx(np.median([r["fit_rrmse"] for r in rows]))


def test_study_commands(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["study", "merl-vs-published", "chrome", "merl/nylon", "-o", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["n_materials"] == 2 and "rows" not in doc
    assert captured.err.count("\n") == 2                  # one progress line per fit
    assert (out / "merl-vs-published.png").stat().st_size > 10_000
    assert len(list(csv.DictReader((out / "merl-vs-published.csv").open()))) == 2


@pytest.mark.parametrize("argv, message", [
    (["study", "ablation"], "name at least one material"),
    (["study", "ablation", "nothing-like-this"], "unknown material"),
    (["study", "ablation", "gold", "--plans", "DS1,DS8"], "unknown plan"),
    (["study", "ablation", "gold", "--plans", ","], "name at least one plan"),
    (["study", "merl-vs-published", "no-such"], "no MERL material"),
])
def test_study_bad_input_exits_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_study_refuses_an_output_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert main(["study", "merl-vs-published", "pvc", "-o", str(target)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert target.read_text() == "x"


def test_study_refuses_an_unwritable_output_before_fitting(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    assert main(["study", "ablation", "merl/nylon", "-o", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write" in err, err  # no progress lines: no fit was run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_ablation_json_is_one_document(tmp_path, capsys):
    out = tmp_path / "abl"
    assert main(["study", "ablation", "merl/nylon", "--plans", "DS1,DS4", "-o", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["study"] == "ablation" and doc["output"] == str(out)
    assert [r["fit"] for r in doc["rows"]] == ["DS1", "DS4", "loew2012"]
    assert json.loads((out / "study.json").read_text())["rows"] == doc["rows"]


def test_ablation_of_a_file_off_the_plan_names_the_file(tmp_path, capsys):
    path = tmp_path / "coarse.csv"  # theta_r every 10 degrees: not on DS1's pairs
    path.write_text("theta_i,theta_r,r,g,b\n" + "".join(f"{ti},{tr},0.1,0.2,0.3\n" for ti in (-30, 0, 30)
                                                         for tr in range(-60, 61, 10)))
    assert main(["study", "ablation", str(path), "-o", str(tmp_path / "abl")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: " in err and "has no sample at" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["coarse.csv"]
