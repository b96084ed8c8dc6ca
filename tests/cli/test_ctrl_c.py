"""Ctrl-C: exit code 130, one line on stderr, no traceback, no abort, nothing half-written.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group (worker processes too),
so the end-to-end tests start each command in a group of its own and signal the group.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitlab import skeleton

GAITLAB = [sys.executable, "-c", "import sys; from gaitlab.cli import main; sys.exit(main())"]


def _interrupt(args: list[str], cwd: Path, ready: Any, *, timeout_s: float = 120.0) -> tuple[
    int, str
]:
    """Run gaitlab ``args``; once ``ready()`` holds, Ctrl-C its process group; (rc, stderr)."""
    proc = subprocess.Popen([*GAITLAB, *args], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + timeout_s
    while not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.fail(f"gaitlab {args[0]} ended (rc {proc.returncode}) before it could be "
                    f"interrupted: {proc.stderr.read() if proc.stderr else ''}")
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"gaitlab {args[0]} hung after Ctrl-C")
    return proc.returncode, err


def _check_one_line(rc: int, err: str) -> None:
    assert rc == 130, (rc, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: interrupted"), err
    assert "Traceback" not in err and "terminate called" not in err


def _partials(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*partial-*"))


@pytest.mark.slow
def test_simulate_with_workers_stops_at_once(tmp_path: Path) -> None:
    def rendering() -> bool:
        return bool(_partials(tmp_path))

    rc, err = _interrupt(
        ["simulate", "s.bag", "--duration", "60", "--image-size", "64x48", "--workers", "2",
         "--quiet"], tmp_path, rendering,
    )
    _check_one_line(rc, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.slow
def test_batch_stops_without_tracebacks_or_empty_folders(
    short_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    recordings = tmp_path / "recordings"
    recordings.mkdir()
    for name in ("v1.bag", "v2.bag"):
        (recordings / name).write_bytes(short_session.read_bytes() + name.encode())
    results = tmp_path / "results"

    def started() -> bool:  # the output folder is locked: the workers' forkserver is starting
        return (results / ".gaitlab-batch.lock").exists()

    rc, err = _interrupt(
        ["batch", str(recordings), "--out", str(results), "--model-dir", str(tiny_models),
         "--conf-threshold", "0", "--quiet"], tmp_path, started,
    )
    _check_one_line(rc, err)
    sessions = results / "sessions"
    left = [p for p in sessions.rglob("*")] if sessions.exists() else []
    assert not [p for p in left if p.is_dir() and not any(p.iterdir())], left
    assert _partials(results) == []


class _SlowEstimator:
    """observe() takes a while, as a model run does."""

    def observe(self, inputs: Any, depths: Any, rig: Any) -> Any:
        time.sleep(0.3)
        n = len(inputs)
        zeros = np.zeros((n, skeleton.N_POSE_KEYPOINTS))
        return type("Obs", (), {"features": zeros, "rejected": zeros, "conf": zeros,
                                "keypoints_2d_px": zeros, "camera_index": zeros})()


def test_ctrl_c_while_the_pose_threads_finish_waits_for_them() -> None:
    # The pose threads left inside ONNX Runtime at interpreter exit aborted analyze ("terminate
    # called without an active exception", rc 134) when Ctrl-C came while they were joined.
    from gaitlab.pose.stream import _Batch, _ModelStage

    stage = _ModelStage(_SlowEstimator(), rig=None, workers=2)
    for k in range(4):
        stage.submit(_Batch(seq=k, time_ns=np.zeros(2, np.int64), inputs=np.zeros((2, 2, 4, 4)),
                            posture_depth=np.zeros((2, 4, 4)), gait_depth=np.zeros((2, 4, 4))))
    # a real signal: it wakes the main thread inside join(), as Ctrl-C does
    threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt):
        stage.close()
    # none still running (a thread that has just stopped may linger in enumerate() a moment)
    assert not [t for t in threading.enumerate()
                if t.name.startswith("gaitlab-pose") and t.is_alive()]
    assert stage.cancelled
