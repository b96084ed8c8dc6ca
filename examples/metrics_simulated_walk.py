"""Gait metrics of a simulated walker session, compared with the simulator's truth.

Simulates a 20-second walk (the parametric gait of ``gaitlab.simulate``), samples it at the
cameras' 30 fps, runs the metrics engine on the walker-frame keypoints and prints, per
parameter, the largest per-cycle difference from the true values; writes events.csv,
cycles.csv, curves.csv and summary.json into OUT (default: a temporary folder).

Run: ``.venv/bin/python examples/metrics_simulated_walk.py [OUT] [--speed 0.5]
[--impairment stiff_knee=1]``
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import numpy as np

from gaitlab import skeleton
from gaitlab.gait import compute_gait
from gaitlab.simulate import Scenario, generate_motion
from gaitlab.simulate.scenario import parse_impairments

COLUMNS = (
    "cadence_steps_per_min",
    "step_length_m",
    "step_width_m",
    "stride_length_m",
    "stance_pct",
    "double_support_pct",
    "knee_rom_deg",
    "trunk_inclination_sagittal_deg",
    "trunk_inclination_frontal_deg",
)


def run(out: Path, *, speed_m_s: float, impairments: dict[str, float]) -> dict[str, float]:
    """Simulate, compute, write; return the largest |ours − truth| per column."""
    motion = generate_motion(
        Scenario(seed=7, duration_s=20.0, speed_m_s=speed_m_s, impairments=impairments)
    )
    time_s = np.arange(0.0, motion.duration_s, 1.0 / 30.0)
    result = compute_gait(
        skeleton.keypoints_to_table(time_s, skeleton.pose_keypoints_only(motion.sample(time_s)))
    )
    result.write(out, overwrite=True)
    ours = result.cycles[result.cycles.valid]
    m = ours.merge(motion.cycles, on="side", suffixes=("", "_true"))
    m = m[(m.start_s - m.start_s_true).abs() < 0.2]
    errors = {"heel_strike_ms": 1e3 * float((m.start_s - m.start_s_true).abs().max())}
    for col in COLUMNS:
        errors[col] = float((m[col] - m[col + "_true"]).abs().max())
    errors["matched_cycles"] = float(len(m))
    errors["true_cycles"] = float(len(motion.cycles))
    return errors


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", nargs="?", type=Path)
    parser.add_argument("--speed", type=float, default=0.5)
    parser.add_argument("--impairment", action="append", default=[])
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "metrics"
        errors = run(out, speed_m_s=args.speed, impairments=parse_impairments(args.impairment))
        print(f"outputs: {', '.join(sorted(p.name for p in out.iterdir()))}")
    for name, value in errors.items():
        print(f"  max |error| {name}: {value:.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
