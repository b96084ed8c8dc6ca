"""Does the simulated walker look like the real one? A simulated gait frame beside a real one.

Renders one gait-camera frame of a simulated session on the nominal ASBGo rig (no per-session
variation, the sensor's registration borders as measured) in the conditions of the real frame —
sunlit, glossy tiles — and compares it with the
real ASBGo frame in tests/data/real-asbgo: a picture (colour and depth of both) and a table of
depth statistics (zero fraction overall, in the centre box u 160–480 × v 120–400 and in each
registration band; 5th / 50th / 95th percentile of the valid depth). The goal for each figure:
within ±5 percentage points or ±0.1 m of the real frame.

Run: ``.venv/bin/python examples/realism_check.py [OUT_FOLDER] [REAL_FOLDER]``
(defaults: docs/realism and tests/data/real-asbgo).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import sys
from pathlib import Path

import cv2
import numpy as np

from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.sensor import DepthSensorModel
from gaitlab.simulate.session import plan_session, render_frame

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real-asbgo"
CENTRE_BOX = (slice(120, 400), slice(160, 480))
BANDS = {"left 20 px": (slice(None), slice(0, 20)),
         "right 55 px": (slice(None), slice(-55, None)),
         "top 16 px": (slice(0, 16), slice(None)),
         "bottom 30 px": (slice(-30, None), slice(None))}
TOLERANCE_PP, TOLERANCE_M = 5.0, 0.1
FRAME = 45

log = logging.getLogger("realism_check")


def depth_statistics(depth_mm: np.ndarray) -> dict[str, float]:
    """Zero fractions (%) overall, in the centre box and the border bands; depth percentiles."""
    zero = depth_mm == 0
    stats = {"zero overall %": 100.0 * zero.mean(),
             "zero centre box %": 100.0 * zero[CENTRE_BOX].mean()}
    for name, region in BANDS.items():
        stats[f"zero {name} %"] = 100.0 * zero[region].mean()
    valid = depth_mm[~zero].astype(np.float64) / 1000.0
    for q in (5, 50, 95):
        stats[f"depth p{q} m"] = float(np.percentile(valid, q))
    return stats


def real_like_scenario(*, first_seed: int = 0) -> Scenario:
    """The first seed whose drawn scene is sunlit glossy tiles (the real frame's conditions)."""
    for seed in range(first_seed, first_seed + 200):
        scenario = Scenario(duration_s=3.0, seed=seed, rig_variation=0.0)
        plan, _ = plan_session(scenario)
        if plan.scene.floor_kind == "glossy_tiles" and plan.scene.lighting.sun > 0:
            return scenario
    raise RuntimeError("no sunlit glossy-tile scene in 200 seeds")


def _depth_picture(depth_mm: np.ndarray) -> np.ndarray:
    scaled = np.clip(depth_mm.astype(np.float32) / 3000.0 * 255.0, 0, 255).astype(np.uint8)
    coloured = cv2.applyColorMap(scaled, cv2.COLORMAP_JET)
    coloured[depth_mm == 0] = 0
    return coloured


def _labelled(image_bgr: np.ndarray, text: str) -> np.ndarray:
    out = image_bgr.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 26), (255, 255, 255), -1)
    cv2.putText(out, text, (8, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def side_by_side(sim_rgb: np.ndarray, sim_mm: np.ndarray, real_rgb: np.ndarray,
                 real_mm: np.ndarray) -> np.ndarray:
    """Colour on top, depth below; simulated left, real right (BGR, for cv2.imwrite)."""
    top = np.hstack([_labelled(cv2.cvtColor(sim_rgb, cv2.COLOR_RGB2BGR), "simulated, colour"),
                     _labelled(cv2.cvtColor(real_rgb, cv2.COLOR_RGB2BGR), "real ASBGo, colour")])
    bottom = np.hstack([_labelled(_depth_picture(sim_mm), "simulated, depth (0-3 m, black = 0)"),
                        _labelled(_depth_picture(real_mm), "real ASBGo, depth (0-3 m, black = 0)")])
    return np.vstack([top, bottom])


def compare(sim: dict[str, float], real: dict[str, float]) -> list[dict[str, object]]:
    """One row per figure: both values, the difference and whether it is within tolerance."""
    rows = []
    for name, value in sim.items():
        tol = TOLERANCE_M if name.endswith(" m") else TOLERANCE_PP
        diff = value - real[name]
        rows.append({"figure": name, "simulated": round(value, 3), "real": round(real[name], 3),
                     "difference": round(diff, 3), "tolerance": tol,
                     "within": bool(abs(diff) <= tol)})
    return rows


def markdown_table(rows: list[dict[str, object]]) -> str:
    lines = ["| figure | simulated | real | difference | within ± |",
             "|---|---|---|---|---|"]
    for r in rows:
        mark = "yes" if r["within"] else "**no**"
        lines.append(f"| {r['figure']} | {r['simulated']:.2f} | {r['real']:.2f} | "
                     f"{r['difference']:+.2f} | {mark} ({r['tolerance']:g}) |")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    out = Path(argv[1]) if len(argv) > 1 else ROOT / "docs" / "realism"
    real_dir = Path(argv[2]) if len(argv) > 2 else REAL
    real_bgr = cv2.imread(str(real_dir / "gait_camera_colour.png"))
    real_mm = cv2.imread(str(real_dir / "gait_camera_depth_mm.png"), cv2.IMREAD_UNCHANGED)
    if real_bgr is None or real_mm is None or real_mm.dtype != np.uint16:
        print(f"error: {real_dir}: expected gait_camera_colour.png and a 16-bit "
              "gait_camera_depth_mm.png (tests/data/real-asbgo)", file=sys.stderr)
        return 2
    real_rgb = cv2.cvtColor(real_bgr, cv2.COLOR_BGR2RGB)
    out.mkdir(parents=True, exist_ok=True)
    scenario = real_like_scenario()
    plan, _ = plan_session(scenario)
    plan = dataclasses.replace(plan, depth_model=dataclasses.replace(
        plan.depth_model, border_px=DepthSensorModel().border_px))
    frame = render_frame(plan, FRAME)
    sim_rgb, sim_mm = frame.color["gait_camera"], frame.depth["gait_camera"]
    assert sim_rgb is not None and sim_mm is not None
    picture = side_by_side(sim_rgb, sim_mm, real_rgb, real_mm)
    cv2.imwrite(str(out / "gait_sim_vs_real.png"), picture)
    rows = compare(depth_statistics(sim_mm), depth_statistics(real_mm))
    (out / "depth_statistics.md").write_text(markdown_table(rows), encoding="utf-8")
    (out / "depth_statistics.json").write_text(json.dumps(
        {"scenario_seed": scenario.seed, "frame": FRAME, "rig": "nominal ASBGo (rig_variation 0)",
         "rows": rows}, indent=1), encoding="utf-8")
    log.info("simulated seed %d, frame %d, nominal rig:\n%s", scenario.seed, FRAME,
             markdown_table(rows))
    log.info("%d of %d figures within tolerance; picture: %s", sum(r["within"] for r in rows),
             len(rows), out / "gait_sim_vs_real.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
