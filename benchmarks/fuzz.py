"""A longer fuzz campaign over the targets of ``tests/fuzz_targets.py`` (the suite runs 100-200 examples each).

Every target feeds damaged input to brdfx -- plain and goniospectrophotometer CSVs, ``.meas`` documents,
acquisition journals, ``artifact.json`` documents and re-sealed graph surgeries -- and checks the
contract: exit 0, 1 or 2, at most one stderr line, no warning, no file left behind, accepted values
finite and >= 0. Hypothesis shrinks a failure to a minimal example, printed with the target's name.

Run: ``.venv/bin/python benchmarks/fuzz.py [--examples 5000] [--seed 0] [--target NAME ...]``
(about 1-3 ms per reader example and 30-60 ms per artifact example on one free core).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import fuzz_targets as targets  # noqa: E402
import mlp_graph  # noqa: E402


def _counted(check, count: list):
    def run(example):
        count[0] += 1
        check(example)

    return run


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=5000, help="examples per target (default 5000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--target", action="append", help="run only these targets (default: all)")
    args = parser.parse_args()

    import brdfx.artifact.document as artifact
    import brdfx.materials.loew2012 as published
    from brdfx.measurement.core import Measurement

    work = Path(tempfile.mkdtemp(prefix="brdfx-fuzz-"))
    folder = work / "inputs"
    folder.mkdir()
    abc_dir = artifact.write_abc_artifact(published.loew2012_parameters("alum-bronze"), work / "alum.brdfx", name="alum")
    mlp_dir = artifact.write_artifact(work / "m.brdfx", name="m", kind="mlp", onnx_bytes=mlp_graph.mlp_bytes(),
                                      signature="in-plane", model=mlp_graph.MODEL, metrics={},
                                      provenance={"source": "simulated"})
    meas = Measurement(theta_i=[0.0, 30.0], theta_r=[10.0, -20.0], values=[[0.1, 0.2], [0.3, 0.4]],
                       wavelengths_nm=[400.0, 410.0], name="fuzz", provenance={"source": "simulated"}).to_document()
    header = json.loads((ROOT / "schemas/examples/journal-record/valid/header.json").read_text())
    reading = {"time": "t", "pixels": [100.0, 101.0], "bands": [10.0, 11.0, 12.0]}
    records = [header, {"type": "dark", **reading}, {"type": "white", "theta_i": 0, "theta_r": 45, **reading},
               {"type": "sample", "index": 0, "theta_i": 30, "theta_r": 30, **reading}, {"type": "end", "time": "t"}]
    three = ["--theta-i", "10,30", "--theta-r", "10,-40"]
    campaign = {
        "plain-csv": (targets.plain_csv(), lambda d: targets.check_measurement_file(folder, "p.csv", d)),
        "gcms-csv": (targets.gcms_csv(), lambda d: targets.check_measurement_file(folder, "g.csv", d)),
        "meas": (st.data(), lambda d: targets.check_meas(folder, meas, d.draw)),
        "journal": (st.data(), lambda d: targets.check_journal(folder, records, d.draw)),
        "artifact-document": (st.data(), lambda d: targets.check_artifact_document(folder, abc_dir, d.draw)),
        "graph-surgery-abc": (st.data(), lambda d: targets.check_graph_surgery(folder, abc_dir, d.draw, three)),
        "graph-surgery-mlp": (st.data(), lambda d: targets.check_graph_surgery(
            folder, mlp_dir, d.draw, three + ["--wavelength", "500"])),
    }
    failed = 0
    print(f"{'target':<20} {'examples':>8} {'seconds':>8}  result")
    for name, (strategy, check) in campaign.items():
        if args.target and name not in args.target:
            continue
        count = [0]
        test = settings(max_examples=args.examples, deadline=None, database=None,
                        suppress_health_check=list(HealthCheck))(seed(args.seed)(given(strategy)(_counted(check, count))))
        start = time.perf_counter()
        try:
            test()
            result = "ok"
        except Exception as exc:  # the contract broke: hypothesis printed the shrunk example
            failed += 1
            result = f"FAILED: {exc.__class__.__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''}"
        print(f"{name:<20} {count[0]:>8} {time.perf_counter() - start:>8.1f}  {result}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
