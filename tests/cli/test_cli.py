import subprocess
import sys

from gaitlab.cli import main


def test_version_runs_in_process(capsys):
    assert main(["version"]) == 0
    assert "gaitlab" in capsys.readouterr().out


def test_checkout_shim_runs():
    out = subprocess.run(
        [sys.executable, "cli.py", "version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("gaitlab ")
