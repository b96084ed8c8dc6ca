"""``gaitlab dataset build``, ``gaitlab train`` and ``gaitlab evaluate``: the pose models' tools.

Training needs the ``train`` extra (PyTorch); building datasets and evaluating do not.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app, command_group
from gaitlab.errors import DatasetError, GaitlabError, InputError

dataset_app = command_group(
    help="Build training and test datasets (session caches).", no_args_is_help=True
)
app.add_typer(dataset_app, name="dataset")
log = logging.getLogger(__name__)


@dataset_app.command("build")
def dataset_build(
    sources: Annotated[
        list[Path],
        typer.Argument(
            help="Simulated bags (with <bag>.truth/) or Smart Walker Database trial folders."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder to write into.")],
    rate_hz: Annotated[float, typer.Option(help="Frame sets kept per second.")] = 10.0,
    overwrite: Annotated[bool, typer.Option(help="Replace existing session caches.")] = False,
) -> None:
    """Cache the model inputs, depth and ground truth of each source under OUT/<name>/."""
    from gaitlab.train.dataset import build_session_cache

    if not rate_hz > 0:
        raise InputError(f"--rate-hz must be positive, got {rate_hz}")
    out.mkdir(parents=True, exist_ok=True)
    for src in sources:
        name = src.name.removesuffix(".bag")
        folder = build_session_cache(src, out / name, rate_hz=rate_hz, overwrite=overwrite)
        typer.echo(f"{src} → {folder}")


@app.command()
def train(
    data: Annotated[list[Path], typer.Argument(help="Training session caches or folders.")],
    run: Annotated[Path, typer.Option("--run", help="Run folder (checkpoints; resumes).")],
    steps_2d: Annotated[int, typer.Option(help="2D-Stage optimiser steps.")] = 20000,
    steps_3d: Annotated[int, typer.Option(help="3D-Stage optimiser steps.")] = 6000,
    batch_size: Annotated[int, typer.Option(help="2D-Stage batch size.")] = 16,
    width: Annotated[float, typer.Option(help="Backbone width (1.0 = lite0).")] = 1.0,
    seed: Annotated[int, typer.Option(help="Seed of sample order, augmentation, init.")] = 0,
    device: Annotated[str | None, typer.Option(help="cpu or cuda (default: cuda if any).")] = None,
    max_minutes: Annotated[
        float | None,
        typer.Option(help="Stop the 2D-Stage after this long (checkpointed; run again to resume)."),
    ] = None,
    export_to: Annotated[
        Path | None,
        typer.Option(help="Folder for pose2d.onnx and lift3d.onnx (default RUN/models)."),
    ] = None,
    tiny: Annotated[bool, typer.Option(help="A tiny network, for trying the tools out.")] = False,
    threads: Annotated[int | None, typer.Option(help="CPU threads for torch.")] = None,
    init: Annotated[
        str, typer.Option(help="Backbone start: imagenet (EfficientNet-lite0) or random "
                          "(--tiny always starts from random).")
    ] = "imagenet",
    empty_view_p: Annotated[
        float, typer.Option(help="Chance a sample's posture or gait half is blanked (no targets).")
    ] = 0.1,
    window_3d: Annotated[
        int, typer.Option(help="Frame sets the 3D-Stage sees per output: 1 (frame by frame) or "
                          "3, 9, 27 (a temporal 3D-Stage over the training data's frame interval).")
    ] = 1,
    interval_3d_s: Annotated[
        float | None,
        typer.Option(help="Time between the frame sets of a 3D-Stage window, s (default: the "
                     "training caches' frame interval, 1 / 10 Hz)."),
    ] = None,
    rig_3d: Annotated[
        bool, typer.Option(help="The 3D-Stage also takes the rig (each camera's mounting).")
    ] = False,
) -> None:
    """Train the 2D-Stage, then the 3D-Stage on its frozen outputs, then export both to ONNX."""
    from dataclasses import replace

    try:
        import torch

        from gaitlab.train.augment import AugmentConfig
        from gaitlab.train.loop import RunConfig, StageConfig, run_training
        from gaitlab.train.models import Lifter3DConfig, Pose2DConfig
    except ImportError as err:
        raise GaitlabError(
            f"training needs PyTorch: install the train extra (pip install 'gaitlab[train]'): {err}"
        ) from err
    if init not in ("imagenet", "random"):
        raise GaitlabError(f"--init must be imagenet or random, got {init!r}")
    if not 0.0 <= empty_view_p <= 1.0:
        raise GaitlabError(f"--empty-view-p must be between 0 and 1, got {empty_view_p}")
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        l3d = Lifter3DConfig(
            window_frames=window_3d,
            interval_s=Lifter3DConfig.interval_s if interval_3d_s is None else interval_3d_s,
            rig_features=rig_3d,
        )
        if tiny:
            l3d = replace(l3d, hidden=64, blocks=1)
    except ValueError as err:
        raise GaitlabError(f"--window-3d / --interval-3d-s: {err}") from err
    if tiny:
        p2d = Pose2DConfig(
            width=0.25, depth=0.5, aspp_channels=16, decoder_channels=8, refine_channels=8
        )
    else:
        p2d = Pose2DConfig(width=width)
    cfg = RunConfig(
        pose2d=p2d,
        lift3d=l3d,
        stage2d=StageConfig(steps=steps_2d, batch_size=batch_size, seed=seed),
        stage3d=StageConfig(steps=steps_3d, batch_size=32, seed=seed, checkpoint_every_s=60),
        backbone_init="random" if tiny else init,
        augment=AugmentConfig(empty_view_p=empty_view_p),
    )
    logging.getLogger("gaitlab").setLevel(logging.INFO)
    result = run_training(
        data,
        run,
        config=cfg,
        device=device,
        max_seconds_2d=None if max_minutes is None else 60 * max_minutes,
        export_to=export_to,
    )
    if not result["finished"]:
        typer.echo(
            f"2D-Stage stopped at step {result['steps_2d']} of {steps_2d} "
            f"(checkpoint in {run}); run the same command again to resume"
        )
        return
    typer.echo(f"models written to {result['models']}")


@app.command()
def evaluate(
    data: Annotated[list[Path], typer.Argument(help="Test session caches or folders.")],
    models: Annotated[
        Path | None,
        typer.Option(help="Folder with pose2d.onnx and lift3d.onnx (default: the shipped models)."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="Folder for results.md/json and box plots.")
    ] = None,
    max_frames: Annotated[int | None, typer.Option(help="Evaluate at most this many.")] = None,
) -> None:
    """Print the paper's tables for a model on a test set."""
    from gaitlab.pose.onnx import DEFAULT_MODEL_DIR
    from gaitlab.train.evaluate import evaluate_models

    if max_frames is not None and max_frames < 1:
        raise DatasetError(f"--max-frames must be at least 1, got {max_frames}")
    result = evaluate_models(models or DEFAULT_MODEL_DIR, data, out_dir=out, max_frames=max_frames)
    typer.echo(result.table())
