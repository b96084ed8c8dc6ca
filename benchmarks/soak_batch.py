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
``tests/batch/test_batch_faults.py`` cover the same faults without root where they can).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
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
    ("kill_worker", 0.1),
    ("read_only_patient", 0.25),
    ("kill_client", 0.45),
    ("fill_disk", 0.75),
)
"""Each fault and the fraction of the sessions finished (in the disturbed output) that
triggers it. The full disk comes last: every session that starts while it lasts fails at
once (its lock cannot be created), so it ends the disturbed run; the operator's rerun does
them."""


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


def build_clinic(bags: list[Path], pristine: Path, clinic: Path) -> dict[str, str]:
    """``clinic`` as hard links of ``bags`` and their sidecars; the :data:`BROKEN` damaged.

    Returns each damaged recording's relative path and how it was damaged.
    """
    shutil.rmtree(clinic, ignore_errors=True)
    damaged: dict[str, str] = {}
    broken = {f"visit{v + 1:02d}.bag": how for how, v in BROKEN.items()}
    for bag in bags:
        dst = clinic / bag.relative_to(pristine)
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.link(f"{bag}.json", f"{dst}.json")
        how = broken.get(bag.name) if bag.parent.name == "PAT-A" else None
        if how is None:
            os.link(bag, dst)
            continue
        data = bytearray(bag.read_bytes())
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
    """RSS of the soak's processes by role, sampled every ``interval_s``.

    The peak of each, and each Dask worker process's samples over time (is it flat?).
    """

    interval_s: float = 0.5
    peaks_mb: dict[str, float] = field(default_factory=dict)
    series_mb: dict[str, list[float]] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    @staticmethod
    def role(proc: Any) -> str | None:
        """The soak's name for a process (None: not one of the batch's).

        ``worker-<pid>``: a Dask worker process; ``forkserver``: the one each worker starts
        its sessions from; ``session``: a session's child process (all of them, one peak).
        """
        try:
            cmd = " ".join(proc.cmdline())
            parent = proc.parent()
            parent_cmd = " ".join(parent.cmdline()) if parent is not None else ""
        except Exception:  # a process that just ended
            return None
        if "forkserver" in cmd:  # (its command line lists the modules it preloads)
            return "session" if "forkserver" in parent_cmd else "forkserver"
        if "gaitlab" in cmd and " batch " in f" {cmd} ":
            return "client"
        if "dask" in cmd and "scheduler" in cmd:
            return "scheduler"
        if "dask" in cmd and "worker" in cmd:
            return "nanny"
        if "resource_tracker" in cmd:
            return None
        if "spawn_main" in cmd:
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
                except Exception:
                    continue
                self.peaks_mb[role] = max(self.peaks_mb.get(role, 0.0), rss)
                if role.startswith("worker-"):
                    self.series_mb.setdefault(role, []).append(rss)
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
    """The worker processes the `dask worker` nannies run (what a nanny restarts).

    Largest first; not multiprocessing's resource tracker beside them.
    """
    import psutil

    found = []
    for proc in psutil.Process().children(recursive=True):
        try:
            parent = proc.parent()
            command = " ".join(parent.cmdline()) if parent is not None else ""
            if "dask" in command and "worker" in command and \
                    "resource_tracker" not in " ".join(proc.cmdline()):
                found.append((proc.memory_info().rss, proc))
        except Exception:
            continue
    return [proc for _, proc in sorted(found, key=lambda f: -f[0])]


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
    """Polls the output for every distinct finished analysis of every session.

    What counts the sessions analysed twice, and the finished count that triggers the faults.
    """

    out: Path
    seen: dict[str, set[str]] = field(default_factory=dict)

    def poll(self) -> int:
        """Note what is finished now; return how many sessions are."""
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


def glob_mounts(below: Path) -> list[Path]:
    """Mount points below ``below`` (deepest first), from /proc/mounts."""
    found = []
    for line in Path("/proc/mounts").read_text().splitlines():
        point = Path(line.split()[1])
        if point != below and point.is_relative_to(below):
            found.append(point)
    return sorted(found, key=lambda p: -len(p.parts))


def unmount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], check=False, capture_output=True)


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
    return soak(args.work, bags, pristine, json_out=args.json)


def soak(work: Path, bags: list[Path], pristine: Path, *, json_out: Path | None) -> int:
    """Run the undisturbed and the disturbed batch; print and write the figures."""
    from gaitlab.batch.cluster import local_cluster

    damaged = build_clinic(bags, pristine, work / "clinic")
    clinic = work / "clinic"
    calm_out, disk = work / "calm", work / "faulty"
    for folder in (calm_out, work / "logs"):
        shutil.rmtree(folder, ignore_errors=True)
    (work / "logs").mkdir()
    unmount(disk)
    shutil.rmtree(disk, ignore_errors=True)
    with local_cluster(n_workers=2, log_dir=work / "logs" / "dask") as address, \
            MemorySampler() as memory:
        calm = run_batch_process(batch_command(clinic, calm_out, address), label="undisturbed",
                                 log=work / "logs" / "undisturbed.log")
        calm_peaks = dict(memory.peaks_mb)
        calm_series = {k: list(v) for k, v in memory.series_mb.items()}
        size_mb = int(sum(p.stat().st_size for p in calm_out.rglob("*") if p.is_file()) / 2**20)
        mount_tmpfs(disk, 2 * size_mb + 64)
        try:
            disturbed, faults, watcher = disturbed_run(clinic, disk / "out", address,
                                                       work / "logs", sessions=len(bags))
            report = figures(calm, calm_out, disturbed, disk / "out", faults, watcher, damaged,
                             work / "logs")
        finally:
            for mounted in glob_mounts(disk):
                unmount(mounted)
            unmount(disk)
        report["memory_peak_mb"] = {"undisturbed": calm_peaks, "whole_soak": memory.peaks_mb}
        report["dask_worker_rss_over_the_undisturbed_batch_mb"] = {
            k: _thirds(v) for k, v in calm_series.items()
        }
    report["tmpfs_mb"] = 2 * size_mb + 64
    # paths relative to WORK: the figures read the same wherever the soak ran
    text = json.dumps(report, indent=2, sort_keys=True).replace(str(work.resolve()), "WORK")
    print(text)
    if json_out is not None:
        json_out.write_text(text + "\n")
    return 0


class FaultInjector:
    """Injects :data:`FAULTS` into a running batch as its finished count reaches each one's.

    The full disk and the read-only folder are undone :data:`HOLD_S` later.
    """

    def __init__(self, out: Path, command: list[str], log: Any, *, sessions: int) -> None:
        self.out, self.command, self.log = out, command, log
        self.pending = [(name, max(1, round(f * sessions))) for name, f in FAULTS]
        self.undo: list[tuple[float, Callable[[], None]]] = []
        self.injected: list[dict[str, Any]] = []
        self.mounted: list[Path] = []

    def tick(self, done: int, proc: subprocess.Popen[bytes]) -> subprocess.Popen[bytes]:
        """Inject what is due; returns the batch process (a new one after ``kill_client``)."""
        while self.pending and done >= self.pending[0][1]:
            name, _ = self.pending.pop(0)
            proc = getattr(self, name)(proc)
        for when, action in list(self.undo):
            if time.perf_counter() >= when:
                action()
                self.undo.remove((when, action))
        return proc

    def finish(self) -> None:
        """Undo what is still in force (the batch ended before its time was up)."""
        for _, action in self.undo:
            action()
        self.undo.clear()

    def kill_worker(self, proc: subprocess.Popen[bytes]) -> subprocess.Popen[bytes]:
        """SIGKILL a Dask worker process running a session (its nanny starts another)."""
        import psutil

        running = {}
        workers = {w.pid: w for w in dask_workers()}
        for child in psutil.Process().children(recursive=True):
            # a session's process (forked by its worker's forkserver) holds the session's lock
            try:
                locks = [f.path for f in child.open_files() if f.path.endswith(".lock")]
                grandparent = child.parent().parent()
            except Exception:
                continue
            if locks and grandparent is not None and grandparent.pid in workers:
                running[workers[grandparent.pid]] = locks[0]
        victim = next(iter(running), None)
        if victim is not None:
            victim.kill()  # its session's process runs on, orphaned
        session = running.get(victim, "")
        self.injected.append({
            "fault": "kill_worker", "pid": victim.pid if victim is not None else None,
            # sessions/<patient>/.<date>_<name>.lock → <patient>/<date>_<name>
            "session": f"{Path(session).parent.name}/{Path(session).name[1:-5]}" if session
            else None,
        })
        return proc

    def fill_disk(self, proc: subprocess.Popen[bytes]) -> subprocess.Popen[bytes]:
        """Fill the output's filesystem to the last byte."""
        filler = fill(self.out)
        self.injected.append({"fault": "fill_disk",
                              "free_bytes_left": shutil.disk_usage(self.out).free})
        self.undo.append((time.perf_counter() + HOLD_S, filler.unlink))
        return proc

    def read_only_patient(self, proc: subprocess.Popen[bytes]) -> subprocess.Popen[bytes]:
        """Make the patient folder being written read-only (a bind mount)."""
        writing = sorted(self.out.glob("sessions/*/.*.partial-*"))
        patient = writing[0].parent if writing else sorted(self.out.glob("sessions/*"))[-1]
        bind_read_only(patient)
        self.mounted.append(patient)
        self.injected.append({"fault": "read_only_patient",
                              "folder": str(patient.relative_to(self.out))})

        def writable() -> None:
            unmount(patient)
            self.mounted.remove(patient)

        self.undo.append((time.perf_counter() + HOLD_S, writable))
        return proc

    def kill_client(self, proc: subprocess.Popen[bytes]) -> subprocess.Popen[bytes]:
        """SIGKILL the `gaitlab batch` process and start it again."""
        proc.kill()
        proc.wait()
        self.injected.append({"fault": "kill_client", "pid": proc.pid,
                              "restarted_after_s": 2.0})
        time.sleep(2.0)
        return subprocess.Popen(self.command, stdout=self.log, stderr=subprocess.STDOUT)


def disturbed_run(clinic: Path, out: Path, address: str, logs: Path, *, sessions: int
                  ) -> tuple[list[Run], FaultInjector, Watcher]:
    """The batch with :data:`FAULTS` injected, then the operator's rerun.

    The client is restarted after its kill; the rerun comes once the disk and the folder are
    back. Each run's batch.json is kept in ``logs``.
    """
    watcher = Watcher(out)
    command = batch_command(clinic, out, address)
    runs = []
    for label in ("disturbed", "operator_rerun"):
        log = logs / f"{label}.log"
        start = time.perf_counter()
        with log.open("wb") as handle:
            faults = FaultInjector(out, command, handle, sessions=sessions)
            if label != "disturbed":
                faults.pending = []
            proc = subprocess.Popen(command, stdout=handle, stderr=subprocess.STDOUT)
            while proc.poll() is None:
                proc = faults.tick(watcher.poll(), proc)
                time.sleep(0.2)
            faults.finish()
        watcher.poll()
        runs.append(Run(label, proc.returncode, time.perf_counter() - start,
                        log.read_text(errors="replace")))
        if (out / "batch.json").is_file():  # (not written while the disk was full)
            shutil.copy(out / "batch.json", logs / f"{label}.batch.json")
        if label == "disturbed":
            injector = faults
    return runs, injector, watcher


HOLD_S = 25.0
"""How long the full disk and the read-only folder last, s (about two sessions per worker)."""


def _outcomes(out: Path) -> list[dict[str, Any]]:
    return list(json.loads((out / "batch.json").read_text())["sessions"])


def figures(calm: Run, calm_out: Path, runs: list[Run], out: Path, faults: FaultInjector,
            watcher: Watcher, damaged: dict[str, str], logs: Path) -> dict[str, Any]:
    """The soak's figures.

    Done, failed with reasons, redone, analysed twice, lost, tracebacks, the database, wall
    times and each worker's memory over the batch.
    """
    final = _outcomes(out)
    calm_outcomes = _outcomes(calm_out)
    names = {o["name"] for o in calm_outcomes}
    finished = finished_sessions(out)
    by_name = {o["name"]: o for o in final}
    lost = sorted(
        n for n in names
        if n not in by_name or (by_name[n]["status"] in ("done", "skipped")
                                and by_name[n]["key"] not in finished)
    )
    twice = sorted(k for k, created in watcher.seen.items() if len(created) > 1)
    with sqlite3.connect(out / "gaitlab-history.sqlite") as db:
        integrity = db.execute("PRAGMA integrity_check").fetchone()[0]
        rows = [r[0] for r in db.execute("SELECT session_key FROM sessions")]
    disturbed_wall = sum(r.wall_s for r in runs)
    tracebacks = {r.label: r.stderr.count("Traceback") for r in [calm, *runs]}
    worker_logs = {p.name: p.read_text(errors="replace").count("Traceback")
                   for p in (logs / "dask").glob("*.log")}
    return {
        "sessions": len(names),
        "damaged_recordings": damaged,
        "faults": {"injected": faults.injected, "not_injected": [n for n, _ in faults.pending]},
        "runs": [{"label": r.label, "returncode": r.returncode, "wall_s": round(r.wall_s, 1),
                  "summary": [line for line in r.stderr.splitlines() if " done, " in line][-1:]}
                 for r in [calm, *runs]],
        "final": {
            "done_or_skipped": sum(o["status"] in ("done", "skipped") for o in final),
            "failed": {o["name"]: o["reason"] for o in final if o["status"] == "failed"},
        },
        "undisturbed_failed": {o["name"]: o["reason"] for o in calm_outcomes
                               if o["status"] == "failed"},
        "failed_along_the_way": _failures_seen(logs),
        "redone": _redone(logs),
        "lost": lost,
        "analysed_twice": twice,
        "killed_workers_session_finished": {
            f["session"]: f["session"] in finished
            for f in faults.injected if f["fault"] == "kill_worker" and f.get("session")
        },
        "tracebacks_client": tracebacks,
        "tracebacks_dask_logs": worker_logs,
        "database": {"integrity_check": integrity, "rows": len(rows),
                     "finished_session_folders": len(finished),
                     "rows_match_folders": sorted(rows) == sorted(finished)},
        "wall_s": {"undisturbed": round(calm.wall_s, 1), "disturbed": round(disturbed_wall, 1),
                   "ratio": round(disturbed_wall / calm.wall_s, 2)},
        "sessions_memory_undisturbed": _rss_trend(calm_outcomes),
    }


def _redone(logs: Path) -> dict[str, Any]:
    """Sessions attempted more than once.

    Within a run (a killed worker), finished by an orphaned attempt, or failed by the
    disturbed run and done by the operator's rerun.
    """
    rerun = json.loads((logs / "operator_rerun.batch.json").read_text())["sessions"]
    summary = (logs / "disturbed.log").read_text(errors="replace").splitlines()
    failed_first = {line.split()[1].rstrip(":") for line in summary if line.startswith("failed ")}
    record = logs / "disturbed.batch.json"
    disturbed = json.loads(record.read_text())["sessions"] if record.is_file() else []
    return {
        "retried_within_a_run": sorted(o["name"] for o in disturbed + rerun
                                       if o.get("attempts", 1) > 1),  # (local pool only)
        "finished_by_an_orphaned_attempt": sorted(
            o["name"] for o in disturbed + rerun if "earlier attempt" in (o["reason"] or "")),
        "failed_then_done_by_the_rerun": sorted(
            o["name"] for o in rerun if o["name"] in failed_first and o["status"] == "done"),
    }


def _failures_seen(logs: Path) -> dict[str, list[str]]:
    """Each run's "failed: …" lines, as the batch printed them when they happened."""
    seen = {}
    for log in sorted(logs.glob("*.log")):
        lines = [line.split("failed: ", 1)[1] for line in log.read_text(errors="replace")
                 .splitlines() if "failed: " in line and not line.startswith("failed ")]
        if lines:
            seen[log.stem] = lines
    return seen


def _thirds(values: list[float]) -> dict[str, float]:
    """Median of the first and the last third of ``values``, and their maximum."""
    third = max(1, len(values) // 3)
    return {"first_third_median": round(float(np.median(values[:third])), 1),
            "last_third_median": round(float(np.median(values[-third:])), 1),
            "max": round(float(max(values)), 1), "n": len(values)}


def _rss_trend(outcomes: list[dict[str, Any]]) -> dict[str, Any]:
    """The sessions' memory over the batch, in batch order.

    Each session's process is its own: ``peak_rss_mb`` is that session's peak.
    """
    peaks = [float(o["peak_rss_mb"]) for o in outcomes if o.get("peak_rss_mb")]
    return {"session_peak_mb": _thirds(peaks)} if peaks else {}


if __name__ == "__main__":
    sys.exit(main())
