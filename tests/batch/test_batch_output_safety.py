"""``gaitlab batch --out DIR`` never overwrites a user's own files in DIR.

A batch writes only into an empty folder or a batch's own (marked with gaitlab's
``.gaitlab-output.json``, or holding a ``batch.json`` gaitlab wrote before batches marked their
folder); anything else is refused before a session runs. The batches here use the test double
of analyze (see support.batch), so no model runs.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from support.batch import FakeConfig, fake_analyze, write_fake_bag

from gaitlab.batch.run import BatchResult, prepare_output, run_batch
from gaitlab.cli import main
from gaitlab.errors import OutputError
from gaitlab.io.atomic import OUTPUT_MARKER, foreign_files, written_by_gaitlab

USER_PAGE = "<html><body>my own clinic page</body></html>\n"
USER_TABLE = "patient,notes\nP1,do not lose me\n"


def _run(source: Path, out: Path, **kwargs: object) -> BatchResult:
    kwargs.setdefault("config", FakeConfig())
    return run_batch(source, out, task_fn=fake_analyze, progress=False, **kwargs)  # type: ignore[arg-type]


@pytest.fixture
def source(tmp_path: Path) -> Path:
    src = tmp_path / "in"
    for name, date in (("w1", "2026-01-05"), ("w2", "2026-01-12")):
        write_fake_bag(src / f"{name}.bag", recording=name)
        (src / f"{name}.bag.json").write_text(
            json.dumps({"patient_id": "P1", "session_date": date})
        )
    write_fake_bag(src / "bad.bag", recording="bad", fail="unreadable bag: truncated")
    return src


def _user_folder(tmp_path: Path) -> Path:
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.html").write_text(USER_PAGE)
    (docs / "sessions.csv").write_text(USER_TABLE)
    return docs


def test_folder_with_users_files_is_refused_and_left_as_it_was(
    source: Path, tmp_path: Path
) -> None:
    docs = _user_folder(tmp_path)
    with pytest.raises(OutputError) as caught:
        _run(source, docs)
    message = str(caught.value)
    assert "\n" not in message
    assert str(docs) in message and "index.html" in message and "sessions.csv" in message
    assert (docs / "index.html").read_text() == USER_PAGE
    assert (docs / "sessions.csv").read_text() == USER_TABLE
    assert sorted(p.name for p in docs.iterdir()) == ["index.html", "sessions.csv"]
    with pytest.raises(OutputError, match=r"index\.html"):  # prepare_output alone, the same
        prepare_output(docs)
    assert sorted(p.name for p in docs.iterdir()) == ["index.html", "sessions.csv"]


def test_cli_refuses_with_exit_code_2_before_any_session(
    source: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    docs = _user_folder(tmp_path)
    # no models are given: the refusal comes first, before the analysis could load anything
    code = main(["batch", str(source), "--out", str(docs), "--quiet",
                 "--model-dir", str(tmp_path / "no-models")])
    err = capsys.readouterr().err
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and str(docs) in lines[0] and "index.html" in lines[0]
    assert (docs / "index.html").read_text() == USER_PAGE
    assert (docs / "sessions.csv").read_text() == USER_TABLE
    assert sorted(p.name for p in docs.iterdir()) == ["index.html", "sessions.csv"]


def test_empty_or_new_folder_is_taken_and_everything_written_is_registered(
    source: Path, tmp_path: Path
) -> None:
    for out in (tmp_path / "empty", tmp_path / "new" / "out"):
        if out.name == "empty":
            out.mkdir()
        result = _run(source, out)
        assert len(result.with_status("done")) == 2 and len(result.with_status("failed")) == 1
        assert (out / "index.html").is_file() and (out / OUTPUT_MARKER).is_file()
        # every file the batch wrote (session folders, history database, lock) is its own
        assert foreign_files(out) == []
        assert written_by_gaitlab(out)


def test_rerun_into_its_own_folder_still_works(source: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    _run(source, out)
    second = _run(source, out)
    assert {o.name: o.reason for o in second.with_status("skipped")} == {
        "w1": "up to date", "w2": "up to date",
    }
    third = _run(source, out, config=FakeConfig(label="v2"))  # every session redone
    assert len(third.with_status("done")) == 2
    assert written_by_gaitlab(out)


def test_a_killed_runs_session_folders_and_temporaries_are_the_batchs(
    source: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    _run(source, out)
    # a kill between a session's folder being written and its listing, and mid-write of a page
    marker = json.loads((out / OUTPUT_MARKER).read_text())
    marker["files"] = [f for f in marker["files"] if not f.startswith("sessions/")]
    (out / OUTPUT_MARKER).write_text(json.dumps(marker))
    (out / ".index.html.partial-abc123.html").write_text("<html>half")
    assert _run(source, out).ok is False  # only the bad session fails: the folder is taken
    assert not [f for f in foreign_files(out) if f.startswith("sessions/")]


def test_batch_folder_from_before_the_marker_is_adopted(source: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    _run(source, out)
    (out / OUTPUT_MARKER).unlink()  # what an earlier gaitlab left: batch.json, no marker
    result = _run(source, out)
    assert len(result.with_status("skipped")) == 2
    assert written_by_gaitlab(out)


def test_users_file_added_to_a_batch_folder_later_is_refused(
    source: Path, tmp_path: Path
) -> None:
    """Refused, not silently worked around: the folder is no longer only gaitlab's (every other
    gaitlab output treats such a folder so, ``written_by_gaitlab`` is false), and gaitlab cannot
    tell which of the user's files a later version of the batch would write over; the user moves
    the file or chooses another folder. Nothing is changed (the file neither)."""
    out = tmp_path / "out"
    _run(source, out)
    notes = out / "notes.txt"
    notes.write_text("my notes\n")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(OutputError, match=r"notes\.txt"):
        _run(source, out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    notes.unlink()

    session = next((out / "sessions" / "P1").iterdir())
    inside = session / "my-annotation.txt"  # inside a session folder the batch wrote
    inside.write_text("gait looked better today\n")
    with pytest.raises(OutputError, match=r"my-annotation\.txt"):
        _run(source, out, config=FakeConfig(label="v2"))  # would redo that session
    assert inside.read_text() == "gait looked better today\n"
    inside.unlink()
    assert _run(source, out).with_status("skipped")


def test_folder_holding_only_a_stray_lock_is_empty(source: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / ".gaitlab-batch.lock").write_text("")
    assert prepare_output(out) == out
    assert (out / OUTPUT_MARKER).is_file()
