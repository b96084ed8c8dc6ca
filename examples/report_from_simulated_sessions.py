"""Physician's report from simulated sessions: a lab's own norms, a comparison, anonymization.

Two simulated healthy walkers make a (tiny) lab norms file; a patient with a stiff knee is
"seen" twice, two weeks apart, getting better; the second visit's report compares with the
first, and an anonymized copy is written for sharing. Each session folder is what
``gaitlab analyze`` would write, minus the camera part: simulator ground truth goes straight
into the metrics engine.

Run: ``.venv/bin/python examples/report_from_simulated_sessions.py OUT_DIR [--seconds 20]``,
then open ``OUT_DIR/visit2/report.html`` (or ``report.pdf``).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from gaitlab.gait import compute_gait
from gaitlab.report import build_norms, write_norms, write_report
from gaitlab.simulate.motion import generate_motion
from gaitlab.simulate.scenario import Scenario
from gaitlab.skeleton import keypoints_to_table, pose_keypoints_only

log = logging.getLogger("example")


def simulated_session(
    folder: Path, *, seed: int, seconds: float, date: str, patient: str,
    impairments: dict[str, float] | None = None,
) -> Path:
    """Simulate a walk at 0.5 m/s and write the metrics engine's session tables."""
    motion = generate_motion(
        Scenario(seed=seed, duration_s=seconds, speed_m_s=0.5, impairments=impairments or {})
    )
    t = np.arange(0.0, motion.duration_s, 1 / 30)
    table = keypoints_to_table(t, pose_keypoints_only(motion.sample(t)))
    odometry = pd.DataFrame({"time_s": motion.time_s, "linear_x_m_s": motion.walker_twist[:, 0]})
    result = compute_gait(table, odometry=odometry)
    result.write(folder, overwrite=True)
    table.to_csv(folder / "trajectories.csv", index=False, float_format="%.6f")
    run = {
        "session": {"patient_id": patient, "session_date": date, "duration_s": float(t[-1]),
                    "protocol": {"speed_m_s": 0.5, "path": "straight"}},
        "event_method": "zeni", "warnings": result.warnings,
    }
    (folder / "run.json").write_text(json.dumps(run))
    return folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", type=Path)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    out: Path = args.out
    healthy = [
        simulated_session(out / f"healthy{i}", seed=20 + i, seconds=args.seconds,
                          date="2026-10-01", patient=f"H{i}")
        for i in range(2)
    ]
    norms = build_norms(healthy, population="simulated healthy adults, walker, 0.5 m/s",
                        source="examples/report_from_simulated_sessions.py")
    norms_file = write_norms(norms, out / "lab_norms.json", overwrite=True)
    visit1 = simulated_session(out / "visit1", seed=1, seconds=args.seconds, date="2026-11-16",
                               patient="PAT-0042", impairments={"stiff_knee": 0.9})
    visit2 = simulated_session(out / "visit2", seed=2, seconds=args.seconds, date="2026-11-30",
                               patient="PAT-0042", impairments={"stiff_knee": 0.4})
    report = write_report(visit2, norms=norms_file, compare=[visit1], overwrite=True)
    shared = write_report(visit2, norms=norms_file, compare=[visit1], anonymize=True,
                          overwrite=True)
    log.info("report: %s and %s", report.html_path, report.pdf_path)
    log.info("anonymized (%s): %s", shared.pseudonym, shared.pdf_path)


if __name__ == "__main__":
    main()
