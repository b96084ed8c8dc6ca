"""A clinic's archive through `gaitlab batch` on a real Dask cluster, with faults injected.

Usage::

    .venv/bin/python benchmarks/soak_batch.py WORK [--patients 2] [--visits 20] [--seconds 8]
        [--json soak.json] [--simulate-only] [--jobs-simulate 2]

1. **The clinic** (``WORK/pristine``, kept between runs; only missing visits are simulated):
   ``--patients`` × ``--visits`` weekly ROS1 bags with sidecars. Each visit draws its own
   impairment (none, a stiff knee or an asymmetry, either side, magnitude 0.3–0.8), walking
   speed and recording defects (dropped frames, timestamp jitter, a clock offset between the
   cameras). ``WORK/clinic`` is rebuilt from it for every run: hard links, and among them
   :data:`BROKEN` recordings damaged on purpose (one cut short, one with its header destroyed).
2. **Undisturbed**: ``gaitlab batch WORK/clinic --out WORK/calm --scheduler ADDR`` on a loopback
   cluster (``dask scheduler`` and two ``dask worker`` processes, one thread each).
3. **Disturbed**: the same into ``WORK/faulty``, a small tmpfs (root only), with the faults of
   :data:`FAULTS` injected as sessions finish: a worker SIGKILLed mid-session, the disk filled
   for a while, a patient's session folder made read-only for a while, the client (the `gaitlab
   batch` process) SIGKILLed and started again. Then the operator's rerun once the disk and
   folder are back.
4. Prints and writes (``--json``) sessions done, failed (each with its reason), redone,
   analysed twice, lost; tracebacks in any log; the history database's integrity and rows; the
   wall times; the peak memory of every process and each worker's per-session peak RSS over the
   batch (is it flat?).

Needs root for the tmpfs and the read-only bind mount (the fault tests in
``tests/test_batch_faults.py`` cover the same faults without root where they can).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

BROKEN = {"cut_short": 5, "destroyed_header": 14}
"""Visits (0-based, of the first patient) whose recording is damaged: cut at 60 % of its bytes
(analysed as far as it goes), or its first 4 KiB overwritten (a one-line failure)."""

FAULTS = (
    ("kill_worker", 4),
    ("fill_disk", 10),
    ("read_only_patient", 16),
    ("kill_client", 22),
)
"""Each fault and the number of finished sessions (in the disturbed output) that triggers it."""


# --- the clinic ---------------------------------------------------------------------------


def _visit_scenario(patient: int, visit: int, seconds: float) -> tuple[str, Any]:
    from gaitlab.simulate.scenario import Scenario

    seed = 7000 + 100 * patient + visit
    rng = np.random.default_rng(seed)
    kind = str(rng.choice(["none", "stiff_knee", "asymmetry"]))
    impairments = {} if kind == "none" else {kind: round(float(rng.uniform(0.3, 0.8)), 2)}
    scenario = Scenario(
        seed=seed,
        duration_s=seconds,
        speed_m_s=round(float(rng.uniform(0.35, 0.65)), 2),
        impairments=impairments,
        impaired_side=str(rng.choice(["left", "right"])),
        drop_rate=round(float(rng.uniform(0.0, 0.04)), 3),
        stamp_jitter_ms=round(float(rng.uniform(0.5, 4.0)), 1),
        camera_offset_ms=round(float(rng.uniform(0.0, 15.0)), 1),
    )
    return f"PAT-{chr(ord('A') + patient)}", scenario


def _simulate_visit(pristine: str, patient: int, visit: int, seconds: float) -> str:
    from gaitlab.simulate.session import simulate_session

    patient_id, scenario = _visit_scenario(patient, visit, seconds)
    bag = Path(pristine) / patient_id / f"visit{visit + 1:02d}.bag"
    if not bag.exists():
        bag.parent.mkdir(parents=True, exist_ok=True)
        simulate_session(bag, scenario, compressed=True, progress=False, workers=1)
    sidecar = {
        "patient_id": patient_id,
        "session_date": (datetime.date(2026, 1, 5) + datetime.timedelta(weeks=visit)).isoformat(),
        "protocol": "10 m corridor with walker",
        "notes": f"visit {visit + 1}: {scenario.impairments or 'no impairment'} "
        f"({scenario.impaired_side})",
    }
    Path(f"{bag}.json").write_text(json.dumps(sidecar))
    return str(bag)


def simulate_clinic(pristine: Path, *, patients: int, visits: int, seconds: float,
                    jobs: int) -> list[Path]:
    """Every visit's bag (simulated when missing), ``jobs`` at a time."""
    with ProcessPoolExecutor(jobs) as pool:
        futures = [
            pool.submit(_simulate_visit, str(pristine), p, v, seconds)
            for p in range(patients) for v in range(visits)
        ]
        return [Path(f.result()) for f in futures]


def build_clinic(pristine: Path, clinic: Path) -> dict[str, str]:
    """``clinic`` as hard links of ``pristine``, the :data:`BROKEN` visits damaged copies.

    Returns each damaged recording's relative path and how it was damaged.
    """
    shutil.rmtree(clinic, ignore_errors=True)
    damaged: dict[str, str] = {}
    broken = {f"visit{v + 1:02d}.bag": how for how, v in BROKEN.items()}
    for src in sorted(pristine.rglob("*")):
        if src.is_dir() or ".truth" in src.parts[-2:] or any(".truth" in p for p in src.parts):
            continue
        dst = clinic / src.relative_to(pristine)
        dst.parent.mkdir(parents=True, exist_ok=True)
        how = broken.get(src.name) if src.parent.name == "PAT-A" else None
        if how is None:
            os.link(src, dst)
            continue
        data = bytearray(src.read_bytes())
        if how == "cut_short":
            data = data[: int(len(data) * 0.6)]
        else:
            data[:4096] = os.urandom(4096)
        dst.write_bytes(bytes(data))
        damaged[str(dst.relative_to(clinic))] = how
    return damaged


# --- processes ----------------------------------------------------------------------------


@dataclass
class MemorySampler:
    """Peak RSS of the soak's processes (by role), sampled every ``interval_s``."""

    interval_s: float = 0.5
    peaks_mb: dict[str, float] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    @staticmethod
    def role(proc: Any) -> str | None:
        try:
            cmd = " ".join(proc.cmdline())
        except Exception:  # noqa: BLE001 - a process that just ended
            return None
        if "gaitlab" in cmd and " batch " in f" {cmd} ":
            return "client"
        if "dask" in cmd and "scheduler" in cmd:
            return "scheduler"
        if "dask" in cmd and "worker" in cmd:
            return "nanny"
        if "distributed" in cmd or "multiprocessing" in cmd or "spawn_main" in cmd:
            return f"worker-{proc.pid}"
        return None

    def _run(self) -> None:
        import psutil

        me = psutil.Process()
        while not self._stop.is_set():
            for proc in me.children(recursive=True):
                role = self.role(proc)
                if role is None:
                    continue
                try:
                    rss = proc.memory_info().rss / 2**20
                except Exception:  # noqa: BLE001
                    continue
                self.peaks_mb[role] = max(self.peaks_mb.get(role, 0.0), rss)
            self._stop.wait(self.interval_s)

    def __enter__(self) -> MemorySampler:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


def dask_workers() -> list[Any]:
    """The `dask worker` processes' worker children (what a nanny restarts)."""
    import psutil

    found = []
    for proc in psutil.Process().children(recursive=True):
        try:
            parent = proc.parent()
            if parent is not None and "worker" in " ".join(parent.cmdline()) and \
                    "dask" in " ".join(parent.cmdline()):
                found.append(proc)
        except Exception:  # noqa: BLE001
            continue
    return found


def batch_command(clinic: Path, out: Path, address: str) -> list[str]:
    exe = Path(sys.executable).with_name("gaitlab")
    return [str(exe), "batch", str(clinic), "--out", str(out), "--scheduler", address]


@dataclass
class Run:
    """One `gaitlab batch` process."""

    label: str
    returncode: int | None
    wall_s: float
    stderr: str


def run_batch_process(command: list[str], *, label: str, log: Path,
                      while_running: Callable[[subprocess.Popen[bytes]], None] | None = None
                      ) -> Run:
    start = time.perf_counter()
    with log.open("wb") as err:
        proc = subprocess.Popen(command, stdout=err, stderr=subprocess.STDOUT)
        if while_running is not None:
            while_running(proc)
        code = proc.wait()
    return Run(label, code, time.perf_counter() - start, log.read_text(errors="replace"))


# --- the disturbed output -------------------------------------------------------------------


def finished_sessions(out: Path) -> dict[str, str]:
    """Each finished session folder (relative) and its run.json's ``created_utc``."""
    found = {}
    root = out / "sessions"
    for run in root.glob("*/*/run.json"):
        if run.parent.name.startswith("."):
            continue
        try:
            found[str(run.parent.relative_to(root))] = str(
                json.loads(run.read_text())["created_utc"]
            )
        except (OSError, ValueError, KeyError):
            continue
    return found


@dataclass
class Watcher:
    """Polls the output: every distinct finished analysis of every session (to count sessions
    analysed twice), and the count that triggers the faults."""

    out: Path
    seen: dict[str, set[str]] = field(default_factory=dict)

    def poll(self) -> int:
        now = finished_sessions(self.out)
        for key, created in now.items():
            self.seen.setdefault(key, set()).add(created)
        return len(now)


def mount_tmpfs(path: Path, size_mb: int) -> None:
    path.mkdir(parents=True, exist_ok=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(path)],
                   check=True)


def bind_read_only(path: Path) -> None:
    subprocess.run(["mount", "--bind", str(path), str(path)], check=True)
    subprocess.run(["mount", "-o", "remount,bind,ro", str(path)], check=True)


def unmount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], check=False)


def fill(path: Path) -> Path:
    """Fill the filesystem of ``path`` with one file; returns it."""
    filler = path / ".filler"
    with filler.open("wb") as f:
        try:
            while True:
                f.write(b"\0" * 2**20)
                f.flush()
        except OSError:
            pass
    return filler


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("--patients", type=int, default=2)
    parser.add_argument("--visits", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--jobs-simulate", type=int, default=2)
    parser.add_argument("--simulate-only", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    pristine = args.work / "pristine"
    start = time.perf_counter()
    bags = simulate_clinic(pristine, patients=args.patients, visits=args.visits,
                           seconds=args.seconds, jobs=args.jobs_simulate)
    print(f"{len(bags)} recordings in {pristine} ({time.perf_counter() - start:.0f} s)")
    if args.simulate_only:
        return 0
    return soak(args.work, pristine, json_out=args.json)


def soak(work: Path, pristine: Path, *, json_out: Path | None) -> int:
    raise NotImplementedError


if __name__ == "__main__":
    sys.exit(main())
