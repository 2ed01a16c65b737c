"""Another runtime: examples/node/replay.mjs reproduces an artifact's reference pairs with onnxruntime-node."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import brdfx.model.abc as abc_model

import brdfx.artifact.document as artifact

import brdfx.materials.loew2012 as published
from brdfx.fitting import hybrid
from brdfx.model.hybrid import HybridParameters

NODE_DIR = Path(__file__).resolve().parents[1] / "examples" / "node"


@pytest.fixture(scope="module")
def node():
    exe = shutil.which("node")
    if exe is None or shutil.which("npm") is None:
        pytest.skip("Node.js/npm are not installed")
    if not (NODE_DIR / "node_modules" / "onnxruntime-node").is_dir():  # test set-up (scripts/test.sh does it too)
        subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--silent"], cwd=NODE_DIR, check=True,
                       capture_output=True, timeout=600)
    return exe


def replay(node, path):
    return subprocess.run([node, str(NODE_DIR / "replay.mjs"), str(path)], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("node")
    rgb = artifact.write_abc_artifact(published.loew2012_parameters("red-fabric2"), tmp / "red.brdfx", name="red")
    wl = np.arange(400.0, 701.0, 20.0)
    spectral = abc_model.ABCParameters(kd=np.linspace(0.05, 0.4, len(wl)), A=np.linspace(3, 1, len(wl)), B=2e5,
                                       C=0.6, eta=1.4, channels=tuple(f"{w:g}nm" for w in wl), wavelengths_nm=wl)
    coefficients = np.random.default_rng(0).normal(scale=0.2, size=(3, 3, 4))
    params = HybridParameters(spectral, coefficients, ((0.0, 0.6), (0.5, 1.0), (400.0, 700.0)))
    fit = hybrid.HybridFit(params, 0.0, 0.0, 0.0, np.array([0.0]), 1, 3.0, "rad", 1e-3)
    return (rgb, artifact.write_abc_artifact(spectral, tmp / "spectral.brdfx", name="spectral"),
            artifact.write_hybrid_artifact(fit, tmp / "hybrid.brdfx", name="hybrid"))


def test_node_reproduces_fresh_artifacts(node, artifacts):
    for path in artifacts:
        r = replay(node, path)
        assert r.returncode == 0, r.stderr
        assert r.stdout.startswith(f"ok {path}") and "reference pairs reproduced" in r.stdout


def test_node_refuses_corrupted_artifacts(node, artifacts, tmp_path):
    hashed = Path(shutil.copytree(artifacts[0], tmp_path / "hash.brdfx"))
    (hashed / "model.onnx").write_bytes((hashed / "model.onnx").read_bytes() + b"\x00")
    r = replay(node, hashed)
    assert r.returncode == 1 and "SHA-256" in r.stderr

    tampered = Path(shutil.copytree(artifacts[0], tmp_path / "tampered.brdfx"))
    doc = json.loads((tampered / "artifact.json").read_text())
    doc["reference"]["outputs"]["f"][2][1] *= 1.001
    (tampered / "artifact.json").write_text(json.dumps(doc))
    r = replay(node, tampered)
    assert r.returncode == 1 and "replays to" in r.stderr

    escaping = Path(shutil.copytree(artifacts[0], tmp_path / "escape.brdfx"))
    doc["onnx"]["file"] = "../hash.brdfx/model.onnx"
    (escaping / "artifact.json").write_text(json.dumps(doc))
    r = replay(node, escaping)
    assert r.returncode == 1 and "not a plain name" in r.stderr

    assert replay(node, tmp_path / "missing.brdfx").returncode == 2
