#!/usr/bin/env bash
# Install brdfx into .venv on a fresh machine and run the main job on the built-in default material.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
# torch==2.13.0: the CPU build on this machine kind's local disk (an unpinned torch pulls CUDA, GBs).
.venv/bin/pip install -q --disable-pip-version-check torch==2.13.0 .
# --force: a second run replaces the files it wrote (and only those)
.venv/bin/brdfx export gold --format usd --force
