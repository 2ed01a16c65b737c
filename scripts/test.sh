#!/usr/bin/env bash
# Set up everything the test suite needs on a fresh machine of this project's kind, then run it.
# Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
# torch==2.13.0 is the CPU build this machine kind keeps on local disk; an unpinned torch pulls a
# multi-GB CUDA build from PyPI.
.venv/bin/pip install -q --disable-pip-version-check torch==2.13.0 -e '.[test]'
# glslangValidator compiles the generated GLSL in the MaterialX tests (Debian package glslang-tools).
if ! command -v glslangValidator >/dev/null 2>&1; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq glslang-tools >/dev/null
fi
# onnxruntime-node for the Node.js example that replays artifacts in another runtime.
if [ -f examples/node/package.json ] && [ ! -d examples/node/node_modules ]; then
  (cd examples/node && npm install --no-audit --no-fund --silent)
fi
exec .venv/bin/python -m pytest "$@"
