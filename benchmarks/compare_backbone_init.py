"""The 2D-Stage from ImageNet weights against random initialisation, on the same budget.

Usage::

    .venv/bin/python benchmarks/compare_backbone_init.py TRAIN... --test data-cache/sim-v2/test
        --run-root runs/init [--steps 600] [--threads 1] [--init imagenet|random|both]

Trains one 2D-Stage per initialisation (``gaitlab.train.loop.train_pose2d``: the shipped
recipe, same data, same seed, same sample order and augmentation, so the start is the only
difference) for ``--steps`` optimiser steps, each in ``RUN_ROOT/<init>/`` (resumable), then
measures both on the held-out caches: the mean 2D error in model pixels (224×128) over the
visible keypoints, and that of the knees and the heels, the keypoints the clinical figures rest
on. Prints a markdown table; each run's row is also written to ``RUN_ROOT/<init>/result.json``,
so the two initialisations can be trained by two processes side by side (``--init``) and
tabulated by a third call.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gaitlab import skeleton
from gaitlab.errors import GaitlabError
from gaitlab.io.atomic import write_text_atomic
from gaitlab.train.dataset import PoseDataset
from gaitlab.train.loop import BACKBONE_INITS, RunConfig, StageConfig, predict_2d, train_pose2d

GROUPS: dict[str, tuple[str, ...]] = {
    "all": skeleton.KEYPOINTS,
    "knees": ("l_knee", "r_knee"),
    "heels": ("l_heel", "r_heel"),
}
"""Keypoint groups of the table."""


def error_2d_px(uv: np.ndarray, test: PoseDataset, names: tuple[str, ...]) -> float:
    """Mean Euclidean 2D error (model px) over the visible keypoints among ``names``."""
    idx = [skeleton.KEYPOINT_INDEX[n] for n in names]
    err = np.linalg.norm(uv[:, idx] - test.uv_model_px[:, idx], axis=-1)
    seen = test.visible[:, idx].astype(bool) & np.isfinite(err)
    return float(err[seen].mean())


def train_and_measure(
    init: str, train: PoseDataset, test: PoseDataset, run_root: Path, steps: int
) -> dict[str, Any]:
    """Train (or resume) one initialisation's 2D-Stage and measure it on ``test``."""
    config = RunConfig(stage2d=StageConfig(steps=steps), backbone_init=init)
    run_dir = run_root / init
    model = train_pose2d(train, run_dir, config=config, device=torch.device("cpu"))
    uv, _ = predict_2d(model, test.inputs)
    state = torch.load(run_dir / "pose2d.pt", map_location="cpu", weights_only=False)
    row: dict[str, Any] = {
        "init": init,
        "steps": int(state["step"]),
        "sample_steps": int(state["samples_seen"]),
        "cpu_h": round(float(state.get("cpu_s", float("nan"))) / 3600.0, 2),
        **{f"{g}_px": round(error_2d_px(uv, test, names), 3) for g, names in GROUPS.items()},
    }
    write_text_atomic(run_dir / "result.json", json.dumps(row, indent=1))
    return row


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown table of the rows."""
    head = "| start | steps | sample-steps | CPU-h | 2D px, all | knees | heels |"
    lines = [head, "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['init']} | {r['steps']} | {r['sample_steps']} | {r['cpu_h']} | "
            f"{r['all_px']:.2f} | {r['knees_px']:.2f} | {r['heels_px']:.2f} |"
        )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("train", type=Path, nargs="+", help="training session caches or folders")
    ap.add_argument("--test", type=Path, required=True, help="held-out session caches")
    ap.add_argument("--run-root", type=Path, required=True)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--init", choices=(*BACKBONE_INITS, "both"), default="both")
    args = ap.parse_args()
    if args.steps < 1 or args.threads < 1:
        ap.error(f"--steps and --threads must be ≥ 1, got {args.steps}, {args.threads}")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    torch.set_num_threads(args.threads)
    try:
        train, test = PoseDataset(args.train), PoseDataset([args.test])
        inits = BACKBONE_INITS if args.init == "both" else (args.init,)
        rows = [train_and_measure(i, train, test, args.run_root, args.steps) for i in inits]
    except GaitlabError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
