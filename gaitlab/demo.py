"""The demo: the whole chain on a simulated session whose truth is known.

``gaitlab demo --out DIR`` simulates the demo session (a fixed scenario: 20 s, 0.5 m/s, a
straight corridor, seed 0) as a compressed ROS1 bag with its ground truth, analyses it with the
shipped models (trajectories → events → cycles → metrics → report), and prints how close the
result came to the truth. Everything it writes stays in DIR.

Running it again in the same DIR replaces what it wrote there before, and reuses the simulated
session when the scenario is unchanged: the demo's outputs are listed in DIR's output marker
(:data:`gaitlab.io.atomic.OUTPUT_MARKER`) and it only ever replaces those. A ``session.bag``
(or ``.truth``, ``.gaitlab``) it did not write is refused unless ``overwrite`` says otherwise,
and even then a recording or folder that gaitlab did not write is never replaced.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitlab import __version__, layout
from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.errors import GaitlabError
from gaitlab.evaluation.accuracy import compare_to_truth
from gaitlab.io.atomic import check_output_path, note_outputs, owned_outputs
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.truth import truth_path

__all__ = [
    "DEMO_SCENARIO",
    "DemoResult",
    "demo_lines",
    "own_outputs",
    "parameter_label",
    "run_demo",
]

log = logging.getLogger(__name__)

BAG, SESSION = "session.bag", "session.gaitlab"
TRUTH = truth_path(Path(BAG)).name  # the simulator's name for the bag's truth folder

DEMO_SCENARIO = Scenario(duration_s=20.0, speed_m_s=0.5, height_m=1.72, path="straight", seed=0)
"""The embedded demo session: what ``gaitlab demo`` simulates (change duration with --duration)."""


@dataclass
class DemoResult:
    """Where the demo wrote its files and what it found."""

    bag: Path
    truth: Path
    session: Path
    comparison: dict[str, Any]
    run: dict[str, Any]
    simulate_s: float
    analyze_s: float
    reused_bag: bool = False


def own_outputs(out: Path | str, /) -> set[str]:
    """Names of the outputs an earlier demo wrote in ``out`` (from the folder's output marker).

    A name counts only while it is a real file or folder directly in ``out`` (not a link the
    user put there in its place); an unreadable or foreign marker counts as none.
    """
    return owned_outputs(out) & {BAG, TRUTH, SESSION}


def _reusable_bag(bag: Path, scenario: Scenario) -> bool:
    """Whether ``bag`` is the demo session of ``scenario``, simulated by this gaitlab version."""
    from gaitlab.simulate.session import load_truth

    try:
        truth = load_truth(bag)
    except GaitlabError:
        return False
    meta = truth.meta
    return (
        bag.is_file()
        and truth.scenario == scenario
        and bool(meta.get("compressed"))
        and meta.get("gaitlab_version") == __version__
    )


def run_demo(
    out: Path | str,
    /,
    *,
    duration_s: float | None = None,
    seed: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
    config: AnalyzeConfig | None = None,
) -> DemoResult:
    """Simulate the demo session, analyse it and compare the result with the truth.

    Parameters
    ----------
    out : Path
        Folder for everything the demo writes: ``session.bag``, ``session.truth/``, the
        session folder ``session.gaitlab/`` (report.html, report.pdf, tables, run.json) and
        the folder's output marker. What an earlier demo wrote there is replaced; the simulated
        session is reused when its scenario and gaitlab version are the same.
    duration_s, seed : optional
        Override the demo scenario's length and seed.
    overwrite : bool
        Also replace ``session.*`` outputs in ``out`` that the demo did not write, and simulate
        afresh.
    progress : bool
        Progress bars on stderr.
    config : AnalyzeConfig, optional
        Analysis options (default: the shipped models, the default filter).

    Raises
    ------
    OutputError
        An output in ``out`` that the demo did not write, without ``overwrite``.
    """
    from gaitlab.simulate.session import simulate_session

    out = Path(out)
    bag, truth_dir, session = out / BAG, out / TRUTH, out / SESSION
    own = own_outputs(out)
    for path, what in ((bag, "demo bag"), (truth_dir, "demo truth folder"),
                       (session, "demo session folder")):
        check_output_path(path, overwrite=overwrite or path.name in own, what=what)
    changes: dict[str, Any] = {}
    if duration_s is not None:
        changes["duration_s"] = duration_s
    if seed is not None:
        changes["seed"] = seed
    scenario = dataclasses.replace(DEMO_SCENARIO, **changes)
    t0 = time.perf_counter()
    reused = not overwrite and {BAG, TRUTH} <= own and _reusable_bag(bag, scenario)
    if reused:
        log.info("%s: the simulated demo session of this scenario is reused", bag)
    else:
        replace = overwrite or {BAG, TRUTH} & own
        simulate_session(
            bag, scenario, compressed=True, overwrite=bool(replace), progress=progress
        )
        own |= {BAG, TRUTH}
        note_outputs(out, own)
    simulate_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = analyze_session(
        bag,
        session,
        config=config or AnalyzeConfig(),
        overwrite=overwrite or SESSION in own,
        progress=progress,
        metadata={
            "patient_id": "DEMO-0001",
            "session_date": time.strftime("%Y-%m-%d"),
            "protocol": {"speed_m_s": scenario.speed_m_s, "path": scenario.path},
            "notes": "simulated demo session",
        },
    )
    note_outputs(out, own | {SESSION})
    analyze_s = time.perf_counter() - t0
    comparison = compare_to_truth(session, truth_dir)
    return DemoResult(
        bag=bag,
        truth=truth_dir,
        session=session,
        comparison=comparison,
        run=result.run,
        simulate_s=simulate_s,
        analyze_s=analyze_s,
        reused_bag=reused,
    )


# unit suffixes of the cycles table's column names (gaitlab.skeleton); the demo prints each
# parameter in the display unit compare_gait gives, so the SI suffix is dropped from its label
_UNIT_SUFFIXES = ("_steps_per_min", "_m", "_s", "_pct", "_deg")


def parameter_label(name: str, /) -> str:
    """A cycles-table column as a words-only label: ``step_length_m`` → ``step length``."""
    for suffix in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return " ".join("ROM" if w == "rom" else w for w in name.split("_"))


def demo_lines(result: DemoResult, /) -> list[str]:
    """A short human-readable account of a demo run."""
    run, cmp_ = result.run, result.comparison
    simulated = (
        f"reused the simulated session {result.bag}"
        if result.reused_bag
        else f"simulated {result.bag} in {result.simulate_s:.0f} s"
    )
    lines = [
        f"{simulated} (truth in {result.truth})",
        f"analysed {run['frame_sets']['analysed']} frame sets in {result.analyze_s:.0f} s "
        f"→ {result.session}",
    ]
    for key in ("raw", "filtered"):
        if key in cmp_:
            e = cmp_[key]
            lines.append(
                f"  3D keypoints ({key}): MPJPE {e['mpjpe_mm']:.0f} mm (pelvis-aligned), "
                f"A-MPJPE {e['a_mpjpe_mm']:.0f} mm, PCK@75mm {e['pck75_pct']:.0f} %, "
                f"jitter {e['jitter_m_s2']:.1f} m/s² (truth {e['truth_jitter_m_s2']:.1f})"
            )
    gait = cmp_.get("gait")
    if gait:
        lines.append(f"  cycles: {gait['matched']} matched of {gait['true']} true")
        for name, v in gait.items():
            if isinstance(v, dict) and "estimate_mean" in v:
                unit = v["unit"]
                sep = "" if unit in ("%", "°") else " "
                lines.append(
                    f"    {parameter_label(name)}: {v['estimate_mean']:.1f}{sep}{unit} vs true "
                    f"{v['truth_mean']:.1f}{sep}{unit} (mean abs error "
                    f"{v['mean_abs_error']:.1f}{sep}{unit})"
                )
            elif (isinstance(v, dict) and name.startswith("symmetry_index_")
                  and math.isfinite(v["estimate"]) and math.isfinite(v["truth"])):
                label = parameter_label(name.removeprefix("symmetry_index_"))
                lines.append(
                    f"    symmetry index of {label}: {v['estimate']:+.1f} vs true "
                    f"{v['truth']:+.1f} pp"
                )
    hs = cmp_.get("events", {}).get("heel_strike")
    if hs and hs["matched"]:
        lines.append(
            f"  heel strikes: {hs['matched']} of {hs['true']} found, median error "
            f"{hs['median_abs_ms']:.0f} ms (95th percentile {hs['p95_abs_ms']:.0f} ms)"
        )
    for name in (layout.REPORT_HTML, layout.REPORT_PDF):
        path = result.session / name
        if path.is_file():
            lines.append(f"report: {path}")
    if run.get("warnings"):
        n = len(run["warnings"])
        lines.append(f"{n} warning(s) from the run: see {result.session / 'run.json'}")
    return lines
