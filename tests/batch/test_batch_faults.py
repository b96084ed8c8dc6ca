"""A batch under faults, on small batches with the test double of analyze (support.batch):
the disk filling up half-way, a patient's folder made read-only, a session failing while it
writes, two writers on one history database, the client killed while a Dask cluster runs on,
a session that crashes its process every time. What must hold each time: every session ends
done or failed with a one-line reason, exactly once; nothing half-written in place; the
history database intact; a rerun redoes only what was not finished.

``benchmarks/soak_batch.py`` runs the same faults on a simulated clinic with the real analysis.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sqlite3
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from support.batch import (
    FakeConfig,
    fake_analyze,
    local_dask_cluster,
    mount_tmpfs,
    wait_for,
    write_fake_bag,
)

from gaitlab.batch.history import (
    DB_NAME,
    FAILED_FOLDER,
    FAILURE_FILE,
    HistoryIndex,
    MeasureValue,
    SessionRecord,
)
from gaitlab.batch.run import BatchResult, run_batch
from gaitlab.batch.task import FINISHED_MEANWHILE

ROOT = os.geteuid() == 0


def _run(source: Path, out: Path, **kwargs: object) -> BatchResult:
    kwargs.setdefault("config", FakeConfig())
    return run_batch(source, out, task_fn=fake_analyze, progress=False, **kwargs)  # type: ignore[arg-type]


def _visits(src: Path, patient: str, n: int, **spec: object) -> None:
    for i in range(n):
        bag = write_fake_bag(src / patient / f"v{i:02d}.bag", recording=f"{patient}/{i}", **spec)
        bag.with_name(f"{bag.name}.json").write_text(
            json.dumps({"patient_id": patient, "session_date": f"2026-02-{i + 1:02d}"})
        )


def _statuses(result: BatchResult) -> Counter[str]:
    return Counter(o.status for o in result.outcomes)


def _half_written(out: Path) -> list[Path]:
    """Temporaries, and session folders in place without every output."""
    partial = [p for p in out.rglob(".*partial*")]
    incomplete = [
        p for p in (out / "sessions").glob("*/*")
        if p.is_dir() and not p.name.startswith(".") and not (p / "run.json").is_file()
    ]
    return partial + incomplete


def _database_ok(out: Path) -> tuple[str, int]:
    with sqlite3.connect(out / DB_NAME) as db:
        return (db.execute("PRAGMA integrity_check").fetchone()[0],
                db.execute("SELECT count(*) FROM sessions").fetchone()[0])


@pytest.fixture
def small_disk(tmp_path: Path):  # type: ignore[no-untyped-def]
    if not ROOT:
        pytest.skip("needs root to mount a small tmpfs")
    out = tmp_path / "small"
    if not mount_tmpfs(out, size="1m"):
        pytest.skip("cannot mount a tmpfs here")
    yield out
    subprocess.run(["umount", "-l", str(out)], check=False)


def test_a_disk_that_fills_up_half_way_fails_the_sessions_it_hits(
    small_disk: Path, tmp_path: Path
) -> None:
    src = tmp_path / "in"
    _visits(src, "P", 8, padding_kb=200)
    out = small_disk / "out"
    first = _run(src, out)
    counts = _statuses(first)
    assert counts["done"] >= 1 and counts["failed"] >= 1, first.summary_lines()
    assert counts["done"] + counts["failed"] == 8
    for o in first.with_status("failed"):
        assert "No space left on device" in o.reason and "\n" not in o.reason, o.reason
    assert _half_written(out) == []
    integrity, rows = _database_ok(out)
    assert integrity == "ok" and rows <= counts["done"]
    # Space again (the folder moved to a bigger disk): the rerun redoes only the failed ones.
    bigger = tmp_path / "bigger"
    subprocess.run(["cp", "-a", str(out), str(bigger)], check=True)
    second = _run(src, bigger)
    assert second.ok, second.summary_lines()
    assert len(second.with_status("skipped")) == counts["done"]
    assert len(second.with_status("done")) == counts["failed"]
    assert _database_ok(bigger) == ("ok", 8)
    assert not (bigger / FAILED_FOLDER).exists()


def _read_only(folder: Path) -> None:
    if ROOT:
        subprocess.run(["mount", "--bind", str(folder), str(folder)], check=True)
        subprocess.run(["mount", "-o", "remount,bind,ro", str(folder)], check=True)
    else:
        folder.chmod(0o555)


def _writable(folder: Path) -> None:
    if ROOT:
        subprocess.run(["umount", "-l", str(folder)], check=False)
    else:
        folder.chmod(0o755)


def test_a_read_only_patient_folder_fails_its_sessions_and_not_the_others(
    tmp_path: Path,
) -> None:
    src = tmp_path / "in"
    _visits(src, "A", 2)
    _visits(src, "B", 1)
    out = tmp_path / "out"
    assert _run(src, out).ok
    _visits(src, "A", 3)  # a new visit of each patient
    _visits(src, "B", 2)
    frozen = out / "sessions" / "B"
    _read_only(frozen)
    try:
        result = _run(src, out)
    finally:
        _writable(frozen)
    failed = result.with_status("failed")
    assert [o.name for o in failed] == ["B/v01"]
    assert failed[0].reason == (
        f"cannot write session folder {frozen / '2026-02-02_B__v01'}: Read-only file system"
        if ROOT else failed[0].reason
    )
    assert "\n" not in failed[0].reason
    assert [o.name for o in result.with_status("done")] == ["A/v02"]
    assert json.loads((out / FAILED_FOLDER / "B" / "2026-02-02_B__v01" / FAILURE_FILE)
                      .read_text())["reason"] == failed[0].reason
    again = _run(src, out)
    assert again.ok and [o.name for o in again.with_status("done")] == ["B/v01"]
    assert _database_ok(out) == ("ok", 5)
    assert not (out / FAILED_FOLDER).exists()


def test_a_session_failing_while_it_writes_keeps_what_it_wrote_apart(tmp_path: Path) -> None:
    src = tmp_path / "in"
    _visits(src, "P", 1)
    bag = write_fake_bag(src / "P" / "v01.bag", recording="P/1",
                         fail_midway="cannot render report.pdf (test)")
    bag.with_name("v01.bag.json").write_text(
        json.dumps({"patient_id": "P", "session_date": "2026-02-02"}))
    out = tmp_path / "out"
    result = _run(src, out)
    assert [(o.name, o.status, o.reason) for o in result.outcomes] == [
        ("P/v00", "done", "analysed"),
        ("P/v01", "failed", "cannot render report.pdf (test)"),
    ]
    assert not (out / "sessions" / "P" / "2026-02-02_P__v01").exists()
    kept = out / FAILED_FOLDER / "P" / "2026-02-02_P__v01"
    record = json.loads((kept / FAILURE_FILE).read_text())
    assert record["partial_outputs"] == ["cycles.csv"] and record["attempts"] == 1
    assert (kept / "cycles.csv").read_text().startswith("side,cycle,")
    assert 'href="failed/P/2026-02-02_P__v01/failure.json"' in (out / "index.html").read_text()
    # fixed: the session is done and its failure record goes
    write_fake_bag(bag, recording="P/1")
    again = _run(src, out)
    assert [o.status for o in again.outcomes] == ["skipped", "done"]
    assert not (out / FAILED_FOLDER).exists()


def _index_many(db: str, prefix: str, n: int) -> None:
    with HistoryIndex(Path(db)) as index:
        for i in range(n):
            index.upsert(SessionRecord(
                session_key=f"{prefix}/{i}", patient_id=prefix, session_date="2026-02-01",
                protocol=None, notes=None, input_path=None, input_sha256=None,
                config_fingerprint=None, run={}, summary={},
                measures=(MeasureValue("cadence_steps_per_min", "left", 100.0 + i, 2.0, 6),),
            ))


def test_two_writers_on_one_history_database_never_corrupt_it(tmp_path: Path) -> None:
    db = tmp_path / DB_NAME
    HistoryIndex(db).close()
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_index_many, args=(str(db), p, 60)) for p in ("A", "B")]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("SELECT count(*) FROM sessions").fetchone()[0] == 120


@pytest.fixture(scope="module")
def impatient_dask(tmp_path_factory: pytest.TempPathFactory) -> object:
    """A loopback cluster that gives up on a task after its second worker died with it."""
    env = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    with local_dask_cluster(tmp_path_factory.mktemp("dask"), n_workers=2, env=env) as address:
        yield address


@pytest.mark.slow
def test_a_session_that_crashes_its_process_every_time_fails_with_the_reason(
    impatient_dask: str, tmp_path: Path
) -> None:
    # Each session runs in a child process of its Dask worker: the crash takes only the child,
    # which is started once more, then the session is failed; the workers live on.
    from gaitlab.batch.cluster import connect

    src = tmp_path / "in"
    _visits(src, "P", 2)
    write_fake_bag(src / "P" / "v01.bag", crash=True)
    out = tmp_path / "out"
    client = connect(impatient_dask)
    try:
        workers_before = set(client.scheduler_info()["workers"])
        result = _run(src, out, scheduler=impatient_dask)
        assert set(client.scheduler_info()["workers"]) == workers_before
    finally:
        client.close()
    by_name = {o.name: o for o in result.outcomes}
    assert by_name["P/v00"].status == "done"
    crashed = by_name["P/v01"]
    assert (crashed.status, crashed.reason) == (
        "failed", "worker process exited with code 3 (attempt 2 of 2)"
    )
    assert (out / FAILED_FOLDER / crashed.key / FAILURE_FILE).is_file()


@pytest.mark.slow
def test_a_killed_client_restarted_on_a_running_cluster_does_nothing_twice(
    impatient_dask: str, tmp_path: Path
) -> None:
    src, out, done = tmp_path / "in", tmp_path / "out", tmp_path / "done"
    done.mkdir()
    _visits(src, "P", 5, pause_s=1.5, done_dir=str(done))
    code = (
        "from pathlib import Path; from support.batch import FakeConfig, fake_analyze; "
        "from gaitlab.batch.run import run_batch; "
        f"run_batch(Path({str(src)!r}), Path({str(out)!r}), config=FakeConfig(), "
        f"scheduler={impatient_dask!r}, task_fn=fake_analyze, progress=False)"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}
    client = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        wait_for(lambda: list(done.iterdir()), timeout_s=90, what="a first finished session")
        wait_for(lambda: list(out.rglob(".*partial*")), timeout_s=30,
                 what="a session being written")
    finally:
        client.send_signal(signal.SIGKILL)  # the workers run on: their sessions are orphaned
        client.wait()
    result = _run(src, out, scheduler=impatient_dask)
    assert result.ok, result.summary_lines()
    finished = Counter(p.name.split(".")[0] for p in done.iterdir())
    assert finished == {f"v{i:02d}": 1 for i in range(5)}  # each analysed exactly once
    assert {o.reason for o in result.with_status("skipped")} <= {"up to date"}
    assert {o.reason for o in result.with_status("done")} <= {"analysed", FINISHED_MEANWHILE}
    assert _half_written(out) == [] and not list((out / "sessions").rglob(".*.lock"))
    assert _database_ok(out) == ("ok", 5)
