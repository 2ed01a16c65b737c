"""``brdfx validate``, ``brdfx eval``, ``brdfx migrate`` and the schemas' example documents."""

import copy
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest

import brdfx.model.abc as abc_model

import brdfx.artifact.document as artifact

import brdfx.model.geometry as geometry

import brdfx.materials.loew2012 as published

import brdfx.documents as schemas_registry
from brdfx.cli.main import main
from brdfx.jsonio import parse_object

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "schemas"
EXAMPLES = sorted(SCHEMAS.glob("examples/*/*/*.json"))
FIXTURES = Path(__file__).parent / "fixtures" / "artifacts"
BRDFX = [sys.executable, "-m", "brdfx"]


def copy_of(src, tmp_path):
    return Path(shutil.copytree(src, tmp_path / src.name))


def edit_doc(path, edit):
    doc = json.loads((path / "artifact.json").read_text())
    edit(doc)
    (path / "artifact.json").write_text(json.dumps(doc))


def validate(*args, capsys):
    code = main(["validate", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


# -- schemas and their examples -------------------------------------------------------------------

def test_every_schema_has_valid_and_invalid_examples():
    names = {p.name[: -len(".schema.json")] for p in SCHEMAS.glob("*.schema.json")}
    with_examples = {p.parent.parent.name for p in EXAMPLES}
    assert {"abc-artifact", "spectral-abc-artifact", "mlp-artifact", "measurement"} <= with_examples <= names
    for name in with_examples:
        assert list((SCHEMAS / "examples" / name / "valid").glob("*.json"))
        assert list((SCHEMAS / "examples" / name / "invalid").glob("*.json"))
    for name in names:
        schema = json.loads((SCHEMAS / f"{name}.schema.json").read_text())
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        assert schema["$id"] == f"https://brdfx.dev/schemas/{name}/1.0.0"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: f"{p.parent.parent.name}/{p.parent.name}/{p.stem}")
def test_schema_examples(path):
    doc = parse_object(path.read_text(), str(path)) if "huge" not in path.stem else json.loads(path.read_text())
    errors = schemas_registry.schema_errors(doc, path.parent.parent.name)
    assert (not errors) == (path.parent.name == "valid"), errors


def test_what_the_fast_pass_cannot_take_is_decided_by_the_reference_validator():
    path = next(p for p in EXAMPLES if p.parent.parent.name == "abc-artifact" and p.parent.name == "valid")
    doc = parse_object(path.read_text(), str(path))
    assert schemas_registry._fast_accepts(doc, "abc-artifact")
    doc["metrics"]["scalar"] = np.int64(3)  # not a JSON number to jsonschema-rs, a number to jsonschema
    assert not schemas_registry._fast_accepts(doc, "abc-artifact")
    assert schemas_registry.schema_errors(doc, "abc-artifact") == []
    doc["metrics"]["scalar"] = 10 ** 301  # beyond the schema's bound: refused by both, in jsonschema's words
    assert not schemas_registry._fast_accepts(doc, "abc-artifact")
    assert schemas_registry.schema_errors(doc, "abc-artifact") == [
        "metrics/scalar: " + next(schemas_registry.validator("abc-artifact").iter_errors(doc)).message[:200]]


@pytest.mark.parametrize("name", sorted({p.parent.parent.name for p in EXAMPLES}))
def test_the_inlined_schema_reports_what_the_referencing_one_does_and_the_fast_pass_agrees(name):
    from jsonschema import Draft202012Validator

    schema = json.loads((SCHEMAS / f"{name}.schema.json").read_text())
    referencing = Draft202012Validator(schema, registry=schemas_registry._registry())
    inlined = schemas_registry.validator(name)
    assert "$ref" not in json.dumps(inlined.schema).replace('"$ref": "#/$defs/', "")  # only recursive refs stay
    for path in sorted((SCHEMAS / "examples" / name).glob("*/*.json")):
        doc = json.loads(path.read_text())
        found = sorted((list(e.absolute_path), e.message) for e in inlined.iter_errors(doc))
        assert found == sorted((list(e.absolute_path), e.message) for e in referencing.iter_errors(doc)), path.name
        assert bool(found) == (path.parent.name == "invalid")
        assert schemas_registry._fast_accepts(doc, name) == (not found), path.name  # jsonschema-rs agrees


def bundled(name: str) -> dict:
    """Schema ``name`` with every other brdfx schema embedded under $defs (2020-12 bundling, no network)."""
    schemas = {p.name[: -len(".schema.json")]: json.loads(p.read_text()) for p in SCHEMAS.glob("*.schema.json")}
    root = copy.deepcopy(schemas[name])
    root.setdefault("$defs", {}).update({f"bundled-{k}": v for k, v in schemas.items() if k != name})
    return root


@pytest.mark.parametrize("name", sorted({p.parent.parent.name for p in EXAMPLES}))
def test_check_jsonschema_independently_agrees(name, tmp_path):
    exe = Path(sys.executable).parent / "check-jsonschema"
    if not exe.exists():
        pytest.skip("check-jsonschema is not installed (pip install '.[test]')")
    schema = tmp_path / f"{name}.bundled.json"
    schema.write_text(json.dumps(bundled(name)))
    folder = SCHEMAS / "examples" / name
    ok = subprocess.run([str(exe), "--no-cache", "--schemafile", str(schema), *map(str, folder.glob("valid/*.json"))],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    invalid = sorted(folder.glob("invalid/*.json"))
    r = subprocess.run([str(exe), "--no-cache", "--schemafile", str(schema), *map(str, invalid)],
                       capture_output=True, text=True)
    assert r.returncode == 1
    for bad in invalid:  # every invalid example is reported
        assert f"{bad}::" in r.stdout, f"check-jsonschema accepted {bad.name}"


# -- brdfx validate ---------------------------------------------------------------------------------

def test_validate_accepts_good_artifacts_and_measurements(abc_dir, spectral_dir, tmp_path, capsys):
    meas = SCHEMAS / "examples" / "measurement" / "valid" / "tiny-rgb.json"
    shutil.copy(meas, tmp_path / "tiny.meas")
    code, out, err = validate(abc_dir, spectral_dir, FIXTURES / "v1.0.0" / "alum-bronze.brdfx", tmp_path / "tiny.meas",
                              capsys=capsys)
    assert code == 0, err
    assert out.count("valid ") == 4 and "replay" in out and "float64-model" in out


def test_validate_json_report_and_exit_codes(abc_dir, tmp_path, capsys):
    bad = copy_of(abc_dir, tmp_path)
    (bad / "model.onnx").write_bytes((bad / "model.onnx").read_bytes()[:-7])
    (tmp_path / "notes.txt").write_text("hello")
    code = main(["validate", "--format", "json", str(abc_dir), str(bad)])
    report = json.loads(capsys.readouterr().out)
    assert code == 1 and report["valid"] is False
    assert [r["exit_code"] for r in report["reports"]] == [0, 1]
    assert [r["status"] for r in report["reports"]] == ["valid", "invalid"]
    assert "SHA-256" in report["reports"][1]["error"]
    assert validate(abc_dir, tmp_path / "missing.brdfx", capsys=capsys)[0] == 2
    assert validate(tmp_path / "notes.txt", capsys=capsys)[0] == 2
    (tmp_path / "empty.brdfx").mkdir()
    assert validate(tmp_path / "empty.brdfx", capsys=capsys)[0] == 2


def test_validate_catches_what_the_hash_cannot(abc_dir, tmp_path, capsys):
    """Consistent but wrong documents: tampered reference outputs, parameters, metadata, a pre-1.0 artifact."""
    cases = {
        "reference": lambda d: d["reference"]["outputs"]["f"][2].__setitem__(0, d["reference"]["outputs"]["f"][2][0] * 1.01),
        "parameters": lambda d: d["model"]["parameters"].update(B=d["model"]["parameters"]["B"] * 1.5),
        "name": lambda d: d.update(name="renamed"),
    }
    for label, edit in cases.items():
        target = tmp_path / label
        target.mkdir()
        edit_doc(copy_of(abc_dir, target), edit)
        code, _, err = validate(target / abc_dir.name, capsys=capsys)
        assert code == 1, label
        assert {"reference": "replays to", "parameters": "float64 ABC model",
                "name": "metadata brdfx.name"}[label] in err, err
    code, _, err = validate(FIXTURES / "v0.9.0" / "alum-bronze.brdfx", capsys=capsys)
    assert code == 1 and "brdfx migrate" in err


def test_validate_refuses_invalid_measurement(tmp_path, capsys):
    doc = json.loads((SCHEMAS / "examples" / "measurement" / "invalid" / "negative-value.json").read_text())
    (tmp_path / "bad.meas").write_text(json.dumps(doc))
    code, _, err = validate(tmp_path / "bad.meas", capsys=capsys)
    assert code == 1 and "bad.meas" in err and err.count("\n") == 1


def test_validate_cli_subprocess_one_line_errors(abc_dir, tmp_path):
    bad = copy_of(abc_dir, tmp_path)
    (bad / "artifact.json").write_text('{"schema_version": "1.0.0", "kind": "abc", "B": 1e400}')
    r = subprocess.run([*BRDFX, "validate", str(bad)], capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "out of the float range" in r.stderr
    assert "Traceback" not in r.stderr


# -- brdfx eval / migrate ----------------------------------------------------------------------------

def test_eval_directions_angles_and_csv(abc_dir, tmp_path, capsys):
    params = published.loew2012_parameters("gold-metallic-paint")
    assert main(["eval", str(abc_dir), "--theta-i", "30,45", "--theta-r", "30,50"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "theta_i,theta_r,f_R,f_G,f_B"
    got = np.array([[float(x) for x in line.split(",")[2:]] for line in lines[1:]])
    np.testing.assert_allclose(got, abc_model.evaluate_inplane(params, [30, 45], [30, 50]), rtol=1e-4)
    assert main(["eval", str(abc_dir), "--wi", "0,0,1", "--wo", "0.6,0,0.8"]) == 0
    row = capsys.readouterr().out.strip().splitlines()[1].split(",")
    np.testing.assert_allclose([float(x) for x in row[6:]],
                               abc_model.evaluate(params, [[0, 0, 1]], [[0.6, 0, 0.8]])[0], rtol=1e-4)
    (tmp_path / "in.csv").write_text("theta_i,theta_r\n10,10\n20,25\n-30,-30\n")
    assert main(["eval", str(abc_dir), "--input", str(tmp_path / "in.csv"), "-o", str(tmp_path / "out.csv")]) == 0
    out = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    np.testing.assert_allclose(out["f_G"], abc_model.evaluate_inplane(params, [10, 20, -30], [10, 25, -30])[:, 1], rtol=1e-4)
    (tmp_path / "bad.csv").write_text("theta_i,theta_r\n10,ten\n")
    assert main(["eval", str(abc_dir), "--input", str(tmp_path / "bad.csv")]) == 2
    assert "line 2: column theta_r" in capsys.readouterr().err


def test_eval_spectral_wavelength(spectral_dir, capsys):
    assert main(["eval", str(spectral_dir), "--theta-i", "30", "--theta-r", "30", "--wavelength", "555"]) == 0
    header, row = capsys.readouterr().out.strip().splitlines()
    assert header == "theta_i,theta_r,wavelength_nm,f"
    assert main(["eval", str(spectral_dir), "--theta-i", "30", "--theta-r", "30", "--wavelength", "800"]) == 2
    assert "outside the model's 400-700 nm" in capsys.readouterr().err
    assert main(["eval", str(spectral_dir), "--theta-i", "30", "--theta-r", "30"]) == 2
    assert "a spectral model needs --wavelength NM" in capsys.readouterr().err


def test_eval_one_geometry_at_several_wavelengths(spectral_dir, capsys):
    """One in-plane pair or direction pair with N wavelengths is a spectrum (N rows); unequal lists are exit 2."""
    art = artifact.load_artifact(spectral_dir)
    wl = np.array([450.0, 550.0, 650.0])
    assert main(["eval", str(spectral_dir), "--theta-i", "30", "--theta-r", "30", "--wavelength", "450,550,650"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(",")[:3] for line in lines[1:]] == [["30", "30", "450"], ["30", "30", "550"], ["30", "30", "650"]]
    l, v = (np.repeat(d, 3, axis=0) for d in geometry.inplane_directions(np.array([30.0]), np.array([30.0])))
    np.testing.assert_allclose([float(line.split(",")[-1]) for line in lines[1:]],
                               artifact.abc_float64(art.abc_parameters(), l, v, wl)[:, 0], rtol=1e-4)
    assert main(["eval", str(spectral_dir), "--wi", "0,0,1", "--wo", "0.6,0,0.8", "--wavelength", "450,550,650"]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 4
    assert main(["eval", str(spectral_dir), "--theta-i", "30,40", "--theta-r", "30", "--wavelength", "450,550,650"]) == 2
    err = capsys.readouterr().err
    assert "cannot be paired" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_eval_refuses_an_invalid_artifact_as_unusable_input(abc_dir, tmp_path, capsys):
    """Like export and render: an artifact that fails validation is bad input, exit 2 (1 is validate's 'invalid')."""
    bad = copy_of(abc_dir, tmp_path)
    data = bytearray((bad / "model.onnx").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (bad / "model.onnx").write_bytes(bytes(data))
    assert main(["eval", str(bad), "--theta-i", "30", "--theta-r", "30"]) == 2
    err = capsys.readouterr().err
    assert "does not match its SHA-256" in err and len(err.strip().splitlines()) == 1


def test_eval_refuses_directions_that_are_not_unit_vectors(abc_dir, tmp_path, capsys):
    """The model's formula assumes unit vectors; --wi 0,0,2 gave a wrong value without a word."""
    assert main(["eval", str(abc_dir), "--wi", "0,0,2", "--wo", "0,0,1"]) == 2
    assert "wi = 0,0,2 has length 2; directions are unit vectors" in capsys.readouterr().err
    (tmp_path / "d.csv").write_text("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0,0,1,0.6,0,0.8\n0,0,1,1,0,1\n")
    assert main(["eval", str(abc_dir), "--input", str(tmp_path / "d.csv")]) == 2
    assert "d.csv: row 2: wo = 1,0,1 has length 1.41421" in capsys.readouterr().err
    assert main(["eval", str(abc_dir), "--wi", "0,0,1", "--wo", "0.6,0,0.8001"]) == 0  # typed decimals are fine


def test_eval_csv_with_wavelength_column(spectral_dir, tmp_path, capsys):
    (tmp_path / "in.csv").write_text("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z,wavelength_nm\n0,0,1,0.6,0,0.8,450\n0,0,1,0,0,1,700\n")
    assert main(["eval", str(spectral_dir), "--input", str(tmp_path / "in.csv")]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].endswith("wavelength_nm,f") and len(lines) == 3
    art = artifact.load_artifact(spectral_dir)
    expected = artifact.abc_float64(art.abc_parameters(), np.array([[0, 0, 1.0], [0, 0, 1]]),
                                    np.array([[0.6, 0, 0.8], [0, 0, 1]]), np.array([450.0, 700]))
    np.testing.assert_allclose([float(line.split(",")[-1]) for line in lines[1:]], expected[:, 0], rtol=1e-4)


def test_migrate_cli(tmp_path, capsys):
    out = tmp_path / "alum-bronze.brdfx"
    assert main(["migrate", str(FIXTURES / "v0.9.0" / "alum-bronze.brdfx"), "-o", str(out)]) == 0
    capsys.readouterr()
    assert validate(out, capsys=capsys)[0] == 0
    assert onnx.load(str(out / "model.onnx")).metadata_props  # rewritten metadata


def test_ci_workflow_and_pre_commit_hook(abc_dir, capsys):
    exe = Path(sys.executable).parent / "check-jsonschema"
    if not exe.exists():
        pytest.skip("check-jsonschema is not installed (pip install '.[test]')")
    r = subprocess.run([str(exe), "--builtin-schema", "vendor.github-workflows",
                        str(ROOT / "examples" / "ci" / "github-actions.yml")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout
    from ruamel.yaml import YAML  # a dependency of check-jsonschema

    (hook,) = YAML(typ="safe").load((ROOT / ".pre-commit-hooks.yaml").read_text())
    assert hook["id"] == "brdfx-validate" and hook["entry"] == "brdfx validate"
    import re

    changed = [abc_dir / "artifact.json", abc_dir / "model.onnx"]
    assert all(re.search(hook["files"], str(p)) for p in changed)
    code, out, _ = validate(*changed, capsys=capsys)  # pre-commit passes the files; one report per artifact
    assert code == 0 and out.count("valid ") == 1


def test_builtin_materials_and_published_fits_validate(tmp_path):
    """Artifacts of fits to the four built-in materials (RGB, and gold spectral) and of published
    parameter sets (a spread over the table, including the extreme B, C and eta) all validate."""
    from brdfx.fitting.abc import fit_abc
    from brdfx.materials.simulated import simulate
    from brdfx.artifact.validate import validate_path

    paths = []
    for name in ("gold", "gonio", "cn", "mag"):
        m = simulate(name)
        fit = fit_abc(m, "DS1")
        paths.append(artifact.write_abc_artifact(fit.parameters, tmp_path / f"{name}.brdfx", name=name,
                                                 metrics=fit.metrics, provenance=m.provenance))
        if name == "gold":
            spectral = fit_abc(m, "DS1", spectral=True)
            paths.append(artifact.write_abc_artifact(spectral.parameters, tmp_path / "gold-spectral.brdfx",
                                                     name="gold-spectral", metrics=spectral.metrics,
                                                     provenance=m.provenance))
    names = published.material_names()
    fits = {n: published.loew2012_parameters(n) for n in names}
    sample = set(names[::10]) | {max(names, key=lambda n: getattr(fits[n], k)) for k in ("B", "C", "eta")}
    for name in sorted(sample):
        paths.append(artifact.write_abc_artifact(fits[name], tmp_path / f"loew2012-{name}.brdfx", name=name,
                                                 provenance={"source": "published", "citation": published.CITATION}))
    reports = [validate_path(p) for p in paths]
    assert [r.error for r in reports if not r.ok] == []
    assert {r.kind for r in reports} == {"abc", "spectral-abc"} and len(reports) >= 17
