"""``gaitlab metrics`` on the real Plug-in Gait trials against Vicon's outputs in the same files.

The metrics engine measures a Plug-in Gait trial with :mod:`gaitlab.gait.plugin_gait`
(``summary.json``'s ``angle_model``); this prints, per file, curve variable and side, the median
|ROM error| over the valid cycles (the engine's ROM from its fine resampling, Vicon's from its
output resampled linearly at the same cycles; for the pelvic tilt and rotation, hip adduction
and rotation and foot progression, which have no cycles.csv column, the range of the engine's
101-sample cycle curve), the RMSE of the mean curve after removing the
offset, and the offset (gaitlab − Vicon). The table is docs/metrics-validation.md's
"Through the metrics engine".

Run: ``.venv/bin/python examples/pig_engine_validation.py``
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np

from gaitlab.gait.api import PLUGIN_GAIT_CURVES, metrics_from_c3d
from gaitlab.gait.kinematics import N_PCT
from gaitlab.gait.plugin_gait import PIG_OUTPUT

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
FILES = (
    "c3d/btkdata_FunctionalWalk.c3d",
    "c3d/gaitalytics_test_small.c3d",
    "c3d/kineticstoolkit_walk.c3d",
    "mocap/c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d",
)
ROM_COLUMN = {
    "hip_flexion_deg": "hip_rom_deg",
    "knee_flexion_deg": "knee_rom_deg",
    "ankle_dorsiflexion_deg": "ankle_rom_deg",
    "pelvic_obliquity_deg": "pelvic_obliquity_rom_deg",
}


def rows(path: Path) -> list[str]:
    """The table's rows for one file."""
    result, trial = metrics_from_c3d(path)
    out = []
    for variable in PLUGIN_GAIT_CURVES:
        output, axis = PIG_OUTPUT[variable]
        cells = []
        for side in ("left", "right"):
            vicon = trial.angles[side[0].upper() + output][:, axis]
            cycles = result.cycles[(result.cycles.side == side) & result.cycles.valid]
            theirs = np.array([
                np.interp(np.linspace(c.start_s, c.end_s, N_PCT), trial.time_s, vicon)
                for c in cycles.itertuples()
            ])
            if variable in ROM_COLUMN:
                ours_rom = cycles[ROM_COLUMN[variable]].to_numpy()
            else:  # no cycles.csv column: the range of the engine's 101-sample cycle curve
                of_side = result.cycles[result.cycles.side == side]
                ours_rom = np.ptp(result.cycle_curves[variable][side][of_side.valid.to_numpy()], 1)
            rom = np.median(np.abs(ours_rom - np.ptp(theirs, 1)))
            ours = result.curves[(result.curves.variable == variable)
                                 & (result.curves.side == side)]["mean"].to_numpy()
            diff = ours - theirs.mean(axis=0)
            offset = float(np.nanmean(diff))
            rmse = float(np.sqrt(np.nanmean((diff - offset) ** 2)))
            cells.append((len(cycles), rom, rmse, offset))
        (nl, rl, el, ol), (nr, rr, er, orr) = cells
        out.append(f"| {path.stem} | {result.summary['angle_model']} | {variable} | {nl} / {nr} "
                   f"| {rl:.2f} / {rr:.2f}° | {el:.2f} / {er:.2f}° | {ol:+.2f} / {orr:+.2f}° |")
    return out


def main() -> int:
    logging.disable(logging.WARNING)
    print("| file | angle model | variable | cycles L / R | ROM error median L / R "
          "| curve RMSE L / R | offset L / R |")
    print("|---|---|---|---|---|---|---|")
    for name in FILES:
        for row in rows(DATA / name):
            print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
