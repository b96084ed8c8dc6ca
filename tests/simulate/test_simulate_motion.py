"""Known-answer tests of the parametric motion generator and its ground truth.

Every check here is computed test-side from the keypoints, the walker pose and the events (plain
geometry), independently of gaitlab.gait and of the generator's internals.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitlab.errors import GaitlabError, InputError, OutputError
from gaitlab.simulate import (
    CYCLE_COLUMNS,
    Scenario,
    anthropometry,
    generate_motion,
    handle_positions_walker_m,
    model_cadence_steps_per_min,
    model_step_length_m,
    read_cycles_csv,
    read_events_csv,
    write_truth_tables,
)
from gaitlab.simulate.anthropometry import Anthropometry
from gaitlab.skeleton import CONNECTION_INDICES, KEYPOINT_INDEX, KEYPOINTS, SIDES

ROOT = Path(__file__).resolve().parents[2]
K = KEYPOINT_INDEX


def _world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Walker-frame points (n, 3) to the world with the walker pose (n, 3)."""
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    return np.stack(
        [
            pose[:, 0] + c * points[:, 0] - s * points[:, 1],
            pose[:, 1] + s * points[:, 0] + c * points[:, 1],
            points[:, 2],
        ],
        axis=-1,
    )


def _events(motion, side: str, kind: str) -> np.ndarray:
    ev = motion.events
    return ev.loc[(ev.side == side) & (ev.kind == kind), "time_s"].to_numpy()


def _stances(motion, side: str) -> list[tuple[float, float]]:
    """(heel strike, toe off) pairs of complete stances."""
    hs, to = _events(motion, side, "heel_strike"), _events(motion, side, "toe_off")
    return [(h, float(to[to > h][0])) for h in hs if np.any(to > h)]


SCENARIOS = {
    "straight": Scenario(seed=1, duration_s=20.0),
    "slow_tall": Scenario(seed=2, duration_s=20.0, speed_m_s=0.3, height_m=1.95),
    "fast_short_left": Scenario(seed=3, duration_s=20.0, speed_m_s=0.7, height_m=1.50, path="left"),
    "tight_right": Scenario(seed=4, duration_s=20.0, path="right", turn_radius_m=1.2),
    "impaired": Scenario(
        seed=5,
        duration_s=20.0,
        impairments={"asymmetry": 1.0, "stiff_knee": 0.8, "shuffling": 0.6, "wide_base": 0.5},
        impaired_side="left",
    ),
    "far_lean": Scenario(
        seed=6,
        duration_s=20.0,
        walker_distance_m=1.3,  # the far end of the handles' reach for 1.72 m, drifting beyond
        distance_drift_m=0.2,
        impairments={"forward_lean": 1.0, "lateral_lean": 1.0},
    ),
}


@pytest.fixture(scope="module", params=list(SCENARIOS))
def motion(request):
    return generate_motion(SCENARIOS[request.param])


# --- cadence -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("speed", "height", "impairments", "path"),
    [
        (0.3, 1.60, {}, "straight"),
        (0.5, 1.75, {}, "left"),
        (0.7, 1.90, {}, "right"),
        (0.5, 1.72, {"shuffling": 0.8}, "straight"),
        (0.4, 1.80, {"asymmetry": 1.0, "stiff_knee": 1.0}, "left"),
        (0.6, 1.55, {"wide_base": 1.0, "forward_lean": 1.0}, "straight"),
    ],
)
def test_cadence_from_events_matches_the_model(speed, height, impairments, path):
    sc = Scenario(
        seed=11,
        duration_s=60.0,
        speed_m_s=speed,
        height_m=height,
        impairments=impairments,
        path=path,
        speed_drift=0.0,
        stride_variability=0.02,
    )
    m = generate_motion(sc)
    expected = model_cadence_steps_per_min(
        speed, height_m=height, shuffling=impairments.get("shuffling", 0.0)
    )
    strikes = np.sort(m.events.loc[m.events.kind == "heel_strike", "time_s"].to_numpy())
    cadence = 60.0 * (len(strikes) - 1) / (strikes[-1] - strikes[0])
    assert cadence == pytest.approx(expected, rel=0.01)
    # the cycles' own cadence agrees too
    assert m.cycles.cadence_steps_per_min.mean() == pytest.approx(expected, rel=0.015)
    # and the walker, hence the subject, moves at the scenario's speed
    assert m.cycles.speed_m_s.mean() == pytest.approx(speed, rel=0.03)


def test_published_relation_values():
    # walk ratio 0.0064 m/(steps/min) at 1.75 m: C = sqrt(60 v / WR)
    assert model_cadence_steps_per_min(0.5, height_m=1.75) == pytest.approx(68.47, abs=0.01)
    assert model_step_length_m(0.5, height_m=1.75) == pytest.approx(0.4382, abs=1e-3)
    for v in (0.3, 0.5, 0.7):
        step = model_step_length_m(v, height_m=1.75)
        assert 0.3 <= step <= 0.55
    assert model_step_length_m(0.5, height_m=1.75, shuffling=1.0) == pytest.approx(
        0.5 * model_step_length_m(0.5, height_m=1.75)
    )


def test_without_variability_every_stride_has_the_model_time():
    sc = Scenario(seed=3, duration_s=15.0, speed_drift=0.0, stride_variability=0.0)
    m = generate_motion(sc)
    expected = 120.0 / model_cadence_steps_per_min(0.5, height_m=sc.height_m)
    assert np.allclose(m.cycles.stride_time_s, expected, rtol=1e-9)
    assert np.allclose(m.cycles.step_time_s, expected / 2, rtol=1e-9)


def test_stride_variability_has_the_requested_cv():
    sc = Scenario(seed=8, duration_s=240.0, speed_drift=0.0, stride_variability=0.05)
    cycles = generate_motion(sc).cycles
    st = cycles.stride_time_s
    assert st.std() / st.mean() == pytest.approx(0.05, rel=0.25)
    # step lengths vary too (time × speed and the placement of each foot)
    sl = cycles.step_length_m
    assert 0.03 < sl.std() / sl.mean() < 0.2
    calm = generate_motion(
        Scenario(seed=8, duration_s=60.0, speed_drift=0.0, stride_variability=0.0)
    )
    assert calm.cycles.step_length_m.std() < 0.3 * sl.std()


# --- kinematics ----------------------------------------------------------------------------


def test_segment_lengths_are_constant(motion):
    kp = motion.keypoints_walker_m
    lengths = np.linalg.norm(
        kp[:, CONNECTION_INDICES[:, 1]] - kp[:, CONNECTION_INDICES[:, 0]], axis=-1
    )
    assert np.all(lengths.max(axis=0) - lengths.min(axis=0) < 1e-3)
    nominal = motion.anthropometry.segment_lengths_m()
    from gaitlab.skeleton import POSE_CONNECTIONS as CONNECTIONS

    for i, pair in enumerate(CONNECTIONS):
        assert lengths[0, i] == pytest.approx(nominal[pair], abs=1e-3), pair


def test_feet_never_below_the_floor(motion):
    b = motion.anthropometry
    kp = motion.keypoints_walker_m
    heels = kp[:, [K["l_ankle"], K["r_ankle"]], 2]
    toes = kp[:, [K["l_toe"], K["r_toe"]], 2]
    assert heels.min() >= b.ankle_height_m - 1e-6
    assert toes.min() >= b.toe_height_m - 1e-6
    assert np.all(kp[..., 2] > 0.0)
    assert np.all(np.isfinite(kp))


def test_stance_foot_is_planted_in_the_world(motion):
    """Heel fixed from heel strike to 35 % of the cycle, toe fixed from 15 % to toe off."""
    t, kp, pose = motion.time_s, motion.keypoints_walker_m, motion.walker_pose_world
    for side in SIDES:
        pre = side[0] + "_"
        heel = _world(kp[:, K[pre + "ankle"]], pose)
        toe = _world(kp[:, K[pre + "toe"]], pose)
        hs = _events(motion, side, "heel_strike")
        n_checked = 0
        for h, to in _stances(motion, side):
            nxt = hs[hs > h]
            if not len(nxt):
                continue
            stride = nxt[0] - h
            sel = (t >= h) & (t <= h + 0.35 * stride)
            assert np.ptp(heel[sel], axis=0).max() < 2e-4
            sel = (t >= h + 0.15 * stride) & (t <= to)
            assert np.ptp(toe[sel], axis=0).max() < 2e-4
            n_checked += 1
        assert n_checked >= 5


def test_events_are_where_heel_and_toe_touch_and_leave(motion):
    b = motion.anthropometry
    for side in SIDES:
        pre = side[0] + "_"
        for h in _events(motion, side, "heel_strike"):
            if h < 0.1:
                continue
            before, at = motion.sample(np.array([h - 0.06, h]))[:, K[pre + "ankle"], 2]
            assert at == pytest.approx(b.ankle_height_m, abs=1e-6)
            assert before > b.ankle_height_m + 1e-3  # coming down from the air
            _, toe_at = motion.sample(np.array([h - 0.06, h]))[:, K[pre + "toe"], 2]
            assert toe_at > b.toe_height_m + 0.01  # toe up at heel strike
        for to in _events(motion, side, "toe_off"):
            if to > motion.duration_s - 0.1:
                continue
            at, after = motion.sample(np.array([to, to + 0.06]))[:, K[pre + "toe"], 2]
            assert at == pytest.approx(b.toe_height_m, abs=1e-6)
            assert after > b.toe_height_m + 1e-3
            heel_at = motion.sample(np.array([to]))[0, K[pre + "ankle"], 2]
            assert heel_at > b.ankle_height_m + 0.02  # heel already off


def test_body_is_behind_the_walker_with_hands_on_the_handles(motion):
    kp = motion.keypoints_walker_m
    sc_distance = -kp[:, K["pelvis"], 0]
    assert np.all(sc_distance > 0.25) and np.all(sc_distance < 1.6)
    handles = handle_positions_walker_m(motion.anthropometry.height_m)
    arm = motion.anthropometry.arm_m
    shoulder = kp[:, [K["l_shoulder"], K["r_shoulder"]]]
    reachable = np.linalg.norm(handles[None] - shoulder, axis=-1) < 0.97 * arm
    wrist = kp[:, [K["l_wrist"], K["r_wrist"]]]
    gap = np.linalg.norm(wrist - handles[None], axis=-1)
    assert np.all(gap[reachable] < 0.05)
    # elbows flexed wherever the hands reach the handles
    assert np.all(kp[:, [K["l_elbow"], K["r_elbow"]], 0][reachable] < wrist[..., 0][reachable])
    # the pelvis sways (1 per stride) and bobs (2 per stride) a few cm at most
    assert 0.005 < np.ptp(kp[:, K["pelvis"], 1]) < 0.15
    assert 0.003 < np.ptp(kp[:, K["pelvis"], 2]) < 0.06


def test_knee_and_hip_patterns_are_normal_shapes():
    m = generate_motion(Scenario(seed=2, duration_s=20.0))
    from gaitlab.simulate.truth import knee_flexion_deg, thigh_inclination_deg

    kn = knee_flexion_deg(m.keypoints_walker_m, "right")
    hp = thigh_inclination_deg(m.keypoints_walker_m, "right")
    hs = _events(m, "right", "heel_strike")
    for h, h2 in itertools.pairwise(hs):
        pct = np.linspace(0.0, 1.0, 101)
        k = np.interp(h + pct * (h2 - h), m.time_s, kn)
        assert 3.0 < k[0] < 10.0  # ≈ 5–8° at heel strike
        assert 10.0 < k[5:20].max() < 30.0  # loading-response flexion
        assert 40.0 < k[65:85].max() < 70.0  # swing peak, early swing
        assert int(np.argmax(k)) in range(66, 85)
        # loading response without a sharp V at contact: < 4° per 30-fps frame after it
        near = h + np.arange(0.0, 0.15, 1 / 30)
        assert np.abs(np.diff(np.interp(near, m.time_s, kn))).max() < 4.0
        hip = np.interp(h + pct * (h2 - h), m.time_s, hp)
        assert 10.0 < hip.max() < 35.0 and -20.0 < hip.min() < 0.0
    st = m.cycles.stance_pct
    assert np.all((st > 60) & (st < 70))


def test_cornering_turns_the_walker_and_keeps_the_feet_planted():
    for path, sign in (("left", 1.0), ("right", -1.0)):
        m = generate_motion(Scenario(seed=4, duration_s=15.0, path=path, turn_radius_m=2.0))
        heading = m.walker_pose_world[:, 2]
        assert sign * (heading[-1] - heading[0]) == pytest.approx(
            m.cycles.speed_m_s.mean() * 15.0 / 2.0, rel=0.1
        )
        assert np.all(sign * m.walker_twist[:, 2] > 0)
        # the pose is the integral of the twist
        v_world = np.gradient(m.walker_pose_world[:, :2], m.time_s, axis=0)
        c, s = np.cos(heading), np.sin(heading)
        forward = c * v_world[:, 0] + s * v_world[:, 1]
        lateral = -s * v_world[:, 0] + c * v_world[:, 1]
        assert np.allclose(forward[5:-5], m.walker_twist[5:-5, 0], atol=1e-3)
        assert np.allclose(lateral[5:-5], m.walker_twist[5:-5, 1], atol=1e-3)
        # the two feet land at about the same width either side of the path
        assert m.cycles.groupby("side").step_width_m.mean().min() > 0.05


# --- truth consistency ---------------------------------------------------------------------


def test_truth_tables_match_events_and_heel_geometry(motion):
    cyc, ev = motion.cycles, motion.events
    assert list(cyc.columns) == list(CYCLE_COLUMNS)
    assert len(cyc) >= 8
    assert set(ev.kind) == {"heel_strike", "toe_off"}
    assert ev.time_s.between(0, motion.duration_s).all()
    # a fine grid of "foot on the ground" flags, computed from the events alone
    grid = np.arange(0.0, motion.duration_s, 1e-3)
    down = {}
    for side in SIDES:
        hs, to = _events(motion, side, "heel_strike"), _events(motion, side, "toe_off")
        flags = np.zeros(len(grid), dtype=bool)
        marks = sorted([(t, 1) for t in hs] + [(t, 0) for t in to])
        state = bool(len(to) and (not len(hs) or to[0] < hs[0]))  # in stance at t=0
        last = 0.0
        for tm, kind in marks:
            flags[(grid >= last) & (grid < tm)] = state
            state, last = bool(kind), tm
        flags[grid >= last] = state
        down[side] = flags
    for side in SIDES:
        other = "left" if side == "right" else "right"
        pre, opre = side[0] + "_", other[0] + "_"
        hs = _events(motion, side, "heel_strike")
        rows = cyc[cyc.side == side].reset_index(drop=True)
        assert np.allclose(rows.start_s, hs[: len(rows)]) or np.allclose(
            rows.start_s, hs[1 : len(rows) + 1]
        )
        for _, r in rows.iterrows():
            assert r.stride_time_s == pytest.approx(r.end_s - r.start_s)
            assert r.cadence_steps_per_min == pytest.approx(120.0 / r.stride_time_s)
            to = _events(motion, side, "toe_off")
            toe_off = to[(to > r.start_s) & (to < r.end_s)]
            assert len(toe_off) == 1 and r.toe_off_s == pytest.approx(toe_off[0])
            assert r.stance_pct == pytest.approx(100 * (toe_off[0] - r.start_s) / r.stride_time_s)
            assert r.swing_pct == pytest.approx(100.0 - r.stance_pct)
            contra = _events(motion, other, "heel_strike")
            assert r.step_time_s == pytest.approx(r.end_s - contra[contra < r.end_s][-1])
            # step length / width: the heels at the ending heel strike, walker frame
            kp = motion.sample(np.array([r.start_s, r.end_s]))
            assert r.step_length_m == pytest.approx(
                kp[1, K[pre + "ankle"], 0] - kp[1, K[opre + "ankle"], 0], abs=1e-6
            )
            assert r.step_width_m == pytest.approx(
                abs(kp[1, K[pre + "ankle"], 1] - kp[1, K[opre + "ankle"], 1]), abs=1e-6
            )
            pose = motion.sample_walker_pose(np.array([r.start_s, r.end_s]))
            heels = _world(kp[:, K[pre + "ankle"]], pose)
            assert r.stride_length_m == pytest.approx(
                np.linalg.norm(heels[1, :2] - heels[0, :2]), abs=2e-4
            )
            assert r.speed_m_s == pytest.approx(r.stride_length_m / r.stride_time_s)
            inside = (grid >= r.start_s) & (grid < r.end_s)
            both = np.mean(down[side][inside] & down[other][inside]) * 100
            assert r.double_support_pct == pytest.approx(both, abs=0.3)


def test_truth_angles_follow_their_definitions():
    m = generate_motion(Scenario(seed=9, duration_s=12.0, impairments={"lateral_lean": 0.5}))
    kp, t = m.keypoints_walker_m, m.time_s
    for _, r in m.cycles.iterrows():
        sel = (t >= r.start_s) & (t <= r.end_s)
        pre = r.side[0] + "_"
        thigh = kp[sel, K[pre + "knee"]] - kp[sel, K[pre + "hip"]]
        shank = kp[sel, K[pre + "ankle"]] - kp[sel, K[pre + "knee"]]
        cos = (
            np.sum(thigh * shank, axis=1)
            / np.linalg.norm(thigh, axis=1)
            / np.linalg.norm(shank, axis=1)
        )
        knee = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        assert r.knee_rom_deg == pytest.approx(np.ptp(knee), abs=1e-6)
        assert r.knee_flexion_max_deg == pytest.approx(knee.max(), abs=1e-6)
        hip = np.degrees(np.arctan2(thigh[:, 0], -thigh[:, 2]))
        assert r.thigh_rom_deg == pytest.approx(np.ptp(hip), abs=1e-6)
        trunk = kp[sel, K["neck"]] - kp[sel, K["pelvis"]]
        sag = np.degrees(np.arctan2(trunk[:, 0], trunk[:, 2])).mean()
        front = np.degrees(np.arctan2(trunk[:, 1], trunk[:, 2])).mean()
        assert r.trunk_inclination_sagittal_deg == pytest.approx(sag, abs=1e-6)
        assert r.trunk_inclination_frontal_deg == pytest.approx(front, abs=1e-6)
        # lean towards the impaired (right) side is negative: + is towards the left
        assert -6.0 < r.trunk_inclination_frontal_deg < -4.0


# --- determinism and bad input -------------------------------------------------------------


def test_deterministic_per_seed():
    a = generate_motion(Scenario(seed=21, duration_s=8.0))
    b = generate_motion(Scenario(seed=21, duration_s=8.0))
    c = generate_motion(Scenario(seed=22, duration_s=8.0))
    assert np.array_equal(a.keypoints_walker_m, b.keypoints_walker_m)
    pd.testing.assert_frame_equal(a.events, b.events)
    pd.testing.assert_frame_equal(a.cycles, b.cycles)
    assert a.anthropometry == b.anthropometry
    assert not np.allclose(a.keypoints_walker_m, c.keypoints_walker_m)
    assert a.anthropometry.mass_kg != c.anthropometry.mass_kg
    assert 19.0 <= a.anthropometry.bmi <= 30.0


def test_sample_is_the_dense_motion_and_checks_its_range():
    m = generate_motion(Scenario(seed=1, duration_s=5.0))
    assert np.allclose(m.sample(m.time_s[::7]), m.keypoints_walker_m[::7])
    assert m.time_s[0] == 0.0 and m.time_s[-1] == pytest.approx(5.0)
    assert np.allclose(np.diff(m.time_s), 1.0 / m.rate_hz)
    mid = 0.5 * (m.time_s[10] + m.time_s[11])
    assert np.allclose(
        m.sample(np.array([mid]))[0],
        0.5 * (m.keypoints_walker_m[10] + m.keypoints_walker_m[11]),
        atol=1e-4,
    )
    with pytest.raises(InputError, match=r"sample times must lie in \[0, 5\] s"):
        m.sample(np.array([5.5]))
    with pytest.raises(InputError, match="sample times"):
        m.sample(np.array([np.nan]))


def test_bad_values_are_input_errors():
    with pytest.raises(InputError, match="rate_hz"):
        generate_motion(Scenario(duration_s=2.0), rate_hz=10.0)
    with pytest.raises(InputError, match="height_m"):
        anthropometry(3.0, 70.0)
    with pytest.raises(InputError, match="mass_kg"):
        anthropometry(1.7, float("nan"))
    with pytest.raises(InputError, match="side"):
        from gaitlab.simulate.truth import knee_flexion_deg

        knee_flexion_deg(np.zeros((1, 17, 3)), "middle")


def test_anthropometry_ratios():
    b = anthropometry(1.80, 80.0)
    assert isinstance(b, Anthropometry)
    assert b.thigh_m == pytest.approx(0.245 * 1.80)
    assert b.shank_m + b.ankle_height_m == pytest.approx(0.285 * 1.80)
    assert b.hip_height_m == pytest.approx(b.leg_m + b.ankle_height_m)
    assert b.upper_arm_m == pytest.approx(0.186 * 1.80)
    assert b.foot_length_m == pytest.approx(0.152 * 1.80)
    assert set(b.limb_radius_m) == set(anthropometry(1.6, 50.0).limb_radius_m)
    wide = anthropometry(1.80, 110.0, body_width=1.3)
    assert wide.torso_width_m > b.torso_width_m and wide.torso_depth_m > b.torso_depth_m
    assert all(wide.limb_radius_m[p] >= b.limb_radius_m[p] for p in b.limb_radius_m)
    # the foot solid stays above the floor
    assert b.limb_radius_m[("l_ankle", "l_toe")] <= b.toe_height_m
    given = Anthropometry.from_scenario(Scenario(mass_kg=64.0, height_m=1.6))
    assert given.mass_kg == 64.0


# --- impairments ---------------------------------------------------------------------------


def _cycles(**impairments) -> pd.DataFrame:
    sc = Scenario(seed=31, duration_s=30.0, impairments=impairments, impaired_side="right")
    return generate_motion(sc).cycles


def test_impairments_move_what_they_should():
    base = _cycles()
    stiff = _cycles(stiff_knee=1.0)
    right = stiff.side == "right"
    assert stiff.knee_rom_deg[right].mean() < base.knee_rom_deg.mean() - 12.0
    assert stiff.knee_flexion_max_deg[right].mean() < base.knee_flexion_max_deg.mean() - 12.0

    lean = _cycles(forward_lean=1.0)
    assert (
        lean.trunk_inclination_sagittal_deg.mean() - base.trunk_inclination_sagittal_deg.mean()
        == pytest.approx(20.0, abs=0.5)
    )

    lateral = _cycles(lateral_lean=1.0)
    assert lateral.trunk_inclination_frontal_deg.mean() == pytest.approx(-10.0, abs=0.5)

    wide = _cycles(wide_base=1.0)
    assert wide.step_width_m.mean() - base.step_width_m.mean() == pytest.approx(0.15, abs=0.03)

    shuffle = _cycles(shuffling=1.0)
    assert shuffle.step_length_m.mean() == pytest.approx(0.5 * base.step_length_m.mean(), rel=0.1)
    assert shuffle.cadence_steps_per_min.mean() == pytest.approx(
        2.0 * base.cadence_steps_per_min.mean(), rel=0.05
    )

    asym = _cycles(asymmetry=1.0)
    by_side = asym.groupby("side").mean(numeric_only=True)
    assert by_side.loc["right", "stance_pct"] < by_side.loc["left", "stance_pct"] - 8.0
    assert by_side.loc["right", "step_length_m"] < by_side.loc["left", "step_length_m"] - 0.1
    assert by_side.loc["right", "knee_rom_deg"] < by_side.loc["left", "knee_rom_deg"] - 5.0
    sym = base.groupby("side").mean(numeric_only=True)
    assert abs(sym.loc["right", "stance_pct"] - sym.loc["left", "stance_pct"]) < 0.5


def test_stiff_knee_stiffens_the_impaired_knee_only():
    # The impaired knee's swing peak is scaled by 1 − 0.6·0.7 = 0.58: at 0.5 m/s the peak the
    # generator aims for drops from 49° to 28°, about 20° less knee ROM; the left knee keeps
    # its normal pattern. The right hip hikes while its leg swings (obliquity 3° − 4.2°: the
    # swing-side hip ≈ 4 mm above the stance one instead of ≈ 10 mm below); the left does not.
    def walk(**impairments):
        sc = Scenario(seed=31, duration_s=20.0, impairments=impairments, impaired_side="right")
        return generate_motion(sc)

    def swing_hip_drop_m(motion, side: str) -> float:
        """Mean height of the stance-side hip above the swing-side hip in mid swing, m."""
        toe_offs, strikes = _events(motion, side, "toe_off"), _events(motion, side, "heel_strike")
        mid = np.array([0.5 * (t + strikes[strikes > t][0]) for t in toe_offs[:-1]])
        kp = motion.sample(mid)
        swing, stance = ("l_hip", "r_hip") if side == "left" else ("r_hip", "l_hip")
        return float(np.mean(kp[:, K[stance], 2] - kp[:, K[swing], 2]))

    normal, stiff = walk(), walk(stiff_knee=0.7)
    rom = {m: m.cycles.groupby("side").knee_rom_deg.mean() for m in (normal, stiff)}
    assert rom[stiff]["right"] == pytest.approx(rom[normal]["right"] - 20.0, abs=4.0)
    assert rom[stiff]["left"] == pytest.approx(rom[normal]["left"], abs=2.0)
    assert swing_hip_drop_m(normal, "right") > 0.005
    assert swing_hip_drop_m(stiff, "right") < -0.002
    assert swing_hip_drop_m(stiff, "left") == pytest.approx(
        swing_hip_drop_m(normal, "left"), abs=0.001
    )


# --- files and speed -----------------------------------------------------------------------


def test_truth_tables_round_trip(tmp_path):
    m = generate_motion(Scenario(seed=1, duration_s=6.0))
    write_truth_tables(tmp_path, events=m.events, cycles=m.cycles)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycles.csv", "events.csv"]
    ev = read_events_csv(tmp_path / "events.csv")
    cyc = read_cycles_csv(tmp_path / "cycles.csv")
    pd.testing.assert_frame_equal(ev, m.events, atol=1e-6)
    pd.testing.assert_frame_equal(cyc, m.cycles, atol=1e-6)
    with pytest.raises(OutputError):
        write_truth_tables(tmp_path / "missing", events=m.events, cycles=m.cycles)
    (tmp_path / "bad.csv").write_text("time_s,side\n0.1,left\n")
    with pytest.raises(InputError, match="lacks columns kind"):
        read_events_csv(tmp_path / "bad.csv")
    (tmp_path / "bad2.csv").write_text("time_s,side,kind\n0.1,middle,heel_strike\n")
    with pytest.raises(InputError, match=r"bad2\.csv: event side"):
        read_events_csv(tmp_path / "bad2.csv")
    with pytest.raises(InputError, match="does not exist"):
        read_cycles_csv(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="lacks columns"):
        write_truth_tables(tmp_path, events=m.events, cycles=m.cycles.drop(columns="side"))


def test_a_long_session_is_fast():
    start = time.process_time()
    m = generate_motion(Scenario(seed=1, duration_s=600.0))
    elapsed = time.process_time() - start
    assert m.keypoints_walker_m.shape == (180001, len(KEYPOINTS), 3)
    assert elapsed < 4.0


def test_example_runs():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "generate_motion.py"), "--duration", "8"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert "cadence" in out.stdout and "steps/min" in out.stdout


def test_errors_are_gaitlab_errors():
    assert issubclass(InputError, GaitlabError)


def test_motion_pickles_for_worker_processes():
    import pickle

    m = generate_motion(Scenario(seed=4, duration_s=4.0))
    back = pickle.loads(pickle.dumps(m))
    t = np.array([0.0, 1.2345, 4.0])
    assert np.array_equal(back.sample(t), m.sample(t))
    pd.testing.assert_frame_equal(back.cycles, m.cycles)


def test_one_subject_seed_is_one_patient_on_every_visit() -> None:
    """Two visits of one simulated patient: the same body, clothing and walking style; the
    visit's own variability (scene, rig, step timing) still differs."""
    from gaitlab.simulate.motion import _ParametricGait
    from gaitlab.simulate.session import plan_session

    visits = [Scenario(seed=s, subject_seed=77, duration_s=8.0, impairments={"stiff_knee": 0.4})
              for s in (1, 2)]
    plans = [plan_session(v, render_size=(64, 48))[0] for v in visits]
    gaits = [_ParametricGait(v) for v in visits]
    assert plans[0].appearance == plans[1].appearance
    assert plans[0].shape == plans[1].shape
    style = ("lean0_deg", "crouch_deg", "sway_m", "toe_out_rad", "base_width_m")
    assert [getattr(gaits[0], a) for a in style] == [getattr(gaits[1], a) for a in style]
    assert not np.array_equal(plans[0].timing.stamp_ns["gait_camera"],
                              plans[1].timing.stamp_ns["gait_camera"])
    # without a subject seed, the seed draws the subject as well: two seeds, two subjects
    other = [_ParametricGait(Scenario(seed=s, duration_s=8.0)) for s in (1, 2)]
    assert other[0].base_width_m != other[1].base_width_m
    assert _ParametricGait(Scenario(seed=1, duration_s=8.0)).base_width_m == pytest.approx(
        _ParametricGait(Scenario(seed=1, subject_seed=None, duration_s=8.0)).base_width_m)
    with pytest.raises(InputError, match="subject_seed"):
        Scenario(subject_seed=-1)
