"""brdfx batch on a real multi-process Dask cluster: isolation, duplicates, a killed worker, resumption."""

import json
import os
import shutil
import signal

import numpy as np
import pytest

import brdfx
from brdfx import batch
from brdfx.artifact.validate import validate_path
from brdfx.cli.main import main
from brdfx.materials import load as load_measurement

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """Two good RGB measurements, a renamed copy of one, a spectral one and a corrupt CSV."""
    folder = tmp_path_factory.mktemp("mixed")
    load_measurement("merl/blue-rubber").save(folder / "rubber.meas")
    load_measurement("merl/alum-bronze").save(folder / "bronze.meas")
    shutil.copy(folder / "rubber.meas", folder / "rubber-copy.meas")
    gold = load_measurement("gold")
    gold.save(folder / "gold.meas")
    (folder / "broken.csv").write_text("theta_i,theta_r,R,G,B\n10,20,0.1,0.2\nnot,a,number,at,all\n")
    (folder / "notes.md").write_text("not a measurement: ignored\n")
    return folder


def by_name(rows):
    return {os.path.basename(r["material"]): r for r in rows}


def test_fit_and_export_over_a_mixed_folder(client, mixed, tmp_path):
    rows = batch.run([str(mixed)], "fit", client, output=tmp_path / "fit")
    assert [os.path.basename(r["material"]) for r in rows] == \
        ["broken.csv", "bronze.meas", "gold.meas", "rubber-copy.meas", "rubber.meas"]
    got = by_name(rows)
    assert got["broken.csv"]["status"] == "failed" and "\n" not in got["broken.csv"]["error"]
    assert got["broken.csv"]["error"].startswith(str(mixed / "broken.csv"))
    # the renamed copy has the same content key: fitted once, reported as a duplicate with the same outputs
    assert got["rubber.meas"]["status"] == "duplicate" and got["rubber-copy.meas"]["status"] == "done"
    assert got["rubber.meas"]["output"] == got["rubber-copy.meas"]["output"]
    # the workers' Eq. 5 errors are those of an in-process fit
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # as the workers run
        expected = brdfx.fit(load_measurement(str(mixed / "bronze.meas"))).metrics
    assert got["bronze.meas"]["eq5"] == pytest.approx(expected["glossy_rrmse"], rel=1e-9)
    assert got["bronze.meas"]["de00"] == pytest.approx(expected["appearance"]["delta_e00_mean"], rel=1e-9)
    assert len({r["worker"] for r in rows if r["status"] == "done"}) >= 1
    folders = sorted(p.name for p in (tmp_path / "fit").iterdir() if p.is_dir())
    assert len(folders) == 3 and all((tmp_path / "fit" / f / "record.json").is_file() for f in folders)
    for r in rows:
        if r["status"] == "done":
            art = next((tmp_path / "fit" / r["key"]).glob("*.brdfx"))
            assert validate_path(art).ok and (tmp_path / "fit" / r["key"] / "thumbnail.png").stat().st_size > 500
    summary = json.loads((tmp_path / "fit" / "summary.json").read_text())
    assert len(summary) == 5
    csv_lines = (tmp_path / "fit" / "summary.csv").read_text().splitlines()
    assert csv_lines[0].startswith("material,name,task,status,eq5,de00") and len(csv_lines) == 6
    report = (tmp_path / "fit" / "report.html").read_text()
    order = [report.index(os.path.basename(n)) for n in ("broken.csv", "bronze.meas", "gold.meas")]
    eq5 = {n: got[n]["eq5"] for n in ("bronze.meas", "gold.meas")}
    assert order[0] < min(order[1:])  # failures first, then the larger Eq. 5 error
    assert (order[1] < order[2]) == (eq5["bronze.meas"] > eq5["gold.meas"])
    assert "thumbnail.png" in report

    rows = batch.run([str(mixed / "bronze.meas"), str(mixed / "gold.meas")], "export", client, output=tmp_path / "x",
                     options={"formats": ["artifact"]})
    assert [r["status"] for r in rows] == ["done", "done"]
    assert rows[0]["files"] == ["bronze.brdfx"]
    assert rows[1]["files"] == ["gold-spectral.brdfx", "gold.brdfx"]  # a spectral measurement: both ABC kinds
    for r in rows:
        assert all(validate_path(tmp_path / "x" / r["key"] / f).ok for f in r["files"])


def test_train_over_spectral_and_rgb_files(client, mixed, tmp_path):
    rows = batch.run([str(mixed / "gold.meas"), str(mixed / "bronze.meas")], "train", client, output=tmp_path,
                     options={"epochs": 2})
    gold, bronze = rows
    assert gold["status"] == "done" and 0 < gold["eq5"] < 1 and gold["thumbnail"] is None
    assert validate_path(tmp_path / gold["key"] / gold["files"][0]).ok
    assert bronze["status"] == "failed" and "spectral" in bronze["error"]


def test_a_worker_killed_mid_batch_loses_no_material(client, tmp_path):
    """Three materials per Dask task: a task lost with its worker reruns, skipping members it had finished."""
    names = [f"merl/{n}" for n in ("blue-rubber", "alum-bronze", "gold-paint", "red-plastic", "white-paint",
                                   "black-obsidian", "green-acrylic", "violet-rubber")]
    pids = list(client.run(os.getpid).values())
    killed = []

    def kill_one(row):
        if not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    rows = batch.run(names, "fit", client, output=tmp_path, thumbnails=False, group=3, on_row=kill_one)
    assert killed and [r["material"] for r in rows] == names
    assert all(r["status"] == "done" for r in rows), [r["error"] for r in rows]
    folders = [p for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith(".")]
    assert sorted(p.name for p in folders) == sorted(r["key"] for r in rows)  # each material exactly once
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed worker


def test_an_interrupted_batch_resumes_where_it_stopped(client, tmp_path):
    names = [f"merl/{n}" for n in ("blue-rubber", "alum-bronze", "gold-paint", "red-plastic", "white-paint")]
    seen = []

    def interrupt(row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        batch.run(names, "fit", client, output=tmp_path, thumbnails=False, on_row=interrupt)
    rows = batch.run(names, "fit", client, output=tmp_path, thumbnails=False)
    status = [r["status"] for r in rows]
    assert status.count("skipped") >= 2 and set(status) <= {"skipped", "done"}
    done_before = {r["material"] for r in seen}
    assert all(r["status"] == "skipped" for r in rows if r["material"] in done_before)
    assert np.allclose([r["eq5"] for r in rows if r["material"] in done_before], [r["eq5"] for r in seen])


def test_cli_on_a_scheduler_address(client, mixed, tmp_path, capsys, monkeypatch):
    address = client.scheduler.address
    code = main(["batch", "fit", str(mixed / "*.meas"), str(mixed / "broken.csv"), "-o", str(tmp_path),
                 "--scheduler", address, "--no-thumbnails"])
    out, err = capsys.readouterr()
    assert code == 1  # one material failed
    assert "5 materials: 3 done, 1 duplicate, 1 failed" in out and f"workers at {address}" in err
    # stderr is not a terminal here: no bar (no carriage returns), the failure still has its line
    failed = [line for line in err.splitlines() if line.startswith("failed  ")]
    assert "\r" not in err and len(failed) == 1 and "broken.csv" in failed[0]
    assert "broken.csv" in out.split("worst first")[1].splitlines()[1]
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)  # the same cluster, named by the environment
    assert main(["batch", "fit", str(mixed / "bronze.meas"), "-o", str(tmp_path / "env"), "--no-thumbnails"]) == 0
    assert f"workers at {address}" in capsys.readouterr().err
    assert main(["batch", "fit", "merl/no-such-*", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "matches no file and no built-in material" in err
    assert main(["batch", "validate", str(mixed), "--epochs", "3", "-o", str(tmp_path)]) == 2
    assert "takes no --epochs" in capsys.readouterr().err


def test_the_embedded_cluster_leaves_glibc_free_to_reuse_memory(monkeypatch):
    """Dask's nannies set MALLOC_TRIM_THRESHOLD_=65536 by default, which fixes glibc's mmap threshold at
    128 KiB (every numpy temporary of a fit an mmap + page faults): brdfx's embedded cluster does not."""
    from brdfx.batch.runner import local_cluster

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    import dask

    assert dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"] == 65536
    with local_cluster(1) as cluster, distributed.Client(cluster) as c:
        seen = c.run(lambda: (os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OMP_NUM_THREADS")))
    assert list(seen.values()) == [(None, "1")]  # Dask's other worker settings kept
