"""A validation study as a clinic runs one: simulated walks, analysed, against their truth.

Usage::

    .venv/bin/python examples/agreement_study.py OUT [--sessions 6] [--seconds 20]
        [--seed 9800] [--language en] [--model-dir DIR] [--no-pdf]

Without trained models (``--model-dir``, or the shipped ones) the sessions have no gait cycles
and no pair can be compared; the example says so.

1. Simulates ``--sessions`` walks into ``OUT/recordings`` (each a ROS1 bag with the simulator's
   truth beside it): healthy walks and stiff knees (0.3–0.8) taking turns on the left and the
   right, subjects 1.55–1.90 m tall.
2. Analyses each with the shipped models (or ``--model-dir``) into ``OUT/sessions``.
3. Writes the study's pairs file, ``OUT/pairs.csv`` (session folder, truth folder), and runs
   the study into ``OUT/study``: agreement.csv, agreement.json and the report.

The same from the shell, for a clinic's own recordings and references::

    gaitlab analyze visit1.bag --out sessions/visit1
    gaitlab agreement sessions/visit1 --reference lab/visit1.c3d --out agreement-visit1
    gaitlab agreement pairs.csv --out study            # one row per pair

Each session is simulated and analysed once (a rerun reuses what is there).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from gaitlab.agreement import read_pairs, run_study
from gaitlab.agreement.output import write_study
from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.errors import GaitlabError
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session


def design(k: int, *, seed: int, seconds: float) -> Scenario:
    """Session ``k`` of the study: every third healthy, else a stiff knee on alternate sides."""
    heights = (1.55, 1.65, 1.75, 1.85, 1.90, 1.70)
    impairments: dict[str, float] = {}
    if k % 3:
        stiffness = (0.3, 0.5, 0.8, 0.6)[k % 4]
        impairments = {"stiff_knee": stiffness}
    side = "right" if k % 2 else "left"
    return Scenario(duration_s=seconds, seed=seed + k, height_m=heights[k % len(heights)],
                    impairments=impairments, impaired_side=side)


def build(out: Path, *, sessions: int, seconds: float, seed: int,
          config: AnalyzeConfig) -> Path:
    """Simulate and analyse what is missing; return the pairs file."""
    rows = ["name,session,reference"]
    for k in range(sessions):
        name = f"s{seed + k}"
        bag = out / "recordings" / f"{name}.bag"
        folder = out / "sessions" / name
        if not bag.exists():
            bag.parent.mkdir(parents=True, exist_ok=True)
            simulate_session(bag, design(k, seed=seed, seconds=seconds), compressed=True,
                             progress=False)
        if not (folder / "run.json").exists():
            try:
                analyze_session(bag, folder, config=config, progress=False, overwrite=True)
            except GaitlabError as err:  # its pair is then listed as not compared, with why
                print(f"{name}: not analysed: {err}")
        rows.append(f"{name},sessions/{name},recordings/{name}.truth")
    pairs = out / "pairs.csv"
    pairs.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return pairs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--sessions", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=9800)
    parser.add_argument("--language", default=None)
    parser.add_argument("--model-dir", type=Path, default=None)
    parser.add_argument("--no-pdf", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s: %(message)s")
    config = AnalyzeConfig(model_dir=str(args.model_dir) if args.model_dir else None)
    pairs = build(args.out, sessions=args.sessions, seconds=args.seconds, seed=args.seed,
                  config=config)
    try:
        study = run_study(read_pairs(pairs))
    except GaitlabError as err:
        print(f"no pair could be compared (are the models trained?): {err}")
        return 0
    write_study(study, args.out / "study", overwrite=True, language=args.language,
                pdf=not args.no_pdf)
    table = study.parameters
    for name in ("step_length_m", "stance_pct", "knee_rom_deg"):
        for side in ("left", "right"):
            r = table[(table.parameter == name) & (table.side == side)
                      & (table.level == "session")]
            if len(r):
                r = r.iloc[0]
                print(f"{name} {side}: bias {r.bias:+.3g}, 95 % LoA [{r.loa_low:+.3g}, "
                      f"{r.loa_high:+.3g}], ICC(2,1) {r.icc2_1:.2f} (n = {int(r.n)})")
    for spec, why in study.failed:
        print(f"{spec.name}: not compared: {why}")
    print(f"study report: {args.out / 'study' / 'report.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
