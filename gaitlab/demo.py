"""The demo: the whole chain on a simulated session whose truth is known.

``gaitlab demo --out DIR`` simulates the demo session (a fixed scenario: 20 s, 0.5 m/s, a
straight corridor, seed 0) as a compressed ROS1 bag with its ground truth, analyses it with the
shipped models (trajectories → events → cycles → metrics → report), and prints how close the
result came to the truth. Everything it writes stays in DIR.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.analyze.accuracy import compare_to_truth
from gaitlab.io.atomic import check_output_path
from gaitlab.simulate.scenario import Scenario

__all__ = ["DEMO_SCENARIO", "DemoResult", "demo_lines", "run_demo"]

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
        Folder for everything the demo writes: ``session.bag``, ``session.truth/`` and the
        session folder ``session.gaitlab/`` (report.html, report.pdf, tables, run.json).
    duration_s, seed : optional
        Override the demo scenario's length and seed.
    overwrite : bool
        Replace an earlier demo in ``out``.
    progress : bool
        Progress bars on stderr.
    config : AnalyzeConfig, optional
        Analysis options (default: the shipped models, the default filter).
    """
    import dataclasses

    from gaitlab.simulate.session import simulate_session

    out = Path(out)
    bag = out / "session.bag"
    session = out / "session.gaitlab"
    check_output_path(bag, overwrite=overwrite, what="demo bag")
    check_output_path(session, overwrite=overwrite, what="demo session folder")
    changes: dict[str, Any] = {}
    if duration_s is not None:
        changes["duration_s"] = duration_s
    if seed is not None:
        changes["seed"] = seed
    scenario = dataclasses.replace(DEMO_SCENARIO, **changes)
    t0 = time.perf_counter()
    truth = simulate_session(bag, scenario, compressed=True, overwrite=overwrite, progress=progress)
    simulate_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = analyze_session(
        bag,
        session,
        config=config or AnalyzeConfig(),
        overwrite=overwrite,
        progress=progress,
        metadata={
            "patient_id": "DEMO-0001",
            "session_date": time.strftime("%Y-%m-%d"),
            "protocol": {"speed_m_s": scenario.speed_m_s, "path": scenario.path},
            "notes": "simulated demo session",
        },
    )
    analyze_s = time.perf_counter() - t0
    truth_dir = truth.truth_dir
    comparison = compare_to_truth(session, truth_dir)
    return DemoResult(
        bag=bag,
        truth=truth_dir,
        session=session,
        comparison=comparison,
        run=result.run,
        simulate_s=simulate_s,
        analyze_s=analyze_s,
    )


def demo_lines(result: DemoResult, /) -> list[str]:
    """A short human-readable account of a demo run."""
    run, cmp_ = result.run, result.comparison
    lines = [
        f"simulated {result.bag} in {result.simulate_s:.0f} s (truth in {result.truth})",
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
            if isinstance(v, dict):
                lines.append(
                    f"    {name}: {v['estimate_mean']:.1f} vs true {v['truth_mean']:.1f} "
                    f"{v['unit']} (mean abs error {v['mean_abs_error']:.1f})"
                )
    for name in ("report.html", "report.pdf"):
        path = result.session / name
        if path.is_file():
            lines.append(f"report: {path}")
    if run.get("warnings"):
        n = len(run["warnings"])
        lines.append(f"{n} warning(s) from the run: see {result.session / 'run.json'}")
    return lines
