"""Bad input answered in one line, before the analysis loads: what a new user typed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from gaitlab.cli import main


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err


def test_a_missing_recording_is_answered_before_the_pipeline_is_imported(tmp_path: Path) -> None:
    code = (
        "import json, sys\n"
        "from gaitlab.cli import main\n"
        f"rc = main(['analyze', {str(tmp_path / 'missing.bag')!r}])\n"
        "heavy = [m for m in ('gaitlab.analyze.pipeline', 'onnxruntime', 'pandas')"
        " if m in sys.modules]\n"
        "print(json.dumps([rc, heavy]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    rc, heavy = json.loads(done.stdout.strip().splitlines()[-1])
    assert rc == 2 and heavy == []
    assert "missing.bag does not exist" in done.stderr


@pytest.mark.parametrize("date", ["01/12/2026", "2026-13-01", "yesterday"])
def test_a_session_date_that_is_not_iso_is_refused(
    short_session: Path, tmp_path: Path, date: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["analyze", str(short_session), "--out", str(tmp_path / "o"),
                 "--session-date", date]) == 2
    err = _one_line_error(capsys)
    assert "--session-date" in err and "YYYY-MM-DD" in err
    assert not (tmp_path / "o").exists()


def test_metrics_on_a_recording_points_to_analyze(
    short_session: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["metrics", str(short_session)]) == 2
    err = _one_line_error(capsys)
    assert "gaitlab analyze" in err and "tokenizing" not in err


def test_analyze_on_a_folder_of_recordings_points_to_batch(
    short_session: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    visits = tmp_path / "visits"
    visits.mkdir()
    for name in ("v1.bag", "v2.bag"):
        (visits / name).symlink_to(short_session)
    assert main(["analyze", str(visits), "--out", str(tmp_path / "o")]) == 2
    err = _one_line_error(capsys)
    assert "folder of 2 recordings" in err and "gaitlab batch" in err


def test_batch_of_an_empty_folder_fails_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "empty").mkdir()
    assert main(["batch", str(tmp_path / "empty"), "--out", str(tmp_path / "results")]) == 2
    assert "holds no session" in _one_line_error(capsys)
    assert not (tmp_path / "results").exists()
