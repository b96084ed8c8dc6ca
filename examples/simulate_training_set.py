"""Simulate walker sessions and cache them as a pose-model dataset (train and held-out test).

Each session is one simulated subject (its seed draws body shape, clothing, scene, the rig's
mounting around the real ASBGo walker's and the walker distance); the test split uses seeds and
body parameters never seen in training. Sessions are simulated directly at
10 frames per second, which is what the paper's 10 Hz sub-sampling of 30 fps recordings keeps,
at a third of the rendering cost. Bags are deleted once cached unless ``--keep-bags``.

Usage::

    python examples/simulate_training_set.py OUT --train 32 --test 4 --duration-s 8 --workers 2

(more subjects for a larger set: ``--first-train-seed 1100 --seed 2027`` into another OUT; a
validation split of new subjects to choose models on: ``--train 0 --test 6 --first-test-seed
9500 --seed 2029``);

writes ``OUT/train/<session>/`` and ``OUT/test/<session>/`` (see gaitlab.train.dataset; with
``--test-rigs-at-edges`` also ``OUT/test-edges/<session>/``: the held-out subjects with the
cameras mounted at the edges of the rig variation), then::

    gaitlab train OUT/train --run runs/mine
    gaitlab evaluate OUT/test --models runs/mine/models
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import GaitlabError
from gaitlab.io.atomic import write_text_atomic
from gaitlab.simulate.scenario import IMPAIRMENTS, PATHS, SIDES, Scenario
from gaitlab.simulate.session import simulate_session, truth_path
from gaitlab.train.dataset import SESSION_FILE, cache_simulated_session

log = logging.getLogger("simulate_training_set")


def draw_scenario(
    rng: np.random.Generator,
    seed: int,
    *,
    duration_s: float,
    height_m: float | None = None,
    body_width: float | None = None,
    impairments: dict[str, float] | None = None,
    impaired_side: str | None = None,
) -> Scenario:
    """A random subject and walk covering the protocol (speeds, paths, impairments).

    ``impairments`` and ``impaired_side``, where given, replace the drawn ones (the random
    draws are made all the same, so every other draw stays as it was).
    """
    drawn: dict[str, float] = {}
    if rng.random() < 0.45:
        for name in rng.choice(list(IMPAIRMENTS), size=int(rng.integers(1, 3)), replace=False):
            drawn[str(name)] = float(np.round(rng.uniform(0.3, 1.0), 2))
    speed = float(np.round(rng.choice([0.3, 0.5, 0.7]) + rng.uniform(-0.05, 0.05), 3))
    height = float(np.round(height_m if height_m is not None else rng.uniform(1.50, 1.95), 3))
    width = float(np.round(body_width if body_width is not None else rng.uniform(0.8, 1.25), 3))
    path = str(rng.choice(PATHS))
    turn_radius = float(np.round(rng.uniform(2.0, 5.0), 2))
    side = str(rng.choice(["left", "right"]))
    return Scenario(
        seed=seed,
        duration_s=duration_s,
        speed_m_s=speed,
        height_m=height,
        body_width=width,
        path=path,
        turn_radius_m=turn_radius,
        impairments=drawn if impairments is None else impairments,
        impaired_side=side if impaired_side is None else impaired_side,
        # walker distance and camera mounting: drawn from the seed (where the hands reach the
        # handles; the ASBGo rig ± RIG_VARIATION), recorded in each session's scenario.json
        fps=10.0,
    )


BALANCED_BLOCK: tuple[tuple[str, ...], ...] = (
    (), (),
    ("stiff_knee",), ("stiff_knee",), ("stiff_knee",),
    ("asymmetry",), ("asymmetry",),
    ("stiff_knee", "asymmetry"), ("stiff_knee", "asymmetry"),
    ("other",),
)
"""The ``--impairments balanced`` design, a block of ten subjects: two healthy, three with a
stiff knee, two with a hemiparetic asymmetry, two with both (the hemiparetic pattern), one with
an impairment of both sides (shuffling, wide base, forward lean) or a lateral lean. The sides
alternate within a block and from one block to the next, so every two blocks carry each
one-sided impairment on the left and on the right in equal shares (an odd number of blocks
leaves one more on one side). The held-out split of the same command is drawn after the
training subjects from the same generator, so this design draws other held-out subjects than
the default for one ``--seed``."""

BALANCED_HEIGHTS_M = (1.45, 1.95)
BALANCED_MAGNITUDE = (0.3, 0.9)


def draw_balanced_scenario(rng: np.random.Generator, seed: int, index: int, *,
                           duration_s: float) -> Scenario:
    """The ``index``-th subject of the balanced design (:data:`BALANCED_BLOCK`).

    Magnitudes are drawn in :data:`BALANCED_MAGNITUDE`, heights in :data:`BALANCED_HEIGHTS_M`;
    speed, path, body width and the rig as :func:`draw_scenario`.
    """
    kinds = BALANCED_BLOCK[index % len(BALANCED_BLOCK)]
    side = SIDES[(index + index // len(BALANCED_BLOCK)) % 2]
    if kinds == ("other",):
        kinds = (str(rng.choice(["shuffling", "wide_base", "forward_lean", "lateral_lean"])),)
    impairments = {k: float(np.round(rng.uniform(*BALANCED_MAGNITUDE), 2)) for k in kinds}
    height = float(rng.uniform(*BALANCED_HEIGHTS_M))
    return draw_scenario(rng, seed, duration_s=duration_s, height_m=height,
                         impairments=impairments, impaired_side=side)


def main() -> None:
    """Simulate and cache the train and test splits."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--train", type=int, default=32, help="training sessions")
    ap.add_argument("--test", type=int, default=4, help="held-out test sessions")
    ap.add_argument("--duration-s", type=float, default=8.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--first-train-seed", type=int, default=1000,
                    help="seed of the first training subject (new subjects for a larger set)")
    ap.add_argument("--first-test-seed", type=int, default=9000,
                    help="seed of the first held-out subject (another one gives a validation "
                    "split of new subjects, to choose between models on)")
    ap.add_argument("--rigs-at-edges-fraction", type=float, default=0.0,
                    help="share of training subjects whose every camera-mounting offset sits at "
                    "an edge of its range (where uniformly drawn rigs are few)")
    ap.add_argument("--test-rigs-at-edges", action="store_true",
                    help="also cache the held-out subjects with every camera-mounting offset at "
                    "an edge of its range, into OUT/test-edges/")
    ap.add_argument("--impairments", choices=("drawn", "balanced"), default="drawn",
                    help="training subjects' impairments: drawn at random (45 %% impaired, as "
                    "the v2-v5 sets), or the balanced design (80 %% impaired: stiff knee, "
                    "asymmetry and both, each on the left and the right in equal shares; "
                    "heights 1.45-1.95 m)")
    ap.add_argument("--only", choices=("train", "test", "test-edges"), action="append",
                    default=None,
                    help="simulate only these splits (repeatable); the others are still drawn, "
                    "so that the held-out draws stay those of the full command")
    ap.add_argument("--keep-bags", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    try:
        simulate_training_set(args)
    except GaitlabError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


def simulate_training_set(args: argparse.Namespace) -> None:
    """Simulate the planned sessions that are not cached yet, then write the manifest."""
    if not 0.0 <= args.rigs_at_edges_fraction <= 1.0:
        raise GaitlabError(
            f"--rigs-at-edges-fraction must be in [0, 1], got {args.rigs_at_edges_fraction}"
        )
    last_train = args.first_train_seed + args.train - 1
    first_test, last_test = args.first_test_seed, args.first_test_seed + args.test - 1
    if args.train > 0 and args.test > 0 and args.first_train_seed <= last_test and (
        last_train >= first_test
    ):
        raise GaitlabError(
            f"--first-train-seed {args.first_train_seed} with --train {args.train} reaches the "
            f"held-out seeds {first_test}–{last_test}: start the training seeds elsewhere"
        )
    rng = np.random.default_rng(args.seed)
    plan = []
    for i in range(args.train):
        seed = args.first_train_seed + i
        scen = (draw_balanced_scenario(rng, seed, i, duration_s=args.duration_s)
                if args.impairments == "balanced"
                else draw_scenario(rng, seed, duration_s=args.duration_s))
        # its own generator, so that the fraction leaves every other draw as it was
        if np.random.default_rng([args.seed, seed]).random() < args.rigs_at_edges_fraction:
            scen = dataclasses.replace(scen, rig_at_edges=True)
        plan.append(("train", scen))
    # Held-out subjects: their own seeds, heights spread over the range, widths off-centre.
    test_heights = np.linspace(1.53, 1.92, max(1, args.test))
    test_widths = np.resize([0.85, 1.18, 0.95, 1.1], max(1, args.test))
    for i in range(args.test):
        scen = draw_scenario(
            rng,
            args.first_test_seed + i,
            duration_s=args.duration_s,
            height_m=float(test_heights[i]),
            body_width=float(test_widths[i]),
        )
        plan.append(("test", scen))
        if args.test_rigs_at_edges:
            # the same subjects and walks, each camera mounting at the edges of its range
            plan.append(("test-edges", dataclasses.replace(scen, rig_at_edges=True)))
    if args.only:
        plan = [(split, scen) for split, scen in plan if split in args.only]
    bags = args.out / "bags"
    bags.mkdir(parents=True, exist_ok=True)
    manifest = _earlier_manifest(args.out)
    for split, scen in plan:
        cache = args.out / split / f"sim{scen.seed:05d}"
        if cache.exists():
            _check_cached_scenario(cache, scen)
    for split, scen in plan:
        name = f"sim{scen.seed:05d}"
        cache = args.out / split / name
        manifest[(split, name)] = {"split": split, "name": name, "scenario": scen.to_dict()}
        if cache.exists():
            continue
        bag = bags / (f"{name}-edges.bag" if split == "test-edges" else f"{name}.bag")
        simulate_session(bag, scen, overwrite=True, workers=args.workers, progress=False)
        cache_simulated_session(bag, cache, overwrite=True)
        if not args.keep_bags:
            bag.unlink()
            shutil.rmtree(truth_path(bag), ignore_errors=True)
        log.info("%s/%s done", split, name)
    write_text_atomic(args.out / "manifest.json", json.dumps(list(manifest.values()), indent=2))


def _earlier_manifest(out: Path) -> dict[tuple[str, str], dict[str, Any]]:
    """The entries of an earlier run into ``out`` whose caches are still there, by split and name.

    A run that adds subjects (``--train 49 --test 0`` after ``--train 48 --test 8``) keeps the
    held-out entries of the first in the manifest.
    """
    path = out / "manifest.json"
    if not path.is_file():
        return {}
    try:
        entries = json.loads(path.read_text())
        return {
            (e["split"], e["name"]): e
            for e in entries
            if (out / e["split"] / e["name"]).is_dir()
        }
    except (ValueError, TypeError, KeyError) as err:
        raise GaitlabError(
            f"{path}: not a dataset manifest ({err}); remove it or use another OUT"
        ) from None


def _check_cached_scenario(cache: Path, scen: Scenario) -> None:
    """Refuse a cached session simulated from another scenario than the one planned for it."""
    try:
        cached = json.loads((cache / SESSION_FILE).read_text())["scenario"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise GaitlabError(
            f"{cache / SESSION_FILE}: no readable scenario ({type(err).__name__}: {err}); "
            "remove that folder (a cache cut short) or use another OUT"
        ) from None
    planned = json.loads(json.dumps(scen.to_dict()))
    differing = sorted(k for k in set(cached) | set(planned) if cached.get(k) != planned.get(k))
    if differing:
        key = differing[0]
        raise GaitlabError(
            f"{cache} was simulated from another scenario ({key}: cached {cached.get(key)!r}, "
            f"planned {planned.get(key)!r}); these options draw other subjects: use another OUT "
            "or remove that folder"
        )


if __name__ == "__main__":
    main()
