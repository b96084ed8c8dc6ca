"""Throughput and memory of ``gaitlab analyze`` (decode → trajectories), with the per-stage split.

Usage::

    .venv/bin/python benchmarks/bench_analyze.py [--duration-s 60] [--cache DIR] [--models DIR]

For a raw and a compressed simulated ROS1 bag of the given length (simulated once into the
cache folder) it measures, in one run:

* the CPU time per frame set of each stage on its own, one thread each: read + decode
  (synchronised frame sets), pre-processing, 2D-Stage, 3D-Stage (batched as analyze does),
  and the filter;
* the bound those costs set on two cores: ``cores / sum(per-stage CPU time)``;
* the end-to-end throughput of :func:`gaitlab.analyze.analyze_session` up to the trajectories
  (metrics and report excluded) and its share of the bound;
* the peak RSS of that end-to-end run (in a child process, so each run is measured alone).

Numbers on these shared 2-core machines are noisy: run it on a quiet machine and quote medians
of a few runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _simulate(path: Path, duration_s: float, compressed: bool) -> Path:
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    if not path.exists():
        simulate_session(
            path, Scenario(duration_s=duration_s, seed=2024), compressed=compressed, progress=True
        )
    return path


def _stage_costs(bag: Path, models: Path | None, batch: int) -> dict[str, float]:
    """Per-frame-set CPU seconds of each stage run alone on one thread."""
    from gaitlab.analyze import AnalyzeConfig
    from gaitlab.analyze.pipeline import filter_track
    from gaitlab.io.bagread import SessionReader
    from gaitlab.io.sync import iter_frame_sets
    from gaitlab.pose.keypoints import lifter_features, sample_depth
    from gaitlab.pose.onnx import PoseEstimator, load_default_models
    from gaitlab.pose.preprocess import model_to_camera_px, preprocess_frame_set

    est = (
        PoseEstimator(models, threads=1, batch_size=batch)
        if models
        else load_default_models(threads=1)
    )
    frames = []
    t0 = time.process_time()
    with SessionReader(bag) as reader:
        rig = reader.rig
        for fs in iter_frame_sets(reader, threads=1):
            frames.append(fs)
            if len(frames) >= 300:  # enough for stable per-frame figures
                break
    n = len(frames)
    out = {"read_decode": (time.process_time() - t0) / n}

    t0 = time.process_time()
    x = np.stack(
        [
            preprocess_frame_set(f.posture_color, f.posture_depth, f.gait_color, f.gait_depth)
            for f in frames
        ]
    )
    out["preprocess"] = (time.process_time() - t0) / n

    t0 = time.process_time()
    uv_model, _conf = est.infer_2d(x)
    out["pose_2d"] = (time.process_time() - t0) / n

    depth = (
        np.stack([f.posture_depth for f in frames]),
        np.stack([f.gait_depth for f in frames]),
    )
    t0 = time.process_time()
    uv, cam = model_to_camera_px(uv_model, size=est.contract.input_size_hw)
    depth_m, _ = sample_depth(depth, uv, cam)
    feats = lifter_features(uv, cam, depth_m, rig, depth_range_m=est.contract.depth_range_m)
    kp = est.lift(feats)
    out["depth_sample_3d"] = (time.process_time() - t0) / n

    time_s = np.arange(n) / 30.0
    t0 = time.process_time()
    filter_track(time_s, rig.posture.to_walker(kp), config=AnalyzeConfig())
    out["filter"] = (time.process_time() - t0) / n
    return out


def _end_to_end(
    bag: Path, models: Path | None, out: Path, threads: int | None
) -> dict[str, float]:
    """Run analyze (no metrics/report timing) in a child process; return fs/s and peak RSS."""
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss across fork/exec from the parent
    code = f"""
import json
from gaitlab.analyze import AnalyzeConfig, analyze_session
cfg = AnalyzeConfig(model_dir={str(models) if models else None!r}, report_formats=(),
                    threads={threads!r})
r = analyze_session({str(bag)!r}, {str(out)!r}, config=cfg, overwrite=True, progress=False)
t = r.run["timings_s"]
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]
print(json.dumps({{"n": r.n_frame_sets, "timings": t, "rss_mb": int(hwm) / 1024}}))
"""
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    wall = time.perf_counter() - t0
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    t = res["timings"]
    trajectory_s = sum(
        t.get(k, 0.0) for k in ("open", "read_decode", "preprocess", "to_walker", "filter")
    )
    # the pose thread overlaps read/decode: the loop's wall time is what the reader waited plus
    # what it did, so measure the loop as total minus the stages after it
    loop_s = t["total"] - sum(t.get(k, 0.0) for k in ("metrics", "write_tables", "report"))
    return {
        "frame_sets": res["n"],
        "fs_per_s": res["n"] / loop_s,
        "loop_s": loop_s,
        "process_wall_s": wall,
        "peak_rss_mb": res["rss_mb"],
        "serial_trajectory_s": trajectory_s,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--cache", type=Path, default=Path("data-cache/bench"))
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--threads", type=int, default=None, help="ONNX Runtime threads in analyze")
    args = ap.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count() or 1
    report: dict[str, object] = {"cores": cores, "duration_s": args.duration_s}
    for compressed in (False, True):
        kind = "compressed" if compressed else "raw"
        bag = _simulate(
            args.cache / f"bench_{kind}_{int(args.duration_s)}s.bag", args.duration_s, compressed
        )
        costs = _stage_costs(bag, args.models, args.batch)
        total = sum(costs.values())
        runs = [
            _end_to_end(bag, args.models, args.cache / f"out_{kind}", args.threads)
            for _ in range(args.repeats)
        ]
        fs = statistics.median(r["fs_per_s"] for r in runs)
        bound = cores / total
        report[kind] = {
            "per_stage_ms": {k: round(v * 1e3, 3) for k, v in costs.items()},
            "sum_ms": round(total * 1e3, 3),
            "bound_fs_per_s": round(bound, 1),
            "end_to_end_fs_per_s_median": round(fs, 1),
            "share_of_bound": round(fs / bound, 3),
            "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
            "runs": runs,
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
