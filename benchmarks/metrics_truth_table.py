"""Measurement: the metrics engine against the simulator's truth, per scenario (worst cycle).

Each scenario walks 20 s per seed, sampled at 30 fps without noise; ``compute_gait``'s valid
cycles are matched to the true ones (same side, start within 0.2 s) and the largest |error|
over all matched cycles is printed as a row of the table in docs/metrics-validation.md
("Simulator truth"). ``tests/gait/test_gait_truth.py`` asserts the tolerances on two seeds.

Run: ``.venv/bin/python benchmarks/metrics_truth_table.py [--seeds 0 1 2 7] [--only NAME ...]``
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.gait import compute_gait
from gaitlab.simulate import Scenario, generate_motion

FPS = 30.0
SCENARIOS: dict[str, dict] = {
    "0.3 m/s": dict(speed_m_s=0.3),
    "0.5 m/s": dict(speed_m_s=0.5),
    "0.7 m/s, 1.90 m": dict(speed_m_s=0.7, height_m=1.9),
    "1.55 m, stiff knee": dict(height_m=1.55, impairments={"stiff_knee": 1.0}),
    "asymmetry 1.0": dict(impairments={"asymmetry": 1.0}),
    "asymmetry 0.5": dict(impairments={"asymmetry": 0.5}),
    "shuffling": dict(impairments={"shuffling": 1.0}),
    "forward + lateral lean": dict(impairments={"forward_lean": 1.0, "lateral_lean": 1.0}),
    "cornering (3 m)": dict(path="left"),
}


def matched_cycles(kwargs: dict, seed: int) -> tuple[pd.DataFrame, int]:
    """The engine's valid cycles merged with the true ones, and the number of true cycles."""
    motion = generate_motion(Scenario(seed=seed, duration_s=20.0, **kwargs))
    time_s = np.arange(0.0, motion.duration_s, 1.0 / FPS)
    result = compute_gait(
        skeleton.keypoints_to_table(time_s, skeleton.pose_keypoints_only(motion.sample(time_s)))
    )
    ours = result.cycles[result.cycles.valid]
    merged = ours.merge(motion.cycles, on="side", suffixes=("", "_true"))
    return merged[(merged.start_s - merged.start_s_true).abs() < 0.2], len(motion.cycles)


def row(name: str, m: pd.DataFrame) -> str:
    """A Markdown table row of the largest per-cycle errors."""

    def err(col: str) -> float:
        return float((m[col] - m[col + "_true"]).abs().max())

    cadence_pct = 100.0 * float(
        (
            (m.cadence_steps_per_min - m.cadence_steps_per_min_true).abs()
            / m.cadence_steps_per_min_true
        ).max()
    )
    trunk = max(err("trunk_inclination_sagittal_deg"), err("trunk_inclination_frontal_deg"))
    cells = [
        1000 * err("start_s"),
        1000 * err("toe_off_s"),
        cadence_pct,
        err("stance_pct"),
        err("double_support_pct"),
        100 * err("step_length_m"),
        100 * err("step_width_m"),
        err("knee_rom_deg"),
        trunk,
        100 * err("stride_length_m"),
    ]
    return (
        f"| {name} | "
        + " | ".join(f"{c:.1f}" if i < 2 else f"{c:.2f}" for i, c in enumerate(cells))
        + " |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 7])
    parser.add_argument("--only", nargs="+", choices=sorted(SCENARIOS), default=None)
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    for name in args.only or SCENARIOS:
        parts, n_true = [], 0
        for seed in args.seeds:
            merged, n = matched_cycles(SCENARIOS[name], seed)
            parts.append(merged)
            n_true += n
        merged = pd.concat(parts, ignore_index=True)
        print(row(name, merged), f"({len(merged)} of {n_true} true cycles matched)")


if __name__ == "__main__":
    main()
