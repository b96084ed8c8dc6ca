"""Benchmark: the metrics of a 30-minute session at 30 fps (issue 5 asks for < 5 s).

Generates a simulated 30-minute walk (54 000 frames) with the simulator's parametric gait,
adds 5 mm of keypoint noise and a few gaps as a pose pipeline would, then times
``compute_gait`` (events, cycles, curves, summary) and ``GaitResult.write``.

Run: ``.venv/bin/python benchmarks/bench_metrics.py [--minutes 30] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

from gaitlab import skeleton
from gaitlab.gait import compute_gait
from gaitlab.simulate import Scenario, generate_motion


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    t0 = time.perf_counter()
    motion = generate_motion(Scenario(seed=0, duration_s=60.0 * args.minutes, speed_m_s=0.5))
    time_s = np.arange(0.0, motion.duration_s, 1.0 / args.fps)
    kp = skeleton.pose_keypoints_only(motion.sample(time_s))
    rng = np.random.default_rng(0)
    kp = kp + rng.normal(0.0, 0.005, kp.shape)
    for start in rng.integers(0, len(time_s) - 30, 20):
        kp[start : start + rng.integers(2, 30), rng.integers(0, 17)] = np.nan
    conf = np.where(np.isnan(kp).any(axis=2), 0.0, 0.9)
    table = skeleton.keypoints_to_table(time_s, kp, conf=conf)
    t1 = time.perf_counter()
    print(
        f"session: {len(time_s)} frames ({args.minutes:g} min at {args.fps:g} fps), "
        f"simulated in {t1 - t0:.1f} s"
    )
    timings = []
    result = None
    for _ in range(args.repeat):
        a = time.perf_counter()
        result = compute_gait(table)
        timings.append(time.perf_counter() - a)
    assert result is not None
    with tempfile.TemporaryDirectory() as tmp:
        a = time.perf_counter()
        result.write(Path(tmp) / "out")
        write_s = time.perf_counter() - a
    s = result.summary
    print(
        f"compute_gait: best {min(timings):.2f} s, median {np.median(timings):.2f} s "
        f"over {args.repeat} runs; write: {write_s:.2f} s"
    )
    print(
        f"{len(result.cycles)} cycles ({int(result.cycles.valid.sum())} valid), cadence "
        f"{s['parameters']['cadence_steps_per_min']['both']['mean']:.1f} steps/min "
        f"(true {motion.cycles.cadence_steps_per_min.mean():.1f})"
    )


if __name__ == "__main__":
    main()
