"""The README's generated figures: written from the JSON the evaluations and benchmarks leave.

    .venv/bin/python scripts/readme_figures.py          # rewrite README.md's generated blocks
    .venv/bin/python scripts/readme_figures.py --check  # exit 1 when README.md differs

Each block sits between ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->`` in README.md and
is made from one source:

- ``pose-models``: ``gaitlab/data/models/evaluation.json`` (``gaitlab train evaluate`` on the
  held-out subjects, written with the shipped models);
- ``analyze-speed``: ``docs/bench_analyze.json`` (``benchmarks/bench_analyze.py --json``);
- ``soak-batch``: ``docs/soak_batch.json`` (``benchmarks/soak_batch.py --json``).

A figure is never typed into a block by hand: rerun the evaluation or benchmark, then this
script; ``tests/test_readme_figures.py`` fails while README.md and the sources disagree.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
EVALUATION = ROOT / "gaitlab" / "data" / "models" / "evaluation.json"
SOAK = ROOT / "docs" / "soak_batch.json"
SPEED = ROOT / "docs" / "bench_analyze.json"

#: evaluation.json's rows, as the README names them, in its order.
POSE_ROWS: tuple[tuple[str, str], ...] = (
    ("default model", "shipped models"),
    ("GT 2D + 3D-Stage", "3D-Stage on the true 2D keypoints (its own share of the error)"),
    ("image removed", "2D-Stage without the grayscale image (depth only)"),
    ("depth removed", "2D-Stage without the depth (image only)"),
    ("Projection_Raw", "Projection_Raw (back-projected measured depth, no 3D-Stage)"),
)
POSE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("mpjpe_2d_px", "MPJPE_2D px (224×128)", "{:.2f}"),
    ("pck_2d_6px", "PCK_2D@6", "{:.1f} %"),
    ("mpjpe_mm", "MPJPE mm", "{:.1f}"),
    ("pa_mpjpe_mm", "PA-MPJPE mm", "{:.1f}"),
    ("a_mpjpe_mm", "A-MPJPE mm", "{:.1f}"),
    ("pck_75mm", "PCK@75 mm", "{:.1f} %"),
    ("knee_amplitude_pct", "knee amplitude", "{:.1f} %"),
)


def _cell(value: Any, fmt: str) -> str:
    if not isinstance(value, int | float) or not math.isfinite(value):
        return "–"
    return fmt.format(value)


def pose_models(doc: dict[str, Any]) -> str:
    """The held-out table of the pose models, its rows and columns from evaluation.json."""
    header = "| | " + " | ".join(title for _, title, _ in POSE_COLUMNS) + " |"
    lines = [header, "|---" * (len(POSE_COLUMNS) + 1) + "|"]
    for key, name in POSE_ROWS:
        row = doc["rows"].get(key)
        if row is not None:
            cells = [_cell(row.get(k), fmt) for k, _, fmt in POSE_COLUMNS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    paper = doc.get("paper", {})
    cells = [_cell(paper.get(k), fmt) for k, _, fmt in POSE_COLUMNS]
    lines.append("| paper, real data (for scale, not comparable) | " + " | ".join(cells) + " |")
    latency = doc.get("latency_ms", {})
    lines += [
        "",
        f"{doc['n_sessions']} held-out subjects, {doc['n_frames']} frame sets "
        "(`gaitlab/data/models/evaluation.json`). One frame set through both stages on one CPU "
        f"thread: {_cell(latency.get('total'), '{:.1f}')} ms (2D-Stage "
        f"{_cell(latency.get('pose2d'), '{:.1f}')} ms, 3D-Stage "
        f"{_cell(latency.get('lift3d'), '{:.2f}')} ms).",
    ]
    return "\n".join(lines)


_KIND_NAMES: dict[str, str] = {
    "raw": "ROS1 raw", "compressed": "ROS1 compressed", "mcap": "ROS2 mcap compressed",
}


def analyze_speed(doc: dict[str, Any]) -> str:
    """The stages alone, their bound, the pose loop and the whole command, from the benchmark."""
    loads = [x for k in doc["kinds"].values()
             for x in (*k["load_stage_runs"], *k["load_end_to_end_runs"])]
    repeats = max(len(k["end_to_end_runs"]) for k in doc["kinds"].values())
    lines = [
        f"Measured {doc['started_utc'].replace('T', ' ').rstrip('Z')} UTC on {doc['machine']} "
        f"(load {min(loads):.1f}–{max(loads):.1f}, the benchmark's own threads included; "
        f"medians of {repeats} runs), {doc['duration_s']:g} s simulated sessions "
        "(`docs/bench_analyze.json`):",
        "",
        "| bag | read | decode | pre-process | 2D-Stage | 3D-Stage | sum (CPU ms per frame set) "
        "| bound | pose loop | share of the bound | whole command | its share | peak RSS |",
        "|---" * 13 + "|",
    ]
    for kind, k in doc["kinds"].items():
        stages = k["per_stage_cpu_ms"]
        cells = [f"{stages[s]:.2f}" for s in ("read", "decode", "preprocess", "pose_2d",
                                             "pose_3d")]
        lines.append(
            f"| {_KIND_NAMES.get(kind, kind)} | " + " | ".join(cells) + f" | {k['sum_cpu_ms']:.2f} "
            f"| {k['bound_fs_per_s']:.0f} fs/s | {k['end_to_end_fs_per_s']:.0f} fs/s "
            f"| **{k['share_of_bound']:.2f}** | {k['whole_fs_per_s']:.0f} fs/s "
            f"| {k['whole_share_of_bound']:.2f} | {k['peak_rss_mb']:.0f} MB |"
        )
    return "\n".join(lines)


def soak_batch(doc: dict[str, Any]) -> str:
    """The soak's outcome: what was lost, done twice or failed, and its cost, from its JSON."""
    tracebacks = sum(doc["tracebacks_client"].values()) + sum(doc["tracebacks_dask_logs"].values())
    final = doc["final"]
    wall = doc["wall_s"]
    workers = doc["dask_worker_rss_over_the_undisturbed_batch_mb"].values()
    first = min(w["first_third_median"] for w in workers)
    last = max(w["last_third_median"] for w in doc["dask_worker_rss_over_the_undisturbed_batch_mb"]
               .values())
    session = doc["sessions_memory_undisturbed"]["session_peak_mb"]
    return (
        f"**{len(doc['lost'])} sessions lost, {len(doc['analysed_twice'])} analysed twice, "
        f"{tracebacks} tracebacks**; {final['done_or_skipped']} done and {len(final['failed'])} "
        f"failed of {doc['sessions']} ({_failures(final['failed'], doc['damaged_recordings'])}),"
        " as undisturbed; the history database "
        f"{'intact' if doc['database']['integrity_check'] == 'ok' else 'DAMAGED'} with "
        f"{doc['database']['rows']} rows for {doc['database']['finished_session_folders']} "
        f"finished sessions; {wall['disturbed']:.1f} s against {wall['undisturbed']:.1f} s "
        f"undisturbed (**{wall['ratio']:.2f} ×**). Memory is flat: each Dask worker "
        f"{first:.1f} → {last:.1f} MiB from the batch's first third to its last, each "
        f"session's own process {session['first_third_median']:.0f} → "
        f"{session['last_third_median']:.0f} MiB at its peak (`docs/soak_batch.json`)."
    )


def _failures(failed: dict[str, str], damaged: dict[str, str], /) -> str:
    """The failed sessions with the damage the soak did to their recordings."""
    return ", ".join(
        f"{name}: {damaged.get(name + '.bag', 'not damaged').replace('_', ' ')}"
        for name in sorted(failed)
    )


BLOCKS: dict[str, tuple[Path, Callable[[dict[str, Any]], str]]] = {
    "pose-models": (EVALUATION, pose_models),
    "analyze-speed": (SPEED, analyze_speed),
    "soak-batch": (SOAK, soak_batch),
}


def render(readme: str, /) -> str:
    """README text with every generated block made anew from its source."""
    for name, (source, make) in BLOCKS.items():
        begin, end = re.escape(f"<!-- generated: {name} -->"), re.escape(f"<!-- end: {name} -->")
        pattern = re.compile(rf"({begin}\n)(?:.*?\n)?({end})", re.DOTALL)
        if not pattern.search(readme):
            raise SystemExit(f"README.md has no block {name!r} (<!-- generated: {name} -->)")
        body = make(json.loads(source.read_text(encoding="utf-8")))
        readme = pattern.sub(lambda m, body=body: m.group(1) + body + "\n" + m.group(2), readme)
    return readme


def main(argv: list[str] | None = None) -> int:
    """Rewrite README.md's generated blocks, or with ``--check`` only say whether they differ."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 when README.md differs")
    args = parser.parse_args(argv)
    text = README.read_text(encoding="utf-8")
    new = render(text)
    if args.check:
        if new != text:
            print("README.md's generated figures differ from their sources: run "
                  "scripts/readme_figures.py", file=sys.stderr)
            return 1
        return 0
    if new != text:
        README.write_text(new, encoding="utf-8")
        print("README.md: generated figures written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
