"""The pipeline's measurement error per side and of the symmetry indices (report intervals).

Usage::

    .venv/bin/python benchmarks/measure_side_error.py [--cache data-cache/side-error]
        [--duration-s 20] [--models DIR] [--knees shank_depth|lifted] [--write]
        [--with-caches data-cache/impairment …] [--label NAME]

Simulates a fixed set of held-out sessions (seeds 9600…, subjects never trained on, validated
on or tested) that carry one-sided impairments on each side in equal shares (stiff knee,
hemiparetic asymmetry, both) beside healthy walks, of 1.55–1.90 m subjects; analyses each with
``gaitlab analyze`` (the shipped models unless ``--models``); and compares the session means
of the matched valid cycles with the truth, per side: the signed error of step length,
stance and knee range of motion (stored in their ``cycles.csv`` columns' units: m, pp, deg;
printed in the report's: cm, pp, °), and of their symmetry indices (pp).

Prints each session's errors, then per parameter and side the bias, SD, RMS and the 95 %
measurement uncertainty ``u95 = 1.96 × RMS`` (bias included: a coverage interval for one
session's error, assuming normal errors). ``--write`` stores them, with the models' hashes, the
scenarios and this command, in ``gaitlab/data/models/measurement_error.json``: the report
combines them with each session's own cycle-to-cycle spread (:mod:`gaitlab.report.uncertainty`).
``--with-caches`` adds the held-out sessions ``benchmarks/impairment_table.py`` analysed with
the same knees (its design, 20–30 s; listed in the record's ``also_sessions``).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from gaitlab.analyze import AnalyzeConfig, analyze_session, model_hashes
from gaitlab.evaluation.accuracy import compare_to_truth
from gaitlab.io.atomic import write_text_atomic
from gaitlab.report.keytable import KEY_PARAMETERS
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session

OUT = Path(__file__).resolve().parent.parent / "gaitlab" / "data" / "models" / (
    "measurement_error.json"
)

# (seed, height m, speed m/s, path, impairments, impaired side)
SESSIONS: tuple[tuple[int, float, float, str, dict[str, float], str], ...] = (
    (9600, 1.55, 0.40, "straight", {}, "right"),
    (9601, 1.90, 0.60, "left", {}, "right"),
    (9602, 1.72, 0.50, "straight", {"stiff_knee": 0.7}, "right"),
    (9603, 1.65, 0.45, "right", {"stiff_knee": 0.7}, "left"),
    (9604, 1.80, 0.50, "straight", {"asymmetry": 0.7}, "right"),
    (9605, 1.60, 0.40, "left", {"asymmetry": 0.7}, "left"),
    (9606, 1.75, 0.35, "right", {"stiff_knee": 0.4, "asymmetry": 0.4}, "right"),
    (9607, 1.85, 0.55, "straight", {"stiff_knee": 0.4, "asymmetry": 0.4}, "left"),
)
PARAMETERS = (("step_length_m", "m"), ("stance_pct", "pp"), ("knee_rom_deg", "deg"))
"""The measures, in their cycles.csv columns' own units (what the file stores)."""
DISPLAY_SCALE = {p.column: p.scale for p in KEY_PARAMETERS}
"""The report's display unit per column (compare_gait's figures are in it): cm for lengths."""


def scenarios(duration_s: float) -> list[Scenario]:
    return [
        Scenario(seed=seed, height_m=h, speed_m_s=v, path=path, impairments=imp,
                 impaired_side=side, duration_s=duration_s)
        for seed, h, v, path, imp, side in SESSIONS
    ]


def session_errors(gait: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Signed errors (estimate − truth) of one session: per parameter, left, right and SI."""
    out: dict[str, dict[str, float]] = {}
    for name, _unit in PARAMETERS:
        entry = gait.get(name, {}).get("by_side", {})
        scale = DISPLAY_SCALE[name]  # back from the display unit to the column's own
        errors = {side: (v["estimate_mean"] - v["truth_mean"]) / scale
                  for side, v in entry.items()}
        si = gait.get(f"symmetry_index_{name}")
        if si is not None and math.isfinite(si["estimate"]) and math.isfinite(si["truth"]):
            errors["symmetry_index"] = si["estimate"] - si["truth"]
        out[name] = errors
    return out


def cached_errors(cache: Path, label: str) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """Each session analysed in an ``impairment_table.py`` cache: its scenario and its errors.

    The analyses are the folders ``s<seed>.<label>.gaitlab``. A session whose metrics failed
    (no cycles) is left out, as it would be here.
    """
    out = []
    for folder in sorted(cache.glob(f"s*.{label}.gaitlab")):
        if folder.name.split(".", 1)[1] != f"{label}.gaitlab":  # not s<seed>.<other>.<label>
            continue
        truth = cache / f"{folder.name.split('.')[0]}.truth"
        gait = compare_to_truth(folder, truth).get("gait")
        if gait:
            scenario = json.loads((truth / "scenario.json").read_text("utf-8"))["scenario"]
            out.append((scenario, session_errors(gait)))
    return out


def summarise(errors: list[dict[str, dict[str, float]]]) -> dict[str, Any]:
    """Bias, SD, RMS and u95 per parameter and side (and symmetry index) over the sessions."""
    out: dict[str, Any] = {}
    for name, unit in PARAMETERS:
        out[name] = {"unit": unit}
        for part in ("left", "right", "symmetry_index"):
            values = [e[name][part] for e in errors if part in e[name]]
            if len(values) < 2:
                continue
            rms = math.sqrt(sum(v * v for v in values) / len(values))
            out[name][part] = {
                "n_sessions": len(values),
                "bias": round(statistics.fmean(values), 5),
                "sd": round(statistics.stdev(values), 5),
                "rms": round(rms, 5),
                "u95": round(1.96 * rms, 5),
            }
        out[name]["symmetry_index_unit"] = "pp"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=Path("data-cache/side-error"))
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--knees", default=AnalyzeConfig.knees,
                    help="shank_depth (default) or lifted: compare the two knee methods")
    ap.add_argument("--write", action="store_true",
                    help=f"store the figures in {OUT.relative_to(OUT.parents[3])}")
    ap.add_argument("--with-caches", type=Path, nargs="*", default=[],
                    help="also the held-out sessions benchmarks/impairment_table.py simulated "
                         "and analysed with the same --knees in these caches")
    ap.add_argument("--label", default=None,
                    help="the cached analyses' name there, s<seed>.<label>.gaitlab (default: "
                         "the knee method; as impairment_table.py's --label)")
    args = ap.parse_args()
    config = AnalyzeConfig(model_dir=str(args.models) if args.models else None,
                           knees=args.knees, report_formats=())
    args.cache.mkdir(parents=True, exist_ok=True)
    errors = []
    t0 = time.perf_counter()
    for sc in scenarios(args.duration_s):
        bag = args.cache / f"s{sc.seed}.bag"
        if not bag.exists():
            simulate_session(bag, sc, compressed=True, progress=False)
        out = args.cache / f"s{sc.seed}.gaitlab"
        analyze_session(bag, out, config=config, overwrite=out.exists(), progress=False)
        gait = compare_to_truth(out, bag.with_suffix(".truth"))["gait"]
        e = session_errors(gait)
        errors.append(e)
        imp = ", ".join(f"{k} {v:g} {sc.impaired_side}" for k, v in sc.impairments.items())
        print(f"{sc.seed} ({sc.height_m:.2f} m, {imp or 'healthy'}): " + "; ".join(
            f"{name} " + " ".join(
                f"{k[0] if k != 'symmetry_index' else 'SI'} "
                f"{v * (1.0 if k == 'symmetry_index' else DISPLAY_SCALE[name]):+.1f}"
                for k, v in e[name].items())
            for name, _ in PARAMETERS
        ) + " (report units)", flush=True)
    also = []
    for cache in args.with_caches:
        cached = cached_errors(cache, args.label or args.knees)
        errors.extend(e for _, e in cached)
        also.append({"cache": str(cache), "sessions": [sc for sc, _ in cached]})
        print(f"{cache}: {len(cached)} sessions", flush=True)
    table = summarise(errors)
    print(f"\n{len(errors)} sessions in {time.perf_counter() - t0:.0f} s")
    for name, entry in table.items():
        for part in ("left", "right", "symmetry_index"):
            if part in entry:
                e = entry[part]
                k = 1.0 if part == "symmetry_index" else DISPLAY_SCALE[name]
                print(f"{name:14s} {part:15s} bias {k * e['bias']:+6.2f}  sd {k * e['sd']:5.2f}"
                      f"  u95 {k * e['u95']:5.2f} (report units)")
    if args.write:
        record = {
            "what": "measurement error of the pose pipeline through gaitlab analyze, per side "
                    "and of the symmetry indices: signed error of a session's mean over its "
                    "matched valid cycles (estimate − truth), over held-out simulated sessions",
            "u95": "1.96 × RMS of the per-session errors (bias included)",
            "units": "each parameter's cycles.csv column unit (step_length_m: m; stance_pct: "
                     "pp; knee_rom_deg: deg); symmetry indices: pp",
            "models_sha256": model_hashes(config),
            "knees": args.knees,
            "cached_label": args.label or args.knees,
            "duration_s": args.duration_s,
            "sessions": [sc.to_dict() for sc in scenarios(args.duration_s)],
            "also_sessions": also,
            "command": " ".join(["benchmarks/measure_side_error.py", *sys.argv[1:]]),
            "parameters": table,
        }
        write_text_atomic(OUT, json.dumps(record, indent=1) + "\n")
        print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
