"""Scale of ``gaitlab batch``: sessions/hour with 1 and 2 jobs, Dask overhead, memory, rerun.

Usage::

    .venv/bin/python benchmarks/bench_batch.py [--sessions 20] [--duration-s 60]
        [--cache DIR] [--models DIR] [--jobs 1 2] [--no-dask] [--json FILE]

It simulates ``--sessions`` compressed ROS1 sessions of ``--duration-s`` seconds (once, into
the cache folder; 4 patients, weekly dates, sidecars), then measures on the same input:

* a batch with each ``--jobs`` value into a fresh output folder: wall time, sessions/hour,
  frame sets/s, the peak RSS of each worker process (one process per session);
* a rerun of the last one, which must skip every session: its wall time;
* the same batch on a local Dask cluster (``dask scheduler`` + 2 ``dask worker`` processes of
  one thread on loopback): wall time, overhead over the local run with the same number of
  parallel sessions, and whether the session folders' tables are byte-identical.

Without ``--models`` the shipped models are used; ``--tiny-models`` exports untrained tiny
models instead (needs the train extra): the pipeline then runs in full but the gait metrics
fail on their keypoints, so the sessions end "no gait metrics" (the timings still cover
reading, pose, filtering and writing). The machine is shared: quote medians of quiet runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

TABLES = ("trajectories.csv", "trajectories_raw.csv", "keypoints_2d.csv")


def simulate_inputs(cache: Path, *, sessions: int, duration_s: float) -> Path:
    """The benchmark's input folder of ``sessions`` bags with sidecars.

    Bags are simulated once into ``cache/sims-<duration>s`` (each by its own ``gaitlab
    simulate`` process, so that the renderer's worker pool starts from a clean process) and
    hard-linked into ``cache/batch-<sessions>x<duration>s``, so runs of different sizes share
    them.
    """
    pool = cache / f"sims-{duration_s:g}s"
    folder = cache / f"batch-{sessions}x{duration_s:g}s"
    gaitlab = Path(sys.executable).with_name("gaitlab")
    for i in range(sessions):
        patient = f"BENCH-{i % 4:02d}"
        rel = Path(patient) / f"week{i // 4 + 1:02d}.bag"
        bag = pool / rel
        if not bag.exists():
            bag.parent.mkdir(parents=True, exist_ok=True)
            print(f"simulating {bag} ({duration_s:g} s)", file=sys.stderr)
            subprocess.run(
                [str(gaitlab), "simulate", str(bag), "--duration", str(duration_s),
                 "--seed", str(1000 + i), "--speed", "0.5", "--compressed"],
                check=True,
            )
        target = folder / rel
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            os.link(bag, target)
        (target.parent / f"{target.name}.json").write_text(
            json.dumps(
                {
                    "patient_id": patient,
                    "session_date": f"2026-{1 + (i // 4) // 4:02d}-{1 + 7 * ((i // 4) % 4):02d}",
                    "protocol": "straight_0.5",
                }
            )
        )
    return folder


def tiny_models(cache: Path) -> Path:
    """Untrained tiny models with the full ONNX contract (as the test suite's)."""
    folder = cache / "tiny-models"
    if (folder / "lift3d.onnx").is_file():
        return folder
    import torch

    from gaitlab.train.export import export_lifter, export_pose2d
    from gaitlab.train.models import Lifter3D, Lifter3DConfig, Pose2D, Pose2DConfig

    torch.manual_seed(0)
    folder.mkdir(parents=True, exist_ok=True)
    p2d = Pose2D(Pose2DConfig(width=0.25, depth=0.34, aspp_channels=16, decoder_channels=8,
                              refine_channels=8)).eval()
    export_pose2d(p2d, folder / "pose2d.onnx", training_data="untrained benchmark model")
    export_lifter(Lifter3D(Lifter3DConfig(hidden=32, blocks=1)).eval(), folder / "lift3d.onnx",
                  training_data="untrained benchmark model")
    return folder


def _frame_sets(out: Path) -> int:
    total = 0
    for run in out.rglob("run.json"):
        total += int(json.loads(run.read_text())["frame_sets"]["analysed"])
    return total


def measure(source: Path, out: Path, config: Any, **kwargs: Any) -> dict[str, Any]:
    """One batch: wall time, counts, throughput and worker memory."""
    from gaitlab.batch.run import run_batch

    start = time.perf_counter()
    result = run_batch(source, out, config=config, progress=False, **kwargs)
    wall_s = time.perf_counter() - start
    analysed = [o for o in result.outcomes if o.attempts > 0]
    rss = [o.peak_rss_mb for o in analysed if o.peak_rss_mb > 0]
    cores = [o.cpu_s / o.elapsed_s for o in analysed if o.elapsed_s > 0 and o.cpu_s > 0]
    counts = result.to_dict()["counts"]
    return {
        "executor": result.executor,
        "wall_s": round(wall_s, 2),
        "counts": counts,
        "sessions_per_hour": round(3600 * len(analysed) / wall_s, 1) if analysed else None,
        "frame_sets_per_s": round(_frame_sets(out) / wall_s, 2) if analysed else None,
        "worker_peak_rss_mb": {
            "median": round(statistics.median(rss), 1) if rss else None,
            "max": round(max(rss), 1) if rss else None,
        },
        "cores_busy_per_session": round(statistics.median(cores), 2) if cores else None,
        "session_elapsed_s_median": (
            round(statistics.median(o.elapsed_s for o in analysed), 2) if analysed else None
        ),
        "reasons": sorted({o.reason for o in result.outcomes}),
    }


@dataclass(frozen=True)
class _NoopTask:
    key: str


def noop_task(task: _NoopTask) -> Any:
    """A session task that does nothing: what is left of its time is the executor's."""
    from gaitlab.batch.task import TaskResult

    return TaskResult(task.key, True)


def executor_overhead(*, n_tasks: int = 20) -> dict[str, float]:
    """Per-task cost of each executor with :func:`noop_task`, ms (2 in parallel)."""
    from gaitlab.batch.cluster import connect, local_cluster, run_dask
    from gaitlab.batch.pool import run_local

    tasks = [_NoopTask(f"t{i}") for i in range(n_tasks)]
    done: list[Any] = []
    run_local(noop_task, tasks[:2], jobs=2, on_result=done.append)  # start the forkserver
    start = time.perf_counter()
    run_local(noop_task, tasks, jobs=2, on_result=done.append)
    local_ms = 1000 * (time.perf_counter() - start) / n_tasks
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent)}
    with local_cluster(n_workers=2, env=env) as address:
        client = connect(address)
        try:
            run_dask(noop_task, tasks[:2], client=client, on_result=done.append)
            start = time.perf_counter()
            run_dask(noop_task, tasks, client=client, on_result=done.append)
            dask_ms = 1000 * (time.perf_counter() - start) / n_tasks
        finally:
            client.close()
    assert all(r.ok for r in done)
    return {"local_ms_per_task": round(local_ms, 1), "dask_ms_per_task": round(dask_ms, 1)}


def identical(a: Path, b: Path) -> bool:
    """Whether two batch outputs hold byte-identical session tables."""
    runs_a = sorted(p.relative_to(a) for p in a.rglob("run.json"))
    runs_b = sorted(p.relative_to(b) for p in b.rglob("run.json"))
    if runs_a != runs_b:
        return False
    for run in runs_a:
        for name in TABLES:
            if (a / run.parent / name).read_bytes() != (b / run.parent / name).read_bytes():
                return False
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sessions", type=int, default=20)
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--cache", type=Path, default=Path("data-cache/bench-batch"))
    parser.add_argument("--models", type=Path, default=None)
    parser.add_argument("--tiny-models", action="store_true")
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--overhead-only", action="store_true",
                        help="Only the executors' per-task overhead (no simulation, no models).")
    args = parser.parse_args(argv)

    import shutil

    from gaitlab.analyze import AnalyzeConfig

    if args.overhead_only:
        print(json.dumps(executor_overhead(), indent=2))
        return 0
    cache = args.cache.resolve()
    source = simulate_inputs(cache, sessions=args.sessions, duration_s=args.duration_s)
    models = tiny_models(cache) if args.tiny_models else args.models
    config = AnalyzeConfig(model_dir=str(models) if models else None,
                           conf_threshold=0.0 if args.tiny_models else 0.05)
    results: dict[str, Any] = {
        "load_average_at_start": os.getloadavg(),
        "cores": len(os.sched_getaffinity(0)),
        "sessions": args.sessions,
        "duration_s": args.duration_s,
        "models": "tiny untrained" if args.tiny_models else str(models or "shipped"),
    }
    last_out = None
    for jobs in args.jobs:
        out = cache / f"out-jobs{jobs}"
        shutil.rmtree(out, ignore_errors=True)
        results[f"jobs{jobs}"] = measure(source, out, config, jobs=jobs)
        print(f"--jobs {jobs}: {results[f'jobs{jobs}']}", file=sys.stderr)
        last_out, last_jobs = out, jobs
    assert last_out is not None
    results["rerun"] = measure(source, last_out, config, jobs=last_jobs)
    print(f"rerun: {results['rerun']}", file=sys.stderr)
    if not args.no_dask:
        from gaitlab.batch.cluster import local_cluster

        results["executor_overhead"] = executor_overhead()
        out = cache / "out-dask"
        shutil.rmtree(out, ignore_errors=True)
        with local_cluster(n_workers=2, threads_per_worker=1) as address:
            results["dask"] = measure(source, out, config, scheduler=address)
        local = results.get("jobs2")
        if local:
            results["dask"]["overhead_vs_local_jobs2_s"] = round(
                results["dask"]["wall_s"] - local["wall_s"], 2
            )
            results["dask"]["identical_to_local"] = identical(cache / "out-jobs2", out)
        print(f"dask: {results['dask']}", file=sys.stderr)
    results["load_average_at_end"] = os.getloadavg()
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
