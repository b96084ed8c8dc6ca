"""Parametric gait of a walker user: keypoints, walker path and the true gait events.

The subject walks behind the walker with both hands on its handles. The gait is built where it
happens — footprints planted in the world, the walker moving along a straight line or a circle —
and expressed in the walker frame (docs/design.md: origin on the floor below the posture camera,
x forward, y left, z up; the user stands at negative x). The path (line or circle of
``turn_radius_m``) is that of the subject's mean pelvis position, which moves at ``speed_m_s``
(drifting slowly by ``speed_drift``) along the walker's heading: when cornering, the walker turns
about a centre on the subject's frontal axis, so its origin also moves sideways
(``Motion.walker_twist``).

How the motion is built
-----------------------
1. **Timing.** Cadence follows speed through the *walk ratio* (step length / cadence), which is
   nearly constant over a wide range of walking speeds in healthy adults (Sekiya & Nagasaki 1998,
   Gait Posture 7:225; the "walk ratio" of Dean 1965): ``WR = 0.0064 m/(steps/min) × H/1.75 m``,
   so ``speed = WR·C²/60`` and ``C = sqrt(60·speed/WR)`` steps/min (at 0.3 / 0.5 / 0.7 m/s and
   1.75 m: 53 / 68 / 81 steps/min, steps of 0.34 / 0.44 / 0.52 m). Murakami & Otaka 2017 (J Phys
   Ther Sci, PMC5430280) found the ratio constant down to ≈ 1 m/s and rising (longer, slower steps)
   below it; the generator keeps it constant, so at 0.3 m/s its cadence is if anything on the
   high side for unassisted walking. Stance is
   ``0.685 − 0.05·speed`` of the cycle (≈ 66 % at 0.5 m/s; stance lengthens as walking slows,
   ≈ 62 % at 1.3 m/s, Perry & Burnfield, *Gait Analysis*, 2010). Each step time is drawn with
   relative SD ``√2·stride_variability`` so stride times have CV ``stride_variability``; the
   foot placement relative to the pelvis varies with the same CV of the step length.
2. **Feet.** Every heel strike plants a footprint in the world, half a model step ahead of the
   pelvis and half a step width beside the path. During stance the foot rolls over the heel
   (heel rocker until foot flat at 10 % of the cycle), lies flat, then rolls over the toe (heel
   off at 40 % of the cycle) until toe off; the pivot keypoint never moves in the world.
   Heel strike is the instant the ankle keypoint reaches its floor height (toe up); toe off is
   the instant the toe keypoint leaves the floor. These are the events in :attr:`Motion.events`.
3. **Pelvis.** It stays ``walker_distance_m`` (drifting slowly) behind the posture camera,
   sways towards the stance leg once per stride, bobs twice per stride (highest in mid single
   support), rotates (the swing side forward) and tilts (the swing side lower). Its height is
   a shape-preserving curve through knots — low at each heel strike, high in mid single
   support — each kept just below the height at which a stance leg would straighten past 5° of
   knee flexion; that bound is then enforced everywhere by a smooth local lowering.
4. **Legs.** The leg chain is hip→knee→ankle (the distal joint of the shank, see
   :mod:`gaitlab.simulate.anthropometry`; in this module's foot code the ankle point is the
   planted foot's rear pivot and its variables are named ``heel``, as the heel rocker turns
   about it; the ``*_heel`` keypoint itself is the calcaneus, placed from the ankle, the toe
   and the knee by :func:`~gaitlab.simulate.anthropometry.calcaneus_m`). In stance the
   knee follows from inverse kinematics onto the planted ankle; in swing the hip→ankle vector is
   interpolated between its toe-off and heel-strike values (cubic Hermite in sagittal angle and
   lateral offset, matching the stance velocities at both ends) while the knee flexion follows a
   normal swing shape — a smooth blend of its end values plus a bump that peaks at 30 % of swing
   at ``45° + 20°·(speed − 0.3)``, lower at slow speed, as reported for slow walking (Lelas et al.
   2003, Gait Posture 17:106). Where that path would not clear the floor (2 cm·H/1.75 at
   mid swing for toe and heel), each swing is lifted by the smallest multiple of a smooth
   profile (zero at toe off and, with zero velocity, at heel strike) that clears it; the lift
   adds swing knee flexion. After heel strike the pelvis rides over the planted leg so that
   its knee flexes gradually (loading response). The resulting joint angles, measured at the
   protocol's speeds: docs/measurements.md.
5. **Trunk and arms.** The pelvis→neck line leans forward by 10–16° (drawn per subject; walker
   users lean on the handles) plus ``forward_lean``, and sideways by ``lateral_lean``, with
   ±1° oscillations; the shoulders counter-rotate a little. The wrists stay on the handles
   (:func:`handle_positions_walker_m`); the elbows follow from inverse kinematics, flexed and
   pointing back and out. Arm swing is therefore absent, as with a walker.

Impairments (magnitudes in [0, 1], :data:`gaitlab.simulate.scenario.IMPAIRMENTS`)
-----------------------------------------------------------------------------------
``stiff_knee``, ``lateral_lean`` and ``asymmetry`` are one-sided (``impaired_side``); the others
are both sides'. ``stiff_knee`` scales the impaired knee's swing-peak flexion by ``1 − 0.6·m``;
that foot clears the floor instead by hiking its hip while it swings (pelvic obliquity reversed by
up to 6°·m), circumducting (8 cm·m) and a lower clearance, with a weaker push-off (toe-off foot
angle ``1 − 0.3·m``); the other leg keeps its normal kinematics. ``forward_lean`` adds
``20°·m`` of sagittal trunk lean (and a little crouch); ``lateral_lean`` adds ``10°·m`` of frontal
lean towards ``impaired_side``; ``shuffling`` shortens steps by ``1 − 0.5·m`` (so cadence rises to
keep the walker's speed), lowers the foot clearance, the heel-strike foot angle and the swing
knee flexion; ``asymmetry`` (hemiparetic) shortens the impaired side's stance (−8 %·m of the
cycle) and step (−20 %·m), lengthens the other's, reduces the impaired knee's swing flexion by
30 %·m and adds circumduction (the impaired foot swings out by up to 6 cm·m); ``wide_base`` adds
``0.15 m·m`` of step width.

Not modelled: arm swing (hands on the handles), a turning step strategy (cornering is the same
gait on a curved path, the feet yawed with the walker), gait initiation and stopping, ankle
keypoints, trunk flexion–extension with breathing, stumbling, head motion. Known deviations from
normal adult curves: the foot–shank angle (heel→toe against knee→heel) is still dorsiflexed at
toe off instead of the ≈ −15° push-off of normal gait, because the push-off foot angle stays
shallow at these slow speeds; knee flexion at toe off is higher than the ≈ 40° of normal gait
(the figures: docs/measurements.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from gaitlab.errors import InputError
from gaitlab.simulate.anthropometry import Anthropometry, calcaneus_m
from gaitlab.simulate.rig import handles_walker_m
from gaitlab.simulate.scenario import IMPAIRMENTS, Scenario
from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS, SIDES, events_table

RATE_HZ: float = 300.0
"""Default rate of the dense internal motion, Hz."""

WALK_RATIO_M_PER_STEPS_MIN: float = 0.0064
"""Walk ratio (step length / cadence) of a 1.75 m adult, m/(steps/min) (Sekiya & Nagasaki 1998)."""

_SIDE_SIGN = {"left": 1.0, "right": -1.0}  # +y is left in the walker frame
_RNG_STREAM_GAIT = 202
_RNG_STREAM_STYLE = 203  # the subject's walking style, with a subject_seed
_MIN_KNEE_DEG = 5.0
_CHUNK = 8192  # samples per evaluation block


# --- published relationships --------------------------------------------------------------


def walk_ratio_m_per_steps_min(height_m: float) -> float:
    """Walk ratio of an adult of a given height, m/(steps/min), proportional to height."""
    return WALK_RATIO_M_PER_STEPS_MIN * height_m / 1.75


def model_cadence_steps_per_min(
    speed_m_s: float | np.ndarray, /, *, height_m: float, shuffling: float = 0.0
) -> float | np.ndarray:
    """Cadence the generator uses at a walking speed.

    Parameters
    ----------
    speed_m_s : float or ndarray
        Walking speed, m/s.
    height_m : float
        Subject height, m.
    shuffling : float
        Magnitude of the ``shuffling`` impairment in [0, 1] (steps ``1 − 0.5·m`` as long).

    Returns
    -------
    float or ndarray
        Cadence, steps/min.

    Notes
    -----
    With the walk ratio ``WR`` (:func:`walk_ratio_m_per_steps_min`), step length ``L = WR·C`` and
    ``speed = L·C/60``, hence ``C = sqrt(60·speed/WR)``. Shuffling keeps the speed with shorter
    steps, so cadence rises by ``1/(1 − 0.5·m)``.
    """
    wr = walk_ratio_m_per_steps_min(height_m)
    c = np.sqrt(60.0 * np.asarray(speed_m_s, dtype=np.float64) / wr) / (1.0 - 0.5 * shuffling)
    return float(c) if np.ndim(c) == 0 else c


def model_step_length_m(
    speed_m_s: float | np.ndarray, /, *, height_m: float, shuffling: float = 0.0
) -> float | np.ndarray:
    """Step length the generator uses at a walking speed, m (``60·speed / cadence``)."""
    c = model_cadence_steps_per_min(speed_m_s, height_m=height_m, shuffling=shuffling)
    return 60.0 * np.asarray(speed_m_s, dtype=np.float64) / c


def model_stance_fraction(speed_m_s: float) -> float:
    """Stance duration as a fraction of the gait cycle at a walking speed (0.58–0.72)."""
    return float(np.clip(0.685 - 0.05 * speed_m_s, 0.58, 0.72))


def handle_positions_walker_m(height_m: float) -> np.ndarray:
    """Walker-frame positions of the left and right handle grips, shape (2, 3), m.

    The walker's handles (:func:`gaitlab.simulate.rig.handles_walker_m`), set to the user's
    height.
    """
    return handles_walker_m(height_m)


# --- the motion ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Motion:
    """A subject's motion behind the walker, densely sampled, with its ground truth.

    Attributes
    ----------
    rate_hz : float
        Dense internal rate, Hz.
    time_s : ndarray, shape (n,)
        Uniform times from 0 to the duration, s.
    keypoints_walker_m : ndarray, shape (n, 17, 3)
        Keypoints in the walker frame (order of :data:`gaitlab.skeleton.KEYPOINTS`), m; the
        heels are the calcaneus of :func:`gaitlab.simulate.anthropometry.calcaneus_m`.
    events : DataFrame
        True gait events (:func:`gaitlab.skeleton.events_table`: ``time_s, side, kind``).
    cycles : DataFrame
        True per-cycle values (:data:`gaitlab.simulate.truth.CYCLE_COLUMNS`).
    walker_pose_world : ndarray, shape (n, 3)
        Walker pose in the odometry (world) frame: x, y (m), heading (rad, CCW from world x).
    walker_twist : ndarray, shape (n, 3)
        Forward speed, lateral speed (m/s, walker frame) and yaw rate (rad/s).
    anthropometry : Anthropometry
        The subject's dimensions.
    source : str
        ``parametric`` or the recorded motion file it was driven by.
    source_time_s : ndarray, shape (n,), optional
        For a recorded motion, the time in the recording (its own time base) each sample was
        taken from (recordings are looped over whole cycles); ``None`` for a parametric one.
    """

    rate_hz: float
    time_s: np.ndarray
    keypoints_walker_m: np.ndarray
    events: pd.DataFrame
    cycles: pd.DataFrame
    walker_pose_world: np.ndarray
    walker_twist: np.ndarray
    anthropometry: Anthropometry
    source: str = "parametric"
    source_time_s: np.ndarray | None = None
    _exact: Callable[[np.ndarray], np.ndarray] | None = field(
        default=None, repr=False, compare=False
    )

    @property
    def duration_s(self) -> float:
        """Duration of the motion, s."""
        return float(self.time_s[-1])

    def sample(self, time_s: np.ndarray, /) -> np.ndarray:
        """Walker-frame keypoints at any times in [0, duration].

        Parameters
        ----------
        time_s : ndarray, shape (m,)
            Times, s.

        Returns
        -------
        ndarray, shape (m, 19, 3)
            Keypoints, m: evaluated exactly for the parametric motion, linearly interpolated
            between the dense samples for a recorded one.

        Raises
        ------
        InputError
            When a time lies outside [0, duration].
        """
        t = np.atleast_1d(np.asarray(time_s, dtype=np.float64))
        if t.ndim != 1:
            raise InputError(f"time_s must be one-dimensional, got shape {t.shape}")
        tol = 1e-9
        if not np.all(np.isfinite(t)):
            raise InputError(f"sample times must lie in [0, {self.duration_s:g}] s, got NaN/inf")
        if t.size and (t.min() < -tol or t.max() > self.duration_s + tol):
            raise InputError(
                f"sample times must lie in [0, {self.duration_s:g}] s, got "
                f"[{t.min():g}, {t.max():g}]"
            )
        t = np.clip(t, 0.0, self.duration_s)
        if self._exact is not None:
            return self._exact(t)
        return interpolate_uniform(self.time_s, self.keypoints_walker_m, t)

    def sample_walker_pose(self, time_s: np.ndarray, /) -> np.ndarray:
        """Walker pose in the world at any times in [0, duration], shape (m, 3)."""
        t = np.clip(np.asarray(time_s, dtype=np.float64), 0.0, self.duration_s)
        pose = interpolate_uniform(self.time_s, self.walker_pose_world, t)
        return pose


def interpolate_uniform(time_s: np.ndarray, values: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Linear interpolation along the first axis of samples at uniform times."""
    n = len(time_s)
    dt = (time_s[-1] - time_s[0]) / (n - 1)
    pos = (np.asarray(at_s, dtype=np.float64) - time_s[0]) / dt
    i = np.clip(np.floor(pos).astype(np.intp), 0, n - 2)
    w = (pos - i).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i] * (1.0 - w) + values[i + 1] * w


def generate_motion(scenario: Scenario, /, *, rate_hz: float = RATE_HZ) -> Motion:
    """Generate the motion of a scenario: parametric, or recorded when ``motion_file`` is set.

    Parameters
    ----------
    scenario : Scenario
        The session parameters (subject, speed, path, impairments, drifts, seed).
    rate_hz : float
        Dense internal rate, 50–1000 Hz.

    Returns
    -------
    Motion
        Deterministic for a given scenario (seed included).
    """
    if not (math.isfinite(rate_hz) and 50.0 <= rate_hz <= 1000.0):
        raise InputError(f"rate_hz must be between 50 and 1000 Hz, got {rate_hz!r}")
    if scenario.motion_file is not None:
        from gaitlab.simulate.recorded import recorded_motion

        return recorded_motion(scenario, rate_hz=rate_hz)
    return _ParametricGait(scenario).motion(rate_hz=rate_hz)


# --- helpers ------------------------------------------------------------------------------


class _SlowNoise:
    """A smooth random signal in [−1, 1]: a few sinusoids with periods of 15–60 s."""

    def __init__(self, rng: np.random.Generator, n: int = 3) -> None:
        self.omega = 2 * np.pi / rng.uniform(15.0, 60.0, n)
        self.phase = rng.uniform(0.0, 2 * np.pi, n)
        amp = rng.uniform(0.5, 1.0, n)
        self.amp = amp / amp.sum()

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)[..., None]
        return np.sum(self.amp * np.sin(self.omega * t + self.phase), axis=-1)

    def integral(self, t: np.ndarray) -> np.ndarray:
        """∫₀ᵗ of the signal."""
        t = np.asarray(t, dtype=np.float64)[..., None]
        terms = self.amp * (np.cos(self.phase) - np.cos(self.omega * t + self.phase)) / self.omega
        return np.sum(terms, axis=-1)


def _smoothstep(s: np.ndarray) -> np.ndarray:
    return s * s * (3.0 - 2.0 * s)


def _hermite(
    s: np.ndarray, p0: np.ndarray, p1: np.ndarray, m0: np.ndarray, m1: np.ndarray
) -> np.ndarray:
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * p0
        + (s3 - 2 * s2 + s) * m0
        + (-2 * s3 + 3 * s2) * p1
        + (s3 - s2) * m1
    )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]


def _two_link(
    root: np.ndarray, end: np.ndarray, pole: np.ndarray, l1: float, l2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Middle joint of a two-segment chain (inverse kinematics).

    Returns the middle joint, shape (m, 3), and the end point moved onto the reachable sphere
    where it was out of reach. The middle joint lies in the plane of root, end and ``pole``,
    on the pole's side.
    """
    d = end - root
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    r_max = (l1 + l2) * (1.0 - 1e-9)
    r_min = abs(l1 - l2) * (1.0 + 1e-9) + 1e-9
    rc = np.clip(r, r_min, r_max)
    u = d / np.maximum(r, 1e-12)[:, None]
    end = root + u * rc[:, None]
    cos_b = np.clip((l1 * l1 + rc * rc - l2 * l2) / (2 * l1 * rc), -1.0, 1.0)
    w = pole - np.einsum("ij,ij->i", pole, u)[:, None] * u
    w = _unit(w)
    mid = root + l1 * (cos_b[:, None] * u + np.sqrt(1.0 - cos_b * cos_b)[:, None] * w)
    return mid, end


def _lift_profile(s: np.ndarray) -> np.ndarray:
    """Shape of the foot's clearance and lift over swing: 0 at both ends, flat at heel strike.

    ``sin(πs)·(1 − s)``, scaled to a peak of 1 (at s ≈ 0.35): rises from toe off at a finite
    rate and lands at heel strike with zero vertical lift velocity.
    """
    return np.sin(np.pi * s) * (1.0 - s) / 0.57923


def _leg_reach(theta_rad: np.ndarray | float, l1: float, l2: float) -> np.ndarray:
    """Hip→heel distance at a knee flexion angle."""
    return np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(theta_rad))


def _knee_angle(r: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """Knee flexion (rad) giving a hip→heel distance."""
    return np.arccos(np.clip((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0))


# --- the generator ------------------------------------------------------------------------


class _ParametricGait:
    """All the random choices and the schedule of one parametric motion; evaluates at any time."""

    def __init__(self, scenario: Scenario) -> None:
        self.sc = sc = scenario
        self.body = body = Anthropometry.from_scenario(scenario)
        rng = np.random.default_rng([scenario.seed, _RNG_STREAM_GAIT])
        self.height = h = body.height_m
        scale = h / 1.75
        imp = {name: sc.impairment(name) for name in IMPAIRMENTS}
        self.imp = imp
        self.impaired = sc.impaired_side
        self.speed_noise = _SlowNoise(rng)
        self.dist_noise = _SlowNoise(rng)

        # subject's own style (a patient's, the same on every visit with one subject_seed)
        style = rng if sc.subject_seed is None else sc.subject_rng(_RNG_STREAM_STYLE)
        self.lean0_deg = float(style.uniform(10.0, 16.0))
        self.crouch_deg = float(style.uniform(8.0, 12.0)) + 8.0 * imp["forward_lean"]
        self.sway_m = float(style.uniform(0.015, 0.025)) * scale + 0.03 * imp["wide_base"]
        self.toe_out_rad = math.radians(float(style.uniform(4.0, 9.0)))
        self.base_width_m = float(style.uniform(0.10, 0.14)) * scale + 0.15 * imp["wide_base"]
        v0 = sc.speed_m_s
        self.bob_m = (0.006 + 0.010 * v0) * scale * (1.0 - 0.4 * imp["shuffling"])
        self.obliquity_rad = math.radians(2.0 + 2.0 * v0)
        self.pelvis_yaw_rad = math.radians(2.0 + 3.0 * v0)
        self.l_hs_deg = (8.0 + 10.0 * v0) * (1.0 - 0.8 * imp["shuffling"])
        # the stiff knee and the hemiparetic asymmetry are the impaired side's; shuffling is
        # both sides'
        stiff = {side: imp["stiff_knee"] if side == self.impaired else 0.0 for side in SIDES}
        to_deg = (25.0 + 20.0 * v0) * (1.0 - 0.5 * imp["shuffling"])
        # a stiff knee pushes off more weakly
        self.l_to_deg: dict[str, float] = {
            side: to_deg * (1.0 - 0.3 * stiff[side]) for side in SIDES
        }
        self.clearance_m: dict[str, float] = {
            side: 0.02 * scale * (1.0 - 0.7 * max(imp["shuffling"], stiff[side])) for side in SIDES
        }
        # a stiff knee clears the floor by hiking its hip while it swings and circumducting
        self.hike_rad = math.radians(6.0) * imp["stiff_knee"]
        peak = (45.0 + 20.0 * (v0 - 0.3)) * (1.0 - 0.4 * imp["shuffling"])
        self.knee_peak_deg: dict[str, float] = {
            side: peak * (1.0 - 0.6 * stiff[side]) for side in SIDES
        }
        self.knee_peak_deg[self.impaired] *= 1.0 - 0.3 * imp["asymmetry"]
        self.circumduction_m: dict[str, float] = {side: 0.08 * stiff[side] for side in SIDES}
        self.circumduction_m[self.impaired] += 0.06 * imp["asymmetry"]
        s0 = model_stance_fraction(v0)
        self.stance: dict[str, float] = {side: s0 + 0.04 * imp["asymmetry"] for side in SIDES}
        self.stance[self.impaired] = s0 - 0.08 * imp["asymmetry"]
        self._schedule(rng)

    # -- walker and pelvis (analytic) ------------------------------------------------------

    def speed(self, t: np.ndarray) -> np.ndarray:
        return self.sc.speed_m_s * (1.0 + self.sc.speed_drift * self.speed_noise(t))

    def distance(self, t: np.ndarray) -> np.ndarray:
        return self.sc.distance_m + self.sc.distance_drift_m * self.dist_noise(t)

    def walker_pose(self, t: np.ndarray) -> np.ndarray:
        """World pose (x, y, heading) of the walker frame's origin, shape (m, 3).

        The path (straight line or circle of ``turn_radius_m``) is that of the subject's mean
        pelvis position, ``walker_distance_m`` behind the origin, whose velocity is along the
        walker's heading: the walker turns about a centre on the subject's frontal axis, so the
        subject's progression direction is the walker's x axis also when cornering.
        """
        t = np.asarray(t, dtype=np.float64)
        s = self.sc.speed_m_s * (t + self.sc.speed_drift * self.speed_noise.integral(t))
        d0 = self.sc.distance_m
        if self.sc.path == "straight":
            return np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=-1)
        radius = self.sc.turn_radius_m
        sign = 1.0 if self.sc.path == "left" else -1.0
        a = s / radius
        heading = sign * a
        return np.stack(
            [
                radius * np.sin(a) + d0 * np.cos(heading) - d0,
                sign * radius * (1.0 - np.cos(a)) + d0 * np.sin(heading),
                heading,
            ],
            axis=-1,
        )

    def walker_twist(self, t: np.ndarray) -> np.ndarray:
        """Forward and lateral speed of the walker's origin (walker frame) and its yaw rate."""
        v = self.speed(t)
        if self.sc.path == "straight":
            yaw_rate = np.zeros_like(v)
        else:
            yaw_rate = (1.0 if self.sc.path == "left" else -1.0) * v / self.sc.turn_radius_m
        return np.stack([v, self.sc.distance_m * yaw_rate, yaw_rate], axis=-1)

    # -- schedule of heel strikes, toe offs and footprints ---------------------------------

    def _schedule(self, rng: np.random.Generator) -> None:
        sc, h = self.sc, self.height
        shuffling, asym = self.imp["shuffling"], self.imp["asymmetry"]
        imp_side = self.impaired
        d_stance = self.stance[self._other(imp_side)] - self.stance[imp_side]
        t_nominal = 120.0 / float(
            model_cadence_steps_per_min(
                sc.speed_m_s * (1 - sc.speed_drift), height_m=h, shuffling=shuffling
            )
        )
        t = -3.0 * t_nominal
        side: str = SIDES[int(rng.integers(2))]
        times: list[float] = [t]
        sides: list[str] = [side]
        cv_step = math.sqrt(2.0) * sc.stride_variability
        while t < sc.duration_s + 4.0 * t_nominal:
            nxt = self._other(side)
            stride = 120.0 / float(
                model_cadence_steps_per_min(
                    float(self.speed(np.array(t))), height_m=h, shuffling=shuffling
                )
            )
            frac = 0.5 * (1.0 + d_stance) if nxt == imp_side else 0.5 * (1.0 - d_stance)
            tau = stride * frac * float(np.clip(1.0 + cv_step * rng.standard_normal(), 0.6, 1.4))
            t += tau
            times.append(t)
            sides.append(nxt)
            side = nxt
        hs = np.asarray(times)
        n = len(hs) - 2  # cycles with a known end
        stride_t = hs[2:] - hs[:-2]
        stance = np.array([self.stance[s] for s in sides[:n]])
        to = hs[:n] + stance * stride_t
        to = np.clip(to, hs[1 : n + 1] + 0.04 * stride_t, hs[2:] - 0.20 * stride_t)
        self.hs_t = hs[:n]
        self.hs_side = np.array(sides[:n])
        self.to_t = to
        self.next_hs = np.arange(n) + 2  # index of the next ipsilateral heel strike
        self.side_index: dict[str, np.ndarray] = {
            s: np.flatnonzero(self.hs_side == s) for s in SIDES
        }

        # footprints: where each heel strike plants the heel (walker frame at that instant)
        v = self.speed(self.hs_t)
        step = np.asarray(model_step_length_m(v, height_m=h, shuffling=shuffling))
        is_imp = self.hs_side == imp_side
        # impaired steps 20 %·m shorter, the others longer, on top of the longer impaired
        # step time that the shorter impaired stance brings (see the module notes)
        lead = 0.5 * step - np.where(is_imp, 0.5, -0.5) * step * (0.2 * asym + d_stance)
        lead = lead + sc.stride_variability * step * rng.standard_normal(n)
        width = self.base_width_m + 0.015 * rng.standard_normal(n) * h / 1.75
        sign = np.where(self.hs_side == "left", 1.0, -1.0)
        pose = self.walker_pose(self.hs_t)
        local = np.stack(
            [-self.distance(self.hs_t) + lead, sign * 0.5 * np.maximum(width, 0.04)], axis=-1
        )
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        self.print_xy = pose[:, :2] + np.stack(
            [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]], axis=-1
        )
        self.print_yaw = pose[:, 2] + sign * self.toe_out_rad
        self.pitch_hs = np.radians(self.l_hs_deg) * np.ones(n)
        self.pitch_to = np.radians([self.l_to_deg[side] for side in self.hs_side])
        self.u_flat = 0.10 / (stance + 1e-12)
        self.u_heel_off = np.minimum(0.40 / stance, 0.9)

        # knots of the periodic pelvis and trunk patterns
        mid_ss = 0.5 * (to[:-1] + hs[2 : n + 1])  # mid single support of side j+1
        self._mid_single_support = mid_ss
        mid_ds = 0.5 * (hs[1:n] + to[:-1])  # mid double support after heel strike j+1
        ss_sign = np.where(self.hs_side[1:] == "left", 1.0, -1.0)
        kt = np.concatenate([mid_ss, mid_ds])
        order = np.argsort(kt)
        kt = kt[order]
        lateral = np.concatenate([ss_sign, np.zeros_like(mid_ds)])[order]
        vertical = np.concatenate([np.ones_like(mid_ss), -np.ones_like(mid_ds)])[order]
        impaired_swing = np.concatenate(
            [(self.hs_side[1:] != imp_side).astype(np.float64), np.zeros_like(mid_ds)]
        )[order]
        keep = np.concatenate([[True], np.diff(kt) > 1e-6])
        self._lateral = CubicSpline(kt[keep], lateral[keep])
        self._vertical = CubicSpline(kt[keep], vertical[keep])
        # 1 in the impaired leg's mid swing, 0 in the other's and in double support
        self._impaired_swing = CubicSpline(kt[keep], impaired_swing[keep])
        yaw_sign = np.where(self.hs_side == "right", 1.0, -1.0)
        self._yaw = CubicSpline(self.hs_t, yaw_sign)
        self.t_valid = (float(kt[0]), float(self.hs_t[-1]))

    @staticmethod
    def _other(side: str) -> str:
        return "left" if side == "right" else "right"

    # -- pelvis and trunk ------------------------------------------------------------------

    def pelvis_frame(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Pelvis position (x, y in the walker frame), rotations and trunk angles at t."""
        lat = self._lateral(t)
        vert = self._vertical(t)
        yaw = self.pelvis_yaw_rad * self._yaw(t)
        obliquity = (self.obliquity_rad - self.hike_rad * self._impaired_swing(t)) * lat
        x = -self.distance(t)
        y = self.sway_m * lat
        lean_sign = _SIDE_SIGN[self.impaired]
        sagittal = np.radians(self.lean0_deg + 20.0 * self.imp["forward_lean"] + 1.0 * vert)
        frontal = np.radians(lean_sign * 10.0 * self.imp["lateral_lean"] + 1.0 * lat)
        return {
            "x": x,
            "y": y,
            "vert": vert,
            "yaw": yaw,
            "obliquity": obliquity,
            "sagittal": sagittal,
            "frontal": frontal,
        }

    def hip_offsets(self, pf: dict[str, np.ndarray], side: str) -> np.ndarray:
        """Hip joint centre relative to the pelvis keypoint, walker frame, shape (m, 3)."""
        half = 0.5 * self.body.pelvis_width_m * _SIDE_SIGN[side]
        co, so = np.cos(pf["obliquity"]), np.sin(pf["obliquity"])
        cy, sy = np.cos(pf["yaw"]), np.sin(pf["yaw"])
        return np.stack([-half * co * sy, half * co * cy, half * so], axis=-1)

    # -- stance feet -----------------------------------------------------------------------

    def stance_foot(
        self, j: np.ndarray, t: np.ndarray, pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Planted foot of heel strike ``j`` at times ``t`` (walker pose ``pose``).

        Returns heel and toe (m, 3) in the walker frame, foot pitch (rad, toe up +) and foot yaw
        in the walker frame.
        """
        b = self.body
        u = (t - self.hs_t[j]) / (self.to_t[j] - self.hs_t[j])
        uf, uh = self.u_flat[j], self.u_heel_off[j]
        x_rock = np.clip(u / uf, 0.0, 1.0)
        x_toe = np.clip((u - uh) / (1.0 - uh), 0.0, 1.0)
        pitch = self.pitch_hs[j] * (1.0 - x_rock) ** 2 - self.pitch_to[j] * x_toe**2
        yaw_w = self.print_yaw[j]
        p0 = math.asin((b.toe_height_m - b.ankle_height_m) / b.ankle_toe_m)
        heel_w = np.concatenate([self.print_xy[j], np.full((len(j), 1), b.ankle_height_m)], axis=-1)
        fw = np.stack([np.cos(yaw_w), np.sin(yaw_w), np.zeros_like(yaw_w)], axis=-1)
        zw = np.array([0.0, 0.0, 1.0])
        toe_flat = heel_w + b.ankle_toe_m * (math.cos(p0) * fw + math.sin(p0) * zw)
        foot_vec = b.ankle_toe_m * (
            np.cos(p0 + pitch)[:, None] * fw + np.sin(p0 + pitch)[:, None] * zw
        )
        on_toe = (u > uh)[:, None]
        heel = np.where(on_toe, toe_flat - foot_vec, heel_w)
        toe = np.where(on_toe, toe_flat, heel_w + foot_vec)
        return (
            self.world_to_walker(heel, pose),
            self.world_to_walker(toe, pose),
            pitch,
            yaw_w - pose[:, 2],
        )

    @staticmethod
    def world_to_walker(p: np.ndarray, pose: np.ndarray) -> np.ndarray:
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        dx, dy = p[:, 0] - pose[:, 0], p[:, 1] - pose[:, 1]
        return np.stack([c * dx + s * dy, -s * dx + c * dy, p[:, 2]], axis=-1)

    def cycle_of(self, side: str, t: np.ndarray) -> np.ndarray:
        """Index of the last heel strike of ``side`` at or before each time."""
        idx = self.side_index[side]
        k = np.searchsorted(self.hs_t[idx], t, side="right") - 1
        if np.any(k < 0):
            raise AssertionError("time before the schedule")  # pragma: no cover
        return idx[k]

    # -- pelvis height ---------------------------------------------------------------------

    def _pelvis_height_grid(self, rate_hz: float) -> None:
        """Pelvis height on a grid over the whole schedule (see the module notes, 3).

        A shape-preserving (PCHIP) curve through knots: low at each heel strike, high in mid
        single support, and at each heel off, every knot 0.3 mm below the height at which a stance
        leg would straighten past 5° of knee flexion. The exact bound is then enforced on the
        grid (by a smooth local lowering) where the curve between knots exceeds it.
        """
        b = self.body
        t0, t1 = self.t_valid
        t0 = max(t0, float(self.hs_t[2]))
        l1, l2 = b.thigh_m, b.shank_m
        top = b.ankle_height_m + float(_leg_reach(math.radians(self.crouch_deg), l1, l2))
        low = top - 2.0 * self.bob_m
        # knots: heel strikes (low), heel offs and mid single supports (high)
        hs = self.hs_t
        stance_dur = self.to_t - hs
        heel_off = hs + self.u_heel_off * stance_dur
        mid_ss = self._mid_single_support
        times = np.concatenate([hs, heel_off, mid_ss])
        base = np.concatenate(
            [
                np.full(len(hs), low),
                np.full(len(heel_off), top - 0.7 * self.bob_m),
                np.full(len(mid_ss), top),
            ]
        )
        keep = (times > t0 + 1e-6) & (times < t1 - 1e-6)
        times, base = times[keep], base[keep]
        base = np.minimum(base, self._bound_all(times) - 0.0003)
        # loading response: after each heel strike the pelvis rides over the planted leg so that
        # its knee flexes gradually (+2.5°, +5.5°, +9.5° at 3, 6, 10 % of the cycle)
        extra_t, extra_z = [], []
        for side in SIDES:
            j = self.side_index[side]
            j = j[(hs[j] > t0 + 1e-6) & (self.next_hs[j] < len(hs))]
            j = j[hs[self.next_hs[j]] < t1 - 1e-6]
            z_hs = np.minimum(low, self._bound_all(hs[j]) - 0.0003)
            knee_hs = np.maximum(self._knee_at_height(j, hs[j], side, z_hs), _MIN_KNEE_DEG)
            stride = hs[self.next_hs[j]] - hs[j]
            for frac, more in ((0.03, 2.5), (0.06, 5.5), (0.10, 9.5)):
                tt = hs[j] + frac * stride
                zz = self._height_bound(j, tt, side, knee_deg=knee_hs + more)
                extra_t.append(tt)
                extra_z.append(np.minimum(np.minimum(zz, top), self._bound_all(tt) - 0.0003))
        times = np.concatenate([times, *extra_t])
        base = np.concatenate([base, *extra_z])
        order = np.argsort(times)
        times, base = times[order], base[order]
        uniq = np.concatenate([[True], np.diff(times) > 1e-4])
        times, base = times[uniq], base[uniq]
        n = math.ceil((t1 - t0) * rate_hz) + 1
        t = np.linspace(t0, t1, n)
        z = PchipInterpolator(times, base, extrapolate=True)(t)
        # where the curve between knots rises above the bound, lower it by a smooth bump that
        # covers the excess (a Gaussian of the excess's running maximum: ≥ the excess at every
        # grid point), leaving the curve untouched elsewhere
        excess = np.maximum(z - self._bound_all(t), 0.0)
        for side in SIDES:
            # the bound is lowest at the heel strike itself, between two grid points
            strikes = self.side_index[side]
            strikes = strikes[(self.hs_t[strikes] >= t0) & (self.hs_t[strikes] <= t1)]
            at_strike = self._height_bound(strikes, self.hs_t[strikes], side)
            i = np.clip(np.searchsorted(t, self.hs_t[strikes]), 1, n - 1)
            for k in (i - 1, i):
                excess[k] = np.maximum(excess[k], z[k] - at_strike)
            # and, for the trailing leg, just before its toe off
            offs = self.side_index[side]
            offs = offs[(self.to_t[offs] >= t0) & (self.to_t[offs] <= t1)]
            at_off = self._height_bound(offs, self.to_t[offs], side)
            i = np.clip(np.searchsorted(t, self.to_t[offs]), 1, n - 1)
            for k in (i - 1, i):
                excess[k] = np.maximum(excess[k], z[k] - at_off)
        half = max(1, round(0.03 * rate_hz))
        excess = maximum_filter1d(excess, 2 * half + 1, mode="nearest")
        z = z - gaussian_filter1d(excess, half / 3.5, mode="nearest", truncate=3.5)
        self._z_grid_t = t
        self._z_grid = z

    def _bound_all(self, t: np.ndarray) -> np.ndarray:
        """Lowest :meth:`_height_bound` of the legs in stance at each time (inf if none)."""
        out = np.full(len(t), np.inf)
        for side in SIDES:
            j = self.cycle_of(side, t)
            stance = t < self.to_t[j]
            js, ts = j[stance], t[stance]
            bound = np.concatenate(
                [
                    self._height_bound(js[i : i + _CHUNK], ts[i : i + _CHUNK], side)
                    for i in range(0, len(ts), _CHUNK)
                ]
                or [np.empty(0)]
            )
            out[stance] = np.minimum(out[stance], bound)
        return out

    def _knee_at_height(
        self, j: np.ndarray, t: np.ndarray, side: str, z_pelvis: np.ndarray
    ) -> np.ndarray:
        """Knee flexion (deg) of the stance leg of heel strike ``j`` with the pelvis at a height."""
        b = self.body
        pf = self.pelvis_frame(t)
        heel, _, _, _ = self.stance_foot(j, t, self.walker_pose(t))
        off = self.hip_offsets(pf, side)
        hip = np.stack([pf["x"], pf["y"], z_pelvis], axis=-1) + off
        r = np.linalg.norm(heel - hip, axis=-1)
        return np.degrees(_knee_angle(r, b.thigh_m, b.shank_m))

    def _height_bound(
        self,
        j: np.ndarray,
        t: np.ndarray,
        side: str,
        *,
        knee_deg: float | np.ndarray = _MIN_KNEE_DEG,
    ) -> np.ndarray:
        """Highest pelvis at which the stance leg of heel strike ``j`` keeps its knee flexed."""
        b = self.body
        reach = _leg_reach(np.radians(knee_deg), b.thigh_m, b.shank_m)
        pf = self.pelvis_frame(t)
        heel, _, _, _ = self.stance_foot(j, t, self.walker_pose(t))
        off = self.hip_offsets(pf, side)
        dx = heel[:, 0] - (pf["x"] + off[:, 0])
        dy = heel[:, 1] - (pf["y"] + off[:, 1])
        return heel[:, 2] + np.sqrt(np.maximum(reach**2 - dx * dx - dy * dy, 0.0)) - off[:, 2]

    def pelvis_z(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self._z_grid_t, self._z_grid)

    def hips(self, t: np.ndarray, pf: dict[str, np.ndarray]) -> tuple[np.ndarray, dict]:
        pelvis = np.stack([pf["x"], pf["y"], self.pelvis_z(t)], axis=-1)
        return pelvis, {side: pelvis + self.hip_offsets(pf, side) for side in SIDES}

    # -- swing -----------------------------------------------------------------------------

    def _swing_ends(self) -> None:
        """Hip→heel vector, foot pitch and yaw, with rates, at every toe off and heel strike."""
        n = len(self.hs_t)
        valid = np.flatnonzero(self.next_hs < n)
        eps = 1e-4
        ends: dict[str, dict[str, np.ndarray]] = {}
        for name, jj, tt in (
            ("to", valid, self.to_t[valid]),
            ("hs", self.next_hs[valid], self.hs_t[self.next_hs[valid]]),
        ):
            sign = -1.0 if name == "to" else 1.0
            vals = []
            for dt in (0.0, sign * eps):
                ts = np.clip(tt + dt, self._z_grid_t[0], self._z_grid_t[-1])
                pose = self.walker_pose(ts)
                heel, _, pitch, yaw = self.stance_foot(jj, ts, pose)
                pf = self.pelvis_frame(ts)
                _, hips = self.hips(ts, pf)
                hip = np.where((self.hs_side[jj] == "left")[:, None], hips["left"], hips["right"])
                vals.append((heel - hip, pitch, yaw))
            (q, p, y), (q2, p2, _) = vals
            ends[name] = {
                "q": q,
                "qd": (q2 - q) / (sign * eps),
                "p": p,
                "pd": (p2 - p) / (sign * eps),
                "yaw": y,
            }
        self._swing = ends
        # position of cycle j in the swing tables
        self._swing_row = np.full(n, -1)
        self._swing_row[valid] = np.arange(len(valid))
        # per swing, the smallest smooth lift (× the lift profile) that clears the floor
        self._swing_lift = np.zeros(len(valid))
        grid = np.linspace(0.0, 1.0, 42)[1:-1]
        lo, hi = self._z_grid_t[0], self._z_grid_t[-1]
        for side in SIDES:
            rows = np.flatnonzero(self.hs_side[valid] == side)
            j = np.repeat(valid[rows], len(grid))
            ss = np.tile(grid, len(rows))
            t0 = self.to_t[j]
            tt = np.clip(t0 + ss * (self.hs_t[self.next_hs[j]] - t0), lo, hi)
            _, hips = self.hips(tt, self.pelvis_frame(tt))
            heel, toe, _ = self.swing_foot(j, tt, hips[side], side, lifted=False)
            deficit = self._deficit(heel, toe, ss, side).max(axis=0)
            ratio = (deficit / _lift_profile(ss)).reshape(len(rows), len(grid))
            self._swing_lift[rows] = 1.02 * np.maximum(ratio.max(axis=1), 0.0)

    def _deficit(self, heel: np.ndarray, toe: np.ndarray, s: np.ndarray, side: str) -> np.ndarray:
        """How far toe and heel of a swinging foot are below their clearance, shape (2, m), m.

        Negative where the foot clears the floor.
        """
        b = self.body
        clear = self.clearance_m[side] * _lift_profile(s)
        return np.stack([b.toe_height_m + clear - toe[:, 2], b.ankle_height_m + clear - heel[:, 2]])

    def swing_foot(
        self, j: np.ndarray, t: np.ndarray, hip: np.ndarray, side: str, *, lifted: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Swinging foot after toe off ``j``: heel, toe (walker frame) and yaw at times ``t``."""
        b = self.body
        l1, l2 = b.thigh_m, b.shank_m
        row = self._swing_row[j]
        e0 = {k: v[row] for k, v in self._swing["to"].items()}
        e1 = {k: v[row] for k, v in self._swing["hs"].items()}
        t0, t1 = self.to_t[j], self.hs_t[self.next_hs[j]]
        dur = t1 - t0
        s = np.clip((t - t0) / dur, 0.0, 1.0)

        def sag(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            rr = q[:, 0] ** 2 + q[:, 2] ** 2
            alpha = np.arctan2(q[:, 0], -q[:, 2])
            alpha_d = (qd[:, 0] * (-q[:, 2]) + qd[:, 2] * q[:, 0]) / rr
            return alpha, alpha_d

        a0, ad0 = sag(e0["q"], e0["qd"])
        a1, ad1 = sag(e1["q"], e1["qd"])
        alpha = _hermite(s, a0, a1, ad0 * dur, ad1 * dur)
        out = _SIDE_SIGN[side]
        qy = _hermite(s, e0["q"][:, 1], e1["q"][:, 1], e0["qd"][:, 1] * dur, e1["qd"][:, 1] * dur)
        qy = qy + out * self.circumduction_m[side] * np.sin(np.pi * s)
        th0 = _knee_angle(np.linalg.norm(e0["q"], axis=-1), l1, l2)
        th1 = _knee_angle(np.linalg.norm(e1["q"], axis=-1), l1, l2)
        sp, kexp = 0.3, 0.7 / 0.3
        bump_max = sp * (1 - sp) ** kexp
        hb = _smoothstep(np.full_like(s, sp))
        amp = np.maximum(math.radians(self.knee_peak_deg[side]) - ((1 - hb) * th0 + hb * th1), 0.0)
        hs_ = _smoothstep(s)
        theta = (1 - hs_) * th0 + hs_ * th1 + amp * (s * (1 - s) ** kexp) / bump_max
        r = _leg_reach(theta, l1, l2)
        rs = np.sqrt(np.maximum(r * r - qy * qy, 1e-8))
        q = np.stack([rs * np.sin(alpha), qy, -rs * np.cos(alpha)], axis=-1)
        heel = hip + q
        # the foot stops plantarflexing soon after toe off
        pitch = _hermite(s, e0["p"], e1["p"], 0.3 * e0["pd"] * dur, e1["pd"] * dur)
        yaw = e0["yaw"] + (e1["yaw"] - e0["yaw"]) * hs_
        p0 = math.asin((b.toe_height_m - b.ankle_height_m) / b.ankle_toe_m)
        fw = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)
        toe = heel + b.ankle_toe_m * (
            np.cos(p0 + pitch)[:, None] * fw
            + np.array([0.0, 0.0, 1.0]) * np.sin(p0 + pitch)[:, None]
        )
        if lifted:
            profile = _lift_profile(s)
            lift = self._swing_lift[row] * profile
            # the smooth lift covers the deficit on the grid it was sized on; a hard clamp
            # catches what falls between that grid's points (sub-millimetre)
            heel[:, 2] += lift
            toe[:, 2] += lift
            lift = np.maximum(0.0, self._deficit(heel, toe, s, side).max(axis=0))
        else:
            lift = np.zeros_like(s)
        heel[:, 2] += lift
        toe[:, 2] += lift
        return heel, toe, yaw

    # -- everything at once ----------------------------------------------------------------

    def evaluate(self, t: np.ndarray) -> dict[str, Any]:
        """Keypoints (m, 17, 3) in the walker frame and the walker pose at any times."""
        b = self.body
        t = np.asarray(t, dtype=np.float64)
        m = len(t)
        pose = self.walker_pose(t)
        pf = self.pelvis_frame(t)
        pelvis, hips = self.hips(t, pf)
        kp = np.empty((m, N_KEYPOINTS, 3))
        kp[:, KEYPOINT_INDEX["pelvis"]] = pelvis
        for side in SIDES:
            pre = "l_" if side == "left" else "r_"
            j = self.cycle_of(side, t)
            stance = t < self.to_t[j]
            heel = np.empty((m, 3))
            toe = np.empty((m, 3))
            yaw = np.empty(m)
            if np.any(stance):
                hh, tt, _, yy = self.stance_foot(j[stance], t[stance], pose[stance])
                heel[stance], toe[stance], yaw[stance] = hh, tt, yy
            sw = ~stance
            if np.any(sw):
                hh, tt, yy = self.swing_foot(j[sw], t[sw], hips[side][sw], side)
                heel[sw], toe[sw], yaw[sw] = hh, tt, yy
            pole = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(m)], axis=-1)
            knee, heel = _two_link(hips[side], heel, pole, b.thigh_m, b.shank_m)
            kp[:, KEYPOINT_INDEX[pre + "hip"]] = hips[side]
            kp[:, KEYPOINT_INDEX[pre + "knee"]] = knee
            kp[:, KEYPOINT_INDEX[pre + "ankle"]] = heel
            kp[:, KEYPOINT_INDEX[pre + "toe"]] = toe
            kp[:, KEYPOINT_INDEX[pre + "heel"]] = calcaneus_m(heel, toe, knee)
        # trunk: the pelvis→neck line at the documented sagittal/frontal inclinations
        direction = _unit(
            np.stack([np.tan(pf["sagittal"]), np.tan(pf["frontal"]), np.ones(m)], axis=-1)
        )
        neck = pelvis + b.trunk_m * direction
        kp[:, KEYPOINT_INDEX["neck"]] = neck
        kp[:, KEYPOINT_INDEX["mid_spine"]] = 0.5 * (pelvis + neck)
        thorax_yaw = -0.5 * pf["yaw"]
        lateral = np.stack([-np.sin(thorax_yaw), np.cos(thorax_yaw), np.zeros(m)], axis=-1)
        lateral = _unit(lateral - np.sum(lateral * direction, axis=-1, keepdims=True) * direction)
        handles = handle_positions_walker_m(b.height_m)
        for i, side in enumerate(SIDES):
            pre = "l_" if side == "left" else "r_"
            sgn = _SIDE_SIGN[side]
            shoulder = neck + sgn * 0.5 * b.shoulder_width_m * lateral
            wrist = np.broadcast_to(handles[i] + np.array([-0.02, 0.0, 0.03]), (m, 3)).copy()
            pole = np.broadcast_to(_unit(np.array([-0.6, 0.5 * sgn, -0.6])), (m, 3))
            elbow, wrist = _two_link(shoulder, wrist, np.asarray(pole), b.upper_arm_m, b.forearm_m)
            kp[:, KEYPOINT_INDEX[pre + "shoulder"]] = shoulder
            kp[:, KEYPOINT_INDEX[pre + "elbow"]] = elbow
            kp[:, KEYPOINT_INDEX[pre + "wrist"]] = wrist
        return {
            "keypoints": kp,
            "pose": pose,
            "trunk_deg": np.degrees(np.stack([pf["sagittal"], pf["frontal"]], axis=-1)),
        }

    def evaluate_chunked(self, t: np.ndarray) -> dict[str, Any]:
        """:meth:`evaluate` in blocks that stay in the CPU caches (faster on long motions)."""
        t = np.asarray(t, dtype=np.float64)
        if len(t) <= _CHUNK:
            return self.evaluate(t)
        out: dict[str, Any] = {}
        for i in range(0, len(t), _CHUNK):
            part = self.evaluate(t[i : i + _CHUNK])
            for key, value in part.items():
                if key not in out:
                    out[key] = np.empty((len(t), *value.shape[1:]))
                out[key][i : i + len(value)] = value
        return out

    def keypoints(self, t: np.ndarray) -> np.ndarray:
        """Walker-frame keypoints at any times, shape (m, 19, 3) (picklable, for Motion)."""
        return np.asarray(self.evaluate_chunked(t)["keypoints"])

    def keypoints_and_pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Keypoints and walker pose at any times."""
        out = self.evaluate_chunked(t)
        return out["keypoints"], out["pose"]

    # -- the Motion ------------------------------------------------------------------------

    def events(self) -> pd.DataFrame:
        dur = self.sc.duration_s
        rows: list[tuple[float, str, str]] = []
        for t, side in zip(self.hs_t, self.hs_side, strict=True):
            if 0.0 <= t <= dur:
                rows.append((float(t), str(side), "heel_strike"))
        for t, side in zip(self.to_t, self.hs_side, strict=True):
            if 0.0 <= t <= dur:
                rows.append((float(t), str(side), "toe_off"))
        return events_table(rows)

    def motion(self, *, rate_hz: float) -> Motion:
        from gaitlab.simulate.truth import cycles_table

        # the pelvis height is smooth: a 100 Hz grid, linearly interpolated, is exact to µm
        self._pelvis_height_grid(min(rate_hz, 100.0))
        self._swing_ends()
        dur = self.sc.duration_s
        n = math.ceil(dur * rate_hz - 1e-9) + 1
        time_s = np.linspace(0.0, dur, n)
        ev = self.evaluate_chunked(time_s)
        events = self.events()

        cycles = cycles_table(
            events,
            time_s=time_s,
            keypoints_walker_m=ev["keypoints"],
            sample=self.keypoints_and_pose,
        )
        return Motion(
            rate_hz=(n - 1) / dur,
            time_s=time_s,
            keypoints_walker_m=ev["keypoints"],
            events=events,
            cycles=cycles,
            walker_pose_world=ev["pose"],
            walker_twist=self.walker_twist(time_s),
            anthropometry=self.body,
            source="parametric",
            _exact=self.keypoints,
        )
