"""Bounded fuzzing (hypothesis) of every reader and of artifacts: damaged input gives exit 0, 1 or 2, one line,
no warning, no file left behind, and accepted values are finite and >= 0 (``benchmarks/fuzz.py`` runs the
same targets for longer)."""

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fuzz_targets as targets
from brdfx.measurement.core import Measurement

EXAMPLES = 200
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
JOURNAL_HEADER = Path(__file__).resolve().parents[1] / "schemas" / "examples" / "journal-record" / "valid" / "header.json"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@FUZZ
@given(data=targets.plain_csv())
def test_plain_csv(folder, data):
    targets.check_measurement_file(folder, "p.csv", data)


@FUZZ
@given(data=targets.gcms_csv())
def test_gcms_csv(folder, data):
    targets.check_measurement_file(folder, "g.csv", data)


MEAS = Measurement(theta_i=[0.0, 30.0], theta_r=[10.0, -20.0], values=[[0.1, 0.2], [0.3, 0.4]],
                   wavelengths_nm=[400.0, 410.0], name="fuzz", provenance={"source": "simulated"}).to_document()


@FUZZ
@given(data=st.data())
def test_meas_documents(folder, data):
    targets.check_meas(folder, MEAS, data.draw)


@FUZZ
@given(data=st.data())
def test_journals(folder, data):
    reading = {"time": "t", "pixels": [100.0, 101.0], "bands": [10.0, 11.0, 12.0]}
    records = [json.loads(JOURNAL_HEADER.read_text()), {"type": "dark", **reading},
               {"type": "white", "theta_i": 0, "theta_r": 45, **reading},
               {"type": "sample", "index": 0, "theta_i": 30, "theta_r": 30, **reading}, {"type": "end", "time": "t"}]
    targets.check_journal(folder, records, data.draw)


@settings(FUZZ, max_examples=EXAMPLES // 2)
@given(data=st.data(), kind=st.sampled_from(["abc", "rgb-hybrid"]))
def test_artifact_documents(folder, abc_dir, rgb_hybrid_dir, data, kind):
    targets.check_artifact_document(folder, abc_dir if kind == "abc" else rgb_hybrid_dir, data.draw)


@settings(FUZZ, max_examples=EXAMPLES // 2)
@given(data=st.data(), kind=st.sampled_from(["abc", "mlp"]))
def test_graph_surgeries(folder, abc_dir, mlp_dir, data, kind):
    source, extra = (abc_dir, []) if kind == "abc" else (mlp_dir, ["--wavelength", "500"])
    targets.check_graph_surgery(folder, source, data.draw, ["--theta-i", "10,30", "--theta-r", "10,-40", *extra])
