"""The README's first steps run start to finish twice in a row in an empty folder: ``scripts/demo.sh``'s
brdfx command, then the ten commands of "A tour in ten commands", exactly as the README writes them."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def demo_commands() -> list[str]:
    """The brdfx lines of demo.sh, without the ``.venv/bin/`` prefix (the setup lines are the test's own)."""
    lines = (ROOT / "scripts" / "demo.sh").read_text().splitlines()
    return [line.split(".venv/bin/", 1)[1] for line in lines if line.startswith(".venv/bin/brdfx ")]


def tour_commands() -> list[str]:
    """The tour's ten command lines, comments removed."""
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## A tour in ten commands\n\n```\n(.*?)```", readme, re.S).group(1)
    return [line.split("  #", 1)[0].strip() for line in block.splitlines() if line.strip()]


def test_the_readme_lists_ten_commands_and_demo_one():
    assert len(tour_commands()) == 10 and all(c.startswith("brdfx ") for c in tour_commands())
    assert demo_commands() == ["brdfx export gold --format usd --force"]


def test_demo_and_tour_run_twice_in_a_row_in_a_fresh_folder(tmp_path):
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "BRDFX_CACHE": str(tmp_path / "cache")}  # a fresh clone's empty cache
    work = tmp_path / "clone"
    work.mkdir()
    for round_ in (1, 2):
        for command in demo_commands() + tour_commands():
            argv = shlex.split(command)
            if "*" in command:  # the shell's glob, as the README's reader types it
                argv = ["bash", "-c", command]
            run = subprocess.run(argv, cwd=work, env=env, capture_output=True, text=True, timeout=300)
            assert run.returncode == 0, f"round {round_}: {command}: {run.stderr.strip()[-500:]}"
    assert (work / "out" / "gold" / "gold.usda").is_file() and (work / "gonio.meas").is_file()
    assert (work / "out" / "gold-mlp" / "gold-mlp.brdfx").is_dir() and (work / "gold.png").is_file()
    assert not (work / "gonio.meas.journal").exists()
