"""Accuracy of ``analyze``'s first half (bag → filtered 3D trajectories) on held-out subjects.

Usage::

    .venv/bin/python benchmarks/eval_analyze_accuracy.py [--sessions 4] [--duration-s 12]
        [--cache DIR] [--models DIR] [--manifest data-cache/sim-v1/manifest.json]
        [--rig-at-edges] [--reuse]

Simulates held-out sessions at 30 fps (by default the test-split subjects of the shipped
models' training set: their seeds and body parameters were never seen in training; read from
the dataset manifest when it is there, else drawn from seeds 9000…), runs the pose stages once
per session, and applies each temporal filter to the same raw trajectories. Prints, per filter,
MPJPE (pelvis-aligned) and A-MPJPE in mm, PCK@75 mm, and the jitter (mean frame-to-frame
acceleration, m/s²) of the estimate and of the truth; plus the gait parameters of the default
filter's cycles against the true ones, once as analyze computed them and once with the other
``--segment-fit`` setting (from the same raw trajectories), in the table of the pose-model
targets: per session the median |error| over matched valid cycles of knee ROM, step length,
stance and trunk inclination, the |error| of the step-length and stance symmetry indices, and
the median |error| of heel strikes; then the median over sessions.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pandas as pd

from gaitlab import skeleton
from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.analyze.pipeline import (
    filter_track,
    fit_segments,
    model_hashes,
    odometry_table,
    session_gait,
)
from gaitlab.batch.resume import input_checksum, read_run_json, resume_decision
from gaitlab.evaluation.accuracy import align_to_truth, compare_events, compare_gait, track_errors
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session
from gaitlab.simulate.truth import SCENARIO_FILE, TRAJECTORIES_FILE, truth_path

FILTERS = {
    "raw (none)": AnalyzeConfig(filter="none"),
    "one_euro (fc_min 1.5 Hz, beta 0.15)": AnalyzeConfig(filter="one_euro"),
    "lowpass (Butterworth 6 Hz, zero-phase)": AnalyzeConfig(filter="lowpass"),
}


def _scenarios(manifest: Path, n: int, duration_s: float, *, edges: bool) -> list[Scenario]:
    out: list[Scenario] = []
    if manifest.is_file():
        for entry in json.loads(manifest.read_text()):
            if entry.get("split") == "test":
                sc = Scenario.from_dict(entry["scenario"])
                out.append(dataclasses.replace(sc, fps=30.0, duration_s=duration_s))
    seed = 9000 + len(out)
    while len(out) < n:
        out.append(Scenario(seed=seed, duration_s=duration_s))
        seed += 1
    return [dataclasses.replace(sc, rig_at_edges=edges) for sc in out[:n]]


TARGET_COLUMNS = (
    ("knee ROM °", "knee_rom_deg", "median_abs_error"),
    ("step length cm", "step_length_m", "median_abs_error"),
    ("stance pp", "stance_pct", "median_abs_error"),
    ("SI step pp", "symmetry_index_step_length_m", "abs_error"),
    ("SI stance pp", "symmetry_index_stance_pct", "abs_error"),
    ("trunk °", "trunk_inclination_sagittal_deg", "median_abs_error"),
)


def bag_odometry(bag: Path, origin_ns: int) -> pd.DataFrame | None:
    """The bag's odometry on the analysis' time base, as analyze hands it to the metrics."""
    from gaitlab.bags.odometry import read_odometry
    from gaitlab.bags.read import SessionReader

    reader = SessionReader(bag)
    reader.open()
    try:
        return odometry_table(read_odometry(reader), origin_ns)
    finally:
        reader.close()


def gait_against_truth(
    raw: pd.DataFrame, truth_dir: Path, shift_s: float, odometry: pd.DataFrame | None, *,
    segment_fit: bool, min_cycle_conf: float,
) -> dict[str, Any]:
    """The filter and metrics of analyze, the knee fit on or off, against the truth.

    From analyze's own raw trajectories, with its metrics step (:func:`session_gait`: event
    options, validity, gaps) and the bag's odometry.
    """
    t, kp, conf = skeleton.table_to_keypoints(raw)
    cfg = AnalyzeConfig(segment_fit=segment_fit)
    filtered, _ = fit_segments(filter_track(t, kp, config=cfg)[0], config=cfg, warnings=[])
    table = skeleton.keypoints_to_table(t, filtered, conf=conf)
    gait = session_gait(table, odometry, config=cfg, min_cycle_conf=min_cycle_conf)
    valid = gait.cycles[gait.cycles["valid"].astype(bool)]
    out = compare_gait(valid, pd.read_csv(truth_dir / "cycles.csv"), shift_s=shift_s)
    out["events"] = compare_events(
        gait.events, pd.read_csv(truth_dir / "events.csv"), shift_s=shift_s
    )
    return out


def target_row(g: dict[str, Any]) -> list[float]:
    """One session's figures in the order of :data:`TARGET_COLUMNS`, then heel strike ms."""
    row = [g[key][field] if key in g else float("nan") for _, key, field in TARGET_COLUMNS]
    return [*row, g["events"]["heel_strike"]["median_abs_ms"]]


def print_targets(title: str, rows: list[tuple[str, list[float]]]) -> None:
    names = [c[0] for c in TARGET_COLUMNS] + ["heel strike ms"]
    print(f"\n{title}")
    print("| session | cycles | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 2) + "|")
    for label, values in rows:
        print(f"| {label} | " + " | ".join(f"{v:.1f}" for v in values) + " |")
    med = [statistics.median(r[1][i + 1] for r in rows) for i in range(len(names))]
    print("| median | | " + " | ".join(f"{v:.1f}" for v in med) + " |")


def _earlier_run(out: Path, bag: Path, cfg: AnalyzeConfig) -> dict[str, Any] | None:
    """run.json of a complete analysis of this bag with these options and models, else None.

    The checks of ``gaitlab batch``'s resume (:func:`gaitlab.batch.resume.resume_decision`):
    outputs complete, the same input bytes, options fingerprint and model hashes.
    """
    decision = resume_decision(
        out, input_sha256=input_checksum(bag), config_fingerprint=cfg.fingerprint(),
        model_sha256=model_hashes(cfg), metadata={},
    )
    return None if decision.run else read_run_json(out)


def _check_cached_bag(bag: Path, sc: Scenario) -> None:
    """Refuse a cached bag simulated from another scenario (cache named by seed only)."""
    try:
        cached = json.loads((truth_path(bag) / SCENARIO_FILE).read_text())["scenario"]
    except (OSError, ValueError, KeyError) as err:
        raise SystemExit(f"error: cached {bag} has no readable truth scenario.json: {err}") from err
    want = sc.to_dict()
    differ = [k for k in ("seed", "duration_s", "fps", "rig_at_edges") if cached.get(k) != want[k]]
    if differ:
        raise SystemExit(
            f"error: cached {bag} was simulated with other {', '.join(differ)} "
            f"({', '.join(f'{k}={cached.get(k)!r}' for k in differ)}): use another --cache"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=4)
    ap.add_argument("--duration-s", type=float, default=12.0)
    ap.add_argument("--cache", type=Path, default=Path("data-cache/accuracy"))
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--manifest", type=Path, default=Path("data-cache/sim-v1/manifest.json"))
    ap.add_argument("--reuse", action="store_true",
                    help="take a session's analysis in the cache when the same models made it")
    ap.add_argument("--rig-at-edges", action="store_true",
                    help="every session's camera mounting at the edges of the simulator's range")
    args = ap.parse_args()
    if args.sessions < 1:
        ap.error(f"--sessions must be at least 1, got {args.sessions}")
    if not 1.0 <= args.duration_s <= 3600.0:
        ap.error(f"--duration-s must be within 1–3600 s, got {args.duration_s}")
    args.cache.mkdir(parents=True, exist_ok=True)
    rows: dict[str, list[dict[str, Any]]] = {k: [] for k in FILTERS}
    gait_rows = []
    targets: dict[bool, list[tuple[str, list[float]]]] = {True: [], False: []}
    for sc in _scenarios(args.manifest, args.sessions, args.duration_s, edges=args.rig_at_edges):
        bag = args.cache / f"heldout_{sc.seed}.bag"
        if not bag.exists():
            simulate_session(bag, sc, compressed=True, progress=False)
        else:
            _check_cached_bag(bag, sc)
        out = args.cache / f"heldout_{sc.seed}.gaitlab"
        cfg = AnalyzeConfig(
            model_dir=str(args.models) if args.models else None, filter="lowpass",
            report_formats=(),
        )
        earlier = _earlier_run(out, bag, cfg) if args.reuse else None
        if earlier is not None:
            result = SimpleNamespace(run=earlier)
        else:
            result = analyze_session(bag, out, config=cfg, overwrite=True, progress=False)
        truth_dir = truth_path(bag)
        truth = pd.read_csv(truth_dir / TRAJECTORIES_FILE)
        start_ns = json.loads((truth_dir / SCENARIO_FILE).read_text())["start_stamp_ns"]
        shift = (result.run["time_origin_ns"] - start_ns) * 1e-9
        raw = pd.read_csv(out / "trajectories_raw.csv")
        t, kp, conf = skeleton.table_to_keypoints(raw)
        for name, fcfg in FILTERS.items():
            filtered, _ = filter_track(t, kp, config=fcfg)
            est, gt = align_to_truth(
                skeleton.keypoints_to_table(t, filtered, conf=conf), truth, shift_s=shift
            )
            rows[name].append(track_errors(est, gt))
        if (out / "cycles.csv").is_file():
            cycles = pd.read_csv(out / "cycles.csv")
            valid = cycles[cycles["valid"].astype(str).str.lower().isin(["true", "1"])]
            gait_rows.append(
                compare_gait(valid, pd.read_csv(truth_dir / "cycles.csv"), shift_s=shift)
            )
        odometry = bag_odometry(bag, result.run["time_origin_ns"])
        for fit in (True, False):
            g = gait_against_truth(raw, truth_dir, shift, odometry, segment_fit=fit,
                                   min_cycle_conf=result.run["min_cycle_conf"])
            label = f"{sc.seed} ({sc.path}, {sc.speed_m_s:.2f} m/s, {sc.height_m:.2f} m)"
            targets[fit].append((label, [float(g["matched"]), *target_row(g)]))
    print(f"held-out sessions: {args.sessions} × {args.duration_s:.0f} s at 30 fps (compressed)")
    print("| filter | MPJPE (mm) | A-MPJPE (mm) | PCK@75 (%) | jitter (m/s²) | truth jitter |")
    print("|---|---|---|---|---|---|")
    for name, rs in rows.items():

        def med(key: str, rs: list[dict[str, Any]] = rs) -> float:
            return statistics.median(r[key] for r in rs)

        print(
            f"| {name} | {med('mpjpe_mm'):.1f} | {med('a_mpjpe_mm'):.1f} | "
            f"{med('pck75_pct'):.1f} | {med('jitter_m_s2'):.2f} | {med('truth_jitter_m_s2'):.2f} |"
        )
    print("(medians over sessions)")
    print("\ngait parameters, default filter (valid cycles matched to the true ones):")
    for g in gait_rows:
        parts = [f"{g['matched']}/{g['true']} cycles"]
        for k, v in g.items():
            if isinstance(v, dict) and "estimate_mean" in v:
                parts.append(
                    f"{k} {v['estimate_mean']:.1f} vs {v['truth_mean']:.1f} {v['unit']} "
                    f"(|err| {v['mean_abs_error']:.1f})"
                )
        print("  " + "; ".join(parts))
    for fit, title in ((False, "targets, knees as estimated (--no-segment-fit)"),
                       (True, "targets, knees fitted to constant bone lengths (--segment-fit)")):
        print_targets(title, targets[fit])


if __name__ == "__main__":
    main()
