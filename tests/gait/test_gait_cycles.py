"""Cycle timing, spatial parameters and validity flags: known answers on constructed data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.gait.cycles import ValidityOptions, cycle_timing, flag_validity, unmeasured_reason
from gaitlab.gait.frames import find_local_frame
from gaitlab.gait.spatiotemporal import Odometry, spatial_parameters
from gaitlab.gait.summary import SUMMARY_PARAMETERS, parameter_stats, symmetry

KP = skeleton.KEYPOINT_INDEX


def _events() -> pd.DataFrame:
    rows = [(t, "left", "heel_strike") for t in (0.0, 1.0, 2.0)]
    rows += [(t, "right", "heel_strike") for t in (0.5, 1.5)]
    rows += [(t, "left", "toe_off") for t in (0.6, 1.6)]
    rows += [(t, "right", "toe_off") for t in (0.1, 1.1, 2.1)]
    return skeleton.events_table(rows)


def test_cycle_timing_known_answer() -> None:
    cycles = cycle_timing(_events())
    left = cycles[cycles.side == "left"].reset_index(drop=True)
    right = cycles[cycles.side == "right"].reset_index(drop=True)
    assert list(left.cycle) == [0, 1] and list(right.cycle) == [0]
    row = left.iloc[0]
    assert row.start_s == 0.0 and row.end_s == 1.0 and row.toe_off_s == 0.6
    assert row.stride_time_s == pytest.approx(1.0)
    assert row.step_time_s == pytest.approx(0.5)
    assert row.cadence_steps_per_min == pytest.approx(120.0)
    assert row.stance_pct == pytest.approx(60.0)
    assert row.swing_pct == pytest.approx(40.0)
    assert row.double_support_pct == pytest.approx(20.0)  # (0.1 − 0) + (0.6 − 0.5)
    assert row.single_support_pct == pytest.approx(40.0)  # right swing 0.1 → 0.5
    assert row.timing_problem == ""
    r = right.iloc[0]
    assert (r.start_s, r.end_s, r.toe_off_s) == (0.5, 1.5, 1.1)
    assert r.step_time_s == pytest.approx(0.5)
    assert r.double_support_pct == pytest.approx(20.0)


def test_missing_events_reported() -> None:
    ev = _events()
    ev = ev[~((ev.side == "left") & (ev.kind == "toe_off") & (ev.time_s == 1.6))]
    ev = ev[~((ev.side == "right") & (ev.kind == "heel_strike") & (ev.time_s == 1.5))]
    cycles = cycle_timing(ev)
    second = cycles[(cycles.side == "left") & (cycles.cycle == 1)].iloc[0]
    assert "no left toe off" in second.timing_problem
    assert "no right heel strike" in second.timing_problem
    assert np.isnan(second.stance_pct)


def test_validity_flags() -> None:
    rows = []
    t = 0.0
    for k, stride in enumerate([1.0, 1.0, 1.6, 1.0, 0.5, 1.0]):
        rows.append((t, "left", "heel_strike"))
        rows.append((t + 0.5 * stride, "right", "heel_strike"))
        rows.append((t + 0.6 * stride, "left", "toe_off"))
        rows.append((t + 0.1 * stride, "right", "toe_off"))
        t += stride
        del k
    rows.append((t, "left", "heel_strike"))
    cycles = cycle_timing(skeleton.events_table(rows))
    left = cycles[cycles.side == "left"].reset_index(drop=True)
    n = len(left)
    missing = np.zeros(n)
    missing[1] = 0.5
    conf = np.ones(n)
    conf[3] = 0.2
    heading = np.zeros(n)
    heading[5] = 40.0
    valid, reasons = flag_validity(
        left, missing_fraction=missing, mean_conf=conf, heading_change_deg=heading
    )
    assert list(valid) == [True, False, False, False, False, False]
    assert "missing data (50 %" in reasons[1]
    assert "too long (1.60 s" in reasons[2]
    assert "low confidence (0.20)" in reasons[3]
    assert "too short (0.50 s" in reasons[4]
    assert "turning (40°" in reasons[5]
    strict = ValidityOptions(stride_time_tolerance=0.7)
    valid2, _ = flag_validity(
        left,
        missing_fraction=missing * 0,
        mean_conf=conf * 0 + 1,
        heading_change_deg=heading * 0,
        options=strict,
    )
    assert valid2.all()


def _footprints(travel: bool) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    """Stepping with footprints 0.5 m apart along +x, 0.2 m wide, at 1 step/0.5 s.

    Each foot jumps instantly to its next footprint at its heel strike (no swing needed for
    the spatial definitions). ``travel=False`` expresses it in a frame moving at 1 m/s (the
    walker frame), where the planted feet slide backwards.
    """
    rate = 100.0
    t = np.arange(0, 4.0, 1 / rate)
    kp = np.zeros((len(t), 19, 3))
    kp[:, 17:] = np.nan  # no calcaneus, as a pose session: the ankle is the foot's rear point
    for side, y, phase in (("left", 0.1, 0.0), ("right", -0.1, 0.5)):
        p = skeleton.SIDE_PREFIX[side]
        n_strike = np.floor((t - phase) / 1.0)  # strikes at phase + k
        x = 1.0 * (n_strike + phase) + 0.25  # 1 m stride, half a step ahead at strike
        heel = np.stack([x, np.full_like(t, y), np.full_like(t, 0.05)], axis=1)
        kp[:, KP[p + "ankle"]] = heel
        kp[:, KP[p + "toe"]] = heel + np.array([0.2, 0, -0.02])
        kp[:, KP[p + "hip"]] = np.stack([t, np.full_like(t, y), np.full_like(t, 0.9)], axis=1)
        kp[:, KP[p + "knee"]] = kp[:, KP[p + "hip"]] + [0.05, 0, -0.43]
    kp[:, KP["pelvis"]] = 0.5 * (kp[:, KP["l_hip"]] + kp[:, KP["r_hip"]])
    kp[:, KP["neck"]] = kp[:, KP["pelvis"]] + [0.05, 0, 0.55]
    if not travel:
        kp[:, :, 0] -= t[:, None]
    rows = [(k + 0.0, "left", "heel_strike") for k in range(4)]
    rows += [(k + 0.5, "right", "heel_strike") for k in range(4)]
    return t, kp, skeleton.events_table(rows)


@pytest.mark.parametrize("travel", [True, False])
def test_spatial_known_answer(travel: bool) -> None:
    t, kp, events = _footprints(travel)
    frame = find_local_frame(t, kp)
    assert frame.travelling is travel
    cycles = cycle_timing(events)
    values, source, _ = spatial_parameters(cycles, t + 1e-9, kp, frame)
    ok = np.isfinite(values["step_length_m"])
    assert ok.sum() >= 4
    # At a heel strike the striking heel has just landed 0.5 m ahead of the other one.
    np.testing.assert_allclose(values["step_length_m"][ok], 0.5, atol=0.011)
    np.testing.assert_allclose(values["step_width_m"][ok], 0.2, atol=1e-9)
    ok_stride = np.isfinite(values["stride_length_m"])  # a cycle from t = 0 has no earlier heel
    assert ok_stride.sum() >= 4
    np.testing.assert_allclose(values["stride_length_m"][ok_stride], 1.0, atol=0.021)
    np.testing.assert_allclose(values["speed_m_s"][ok_stride], 1.0, atol=0.021)
    assert source == "stride"
    if not travel:
        odo = Odometry(pd.DataFrame({"time_s": t, "linear_x_m_s": np.full_like(t, 1.0)}))
        v2, s2, _ = spatial_parameters(cycles, t + 1e-9, kp, frame, odometry=odo)
        assert s2 == "odometry"
        np.testing.assert_allclose(v2["speed_m_s"][ok], 1.0, atol=1e-9)
        ok2 = np.isfinite(v2["stride_length_m"])
        assert ok2.sum() >= 4
        np.testing.assert_allclose(v2["stride_length_m"][ok2], 1.0, atol=0.011)


def test_summary_stats_and_symmetry() -> None:
    cycles = pd.DataFrame(
        {
            "side": ["left", "left", "right", "right", "right"],
            "valid": [True, True, True, True, False],
            "step_length_m": [0.50, 0.54, 0.40, 0.44, 9.9],
        }
    )
    for name in SUMMARY_PARAMETERS:
        if name not in cycles:
            cycles[name] = np.nan
    stats = parameter_stats(cycles)
    left = stats["step_length_m"]["left"]
    assert left["mean"] == pytest.approx(0.52) and left["n"] == 2
    assert left["sd"] == pytest.approx(np.std([0.50, 0.54], ddof=1))
    assert left["cv_pct"] == pytest.approx(100 * left["sd"] / 0.52)
    assert stats["step_length_m"]["both"]["n"] == 4
    sym = symmetry(stats)["step_length_m"]
    assert sym["ratio_left_right"] == pytest.approx(0.52 / 0.42)
    assert sym["symmetry_index_pct"] == pytest.approx(200 * 0.10 / 0.94)
    assert "trunk_inclination_sagittal_deg" not in symmetry(stats)


def test_unmeasured_reason_names_what_is_missing() -> None:
    options = ValidityOptions(max_missing_fraction=0.2, min_mean_conf=0.5)
    ok = {"missing_fraction": 0.2, "mean_conf": 0.5, "gap_fraction": 0.1, "options": options}
    assert unmeasured_reason(**ok) == ""
    assert unmeasured_reason(**{**ok, "missing_fraction": 0.62}) == "missing data (62 % of frames)"
    assert unmeasured_reason(**{**ok, "gap_fraction": 0.18}) == "gaps over 18 % of the cycle"
    assert unmeasured_reason(**{**ok, "mean_conf": 0.31}) == "low confidence (0.31)"
    assert unmeasured_reason(**{**ok, "missing_fraction": 1.0, "mean_conf": 0.1}) == (
        "missing data (100 % of frames), low confidence (0.10)"
    )
    assert unmeasured_reason(**{**ok, "mean_conf": float("nan")}) == ""  # no confidence known


@pytest.mark.parametrize("split", [True, False])
def test_edge_and_gap_flags_give_their_own_reasons(split: bool) -> None:
    ev = _events()
    ev["near_gap"] = ev["time_s"] == 1.6  # a left toe off beside a gap: left cycle 1
    if split:  # today's events.csv: the recording's edge flagged apart
        ev["near_edge"] = ev["time_s"] == 0.0  # left cycle 0 starts at the recording's start
    else:  # older events.csv: near_gap meant either
        ev.loc[ev["time_s"] == 0.0, "near_gap"] = True
    cycles = cycle_timing(ev)
    assert ("near_edge" in cycles) == split
    n = len(cycles)
    _, reasons = flag_validity(
        cycles, missing_fraction=np.zeros(n), mean_conf=np.ones(n),
        heading_change_deg=np.zeros(n), recording_s=(0.0, 2.2), edge_margin_s=0.1,
    )
    by_cycle = dict(zip(zip(cycles.side, cycles.cycle, strict=True), reasons, strict=True))
    assert by_cycle[("left", 0)] == "event at the recording's start or end"
    assert by_cycle[("left", 1)] == "event near a gap in the keypoints"
    assert by_cycle[("right", 0)] == ""
