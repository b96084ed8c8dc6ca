"""Benchmark: cost of the temporal filters on 17 keypoints × 3 axes.

One-Euro per frame (streaming, as in the live loop; the paper reports 0.1 ms) and the zero-phase
low-pass per minute of trajectory. Run from a checkout: ``python benchmarks/bench_filters.py``.
"""

from __future__ import annotations

import time

import numpy as np

from gaitlab.filters import OneEuroFilter, lowpass
from gaitlab.skeleton import keypoints_to_table


def main() -> None:
    rng = np.random.default_rng(0)
    n = 9000  # five minutes at 30 fps
    t = np.arange(n) / 30.0
    kp = np.sin(t)[:, None, None] + rng.normal(0, 0.01, (n, 17, 3))
    kp[rng.random((n, 17)) < 0.02] = np.nan
    f = OneEuroFilter()
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        f.update(t[i], kp[i])
        times.append(time.perf_counter() - t0)
    ms = 1e3 * np.asarray(times[100:])
    print(
        f"One-Euro, one frame of 17×3: median {np.median(ms):.3f} ms, "
        f"p99 {np.percentile(ms, 99):.3f} ms"
    )
    table = keypoints_to_table(t, kp)
    t0 = time.perf_counter()
    lowpass(table, cutoff_hz=6.0)
    dt = time.perf_counter() - t0
    print(
        f"lowpass (Butterworth 4, 6 Hz, gaps filled): {dt / (n / 1800):.3f} s "
        "per minute of trajectory"
    )


if __name__ == "__main__":
    main()
