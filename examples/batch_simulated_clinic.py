"""A rehabilitation clinic's week-by-week recordings, analysed as one batch, then each history.

Usage::

    .venv/bin/python examples/batch_simulated_clinic.py OUT [--patients 2] [--visits 3]
        [--seconds 8] [--jobs 2] [--model-dir DIR] [--dask]

1. Simulates ``--visits`` weekly sessions for each of ``--patients`` patients, whose stiff-knee
   impairment eases from visit to visit, as ROS1 bags with sidecars (patient id, date,
   protocol, notes) in ``OUT/recordings``.
2. Runs the batch into ``OUT/batch`` with ``--jobs`` processes and prints the summary.
3. Runs it again: every session is skipped (nothing changed).
4. With ``--dask``: the same batch on a local Dask cluster (scheduler and workers in their own
   processes) into ``OUT/batch-dask``, and checks that its tables equal the local run's.
5. Writes each patient's history report, ``OUT/history-<patient>.html``.

The same from the shell::

    gaitlab batch OUT/recordings --out OUT/batch --jobs 2
    gaitlab batch OUT/recordings --out OUT/batch --jobs 2          # rerun: all skipped
    gaitlab batch OUT/recordings --out OUT/batch-dask --scheduler tcp://HOST:PORT
    gaitlab history PAT-A --db OUT/batch --out OUT/history-PAT-A.html

Without trained models (``--model-dir``, or the shipped ones) the gait metrics cannot be
computed and there is no history to draw; the example says so.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from gaitlab.analyze import AnalyzeConfig
from gaitlab.batch import HistoryIndex, run_batch, write_history_report
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session

TABLES = ("trajectories.csv", "trajectories_raw.csv", "keypoints_2d.csv")


def simulate_clinic(folder: Path, *, patients: int, visits: int, seconds: float) -> None:
    """Weekly sessions per patient, stiff knee easing from 0.6 by 0.2 a visit."""
    for p in range(patients):
        patient = f"PAT-{chr(ord('A') + p)}"
        for v in range(visits):
            bag = folder / patient / f"visit{v + 1}.bag"
            if bag.exists():
                continue
            bag.parent.mkdir(parents=True, exist_ok=True)
            stiffness = max(0.0, 0.6 - 0.2 * v)
            scenario = Scenario(
                duration_s=seconds, seed=100 * p + v, impairments={"stiff_knee": stiffness}
            )
            simulate_session(
                bag,
                scenario,
                compressed=True,
                progress=False,
                # In-process rendering: a second simulate_session with a worker pool in the
                # same process was seen to hang here (reported to the simulator's owner).
                workers=1,
            )
            (bag.parent / f"{bag.name}.json").write_text(
                json.dumps(
                    {
                        "patient_id": patient,
                        "session_date": f"2026-03-{2 + 7 * v:02d}",
                        "protocol": "straight_0.5",
                        "notes": f"week {v + 1} of knee rehabilitation",
                    }
                )
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--patients", type=int, default=2)
    parser.add_argument("--visits", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--model-dir", type=Path, default=None)
    parser.add_argument("--conf-threshold", type=float, default=0.05)
    parser.add_argument("--dask", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")

    recordings = args.out / "recordings"
    simulate_clinic(recordings, patients=args.patients, visits=args.visits, seconds=args.seconds)
    config = AnalyzeConfig(
        model_dir=str(args.model_dir) if args.model_dir else None,
        conf_threshold=args.conf_threshold,
    )
    batch = args.out / "batch"
    for label in ("batch", "rerun"):
        result = run_batch(recordings, batch, config=config, jobs=args.jobs, progress=False)
        print(f"{label}: " + "\n  ".join(result.summary_lines()))
    if args.dask:
        from gaitlab.batch.cluster import local_cluster

        with local_cluster(n_workers=2) as address:
            dask = run_batch(recordings, args.out / "batch-dask", config=config,
                             scheduler=address, progress=False)
        print("dask: " + "\n  ".join(dask.summary_lines()))
        same = all(
            (batch / "sessions" / o.key / name).read_bytes()
            == (args.out / "batch-dask" / "sessions" / o.key / name).read_bytes()
            for o in dask.outcomes
            if o.key and (batch / "sessions" / o.key / "run.json").exists()
            for name in TABLES
        )
        print(f"dask tables identical to the local run's: {same}")
        if not same:
            return 1
    with HistoryIndex(batch) as index:
        patients = index.patients()
    if not patients:
        print("no session has gait metrics (are the models trained?): no history to draw")
    for patient in patients:
        path = write_history_report(batch, patient, args.out / f"history-{patient}.html")
        print(f"history of {patient}: {path}")
    print(f"index of all sessions: {batch / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
