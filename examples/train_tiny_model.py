"""Train and evaluate a tiny pose model end to end on two short simulated sessions.

It shows every step a clinic would take with its own data, in a minute on a laptop CPU:

1. simulate a training session and a held-out test session (another subject),
2. cache them as datasets (what ``gaitlab dataset build`` does),
3. train both stages and export them to ONNX (what ``gaitlab train --tiny`` does),
4. evaluate on the held-out session (what ``gaitlab evaluate`` does).

Usage::

    python examples/train_tiny_model.py OUT_FOLDER

The tiny network is far too small and too briefly trained to be useful; the shipped models
(models/README.md) were trained the same way with the default network and a large budget.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session
from gaitlab.train.dataset import cache_simulated_session
from gaitlab.train.evaluate import evaluate_models
from gaitlab.train.loop import RunConfig, StageConfig, run_training
from gaitlab.train.models import Lifter3DConfig, Pose2DConfig


def run(out: Path, *, duration_s: float = 1.5, steps_2d: int = 5) -> str:
    """Do the four steps into ``out``; return the evaluation table (Markdown)."""
    sessions = {
        "train": Scenario(seed=21, duration_s=duration_s, fps=10.0, height_m=1.62),
        "test": Scenario(seed=22, duration_s=duration_s, fps=10.0, height_m=1.84, path="left"),
    }
    for split, scenario in sessions.items():
        bag = out / "bags" / f"{split}.bag"
        simulate_session(bag, scenario, overwrite=True, workers=1, progress=False)
        cache_simulated_session(bag, out / split / f"{split}-session", overwrite=True)
    config = RunConfig(
        pose2d=Pose2DConfig(
            width=0.25, depth=0.5, aspp_channels=16, decoder_channels=8, refine_channels=8
        ),
        lift3d=Lifter3DConfig(hidden=64, blocks=1),
        stage2d=StageConfig(steps=steps_2d, batch_size=4, log_every=1),
        stage3d=StageConfig(steps=50, batch_size=32, log_every=5),
    )
    result = run_training([out / "train"], out / "run", config=config)
    evaluation = evaluate_models(
        Path(result["models"]), [out / "test"], out_dir=out / "evaluation", latency_repeats=5
    )
    return evaluation.table()


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--steps-2d", type=int, default=5)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger(__name__).info("%s", run(args.out, steps_2d=args.steps_2d))


if __name__ == "__main__":
    main()
