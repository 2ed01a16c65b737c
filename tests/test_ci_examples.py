"""The CI examples run as written: the pre-commit hook (``repo: local``) passes a good artifact and fails
a tampered one in a real git repository, and the Actions workflow is a valid GitHub workflow."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOOD = ROOT / "tests" / "fixtures" / "artifacts" / "v1.0.0" / "alum-bronze.brdfx"
BIN = Path(sys.executable).parent


def _run(cmd: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture
def repo(tmp_path):
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "PRE_COMMIT_HOME": str(tmp_path / "pre-commit-home"), "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t", "GIT_CONFIG_GLOBAL": os.devnull}
    work = tmp_path / "materials"
    work.mkdir()
    assert _run(["git", "init", "-q"], work, env).returncode == 0
    shutil.copy(ROOT / "examples" / "ci" / "pre-commit-config.yaml", work / ".pre-commit-config.yaml")
    shutil.copytree(GOOD, work / "good.brdfx")
    return work, env


def test_pre_commit_hook_passes_a_good_artifact_and_fails_a_tampered_one(repo):
    work, env = repo
    assert _run(["git", "add", "-A"], work, env).returncode == 0
    ok = _run([str(BIN / "pre-commit"), "run", "--all-files"], work, env)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "brdfx validate" in ok.stdout and "Passed" in ok.stdout

    shutil.copytree(GOOD, work / "bad.brdfx")
    doc = work / "bad.brdfx" / "artifact.json"
    doc.write_text(doc.read_text().replace('"name": "alum-bronze"', '"name": "tampered"'))
    assert _run(["git", "add", "-A"], work, env).returncode == 0
    bad = _run([str(BIN / "pre-commit"), "run", "--all-files"], work, env)
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert "Failed" in bad.stdout and "valid    good.brdfx" in bad.stdout
    assert any(line.startswith("invalid") and "bad.brdfx" in line for line in bad.stdout.splitlines())


def test_github_workflow_is_valid_and_installs_brdfx_from_the_repository():
    workflow = ROOT / "examples" / "ci" / "github-actions.yml"
    check = subprocess.run([str(BIN / "check-jsonschema"), "--builtin-schema", "vendor.github-workflows", str(workflow)],
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    text = workflow.read_text()
    assert "pip install brdfx" not in text and 'pip install "$BRDFX_SOURCE"' in text and 'BRDFX_SOURCE: "."' in text
