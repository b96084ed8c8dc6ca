"""Benchmark of the session simulator: frame sets per second and the per-stage split.

Usage::

    python benchmarks/bench_simulate.py [--duration 10] [--workers 2] [--json OUT.json]

Measures, at full resolution (640×480, both cameras):

- **motion**: generating the motion and planning every frame (one process);
- **render** and **sensor**: ray casting both cameras and applying the depth/colour defects, per
  frame set, in one process (CPU time, so a busy machine inflates it less);
- **encode**: JPEG colour + compressedDepth PNG of both cameras, per frame set;
- **write**: serialising and writing one frame set to a ROS1 bag (raw and compressed);
- **end to end**: :func:`simulate_session` with ``--workers`` processes, raw and compressed,
  wall-clock frame sets per second.

Also prints how often each camera's keypoints are in view (visible flag) over subjects of
1.45–2.00 m at the near, middle and far walker distance where their hands reach the handles,
on the nominal rig. The issue's target: ≥ 10 frame sets/s end to end
on the 2-core machine. Prints a Markdown table; ``--json`` writes the numbers too.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from gaitlab.bags import images
from gaitlab.bags.write import SessionBagWriter
from gaitlab.simulate.anthropometry import Anthropometry
from gaitlab.simulate.rig import walker_distance_range_m
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import (
    CAMERA_KEYPOINTS,
    FrameRenderer,
    plan_session,
    simulate_session,
)
from gaitlab.skeleton import CAMERAS, KEYPOINT_INDEX


def per_stage(duration_s: float, n_frames: int) -> dict[str, float]:
    scenario = Scenario(duration_s=duration_s, seed=1)
    t0 = time.perf_counter()
    plan, _ = plan_session(scenario)
    motion_s = time.perf_counter() - t0
    renderer = FrameRenderer(plan)
    renderer(0)  # warm up
    frames = []
    cpu0 = time.process_time()
    for i in range(1, n_frames + 1):
        frames.append(renderer(i))
    cpu = (time.process_time() - cpu0) / n_frames
    render = np.mean([f.seconds["render"] for f in frames])
    sensor = np.mean([f.seconds["sensor"] for f in frames])
    t0 = time.process_time()
    for f in frames:
        for cam in CAMERAS:
            images.encode_jpeg(f.color[cam])
            images.encode_compressed_depth(f.depth[cam])
    encode = (time.process_time() - t0) / n_frames
    write = {}
    with tempfile.TemporaryDirectory() as tmp:
        for compressed in (False, True):
            path = Path(tmp) / f"w{int(compressed)}.bag"
            t0 = time.perf_counter()
            with SessionBagWriter(path, rig=plan.rig, compressed=compressed) as bag:
                for f in frames:
                    for cam in CAMERAS:
                        stamp = int(plan.timing.stamp_ns[cam][f.index])
                        bag.write_image(cam, "color", stamp, f.color[cam])
                        bag.write_image(cam, "depth", stamp, f.depth[cam])
            write["compressed" if compressed else "raw"] = (time.perf_counter() - t0) / n_frames
    return {
        "motion_s": motion_s,
        "render_ms": 1e3 * render,
        "sensor_ms": 1e3 * sensor,
        "render_sensor_cpu_ms": 1e3 * cpu,
        "encode_ms": 1e3 * encode,
        "write_raw_ms": 1e3 * write["raw"],
        "write_compressed_ms": 1e3 * (write["compressed"] - encode),
    }


def end_to_end(duration_s: float, workers: int, compressed: bool) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        timings: dict[str, float] = {}
        truth = simulate_session(Path(tmp) / "b.bag", Scenario(duration_s=duration_s, seed=2),
                                 workers=workers, progress=False, compressed=compressed,
                                 timings=timings)
        n = truth.meta["frame_slots"]
        size_mb = (Path(tmp) / "b.bag").stat().st_size / 1e6
    cpu_per_set = (timings["render"] + timings["sensor"] + timings["write"]) / n
    return {"frame_sets": n, "seconds": timings["total"],
            "frame_sets_per_s": n / timings["total"], "bag_mb": size_mb,
            "cpu_ms_per_set": 1e3 * cpu_per_set,
            "projected_frame_sets_per_s": workers / cpu_per_set}


def coverage() -> dict[str, float]:
    """Fraction of frames in which each camera's own keypoints are flagged visible."""
    out: dict[str, list[float]] = {}
    for height in (1.45, 1.75, 2.0):
        body = Anthropometry.from_scenario(Scenario(height_m=height))
        near, far = walker_distance_range_m(height_m=height,
                                            shoulder_height_m=body.shoulder_height_m,
                                            trunk_m=body.trunk_m, arm_m=body.arm_m)
        for distance in (near, 0.5 * (near + far), far):
            sc = Scenario(duration_s=1.2, seed=3, height_m=height,
                          walker_distance_m=round(distance, 3), rig_variation=0.0)
            plan, _ = plan_session(sc, render_size=(320, 240))
            renderer = FrameRenderer(plan)
            for i in range(0, plan.timing.n_frames, 4):
                f = renderer(i)
                for cam in CAMERAS:
                    for name in CAMERA_KEYPOINTS[cam]:
                        out.setdefault(name, []).append(float(f.visible[cam][KEYPOINT_INDEX[name]]))
    return {name: float(np.mean(v)) for name, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="end-to-end session, s")
    parser.add_argument("--frames", type=int, default=30, help="frame sets for the split")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    parser.add_argument("--no-coverage", action="store_true")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    stages = per_stage(args.duration, args.frames)
    raw = end_to_end(args.duration, args.workers, compressed=False)
    comp = end_to_end(args.duration, args.workers, compressed=True)
    print(f"machine: {os.cpu_count()} CPUs, load average {load:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end\n")
    print("| stage (one process, per frame set of 2 cameras) | ms |\n|---|---|")
    print(f"| motion + planning of the {args.duration:g} s session (once) | "
          f"{1e3 * stages['motion_s']:.0f} |")
    for key, label in (("render_ms", "render (ray casting, labels, visibility)"),
                       ("sensor_ms", "sensor (depth defects, colour noise)"),
                       ("render_sensor_cpu_ms", "render + sensor, CPU time"),
                       ("encode_ms", "encode (2 × JPEG q80 + 2 × compressedDepth PNG)"),
                       ("write_raw_ms", "write raw (serialise + disk)"),
                       ("write_compressed_ms", "write compressed, excluding encoding")):
        print(f"| {label} | {stages[key]:.1f} |")
    print(f"\n| end to end, {args.workers} workers | frame sets | s | frame sets/s | bag MB "
          "| CPU ms per set (workers + writer) | frame sets/s on idle cores (projected) |")
    print("|---|---|---|---|---|---|---|")
    for name, r in (("raw", raw), ("compressed", comp)):
        print(f"| {name} | {r['frame_sets']} | {r['seconds']:.1f} | "
              f"{r['frame_sets_per_s']:.1f} | {r['bag_mb']:.0f} | {r['cpu_ms_per_set']:.0f} | "
              f"{r['projected_frame_sets_per_s']:.1f} |")
    cov = {} if args.no_coverage else coverage()
    if cov:
        print("\n| keypoint | visible in its camera (fraction of frames) |\n|---|---|")
        for name, v in cov.items():
            print(f"| {name} | {v:.2f} |")
    if args.json:
        args.json.write_text(json.dumps({"stages": stages, "raw": raw, "compressed": comp,
                                         "coverage": cov, "load": load}, indent=2))


if __name__ == "__main__":
    main()
