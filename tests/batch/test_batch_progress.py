"""Frame-set progress of each session reaches the batch's parent: local jobs > 1 and Dask.

The sessions are analysed for real (bag, sync, ONNX with the suite's tiny models); the worker
processes report how many frame sets they have read, and the parent must get, for every
session, counts that only grow and end at the number of frame sets the session analysed.
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
import shutil
from pathlib import Path
from typing import Any, ClassVar

import pytest
from support.batch import local_dask_cluster

import gaitlab.progress
from gaitlab.analyze import AnalyzeConfig
from gaitlab.batch.run import _FrameNotes, run_batch
from gaitlab.batch.task import FrameProgress, SessionTask, TaskResult, run_session_task


def _tasks(short_session: Path, tiny_models: Path, tmp_path: Path, *, topic: str | None = None
           ) -> list[SessionTask]:
    config = AnalyzeConfig(model_dir=str(tiny_models), conf_threshold=0.0, report_formats=())
    return [
        SessionTask(key=f"s{i}", input_path=str(short_session), out_dir=str(tmp_path / f"s{i}"),
                    config=config, report_frames=True, progress_topic=topic)
        for i in range(2)
    ]


def _check(messages: list[FrameProgress], results: list[TaskResult], tmp_path: Path) -> None:
    assert sorted(r.key for r in results) == ["s0", "s1"]
    for key in ("s0", "s1"):
        mine = [m for m in messages if m.key == key]
        assert mine, f"no frame progress from session {key}"
        run = json.loads((tmp_path / key / "run.json").read_text())
        analysed = run["frame_sets"]["analysed"]
        assert mine[-1].done == analysed > 0
        assert mine[-1].total is not None and mine[-1].total >= analysed
        done = [m.done for m in mine]
        assert done == sorted(done)


@pytest.mark.slow
def test_dask_workers_send_frame_progress_to_the_client(
    short_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    pytest.importorskip("distributed")
    from gaitlab.batch.cluster import connect, run_dask

    topic = "gaitlab-frames-test"
    messages: list[FrameProgress] = []
    results: list[TaskResult] = []
    with local_dask_cluster(tmp_path, n_workers=1) as address:  # one worker: the cheapest
        client = connect(address)
        try:
            run_dask(run_session_task, _tasks(short_session, tiny_models, tmp_path, topic=topic),
                     client=client, on_result=results.append, on_progress=messages.append,
                     progress_topic=topic)
        finally:
            client.close()
    _check(messages, results, tmp_path)


class _RecordingProgress(gaitlab.progress.Progress):
    """The batch's bar, drawn into a string whatever the terminal, its notes kept."""

    notes: ClassVar[list[str]] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.update(force=True, stream=io.StringIO())
        super().__init__(*args, **kwargs)

    def set_note(self, note: str, /) -> None:
        type(self).notes.append(note)
        super().set_note(note)


def test_batch_with_two_jobs_shows_each_sessions_frame_sets(
    short_session: Path, tiny_models: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    src = tmp_path / "in"
    (src / "a").mkdir(parents=True)
    shutil.copy(short_session, src / "a" / "a.bag")
    # a second, different recording (a copy would be analysed once, as a duplicate)
    simulate_session(src / "b" / "b.bag", Scenario(duration_s=1.0, seed=12), progress=False)
    monkeypatch.setattr(gaitlab.progress, "Progress", _RecordingProgress)
    _RecordingProgress.notes = []
    config = AnalyzeConfig(model_dir=str(tiny_models), conf_threshold=0.0, report_formats=())
    run_batch(src, tmp_path / "out", config=config, jobs=2, progress=True)
    notes = _RecordingProgress.notes
    assert any("frame sets" in n for n in notes), notes
    runs = {r.parent.name: json.loads(r.read_text())
            for r in (tmp_path / "out" / "sessions").rglob("run.json")}
    assert len(runs) == 2
    for name in ("a/a", "b/b"):  # each session's counts only grow, up to its final count
        folder = next(k for k in runs if k.endswith(name.replace("/", "__")))
        n = runs[folder]["frame_sets"]["analysed"]
        counts = [int(c) for note in notes for c in re.findall(rf"{name} (\d+)/", note)]
        assert counts and counts == sorted(counts) and counts[-1] == n, (name, n, notes)
    total = sum(r["frame_sets"]["analysed"] for r in runs.values())
    assert notes[-1] == f"frame sets: {total} done"  # nothing left running


def test_frame_notes_name_the_running_sessions_and_drop_finished_ones() -> None:
    class Bar:
        note = ""

        def set_note(self, note: str) -> None:
            self.note = note

    bar = Bar()
    notes = _FrameNotes(bar, {f"k{i}": f"session{i}" for i in range(5)})
    notes.update(FrameProgress("k0", 10, 600))
    notes.update(FrameProgress("k1", 5, None))
    assert bar.note == "frame sets: 15 done; session0 10/600, session1 5"
    for i in range(2, 5):
        notes.update(FrameProgress(f"k{i}", 1, 60))
    assert bar.note.endswith("session2 1/60, +2 more")
    notes.finished("k0")
    notes.finished("k1")
    notes.finished("k2")
    notes.finished("k3")
    assert bar.note == "frame sets: 18 done; session4 1/60"  # 10 + 5 + 1 + 1 ended, 1 running
    notes.finished("k4")
    assert bar.note == "frame sets: 18 done"


def test_frame_progress_survives_the_dask_event_format() -> None:
    m = FrameProgress("p/2026-01-01_a", 120, 600)
    assert FrameProgress.from_event(json.loads(json.dumps(m.to_event()))) == m
    assert FrameProgress.from_event({"key": "k", "done": 3, "total": None}).total is None
    assert dataclasses.replace(m, total=None).to_event()["total"] is None


def test_the_bar_prints_a_failure_above_itself_and_counts_slow_items_per_minute() -> None:
    import io

    from gaitlab.progress import Progress

    stream = io.StringIO()
    with Progress(40, label="sessions", unit="sessions", force=True, stream=stream) as bar:
        bar._start -= 60.0  # a minute has passed
        bar.update(3)
        bar.print("failed: PAT-B/visit03: cannot write session folder x: Read-only file system")
    text = stream.getvalue()
    assert "\r\x1b[Kfailed: PAT-B/visit03: cannot write session folder x" in text
    last = text.rsplit("\r", 1)[-1]
    assert "3/40 sessions 3.0/min ETA 12:20" in last and last.endswith("\n")
