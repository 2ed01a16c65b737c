# Validate brdfx artifacts in CI (GitHub Actions). Copy to .github/workflows/brdfx-validate.yml.
# brdfx is not on a package index yet: the job installs it from the repository it runs in (a clone or
# fork of brdfx that holds your artifacts), or from BRDFX_SOURCE (a pip requirement: a path, a
# git+https:// URL or a wheel) if you set it below.
# Every <name>.brdfx/ folder and .meas file in the repository is checked: schema, ONNX checker,
# SHA-256, metadata, and a replay of the reference pairs in onnxruntime (Python) and, as an independent
# runtime, onnxruntime-node (copy brdfx's examples/node to tools/brdfx-replay to enable that step). `brdfx validate` exits 0 valid, 1 invalid, 2 unusable input.
name: brdfx-validate
on:
  push:
  pull_request:
env:
  BRDFX_SOURCE: "."
jobs:
  validate:
    runs-on: ubuntu-latest
    timeout-minutes: 15
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install brdfx from this repository (CPU torch first, so pip does not pull a CUDA build)
        run: |
          pip install torch --index-url https://download.pytorch.org/whl/cpu
          pip install "$BRDFX_SOURCE"
      - name: brdfx validate
        run: |
          shopt -s globstar nullglob
          paths=(**/*.brdfx **/*.meas)
          if [ ${#paths[@]} -eq 0 ]; then echo "no artifacts"; exit 0; fi
          brdfx validate --format json "${paths[@]}" | tee brdfx-validate.json
      - uses: actions/setup-node@v4
        with:
          node-version: "20"
      - name: Replay in onnxruntime-node (examples/node of brdfx vendored as tools/brdfx-replay)
        if: hashFiles('tools/brdfx-replay/package.json') != ''
        run: |
          shopt -s globstar nullglob
          (cd tools/brdfx-replay && npm install --no-audit --no-fund)
          for a in **/*.brdfx; do node tools/brdfx-replay/replay.mjs "$a"; done
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: brdfx-validate-report
          path: brdfx-validate.json
