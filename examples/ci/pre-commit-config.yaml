# pre-commit (https://pre-commit.com) running `brdfx validate` on the artifacts a commit changes.
# Copy to .pre-commit-config.yaml in a repository holding artifacts. brdfx is not on a package index
# yet, so the hook is a `repo: local` one that runs the brdfx installed in your environment
# (`pip install torch==2.13.0 /path/to/brdfx`, or `bash scripts/demo.sh` in a clone and add its .venv/bin
# to PATH); pre-commit does not build an environment of its own for it.
repos:
  - repo: local
    hooks:
      - id: brdfx-validate
        name: brdfx validate
        entry: brdfx validate
        language: system
        files: '(\.brdfx/(artifact\.json|model\.onnx)|\.meas)$'
        pass_filenames: true
        require_serial: true
