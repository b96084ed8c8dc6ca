"""Does the impairment show? The pose pipeline per side and per impairment, on held-out sessions.

Usage::

    .venv/bin/python benchmarks/impairment_table.py [--cache data-cache/impairment]
        [--duration-s 30] [--workers 2] [--knees shank_depth|lifted] [--models DIR]
        [--simulate-only] [--json OUT.json] [--label NAME]

Simulates 16 held-out sessions (seeds 9800–9815: subjects never trained on, validated on or
used to choose a constant) of 1.50–1.95 m subjects: a stiff knee of 0.3, 0.5, 0.7 and 0.8 on
each side, a hemiparetic asymmetry of 0.5 and 0.8 on each side, both together on each side,
and two healthy walks; five of them with every mounting offset at the edge of its range
(``Scenario.rig_at_edges``: the gait camera's pitch at ±8°, the steep end included). Analyses
each with ``gaitlab analyze`` (cached: the bags and the session folders stay in ``--cache``)
and compares it with its truth, per side.

Prints one row per session and side: the knee range of motion's median absolute error over
the matched valid cycles and the error of the session mean (°), the same of the ankle's ROM
(the simulated foot against the shank, :func:`gaitlab.simulate.truth.ankle_dorsiflexion_deg`),
the knee-ROM and step-length
symmetry indices' errors (pp; estimate and truth, signed L − R as
:func:`gaitlab.evaluation.accuracy.symmetry_index_pct`), the share of the true cycles matched by a
valid cycle (timing and steps) and by one that measured the knee; then the same grouped by
impairment, side, mounting and height. ``--json`` stores every figure.

The targets it checks (issue "the pipeline must show the impairment"): knee ROM ≤ 3° and ankle
ROM ≤ 4° per side; knee-ROM SI within 3 pp and of the right sign where the true asymmetry is
≥ 10 %; step-length SI within 3 pp; ≥ 95 % of the true cycles valid, ≥ 90 % with the knee. A
truth written before it had the ankle's ROM is rewritten from the regenerated motion.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pandas as pd

from gaitlab.analyze import AnalyzeConfig, analyze_session, model_hashes
from gaitlab.evaluation.accuracy import compare_to_truth
from gaitlab.io.atomic import write_text_atomic
from gaitlab.simulate.motion import generate_motion
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session
from gaitlab.simulate.truth import truth_path, write_truth_tables

# seed, height m, speed m/s, path, impairments, impaired side, mounting at the edges
SESSIONS: tuple[tuple[int, float, float, str, dict[str, float], str, bool], ...] = (
    (9800, 1.50, 0.40, "straight", {"stiff_knee": 0.3}, "right", False),
    (9801, 1.58, 0.45, "straight", {"stiff_knee": 0.3}, "left", True),
    (9802, 1.66, 0.50, "left", {"stiff_knee": 0.5}, "right", False),
    (9803, 1.74, 0.45, "straight", {"stiff_knee": 0.5}, "left", False),
    (9804, 1.82, 0.50, "straight", {"stiff_knee": 0.7}, "right", True),
    (9805, 1.90, 0.55, "right", {"stiff_knee": 0.7}, "left", False),
    (9806, 1.95, 0.50, "straight", {"stiff_knee": 0.8}, "right", False),
    (9807, 1.54, 0.40, "straight", {"stiff_knee": 0.8}, "left", True),
    (9808, 1.62, 0.45, "straight", {"asymmetry": 0.5}, "right", False),
    (9809, 1.70, 0.50, "right", {"asymmetry": 0.5}, "left", True),
    (9810, 1.78, 0.40, "straight", {"asymmetry": 0.8}, "right", False),
    (9811, 1.86, 0.50, "straight", {"asymmetry": 0.8}, "left", False),
    (9812, 1.93, 0.45, "straight", {"stiff_knee": 0.5, "asymmetry": 0.5}, "right", True),
    (9813, 1.52, 0.40, "left", {"stiff_knee": 0.5, "asymmetry": 0.5}, "left", False),
    (9814, 1.95, 0.60, "straight", {}, "right", False),
    (9815, 1.50, 0.35, "straight", {}, "right", False),
)

KNEE_ROM_MAX_DEG = 3.0
ANKLE_ROM_MAX_DEG = 4.0
SI_MAX_PP = 3.0
SI_SIGN_FROM_PCT = 10.0
VALID_MIN = 0.95
KNEE_VALID_MIN = 0.90


def scenarios(duration_s: float, seed_offset: int = 0) -> list[Scenario]:
    """The design's sessions, their seeds moved by ``seed_offset``.

    Another offset draws new subjects, rigs and walks of the same design: a validation split,
    a fresh test split.
    """
    return [
        Scenario(seed=seed + seed_offset, height_m=h, speed_m_s=v, path=path, impairments=imp,
                 impaired_side=side, rig_at_edges=edges, duration_s=duration_s)
        for seed, h, v, path, imp, side, edges in SESSIONS
    ]


def _simulate(bag: Path, scenario: Scenario) -> str:
    if not bag.exists():
        simulate_session(bag, scenario, compressed=True, progress=False, workers=1)
    return bag.name


def simulate_all(
    cache: Path, duration_s: float, workers: int, *, reverse: bool = False, seed_offset: int = 0
) -> None:
    """Every session's bag and truth in ``cache``: the missing ones, ``workers`` at a time.

    ``reverse``: the last first, for a second process filling the same cache.
    """
    cache.mkdir(parents=True, exist_ok=True)
    todo = [(cache / f"s{sc.seed}.bag", sc) for sc in scenarios(duration_s, seed_offset)]
    todo = todo[::-1] if reverse else todo
    todo = [(b, sc) for b, sc in todo if not b.exists()]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for name in pool.map(_simulate, *zip(*todo, strict=True)) if todo else ():
            print(f"simulated {name}", flush=True)


def refresh_truth(truth: Path, scenario: Scenario) -> None:
    """Rewrite a truth written before it had the ankle's ROM from the regenerated motion.

    The regenerated motion is the simulated one to the CSV's precision.
    """
    if "ankle_rom_deg" in pd.read_csv(truth / "cycles.csv", nrows=1).columns:
        return
    motion = generate_motion(scenario)
    write_truth_tables(truth, events=motion.events, cycles=motion.cycles)


def gait_camera_pitch_deg(truth: Path) -> float:
    scenario = json.loads((truth / "scenario.json").read_text("utf-8"))
    return float(scenario["rig_mounting"]["cameras"]["gait_camera"]["pitch_deg"])


def session_rows(sc: Scenario, folder: Path, truth: Path) -> list[dict[str, Any]]:
    """One row per side: the knee's errors, the symmetry indices' and the cycles kept."""
    gait = compare_to_truth(folder, truth).get("gait", {})
    cycles = pd.read_csv(folder / "cycles.csv") if (folder / "cycles.csv").is_file() else None
    true_cycles = pd.read_csv(truth / "cycles.csv")
    knee = gait.get("knee_rom_deg", {}).get("by_side", {})
    ankle = gait.get("ankle_rom_deg", {}).get("by_side", {})
    si_knee = gait.get("symmetry_index_knee_rom_deg", {})
    si_step = gait.get("symmetry_index_step_length_m", {})
    rows = []
    for side in ("left", "right"):
        n_true = int((true_cycles["side"] == side).sum())
        kept = knee.get(side, {})
        rows.append({
            "seed": sc.seed,
            "height_m": sc.height_m,
            "impairment": " + ".join(f"{k} {v:g}" for k, v in sc.impairments.items())
                          or "healthy",
            "impaired": bool(sc.impairments) and side == sc.impaired_side,
            "side": side,
            "mounting": "edges" if sc.rig_at_edges else "within",
            "gait_pitch_deg": gait_camera_pitch_deg(truth),
            "knee_rom_median_abs_deg": kept.get("median_abs_error", math.nan),
            "knee_rom_mean_error_deg": kept.get("estimate_mean", math.nan)
                                       - kept.get("truth_mean", math.nan),
            "knee_rom_truth_deg": kept.get("truth_mean", math.nan),
            "ankle_rom_median_abs_deg": ankle.get(side, {}).get("median_abs_error", math.nan),
            "ankle_rom_mean_error_deg": ankle.get(side, {}).get("estimate_mean", math.nan)
                                        - ankle.get(side, {}).get("truth_mean", math.nan),
            "knee_si_estimate_pp": si_knee.get("estimate", math.nan),
            "knee_si_truth_pp": si_knee.get("truth", math.nan),
            "step_si_estimate_pp": si_step.get("estimate", math.nan),
            "step_si_truth_pp": si_step.get("truth", math.nan),
            "valid_fraction": _matched_fraction(gait, side, "step_length_m", n_true),
            "knee_fraction": kept.get("n", 0) / n_true if n_true else math.nan,
            "failed": cycles is None,
        })
    return rows


def _matched_fraction(gait: dict[str, Any], side: str, name: str, n_true: int) -> float:
    n = gait.get(name, {}).get("by_side", {}).get(side, {}).get("n", 0)
    return n / n_true if n_true else math.nan


def _fmt(v: float, spec: str) -> str:
    return format(v, spec) if isinstance(v, float) and math.isfinite(v) else "n/a"


def print_rows(rows: list[dict[str, Any]]) -> None:
    print("seed  height impairment                      side  imp mount pitch | knee med  "
          "mean | ankle med mean | kneeSI est/true | stepSI est/true | valid knee")
    for r in rows:
        cells = [
            f"{r['seed']} {r['height_m']:.2f}  {r['impairment']:32s} {r['side']:5s} "
            f"{'*' if r['impaired'] else ' ':3s} {r['mounting']:6s}{r['gait_pitch_deg']:5.1f}",
            f"{_fmt(r['knee_rom_median_abs_deg'], '5.1f')} "
            f"{_fmt(r['knee_rom_mean_error_deg'], '+5.1f')}",
            f"{_fmt(r['ankle_rom_median_abs_deg'], '5.1f')} "
            f"{_fmt(r['ankle_rom_mean_error_deg'], '+5.1f')}",
            f"{_fmt(r['knee_si_estimate_pp'], '+6.1f')}/{_fmt(r['knee_si_truth_pp'], '+6.1f')}",
            f"{_fmt(r['step_si_estimate_pp'], '+5.1f')}/{_fmt(r['step_si_truth_pp'], '+5.1f')}",
            f"{_fmt(100 * r['valid_fraction'], '4.0f')} % "
            f"{_fmt(100 * r['knee_fraction'], '4.0f')} %",
        ]
        print(" | ".join(cells))


def markdown_rows(rows: list[dict[str, Any]]) -> str:
    """The per-session table of the model card (models/README.md), impaired sides in bold."""
    lines = ["| session | side | knee ROM median \\|err\\| ° (mean err) | ankle ROM median "
             "\\|err\\| ° | knee SI est / true pp | step SI est / true pp | cycles valid / "
             "with knee |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        first = r["side"] == "left"
        side = bool(r["impaired"])
        where = f"{r['impairment']} ({_impaired_side(rows, r)})" if r["impairment"] != "healthy" \
            else "healthy"
        head = (f"{r['seed']} {r['height_m']:.2f} m, {where}, pitch {r['gait_pitch_deg']:.0f}°"
                + (" (edges)" if r["mounting"] == "edges" else "")) if first else ""
        shared = (f"{_fmt(r['knee_si_estimate_pp'], '+.1f')} / "
                  f"{_fmt(r['knee_si_truth_pp'], '+.1f')} | "
                  f"{_fmt(r['step_si_estimate_pp'], '+.1f')} / "
                  f"{_fmt(r['step_si_truth_pp'], '+.1f')}") if first else "″ | ″"
        lines.append(
            f"| {head} | {'**' + r['side'] + '**' if side else r['side']} | "
            f"{_fmt(r['knee_rom_median_abs_deg'], '.1f')} "
            f"({_fmt(r['knee_rom_mean_error_deg'], '+.1f')}) | "
            f"{_fmt(r['ankle_rom_median_abs_deg'], '.1f')} | {shared} | "
            f"{_fmt(100 * r['valid_fraction'], '.0f')} % / "
            f"{_fmt(100 * r['knee_fraction'], '.0f')} % |"
        )
    return "\n".join(lines)


def _impaired_side(rows: list[dict[str, Any]], row: dict[str, Any]) -> str:
    return next(r["side"] for r in rows if r["seed"] == row["seed"] and r["impaired"])


def _median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return statistics.median(finite) if finite else math.nan


def groups(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The knee's median |error| (of the per-side medians) and the worst, per group of rows."""
    keys = {
        "impaired side": lambda r: r["impaired"],
        "side": lambda r: r["side"],
        "impairment": lambda r: r["impairment"].split(" ")[0] if r["impaired"] else "unimpaired",
        "mounting": lambda r: r["mounting"],
        "gait camera pitch": lambda r: "steeper than -45°" if r["gait_pitch_deg"] < -45
                                        else "-45° or shallower",
        "height": lambda r: "< 1.65 m" if r["height_m"] < 1.65
                            else ("1.65–1.80 m" if r["height_m"] <= 1.80 else "> 1.80 m"),
    }
    out: dict[str, dict[str, Any]] = {}
    for name, key in keys.items():
        by: dict[str, list[dict[str, Any]]] = {}
        for r in rows:
            by.setdefault(str(key(r)), []).append(r)
        out[name] = {
            label: {
                "n_sides": len(members),
                "knee_rom_median_abs_deg": _median([m["knee_rom_median_abs_deg"] for m in members]),
                "knee_rom_worst_deg": max((m["knee_rom_median_abs_deg"] for m in members
                                           if math.isfinite(m["knee_rom_median_abs_deg"])),
                                          default=math.nan),
                "ankle_rom_median_abs_deg": _median(
                    [m["ankle_rom_median_abs_deg"] for m in members]),
                "valid_fraction_min": min(m["valid_fraction"] for m in members),
                "knee_fraction_min": min(m["knee_fraction"] for m in members),
            }
            for label, members in sorted(by.items())
        }
    return out


def _share(flags: list[bool]) -> str:
    return f"{sum(flags)} of {len(flags)}"


def targets(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Each of the issue's targets: met on how many sides / sessions."""
    sessions = {r["seed"]: r for r in rows if r["side"] == "left"}
    knee_ok = [r["knee_rom_median_abs_deg"] <= KNEE_ROM_MAX_DEG for r in rows]
    ankle_ok = [r["ankle_rom_median_abs_deg"] <= ANKLE_ROM_MAX_DEG for r in rows]
    asym = [r for r in sessions.values() if abs(r["knee_si_truth_pp"]) >= SI_SIGN_FROM_PCT]
    si_ok = [abs(r["knee_si_estimate_pp"] - r["knee_si_truth_pp"]) <= SI_MAX_PP
             and r["knee_si_estimate_pp"] * r["knee_si_truth_pp"] > 0 for r in asym]
    sign_ok = [r["knee_si_estimate_pp"] * r["knee_si_truth_pp"] > 0 for r in asym]
    step_ok = [abs(r["step_si_estimate_pp"] - r["step_si_truth_pp"]) <= SI_MAX_PP
               for r in sessions.values()]
    return {
        "knee_rom_le_3deg_sides": _share(knee_ok),
        "ankle_rom_le_4deg_sides": _share(ankle_ok),
        "knee_si_within_3pp_right_sign_sessions": _share(si_ok),
        "knee_si_right_sign_sessions": _share(sign_ok),
        "step_si_within_3pp_sessions": _share(step_ok),
        "valid_ge_95pct_sides": _share([r["valid_fraction"] >= VALID_MIN for r in rows]),
        "knee_ge_90pct_sides": _share([r["knee_fraction"] >= KNEE_VALID_MIN for r in rows]),
        "left_vs_right_median_deg": {
            side: _median([r["knee_rom_median_abs_deg"] for r in rows if r["side"] == side])
            for side in ("left", "right")
        },
    }


def _analysed_as(folder: Path, config: AnalyzeConfig) -> bool:
    """Whether ``folder`` holds an analysis of this configuration and analysis revision.

    Compared through its run.json's ``config_fingerprint``: a cached analysis of an older
    gaitlab is done again.
    """
    try:
        run = json.loads((folder / "run.json").read_text("utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(run, dict) and run.get("config_fingerprint") == config.fingerprint()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=Path("data-cache/impairment"))
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=2, help="sessions simulated at once")
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--knees", default=AnalyzeConfig.knees)
    ap.add_argument("--simulate-only", action="store_true")
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="new subjects of the same design: 100 for the validation split 9900-, "
                         "200 for a fresh test split 10000-")
    ap.add_argument("--reverse", action="store_true",
                    help="simulate the last sessions first (a second process on one cache)")
    ap.add_argument("--json", type=Path, default=None, help="store every figure here")
    ap.add_argument("--markdown", action="store_true",
                    help="also print the per-session table as the model card has it")
    ap.add_argument("--label", default=None,
                    help="the analysed folders' name, s<seed>.<label>.gaitlab (default: the "
                         "knee method, followed by the models folder's name with --models, so "
                         "that other models never read another's cached analyses)")
    args = ap.parse_args()
    label = args.label or (f"{args.knees}.{args.models.name}" if args.models else args.knees)
    t0 = time.perf_counter()
    simulate_all(args.cache, args.duration_s, args.workers, reverse=args.reverse,
                 seed_offset=args.seed_offset)
    print(f"bags ready in {time.perf_counter() - t0:.0f} s", flush=True)
    if args.simulate_only:
        return
    config = AnalyzeConfig(model_dir=str(args.models) if args.models else None,
                           knees=args.knees, report_formats=())
    rows: list[dict[str, Any]] = []
    for sc in scenarios(args.duration_s, args.seed_offset):
        bag = args.cache / f"s{sc.seed}.bag"
        out = args.cache / f"s{sc.seed}.{label}.gaitlab"
        if not _analysed_as(out, config):
            analyze_session(bag, out, config=config, overwrite=out.exists(), progress=False)
        refresh_truth(truth_path(bag), sc)
        rows.extend(session_rows(sc, out, truth_path(bag)))
    print_rows(rows)
    if args.markdown:
        print(markdown_rows(rows))
    summary = {"groups": groups(rows), "targets": targets(rows)}
    print(json.dumps(summary, indent=1))
    if args.json:
        record = {
            "command": " ".join(["benchmarks/impairment_table.py", *sys.argv[1:]]),
            "models_sha256": model_hashes(config),
            "knees": args.knees,
            "duration_s": args.duration_s,
            "rows": rows,
            **summary,
        }
        write_text_atomic(args.json, json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
