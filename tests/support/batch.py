"""Helpers of the batch tests: session folders with known cycles, and a test double of
``analyze_session`` that exercises the batch plumbing (processes, resume, faults) without the
pose models.

The double reads a *fake bag*: a ``.bag`` file whose text is a JSON object with the per-cycle
values to write (``{"cadence": 100, "speed": 0.5, ...}``), and optionally ``"fail"`` (a
one-line error, like a corrupt bag), ``"sleep_s"`` (to be killed mid-session), ``"crash"``
(the worker process dies), ``"padding_kb"`` (a file that size, to fill a small disk),
``"fail_midway"`` (fails after writing the cycles) or ``"done_dir"`` (a file there per
finished analysis). The real analyze is exercised in ``test_batch_analyze.py``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab.batch.resume import SESSION_OUTPUTS, input_checksum
from gaitlab.batch.task import SessionTask, TaskResult, session_result
from gaitlab.errors import GaitlabError
from gaitlab.io.atomic import atomic_path


@dataclass(frozen=True)
class FakeConfig:
    """Stands in for AnalyzeConfig: a fingerprint, model hashes and a thread budget."""

    label: str = "v1"
    threads: int = 1
    model_sha256: tuple[str, ...] = ("a" * 64,)

    def fingerprint(self) -> str:
        return hashlib.sha256(self.label.encode()).hexdigest()


def cycles_table(
    *, n: int = 6, speed: float = 0.5, cadence: float = 100.0, step_length: float = 0.3,
    spread: float = 0.02, seed: int = 0,
) -> pd.DataFrame:
    """``n`` valid cycles per side with known means: values = mean × (1 + spread · z), z sums
    to 0 per side, so every side's mean is exactly the given one."""
    rng = np.random.default_rng(seed)
    rows = []
    for side in ("left", "right"):
        z = rng.standard_normal(n)
        z -= z.mean()
        for i in range(n):
            f = 1.0 + spread * z[i]
            rows.append(
                {
                    "side": side,
                    "cycle": i,
                    "start_s": i * 1.2,
                    "end_s": i * 1.2 + 1.2,
                    "valid": True,
                    "speed_m_s": speed * f,
                    "cadence_steps_per_min": cadence * f,
                    "step_length_m": step_length * f,
                    "stance_pct": 62.0 * f,
                    "double_support_pct": 24.0 * f,
                    "step_width_m": 0.12 * f,
                    "knee_rom_deg": 55.0 * f,
                    "trunk_inclination_sagittal_deg": 5.0 * f,
                }
            )
    return pd.DataFrame(rows)


def write_session_folder(
    folder: Path, *, cycles: pd.DataFrame, run: dict[str, Any], pause_s: float = 0.0,
    padding_kb: int = 0, failed_to: str | None = None, fail_midway: str | None = None,
) -> None:
    """Write a complete session folder (every SESSION_OUTPUTS file) atomically; ``pause_s``
    waits half-way, to be killed with a half-written temporary folder; ``padding_kb`` adds a
    file of that size after the cycles (to fill a small disk); ``failed_to`` is where the
    partial folder goes when writing fails (``atomic_path``); ``fail_midway`` fails with that
    reason after the cycles (a report that cannot be rendered)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder, directory=True, failed_to=failed_to) as tmp:
        cycles.to_csv(tmp / "cycles.csv", index=False)
        if fail_midway:
            raise GaitlabError(fail_midway)
        time.sleep(pause_s)
        if padding_kb:
            with (tmp / "padding.bin").open("wb") as f:
                for _ in range(padding_kb):
                    f.write(b"\0" * 1024)
                    f.flush()
        (tmp / "summary.json").write_text(json.dumps({"n_cycles": len(cycles)}))
        (tmp / "run.json").write_text(json.dumps(run))
        (tmp / "curves.csv").write_text("variable,side,pct,mean,sd,n_cycles\n")
        (tmp / "events.csv").write_text("time_s,side,kind\n")
        for name in SESSION_OUTPUTS:
            if not (tmp / name).exists():
                (tmp / name).write_text(f"{name}\n")


def write_fake_bag(path: Path, **spec: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(spec))
    return path


def fake_analyze(task: SessionTask) -> TaskResult:
    """Test double of run_session_task: 'analyses' a fake bag into a session folder, through
    the batch's own attempt wrapper (lock, errors as reasons: ``session_result``)."""
    return session_result(task, _fake_work)


def _fake_work(task: SessionTask) -> None:
    try:
        spec = json.loads(Path(task.input_path).read_text())
    except (OSError, ValueError) as err:
        raise GaitlabError(f"{task.input_path} is not a bag (test double)") from err
    if "pid_dir" in spec:
        pid = os.getpid()
        (Path(spec["pid_dir"]) / f"{Path(task.input_path).stem}.{pid}.pid").write_text(str(pid))
    if "crash" in spec:
        os._exit(3)
    if "sleep_s" in spec:
        time.sleep(float(spec["sleep_s"]))
    if "fail" in spec:
        raise GaitlabError(str(spec["fail"]))
    cfg = task.config
    cycles = cycles_table(
        speed=spec.get("speed", 0.5),
        cadence=spec.get("cadence", 100.0),
        step_length=spec.get("step_length", 0.3),
        spread=spec.get("spread", 0.02),
    )
    run = {
        "input_sha256": input_checksum(Path(task.input_path)),
        # "worker_fingerprint" plays a worker whose gaitlab computes another fingerprint.
        "config_fingerprint": spec.get("worker_fingerprint", cfg.fingerprint()),
        "models": [{"sha256": h} for h in cfg.model_sha256],
        "threads": task.threads,
        "session": dict(task.metadata),
        "created_utc": time.time(),
    }
    write_session_folder(
        Path(task.out_dir), cycles=cycles, run=run, pause_s=float(spec.get("pause_s", 0.0)),
        padding_kb=int(spec.get("padding_kb", 0)), failed_to=task.failed_dir,
        fail_midway=spec.get("fail_midway"),
    )
    if "done_dir" in spec:  # one file per finished analysis: a session analysed twice shows
        name = f"{Path(task.input_path).stem}.{os.getpid()}.{time.time_ns()}.done"
        (Path(spec["done_dir"]) / name).write_text("")


def echo_task(task: Any) -> TaskResult:
    """A trivial picklable task for the executors: records its pid, sleeps, succeeds."""
    if task.pid_dir:
        (Path(task.pid_dir) / f"{task.key}.{os.getpid()}.pid").write_text(str(os.getpid()))
    if task.crash:
        os._exit(3)
    time.sleep(task.sleep_s)
    if task.fail:
        return TaskResult(task.key, False, task.fail)
    return TaskResult(task.key, True, worker=f"{socket.gethostname()}:{os.getpid()}")


@dataclass(frozen=True)
class EchoTask:
    key: str
    sleep_s: float = 0.0
    fail: str | None = None
    crash: bool = False
    pid_dir: str | None = None


def wait_for(predicate: Any, *, timeout_s: float, what: str) -> Any:
    """Poll ``predicate()`` until it returns something truthy."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@contextlib.contextmanager
def local_dask_cluster(
    tmp: Path, *, n_workers: int = 2, env: dict[str, str] | None = None
) -> Iterator[str]:
    """gaitlab's local_cluster (real scheduler and worker subprocesses on loopback) whose
    workers can import this module (PYTHONPATH=tests); ``env`` adds to their environment."""
    from gaitlab.batch.cluster import local_cluster

    path = os.pathsep.join(p for p in (str(Path(__file__).parents[1]),
                                       os.environ.get("PYTHONPATH", "")) if p)
    with local_cluster(n_workers=n_workers, env={**os.environ, "PYTHONPATH": path, **(env or {})},
                       log_dir=tmp / "dask-logs") as address:
        yield address


def mount_tmpfs(path: Path, *, size: str) -> bool:
    """Mount a tmpfs of ``size`` (``"1m"``) on ``path`` (root only); whether it worked."""
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                         capture_output=True)
    return res.returncode == 0
