"""TEST FIXTURE ONLY — writes synthetic session folders in the session-folder schema.

Used by the report tests while (and in addition to) the real metrics engine: the values are
plausible, seeded and known, so tests can check the report against them. Not a product
feature; nothing in gaitlab imports this.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

CURVE_SHAPES = {
    # variable: (offset deg, amplitude deg, phase) — rough textbook shapes, nothing more
    # a keypoint session: the thigh against the vertical, no hip angle (no pelvis frame)
    "thigh_inclination_deg": (2.0, 20.0, 0.0),
    "knee_flexion_deg": (25.0, 28.0, 2.1),
    "ankle_dorsiflexion_deg": (0.0, 10.0, 1.3),
    "pelvic_obliquity_deg": (0.0, 4.0, 0.4),
    "trunk_inclination_sagittal_deg": (8.0, 1.5, 0.2),
    "trunk_inclination_frontal_deg": (0.0, 2.0, 0.6),
    "shoulder_flexion_deg": (5.0, 12.0, 3.1),
    "elbow_flexion_deg": (30.0, 8.0, 0.5),
}


def mark_as_written(folder: Path) -> None:
    """List every file of a hand-made session folder in its output marker, as analyze does."""
    from gaitlab.io.atomic import note_outputs

    note_outputs(folder, [p.relative_to(folder).as_posix() for p in folder.rglob("*")
                          if p.is_file() and p.name != ".gaitlab-output.json"])


def write_session(
    folder: Path,
    *,
    n_cycles: int = 12,
    cycle_s: float = 1.2,
    seed: int = 0,
    invalid_every: int = 5,
    all_invalid: bool = False,
    patient_id: str = "PAT-0001",
    session_date: str = "2026-11-30",
    recording: str = "/data/recordings/PAT-0001/session_2026-11-30.bag",
    knee_rom_offset_deg: float = 0.0,
    step_length_offset_m: float = 0.0,
    warnings: list[str] | None = None,
    run: bool = True,
    curves: bool = True,
    trajectories: bool = False,
) -> Path:
    """Write cycles.csv, curves.csv, events.csv, summary.json and run.json into ``folder``."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    events = []
    for side, shift in (("left", 0.0), ("right", 0.5 * cycle_s)):
        for i in range(n_cycles):
            start = 0.4 + shift + i * cycle_s + rng.normal(0, 0.01)
            stride = cycle_s + rng.normal(0, 0.02)
            stance = 62.0 + rng.normal(0, 1.0)
            invalid = all_invalid or (invalid_every > 0 and i % invalid_every == invalid_every - 1)
            step_len = 0.42 + step_length_offset_m + rng.normal(0, 0.015)
            rows.append({
                "side": side,
                "cycle": i,
                "start_s": start,
                "end_s": start + stride,
                "toe_off_s": start + stride * stance / 100,
                "stride_time_s": stride,
                "step_time_s": stride / 2,
                "cadence_steps_per_min": 120.0 / stride,
                "stance_pct": stance,
                "swing_pct": 100 - stance,
                "double_support_pct": 24.0 + rng.normal(0, 1.0),
                "single_support_pct": 38.0 + rng.normal(0, 1.0),
                "step_length_m": step_len,
                "stride_length_m": 2 * step_len,
                "step_width_m": 0.12 + rng.normal(0, 0.01),
                "speed_m_s": 2 * step_len / stride,
                "knee_rom_deg": 55.0 + knee_rom_offset_deg + rng.normal(0, 2.0),
                "knee_flexion_max_deg": 58.0 + rng.normal(0, 2.0),
                "knee_flexion_max_timing_pct": 72.0 + rng.normal(0, 1.0),
                "hip_rom_deg": np.nan,
                "thigh_rom_deg": 40.0 + rng.normal(0, 2.0),
                "ankle_rom_deg": 22.0 + rng.normal(0, 2.0),
                "pelvic_obliquity_rom_deg": 7.0 + rng.normal(0, 0.5),
                "trunk_inclination_sagittal_deg": 8.0 + rng.normal(0, 0.8),
                "trunk_inclination_frontal_deg": 0.5 + rng.normal(0, 0.5),
                "shoulder_flexion_rom_deg": 25.0 + rng.normal(0, 2.0),
                "elbow_flexion_rom_deg": 15.0 + rng.normal(0, 2.0),
                "mean_conf": 0.85 + rng.normal(0, 0.02),
                "valid": not invalid,
                "invalid_reason": "stride time outlier" if invalid else "",
            })
            events.append((start, side, "heel_strike"))
            events.append((start + stride * stance / 100, side, "toe_off"))
    cycles = pd.DataFrame(rows)
    cycles.to_csv(folder / "cycles.csv", index=False)
    pd.DataFrame(events, columns=["time_s", "side", "kind"]).sort_values("time_s").to_csv(
        folder / "events.csv", index=False
    )
    pct = np.arange(101, dtype=np.float64)
    if curves:
        crows = []
        for variable, (off, amp, phase) in CURVE_SHAPES.items():
            for side in ("left", "right"):
                extra = knee_rom_offset_deg / 2 if variable == "knee_flexion_deg" else 0.0
                lag = 0.0 if side == "left" else 0.15
                mean = off + (amp + extra) * np.sin(2 * np.pi * pct / 100 + phase + lag)
                n = int(cycles[(cycles.side == side) & cycles.valid].shape[0])
                for p, m in zip(pct, mean, strict=True):
                    crows.append({
                        "variable": variable, "side": side, "pct": p,
                        "mean": m if n else np.nan, "sd": 3.0 if n else np.nan, "n_cycles": n,
                    })
        pd.DataFrame(crows).to_csv(folder / "curves.csv", index=False)
    summary = {
        "speed_m_s": float(cycles.loc[cycles.valid, "speed_m_s"].mean()) if cycles.valid.any()
        else None,
        "speed_source": "walker odometry",
        "warnings": ["fixture warning: synthetic session"],
    }
    (folder / "summary.json").write_text(json.dumps(summary))
    duration = float(cycles.end_s.max()) + 0.5
    if run:
        doc = {
            "gaitlab_version": "0.1.0",
            "session": {
                "path": recording,
                "patient_id": patient_id,
                "session_date": session_date,
                "duration_s": duration,
                "protocol": {"speed_m_s": 0.5, "path": "straight"},
            },
            "models": [
                {"name": "pose2d", "sha256": "ab" * 32, "version": "1",
                 "training_data": "simulated sessions (gaitlab simulate)"},
                {"name": "lifter3d", "sha256": "cd" * 32, "version": "1",
                 "training_data": "simulated sessions (gaitlab simulate)"},
            ],
            "filter": {"kind": "one_euro", "min_cutoff_hz": 1.0, "beta": 0.05},
            "event_method": "Zeni 2008 (heel and toe relative to the pelvis)",
            "frame_sets": {"analysed": int(duration * 30), "dropped": 3, "unmatched": 2},
            "mean_conf": 0.86,
            "timings_s": {"total": 1.0},
            "warnings": warnings if warnings is not None else [],
        }
        (folder / "run.json").write_text(json.dumps(doc, ensure_ascii=False))
    if trajectories:
        from gaitlab.skeleton import N_KEYPOINTS, keypoints_to_table

        t = np.arange(0, duration, 1 / 30)
        kp = rng.normal(0, 0.01, (len(t), N_KEYPOINTS, 3))
        keypoints_to_table(t, kp).to_csv(folder / "trajectories.csv", index=False)
    mark_as_written(folder)
    return folder


def write_real_session(
    folder: Path,
    *,
    seed: int = 0,
    duration_s: float = 16.0,
    speed_m_s: float = 0.5,
    impairments: dict[str, float] | None = None,
    patient_id: str = "PAT-0002",
    session_date: str = "2026-12-01",
    rate_hz: float = 30.0,
) -> Path:
    """A session folder from the real metrics engine on simulator ground truth.

    ``gaitlab.simulate.generate_motion`` gives the true keypoints (and the walker's odometry);
    ``gaitlab.gait.compute_gait`` computes events, cycles, curves and the summary from them and
    writes its tables; this fixture adds the ``trajectories.csv`` and a ``run.json`` of the
    shape ``gaitlab analyze`` writes (there are no camera images or models involved).
    """
    from gaitlab.gait import compute_gait
    from gaitlab.simulate.motion import generate_motion
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.skeleton import keypoints_to_table, pose_keypoints_only

    scenario = Scenario(
        seed=seed, duration_s=duration_s, speed_m_s=speed_m_s, impairments=impairments or {}
    )
    motion = generate_motion(scenario)
    t = np.arange(0.0, motion.duration_s, 1.0 / rate_hz)
    table = keypoints_to_table(t, pose_keypoints_only(motion.sample(t)))
    odometry = pd.DataFrame({"time_s": motion.time_s, "linear_x_m_s": motion.walker_twist[:, 0]})
    result = compute_gait(table, odometry=odometry)
    folder.mkdir(parents=True, exist_ok=True)
    result.write(folder, overwrite=True)
    table.to_csv(folder / "trajectories.csv", index=False, float_format="%.6f")
    run = {
        "gaitlab_version": "0.1.0",
        "command": "analyze",
        "session": {
            "path": f"/clinic/{patient_id}/walk_{session_date}.bag",
            "name": f"walk_{session_date}",
            "patient_id": patient_id,
            "session_date": session_date,
            "protocol": {"speed_m_s": speed_m_s, "path": "straight"},
            "duration_s": float(t[-1]),
        },
        "models": [{"name": "ground truth (no model)", "sha256": "", "version": "",
                    "training_data": "not applicable: simulator truth"}],
        "filter": {"kind": "none"},
        "event_method": "zeni",
        "frame_sets": {"analysed": len(t), "with_nobody": 0, "dropped_images": 0,
                       "unmatched_images": 0},
        "mean_conf": 1.0,
        "warnings": list(result.warnings),
    }
    (folder / "run.json").write_text(json.dumps(run, ensure_ascii=False))
    mark_as_written(folder)
    return folder
