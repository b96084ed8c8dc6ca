"""Generate a simulated walker user's motion and print its true gait parameters.

Run from a checkout: ``python examples/generate_motion.py [--duration 20] [--speed 0.5]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from gaitlab.simulate import Scenario, generate_motion, model_cadence_steps_per_min


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0, help="seconds")
    parser.add_argument("--speed", type=float, default=0.5, help="walker speed, m/s")
    parser.add_argument("--path", default="straight", choices=["straight", "left", "right"])
    parser.add_argument("--impairment", action="append", default=[], help="name=magnitude")
    args = parser.parse_args()
    impairments = {k: float(v) for k, _, v in (s.partition("=") for s in args.impairment)}
    scenario = Scenario(
        seed=7,
        duration_s=args.duration,
        speed_m_s=args.speed,
        path=args.path,
        impairments=impairments,
    )
    motion = generate_motion(scenario)
    cycles = motion.cycles
    body = motion.anthropometry
    print(f"subject: {body.height_m:.2f} m, {body.mass_kg:.1f} kg")
    print(
        f"{len(motion.time_s)} samples at {motion.rate_hz:.0f} Hz, "
        f"{len(motion.events)} events, {len(cycles)} complete cycles"
    )
    model = model_cadence_steps_per_min(args.speed, height_m=body.height_m)
    print(f"model cadence at {args.speed} m/s: {model:.1f} steps/min")
    for side, rows in cycles.groupby("side"):
        print(
            f"{side:>5}: cadence {rows.cadence_steps_per_min.mean():.1f} steps/min, "
            f"step length {100 * rows.step_length_m.mean():.1f} cm, "
            f"step width {100 * rows.step_width_m.mean():.1f} cm, "
            f"stance {rows.stance_pct.mean():.1f} %, "
            f"knee ROM {rows.knee_rom_deg.mean():.1f}°, "
            f"trunk lean {rows.trunk_inclination_sagittal_deg.mean():.1f}°"
        )
    pelvis_x = motion.keypoints_walker_m[:, 0, 0]
    print(f"pelvis {-np.mean(pelvis_x):.2f} m behind the posture camera on average")


if __name__ == "__main__":
    main()
