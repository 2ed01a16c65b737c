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
# Blender as a Python module (bpy 5.0.1, ~500 MB, pins numpy 1.26) in its own venv: tests/test_blender.py
# renders USD exports with Blender's own USD importer and Cycles in a subprocess.
if [ ! -x .venv-blender/bin/python ] || ! .venv-blender/bin/python -c "import bpy" >/dev/null 2>&1; then
  python3 -m venv .venv-blender
  .venv-blender/bin/pip install -q --disable-pip-version-check bpy==5.0.1
fi
# Mitsuba's LLVM variants need libLLVM >= 16 (Debian 12's 14/15 abort with "Cannot select: fminimum");
# brdfx.mitsuba finds /usr/lib/*/libLLVM-19.so itself (DRJIT_LIBLLVM_PATH overrides).
if ! ls /usr/lib/*/libLLVM-19.so* >/dev/null 2>&1; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
fi
# xvfb-run gives MaterialX's GLSL renderer (tests/mtlx_render.py) an OpenGL context on Mesa's llvmpipe.
if ! command -v xvfb-run >/dev/null 2>&1; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb xauth libgl1-mesa-dri >/dev/null
fi
# onnxruntime-node for the Node.js example that replays artifacts in another runtime.
if [ -f examples/node/package.json ] && [ ! -d examples/node/node_modules ]; then
  (cd examples/node && npm install --no-audit --no-fund --silent)
fi
exec .venv/bin/python -m pytest "$@"
