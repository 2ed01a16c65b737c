"""The house rules of issue 9, checked on the code: one-way imports, a pure model layer, a library that
never prints, and the public API."""

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import brdfx

PACKAGE = Path(brdfx.__file__).parent
CONVERTERS = PACKAGE.parent / "converters"


def _module_name(path: Path) -> str:
    if path.is_relative_to(CONVERTERS):
        parts = ("brdfx", "converters", *path.relative_to(CONVERTERS).with_suffix("").parts)
    else:
        parts = ("brdfx", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _sources() -> dict[str, Path]:
    files = [*PACKAGE.rglob("*.py"), *CONVERTERS.rglob("*.py")]
    return {_module_name(f): f for f in files if "__pycache__" not in f.parts}


def _imports(name: str, path: Path, modules: set[str]) -> set[str]:
    """brdfx modules that ``path`` imports anywhere in it (module level or inside functions)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:
                t = t.rpartition(".")[0]
            if t and t != name and t != "brdfx":
                found.add(t)
    return found


def test_the_import_graph_has_no_cycles():
    sources = _sources()
    graph = {n: _imports(n, p, set(sources)) for n, p in sources.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                cycle = stack[stack.index(m):] + [m]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)


def test_model_modules_import_nothing_outside_the_model_layer_in_a_fresh_interpreter():
    """brdfx.model is pure maths: importing any of its modules loads no other brdfx layer (only the
    dependency-free brdfx.errors) and no IO, graph or rendering library."""
    names = sorted(n for n in _sources() if n.startswith("brdfx.model"))
    code = ("import json, sys, importlib\n"
            f"for name in {names!r}: importlib.import_module(name)\n"
            "print(json.dumps(sorted(sys.modules)))")
    loaded = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                       check=True).stdout)
    outside = [m for m in loaded if m.startswith("brdfx.") and not m.startswith("brdfx.model")
               and m != "brdfx.errors"]
    assert outside == []
    heavy = {"onnx", "onnxruntime", "torch", "pxr", "OpenImageIO", "usb", "matplotlib", "MaterialX", "csv",
             "jsonschema"}
    assert heavy.isdisjoint(m.split(".")[0] for m in loaded)


def test_every_module_imports_in_a_fresh_interpreter():
    names = sorted(n for n in _sources() if n != "brdfx.__main__")
    code = ("import importlib\n"
            f"for name in {names!r}: importlib.import_module(name)\n")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)


def test_library_code_never_prints_or_exits():
    """Only brdfx.cli talks to the terminal and sets exit codes."""
    offenders = []
    for name, path in _sources().items():
        if name.startswith("brdfx.cli") or name == "brdfx.__main__":
            continue
        for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            if re.search(r"(?<![\w.])print\(|\bsys\.exit\(|\bsys\.std(out|err)\b", code):
                offenders.append(f"{path.relative_to(PACKAGE.parent)}:{lineno}: {line.strip()}")
    assert offenders == []


def test_the_public_api():
    expected = {"read_measurement", "materials", "fit_abc", "FitResult", "export", "load", "validate",
                "Measurement", "InputError", "InvalidArtifactError", "BrdfxError", "__version__"}
    assert expected <= set(brdfx.__all__)
    for name in brdfx.__all__:
        assert getattr(brdfx, name) is not None
    assert issubclass(brdfx.InputError, ValueError) and issubclass(brdfx.InputError, brdfx.BrdfxError)
    with pytest.raises(AttributeError):
        brdfx.no_such_name


def test_import_brdfx_stays_light():
    code = "import sys, brdfx; print(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'pxr', 'onnx', 'OpenImageIO', 'numpy')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
