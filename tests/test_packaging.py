"""A plain `pip install .` gives a working brdfx outside the source tree (schemas, data, converters shipped)."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(out), str(ROOT)], check=True, capture_output=True)
    (whl,) = out.glob("brdfx-*.whl")
    return whl


def test_wheel_ships_schemas_data_and_converters(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "brdfx/schemas/measurement.schema.json" in names
    assert "brdfx/schemas/common.schema.json" in names
    assert "brdfx/data/merl_nbrdf_weights.npz" in names
    assert "brdfx/data/loew2012_abc_params.csv" in names
    assert "brdfx/converters/__init__.py" in names
    assert any(n.startswith("brdfx-") and n.endswith("entry_points.txt") for n in names)


def test_installed_wheel_runs_outside_the_source_tree(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(target))
    code = ("import brdfx, sys; from pathlib import Path\n"
            f"assert Path(brdfx.__file__).is_relative_to({str(target)!r}), brdfx.__file__\n"
            "from brdfx.materials.merl_nbrdf import inplane_measurement\n"
            "m = inplane_measurement('blue-acrylic'); p = m.save('x.meas')\n"
            "from brdfx.measurement.core import Measurement\n"
            "assert Measurement.load(p) == m\n"
            "from brdfx.materials.loew2012 import loew2012_parameters; loew2012_parameters('nylon')\n"
            "import brdfx.converters\n"
            "print('OK', len(m))")
    r = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "OK 909"
    r = subprocess.run([sys.executable, "-m", "brdfx", "plan", "show", "DS4"], cwd=work, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0 and "28*" in r.stdout
