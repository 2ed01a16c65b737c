# pre-commit hooks provided by brdfx (https://pre-commit.com). brdfx is not on a package index or a
# public host yet; use the hook as `repo: local` with the brdfx you installed (examples/ci/pre-commit-config.yaml,
# tested in tests/test_ci_examples.py), or from a clone: `repo: /path/to/brdfx`, `rev: <commit>`.
#
# The hook validates every artifact (<name>.brdfx/ folder) and .meas measurement whose files changed:
# schema, ONNX checker, SHA-256, metadata and a replay of the reference pairs. `brdfx validate` takes a
# file inside an artifact (artifact.json, model.onnx) as its folder, so pre-commit's file names work.
- id: brdfx-validate
  name: brdfx validate
  description: Validate brdfx artifacts (schema, ONNX checks, hash, reference replay) and .meas measurements.
  entry: brdfx validate
  language: python
  files: '(\.brdfx/(artifact\.json|model\.onnx)|\.meas)$'
  pass_filenames: true
  require_serial: true
