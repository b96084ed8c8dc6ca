"""The batch's orchestration (discovery → resume → processes → index) with a test double of
analyze (see support.batch); the real analyze runs in test_batch_analyze.py."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from support.batch import FakeConfig, fake_analyze, mount_tmpfs, wait_for, write_fake_bag

from gaitlab.batch.history import DB_NAME, HistoryIndex, rebuild_index
from gaitlab.batch.run import BatchResult, output_lock, run_batch
from gaitlab.errors import OutputError

CFG = FakeConfig()


def _run(source: Path, out: Path, **kwargs: object) -> BatchResult:
    kwargs.setdefault("config", CFG)
    return run_batch(source, out, task_fn=fake_analyze, progress=False, **kwargs)  # type: ignore[arg-type]


def _session(folder: Path, name: str, *, patient: str | None, date: str | None,
             **spec: object) -> Path:
    bag = write_fake_bag(folder / f"{name}.bag", recording=f"{folder.name}/{name}", **spec)
    meta = {k: v for k, v in (("patient_id", patient), ("session_date", date)) if v}
    if meta:
        (folder / f"{name}.bag.json").write_text(json.dumps(meta))
    return bag


def _status(result: BatchResult) -> dict[str, tuple[str, str]]:
    return {o.name: (o.status, o.reason) for o in result.outcomes}


def _tree_digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*")) if p.is_file() and not p.name.endswith(("-wal", "-shm"))
    }


@pytest.fixture
def sessions(tmp_path: Path) -> Path:
    src = tmp_path / "in"
    _session(src / "p1", "w1", patient="P1", date="2026-01-05", cadence=90.0)
    _session(src / "p1", "w2", patient="P1", date="2026-01-12", fail="unreadable bag: truncated")
    _session(src / "p1", "w3", patient="P1", date="2026-01-19", cadence=100.0)
    _session(src / "p2", "w1", patient="P2", date="2026-01-07", cadence=110.0)
    return src


def test_batch_runs_resumes_and_reports(sessions: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = _run(sessions, out, jobs=2)
    assert _status(first) == {
        "p1/w1": ("done", "analysed"),
        "p1/w2": ("failed", "unreadable bag: truncated"),
        "p1/w3": ("done", "analysed"),
        "p2/w1": ("done", "analysed"),
    }
    assert not first.ok
    assert first.summary_lines()[0].startswith("3 done, 0 skipped, 1 failed")
    assert "failed p1/w2: unreadable bag: truncated" in first.summary_lines()
    assert (out / "sessions" / "P1" / "2026-01-05_p1__w1" / "report.pdf").is_file()
    for name in ("index.html", "sessions.csv", "batch.json", DB_NAME):
        assert (out / name).is_file()
    saved = json.loads((out / "batch.json").read_text())
    assert saved["counts"] == {"done": 3, "skipped": 0, "failed": 1}
    with HistoryIndex(out) as index:
        assert index.patients() == ["P1", "P2"]
        p1 = index.sessions("P1")
    assert [r.session_date for r in p1] == ["2026-01-05", "2026-01-19"]
    cadence = p1[0].measure("cadence_steps_per_min", "both")
    assert cadence is not None and cadence.mean == pytest.approx(90.0, abs=1e-9)
    assert cadence.n == 12
    run = json.loads((out / "sessions" / "P1" / "2026-01-05_p1__w1" / "run.json").read_text())
    assert run["session"]["patient_id"] == "P1"
    assert run["session"]["metadata_sources"]["patient_id"] == "sidecar w1.bag.json"
    assert run["threads"] == max(1, len(os.sched_getaffinity(0)) // 2)

    # Rerun: nothing to redo but the failure, which is tried (and fails) again.
    second = _run(sessions, out, jobs=2)
    assert _status(second)["p1/w1"] == ("skipped", "up to date")
    assert _status(second)["p2/w1"] == ("skipped", "up to date")
    assert _status(second)["p1/w2"][0] == "failed"

    # What changed is redone, with the reason.
    bag = sessions / "p1" / "w3.bag"
    bag.write_text(bag.read_text().replace("100.0", "101.0"))
    (sessions / "p2" / "w1.bag.json").write_text(
        json.dumps({"patient_id": "P2", "session_date": "2026-01-07", "notes": "new note"})
    )
    (out / "sessions" / "P1" / "2026-01-05_p1__w1" / "report.pdf").unlink()
    third = _run(sessions, out, jobs=1)
    assert _status(third)["p1/w3"] == ("done", "analysed")
    assert _status(third)["p2/w1"] == ("done", "analysed")
    assert _status(third)["p1/w1"] == ("done", "analysed")
    reasons = json.loads((out / "batch.json").read_text())["sessions"]
    assert {s["name"]: s["reason"] for s in reasons}["p1/w1"] == "analysed"
    fourth = _run(sessions, out, config=FakeConfig(label="v2"))
    assert {o.reason for o in fourth.outcomes if o.status == "done"} == {"analysed"}
    assert len(fourth.with_status("done")) == 3


def test_resume_reasons(sessions: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    out = tmp_path / "out"
    _run(sessions, out)
    (sessions / "p1" / "w3.bag").write_text(json.dumps({"cadence": 99.0}))
    (out / "sessions" / "P1" / "2026-01-05_p1__w1" / "events.csv").unlink()
    caplog.set_level("INFO", logger="gaitlab.batch.run")
    _run(sessions, out, config=FakeConfig(model_sha256=("b" * 64,)))
    text = caplog.text
    assert "session p1/w1: outputs incomplete (missing events.csv)" in text
    assert "session p1/w3: input changed" in text
    assert "session p2/w1: models changed" in text


def test_checksum_cache_and_rehash(tmp_path: Path) -> None:
    src = tmp_path / "in"
    bag = _session(src, "s", patient="P", date="2026-02-02", cadence=100.0)
    out = tmp_path / "out"
    _run(src, out)
    # Same size, same mtime, same inode, new content: only --rehash can see it.
    st = bag.stat()
    with bag.open("r+b") as f:
        f.write(bag.read_bytes().replace(b"100.0", b"120.0"))
    os.utime(bag, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert _status(_run(src, out))["s"] == ("skipped", "up to date")
    assert _status(_run(src, out, rehash=True))["s"] == ("done", "analysed")
    # An ordinary edit changes the mtime and is seen without --rehash.
    bag.write_text(json.dumps({"cadence": 130.0}))
    assert _status(_run(src, out))["s"] == ("done", "analysed")


def test_workers_with_another_gaitlab_are_reported(tmp_path: Path) -> None:
    src = tmp_path / "in"
    _session(src, "a", patient="P", date="2026-01-01")
    _session(src, "b", patient="P", date="2026-01-02", worker_fingerprint="0" * 64)
    out = tmp_path / "out"
    first = _run(src, out)
    assert first.ok
    (warning,) = first.warnings
    assert warning.startswith("1 session(s) (b) were analysed with another configuration")
    assert f"warning: {warning}" in first.summary_lines()
    second = _run(src, out)
    assert _status(second) == {"a": ("skipped", "up to date"), "b": ("done", "analysed")}
    assert json.loads((out / "batch.json").read_text())["warnings"] == [warning]


def test_duplicates_rows_pointing_nowhere_and_bad_metadata(tmp_path: Path) -> None:
    data = tmp_path / "data"
    a = write_fake_bag(data / "a.bag", cadence=100.0)
    copy = data / "copy_of_a.bag"
    copy.write_bytes(a.read_bytes())
    other = data / "other_copy.bag"
    other.write_bytes(a.read_bytes())
    write_fake_bag(data / "b.bag", cadence=105.0)
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(
        "session,patient_id,session_date,protocol,notes\n"
        "data/a.bag,P1,2026-03-01,,\n"
        "data/nowhere.bag,P1,2026-03-02,,\n"
        "data/a.bag,P1,2026-03-01,,\n"
        "data/copy_of_a.bag,P1,2026-03-01,,\n"
        "data/other_copy.bag,P9,2026-03-01,,\n"
        "data/b.bag,P1,01.03.2026,,\n"
        "data/b.bag,P1,2026-03-08,,\n"
    )
    result = _run(manifest, tmp_path / "out")
    by_origin = {o.origin: (o.status, o.reason) for o in result.outcomes}
    assert by_origin["manifest.csv row 2"] == ("done", "analysed")
    status, reason = by_origin["manifest.csv row 3"]
    assert status == "failed" and "manifest.csv row 3" in reason and "does not exist" in reason
    assert by_origin["manifest.csv row 4"] == (
        "skipped", f"duplicate: the same session as manifest.csv row 2 ({a})"
    )
    assert by_origin["manifest.csv row 5"] == (
        "skipped", f"duplicate: a copy (same SHA-256) of manifest.csv row 2 ({a})"
    )
    status, reason = by_origin["manifest.csv row 6"]
    assert status == "failed" and "different patient_id" in reason
    status, reason = by_origin["manifest.csv row 7"]
    assert status == "failed" and "01.03.2026" in reason and "YYYY-MM-DD" in reason
    assert by_origin["manifest.csv row 8"] == ("done", "analysed")
    assert len(list((tmp_path / "out" / "sessions").rglob("run.json"))) == 2


def test_missing_metadata_analysed_but_reported_or_strict(tmp_path: Path) -> None:
    src = tmp_path / "in"
    _session(src, "anon", patient=None, date=None)
    _session(src, "nodate", patient="P", date=None)
    result = _run(src, tmp_path / "out")
    assert _status(result) == {"anon": ("done", "analysed"), "nodate": ("done", "analysed")}
    assert (tmp_path / "out" / "sessions" / "_no-patient-id" / "undated_anon").is_dir()
    lines = result.summary_lines()
    assert any("missing metadata anon: no patient_id and no session_date" in x for x in lines)
    assert any("missing metadata nodate: no session_date" in x for x in lines)
    index_html = (tmp_path / "out" / "index.html").read_text()
    assert "Sessions without patient id or date" in index_html
    strict = _run(src, tmp_path / "strict", strict_metadata=True)
    assert {o.status for o in strict.outcomes} == {"failed"}
    assert "--strict-metadata" in strict.outcomes[0].reason


def test_patient_id_with_path_characters_stays_inside_out(tmp_path: Path) -> None:
    src = tmp_path / "in"
    _session(src, "s1", patient="../../../escape", date="2026-01-01")
    _session(src, "s2", patient="/etc/passwd", date="2026-01-02")
    out = tmp_path / "deep" / "out"
    result = _run(src, out)
    assert result.ok
    sessions_root = (out / "sessions").resolve()
    folders = [p.parent for p in out.rglob("run.json")]
    assert len(folders) == 2
    assert all(f.resolve().is_relative_to(sessions_root) for f in folders)
    created = {p for p in tmp_path.rglob("*") if "escape" in p.name or p.name == "passwd"}
    assert all(p.resolve().is_relative_to(sessions_root) for p in created)
    with HistoryIndex(out) as index:
        assert index.patients() == ["../../../escape", "/etc/passwd"]


def test_hostile_metadata_is_escaped_everywhere(tmp_path: Path) -> None:
    src = tmp_path / "in"
    bag = write_fake_bag(src / "s.bag", cadence=100.0)
    hostile = {
        "patient_id": "<script>alert('pid')</script>",
        "session_date": "2026-01-01",
        "protocol": "\"><img src=x onerror=alert(1)>",
        "notes": "=HYPERLINK(\"http://evil\",\"click\") </td><script>alert(2)</script>",
    }
    (src / "s.bag.json").write_text(json.dumps(hostile))
    write_fake_bag(src / "t.bag", cadence=104.0)
    (src / "t.bag.json").write_text(json.dumps({**hostile, "session_date": "2026-02-01"}))
    out = tmp_path / "out"
    assert _run(src, out).ok
    page = (out / "index.html").read_text()
    assert "<script>" not in page and "<img" not in page
    assert "&lt;script&gt;alert(&#39;pid&#39;)&lt;/script&gt;" in page
    with (out / "sessions.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[0]["notes"].startswith("'=HYPERLINK")
    assert rows[0]["patient_id"] == hostile["patient_id"]

    from gaitlab.batch.history_report import write_history_report

    report = write_history_report(out, hostile["patient_id"], tmp_path / "h.html")
    text = report.read_text()
    assert "<script>" not in text and "<img" not in text
    assert "&lt;script&gt;" in text
    assert bag.exists()


def test_killed_worker_session_is_redone_and_nothing_half_written(tmp_path: Path) -> None:
    src = tmp_path / "in"
    pids = tmp_path / "pids"
    pids.mkdir()
    for name in ("a", "b"):
        _session(src, name, patient="P", date=f"2026-01-0{1 if name == 'a' else 2}")
    _session(src, "victim", patient="P", date="2026-01-03", pause_s=1.5, pid_dir=str(pids))
    out = tmp_path / "out"
    # A leftover of an earlier, killed attempt:
    stale = out / "sessions" / "P" / ".2026-01-03_victim.partial-old"
    stale.mkdir(parents=True)
    (stale / "cycles.csv").write_text("half")

    def kill() -> None:
        pid_file = wait_for(lambda: sorted(pids.glob("victim.*.pid")), timeout_s=60,
                            what="the victim session to start")[0]
        wait_for(lambda: list((out / "sessions" / "P").glob(".2026-01-03_victim.partial-*")),
                 timeout_s=30, what="its half-written folder")
        os.kill(int(pid_file.read_text()), signal.SIGKILL)

    killer = threading.Thread(target=kill, daemon=True)
    killer.start()
    result = _run(src, out, jobs=2)
    killer.join(timeout=5)
    assert result.ok, result.summary_lines()
    victim = next(o for o in result.outcomes if o.name == "victim")
    assert victim.attempts == 2
    assert len(list(pids.glob("victim.*.pid"))) == 2
    assert sorted(p.parent.name for p in out.rglob("run.json")) == [
        "2026-01-01_a", "2026-01-02_b", "2026-01-03_victim"
    ]
    assert not [p for p in out.rglob(".*partial*")]


def _finished(out: Path) -> set[str]:
    """The session folders in place (a hidden ``.name.partial-*`` one is still being written)."""
    return {p.parent.name for p in out.rglob("run.json") if not p.parent.name.startswith(".")}


@pytest.mark.slow
def test_interrupted_batch_resumes(tmp_path: Path) -> None:
    src = tmp_path / "in"
    for i in range(4):
        _session(src, f"s{i}", patient="P", date=f"2026-01-0{i + 1}", pause_s=0.6)
    out = tmp_path / "out"
    code = (
        "import sys; from pathlib import Path; from support.batch import FakeConfig, "
        "fake_analyze; from gaitlab.batch.run import run_batch; "
        f"run_batch(Path({str(src)!r}), Path({str(out)!r}), config=FakeConfig(), jobs=1, "
        "task_fn=fake_analyze, progress=False)"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, start_new_session=True)
    try:
        wait_for(lambda: len(_finished(out)) >= 1, timeout_s=60, what="the first session")
        wait_for(lambda: list(out.rglob(".*partial*")), timeout_s=30,
                 what="a session being written")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # power loss: the batch and its workers
        proc.wait()
    done_before = _finished(out)  # not a run.json inside a session still being written
    assert 1 <= len(done_before) < 4
    result = _run(src, out, jobs=2)
    assert result.ok
    skipped = {o.key.split("/")[1] for o in result.with_status("skipped") if o.key}
    assert skipped == done_before
    assert len(list(out.rglob("run.json"))) == 4
    assert not list(out.rglob(".*partial*"))


def test_second_batch_on_the_same_output_is_refused(sessions: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with output_lock(out), pytest.raises(OutputError, match="another gaitlab batch is writing"):
        _run(sessions, out)


def test_read_only_output_is_a_clear_error_and_nothing_changes(
    sessions: Path, tmp_path: Path
) -> None:
    out = tmp_path / "ro"
    if os.geteuid() == 0:
        if not mount_tmpfs(out, size="8m"):
            pytest.skip("cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)")
    try:
        _run(sessions, out)
        before = _tree_digest(out)
        if os.geteuid() == 0:
            subprocess.run(["mount", "-o", "remount,ro", str(out)], check=True)
        else:
            for p in [out, *out.rglob("*")]:
                if p.is_dir():
                    p.chmod(0o555)
        with pytest.raises(OutputError, match=rf"cannot write batch output folder {out}"):
            _run(sessions, out, config=FakeConfig(label="v2"))
        assert _tree_digest(out) == before
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", "-l", str(out)], check=False)
        else:
            for p in [out, *out.rglob("*")]:
                if p.is_dir():
                    p.chmod(0o755)


def test_full_output_disk_fails_sessions_cleanly(tmp_path: Path) -> None:
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a small tmpfs")
    out = tmp_path / "full"
    if not mount_tmpfs(out, size="256k"):
        pytest.skip("cannot mount a tmpfs here")
    try:
        src = tmp_path / "in"
        _session(src, "a", patient="P", date="2026-01-01")
        first = _run(src, out)
        assert first.ok
        before = _tree_digest(out)
        filler = out / "filler"
        with filler.open("wb") as f, pytest.raises(OSError):
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        with pytest.raises(OutputError, match="cannot write batch output folder"):
            _run(src, out, config=FakeConfig(label="v2"))
        filler.unlink()
        assert _tree_digest(out) == before
    finally:
        subprocess.run(["umount", "-l", str(out)], check=False)


def test_rebuild_index_from_session_folders(sessions: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    _run(sessions, out)
    with HistoryIndex(out) as index:
        before = [(r.session_key, r.measures) for r in index.sessions()]
    (out / DB_NAME).unlink()
    for suffix in ("-wal", "-shm"):
        Path(f"{out / DB_NAME}{suffix}").unlink(missing_ok=True)
    n, problems = rebuild_index(out)
    assert (n, problems) == (3, [])
    with HistoryIndex(out) as index:
        assert [(r.session_key, r.measures) for r in index.sessions()] == before
    # A corrupt database is moved aside and rebuilt.
    (out / DB_NAME).write_bytes(b"this is not an sqlite file" * 100)
    for suffix in ("-wal", "-shm"):
        Path(f"{out / DB_NAME}{suffix}").unlink(missing_ok=True)
    assert rebuild_index(out)[0] == 3
    assert list(out.glob(f"{DB_NAME}.corrupt-*"))
    with sqlite3.connect(out / DB_NAME) as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert db.execute("SELECT count(*) FROM sessions").fetchone()[0] == 3
