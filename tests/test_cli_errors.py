"""Bad input through the real command line: one line on stderr naming the problem, exit 2, no traceback,
nothing written."""

import subprocess
import sys

import pytest

from brdfx.cli.main import main

HEADER = "theta_i,theta_r,r,g,b\n"


def bad_files(tmp_path):
    cases = {
        "missing_column.csv": ("theta_i,theta_r,r,g\n10,20,0.1,0.1\n", "column"),
        "non_numeric.csv": (HEADER + "10,20,0.1,abc,0.1\n", "line 2"),
        "nan.csv": (HEADER + "10,20,nan,0.1,0.1\n", "NaN"),
        "negative.csv": (HEADER + "10,20,-0.1,0.1,0.1\n", "negative"),
        "grazing.csv": (HEADER + "95,20,0.1,0.1,0.1\n", "90"),
        "duplicate.csv": (HEADER + "10,20,0.1,0.1,0.1\n10,20,0.1,0.1,0.1\n", "duplicate"),
        "grid.csv": ("theta_i,theta_r,410nm,400nm\n10,20,0.1,0.1\n", "increasing"),
        "empty.csv": ("", "empty"),
    }
    for name, (text, _) in cases.items():
        (tmp_path / name).write_text(text)
    import struct

    (tmp_path / "truncated.binary").write_bytes(struct.pack("<3i", 90, 90, 180) + b"\x00" * 100)
    (tmp_path / "wrong_dims.binary").write_bytes(struct.pack("<3i", 90, 90, 90) + b"\x00" * 100)
    cases["truncated.binary"] = ("", "truncated")
    cases["wrong_dims.binary"] = ("", "dimensions")
    return {tmp_path / name: hint for name, (_, hint) in cases.items()}


def test_bad_files_fail_with_one_line_and_exit_2(tmp_path, capsys):
    for path, hint in bad_files(tmp_path).items():
        before = sorted(p.name for p in tmp_path.iterdir())
        assert main(["fit", str(path)]) == 2, path
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert path.name in err and hint.lower() in err.lower(), (path.name, err)
        assert "Traceback" not in err
        assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_problems_found_after_reading_a_file_name_the_file(tmp_path, capsys):
    rgb = tmp_path / "rgb.csv"
    rgb.write_text(HEADER + "".join(f"{ti},{tr},0.1,0.2,0.3\n" for ti in (-30, 0, 30) for tr in range(-60, 61, 5)))
    for args, hint in ((["--spectral"], "a spectral fit needs a spectral measurement"),
                       (["--plan", "DS1"], "has no sample at")):
        assert main(["fit", str(rgb), *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{rgb}: " in err and hint in err, err


@pytest.mark.parametrize("args,hint", [
    (["fit", "no-such-material"], "unknown material"),
    (["fit", "merl/no-such"], "no MERL material"),
    (["fit", "gold", "--plan", "DS7"], "unknown plan"),
    (["fit", "loew2012/nylon"], "published parameter set"),
    (["plan", "show", "missing.csv"], "missing.csv"),
])
def test_unknown_names_fail_with_one_line(args, hint, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and hint in err, err


def test_unwritable_output_leaves_nothing(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    assert main(["fit", "merl/nylon", "--plan", "DS4", "-o", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert blocker.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_real_process_prints_no_traceback(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text(HEADER + "10,20,0.1,inf,0.1\n")
    r = subprocess.run([sys.executable, "-m", "brdfx", "fit", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "bad.csv" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""


def test_a_failed_folder_write_leaves_no_new_parent_folders(tmp_path):
    from brdfx.errors import BrdfxError
    from brdfx.fileio import write_folder

    def build(tmp):
        (tmp / "half.png").write_bytes(b"x")
        raise BrdfxError("build failed")

    with pytest.raises(BrdfxError, match="build failed"):
        write_folder(tmp_path / "new" / "deeper" / "study", build, marker="study.json", what="a study folder")
    assert list(tmp_path.iterdir()) == []


def test_without_dask_batch_names_the_extra_and_the_study_runs_in_one_process(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the batch extra were not installed
    assert main(["batch", "fit", "gold", "-o", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'brdfx[batch]'" in err
    assert main(["study", "acquisition", "gold", "cn", "--budgets", "6", "--random-plans", "1", "-o",
                 str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    assert "Dask workers" not in err and "[2/2] cn" in err
