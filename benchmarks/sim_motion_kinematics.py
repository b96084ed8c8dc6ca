"""Measurement: joint angles of the simulator's parametric walk at the protocol's speeds.

For each speed, ``--seeds`` subjects of ``--height`` m walk 20 s; per complete cycle (heel
strike to heel strike of one side, with its toe off) the angles of :mod:`gaitlab.gait.kinematics`
are read on the dense motion: knee flexion at heel strike, its loading-response peak (first
20 % of the cycle), at toe off and its swing peak; the thigh angle's extremes; the pelvis
keypoint's vertical excursion (max − min over the cycle); the foot–shank angle's extremes and
its value at toe off. Means over all cycles. The figures are quoted in docs/measurements.md.

Run: ``.venv/bin/python benchmarks/sim_motion_kinematics.py [--seeds 0 1 2 3] [--height 1.72]``
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from gaitlab.gait.frames import find_local_frame
from gaitlab.gait.kinematics import joint_angles
from gaitlab.simulate import Scenario, generate_motion
from gaitlab.skeleton import KEYPOINT_INDEX, SIDES

SPEEDS_M_S = (0.3, 0.5, 0.7)


def cycle_figures(motion) -> dict[str, list[float]]:
    """The per-cycle figures of one motion (see the module docstring)."""
    kp, t = motion.keypoints_walker_m, motion.time_s
    angles = joint_angles(kp, find_local_frame(t, kp))
    out: dict[str, list[float]] = {}
    ev = motion.events

    def at(time_s: float) -> int:
        return round(time_s * motion.rate_hz)

    for side in SIDES:
        hs = ev[(ev.side == side) & (ev.kind == "heel_strike")].time_s.to_numpy()
        to = ev[(ev.side == side) & (ev.kind == "toe_off")].time_s.to_numpy()
        knee = angles["knee_flexion_deg"][side]
        thigh = angles["thigh_inclination_deg"][side]
        foot = angles["ankle_dorsiflexion_deg"][side]
        for start, end in itertools.pairwise(hs):
            off = to[(to > start) & (to < end)]
            if len(off) != 1:
                continue
            cycle = slice(at(start), at(end))
            pelvis_z = kp[cycle, KEYPOINT_INDEX["pelvis"], 2]
            figures = {
                "knee_hs_deg": knee[at(start)],
                "knee_loading_peak_deg": knee[at(start) : at(start + 0.2 * (end - start))].max(),
                "knee_to_deg": knee[at(off[0])],
                "knee_swing_peak_deg": knee[at(off[0]) : at(end)].max(),
                "thigh_max_deg": thigh[cycle].max(),
                "thigh_min_deg": thigh[cycle].min(),
                "pelvis_excursion_cm": 100.0 * (pelvis_z.max() - pelvis_z.min()),
                "foot_shank_min_deg": foot[cycle].min(),
                "foot_shank_max_deg": foot[cycle].max(),
                "foot_shank_to_deg": foot[at(off[0])],
            }
            for name, value in figures.items():
                out.setdefault(name, []).append(float(value))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--height", type=float, default=1.72)
    args = parser.parse_args()
    for speed in SPEEDS_M_S:
        acc: dict[str, list[float]] = {}
        for seed in args.seeds:
            sc = Scenario(seed=seed, duration_s=20.0, speed_m_s=speed, height_m=args.height)
            for name, values in cycle_figures(generate_motion(sc)).items():
                acc.setdefault(name, []).extend(values)
        mean = {name: float(np.mean(values)) for name, values in acc.items()}
        print(
            f"{speed} m/s ({len(acc['knee_hs_deg'])} cycles): knee {mean['knee_hs_deg']:.1f}° at "
            f"heel strike, loading peak {mean['knee_loading_peak_deg']:.1f}°, "
            f"{mean['knee_to_deg']:.1f}° at toe off, "
            f"swing peak {mean['knee_swing_peak_deg']:.1f}°; "
            f"thigh {mean['thigh_max_deg']:+.1f}° to {mean['thigh_min_deg']:+.1f}°; pelvis "
            f"{mean['pelvis_excursion_cm']:.1f} cm; foot–shank {mean['foot_shank_min_deg']:+.1f}° "
            f"… {mean['foot_shank_max_deg']:+.1f}°, {mean['foot_shank_to_deg']:+.1f}° at toe off"
        )


if __name__ == "__main__":
    main()
