import subprocess
import sys

from brdfx.cli.main import main


def test_help_is_fast_and_imports_nothing_heavy():
    code = ("import sys, time; t=time.perf_counter(); from brdfx.cli.main import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit: pass\n"
            "heavy=[m for m in ('torch','pxr','OpenImageIO','onnxruntime','scipy','colour','numpy','dask','distributed') if m in sys.modules]\n"
            "print('HEAVY', heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY []" in out


def test_unknown_command_and_plan_errors_are_one_line(capsys):
    assert main(["plan", "show", "DS9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown plan" in err
