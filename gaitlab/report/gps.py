"""The Gait Profile Score and the Movement Analysis Profile (Baker et al. 2009).

For each kinematic variable and side, the **Gait Variable Score** is the root mean square,
over the gait cycle, of the difference between the patient's mean curve and the reference's
mean curve (Baker's formula, on his 51 points: every 2 % of the cycle):

    GVS = √( (1/T) Σₜ (x̄ₜ − x̄ₜ^ref)² )

The **Gait Profile Score** is the root mean square of the GVS: per side over that side's
variables, and overall over every variable of both sides. The **Movement Analysis Profile** is
the bar chart of the GVS per variable and side, with the GPS.

Baker's GPS takes nine Plug-in Gait variables per side: pelvic tilt, obliquity and rotation,
hip flexion, abduction and rotation, knee flexion, ankle dorsiflexion and foot progression.
A Plug-in Gait trial gives all nine (:data:`GPS_VARIABLES`, ``angle_model`` ``plugin_gait``); a
walker session's keypoints give three (pelvic obliquity, knee and ankle: the hip angle and the
transverse angles need pelvis and foot frames, :data:`gaitlab.skeleton.MARKER_MODEL_CURVES`), so
its score is a GPS over those three and is labelled so, never passed off as Baker's
nine-variable score. The reference is the
norms in use: Plug-in Gait norms (the shipped Schwartz 2008 children's curves) carry the
difference between gaitlab's angle definitions and Plug-in Gait's (see
:mod:`gaitlab.gait.kinematics`) into every GVS; a lab's own walker norms (``gaitlab norms
build``) are measured with gaitlab's definitions and do not.

Reference: Baker R, McGinley JL, Schwartz MH, Beynon S, Rozumalski A, Graham HK, Tirosh O. The
Gait Profile Score and Movement Analysis Profile. Gait Posture 2009;30(3):265–269.
doi:10.1016/j.gaitpost.2009.05.020.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import pandas as pd

from gaitlab.report.i18n import N_
from gaitlab.report.norms import Norms

__all__ = ["BAKER_VARIABLE_COUNT", "GPS_VARIABLES", "GaitScores", "gait_scores"]

GPS_VARIABLES: Final[dict[str, str]] = {
    "pelvic_tilt_deg": N_("pelvic tilt"),
    "pelvic_obliquity_deg": N_("pelvic obliquity"),
    "pelvic_rotation_deg": N_("pelvic rotation"),
    "hip_flexion_deg": N_("hip flexion"),
    "hip_adduction_deg": N_("hip adduction"),
    "hip_rotation_deg": N_("hip rotation"),
    "knee_flexion_deg": N_("knee flexion"),
    "ankle_dorsiflexion_deg": N_("ankle dorsiflexion"),
    "foot_progression_deg": N_("foot progression"),
}
"""The curves of ``curves.csv`` that stand for variables of Baker's GPS (short labels)."""

BAKER_VARIABLE_COUNT: Final[int] = 9
"""Variables per side in Baker et al.'s GPS."""

SCORE_PCT: Final[np.ndarray] = np.arange(0.0, 100.0 + 1e-9, 2.0)
"""Baker's 51 points of the cycle, %."""


@dataclass(frozen=True)
class GaitScores:
    """GVS per (variable, side), the GPS per side and overall, degrees."""

    gvs: dict[tuple[str, str], float]
    gps_side: dict[str, float]
    gps: float
    variables: tuple[str, ...]  # those scored, in GPS_VARIABLES order
    missing: tuple[str, ...] = field(default_factory=tuple)  # without a curve or a norm

    @property
    def label_count(self) -> str:
        """``'4 / 9'``: how many of Baker's variables the score rests on."""
        return f"{len(self.variables)} / {BAKER_VARIABLE_COUNT}"


def _mean_curve(curves: pd.DataFrame, variable: str, side: str) -> np.ndarray | None:
    rows = curves[(curves["variable"] == variable) & (curves["side"] == side)].sort_values("pct")
    if rows.empty:
        return None
    pct = rows["pct"].to_numpy(dtype=np.float64)
    mean = rows["mean"].to_numpy(dtype=np.float64)
    ok = np.isfinite(mean)
    if ok.sum() < 2 or pct[ok][0] > 0.0 or pct[ok][-1] < 100.0:
        return None
    return np.interp(SCORE_PCT, pct[ok], mean[ok])


def gait_scores(curves: pd.DataFrame | None, norms: Norms | None, /) -> GaitScores | None:
    """The GVS and GPS of a session's mean curves (``curves.csv``) against ``norms``.

    None without curves, norms, or any variable that both have over the whole cycle.
    """
    if curves is None or norms is None or curves.empty:
        return None
    gvs: dict[tuple[str, str], float] = {}
    scored: list[str] = []
    missing: list[str] = []
    for variable in GPS_VARIABLES:
        norm = norms.curves.get(variable)
        if norm is None:
            missing.append(variable)
            continue
        reference, _sd = norm.on(SCORE_PCT)
        if not np.isfinite(reference).all():
            missing.append(variable)
            continue
        found = False
        for side in ("left", "right"):
            patient = _mean_curve(curves, variable, side)
            with np.errstate(over="ignore", invalid="ignore"):
                score = (
                    float(np.sqrt(np.mean((patient - reference) ** 2))) if patient is not None
                    else math.nan
                )
            if math.isfinite(score):  # a curve off any scale (a corrupt table) scores nothing
                gvs[(variable, side)] = score
                found = True
        (scored if found else missing).append(variable)
    if not gvs:
        return None
    gps_side = {
        side: _rms([v for (var, s), v in gvs.items() if s == side])
        for side in ("left", "right") if any(s == side for _v, s in gvs)
    }
    return GaitScores(gvs, gps_side, _rms(list(gvs.values())), tuple(scored), tuple(missing))


def _rms(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan
