"""Gait events: the real C3D files' labels, constructed signals, clean-up rules."""

from __future__ import annotations

import itertools
import logging
from pathlib import Path

import numpy as np
import pytest

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.gait import EventOptions, metrics_from_c3d
from gaitlab.gait.events import detect_events
from gaitlab.gait.frames import find_local_frame
from gaitlab.gait.validation import compare_events, labelled_cadence

DATA = Path(__file__).resolve().parents[1] / "data" / "c3d"
REAL = sorted(p.name for p in DATA.glob("*.c3d"))
KP = skeleton.KEYPOINT_INDEX


@pytest.fixture(scope="module")
def real_results() -> dict:
    logging.disable(logging.WARNING)
    try:
        # The detector's events (the default would form the cycles from the files' labels).
        return {name: metrics_from_c3d(DATA / name, events="detect") for name in REAL}
    finally:
        logging.disable(logging.NOTSET)


@pytest.mark.parametrize("name", REAL)
def test_real_c3d_events_meet_targets(name: str, real_results: dict) -> None:
    result, trial = real_results[name]
    ev = compare_events(result.events, trial.events)
    hs, to = ev["heel_strike"], ev["toe_off"]
    # Issue targets: ≤ 20 ms median HS, ≤ 35 ms median TO, nothing missed or extra.
    assert hs["median_abs_ms"] <= 20.0
    assert to["median_abs_ms"] <= 35.0
    assert hs["missed"] == hs["extra"] == to["missed"] == to["extra"] == 0
    lab = labelled_cadence(trial.events)
    span = result.events.time_s.between(
        trial.events.time_s.min() - 0.05, trial.events.time_s.max() + 0.05
    )
    det = labelled_cadence(result.events[span])
    assert abs(det - lab) / lab <= 0.01
    # Events stay on the file's own time base (the trials start at 1.5–4 s).
    assert result.events.time_s.min() >= trial.time_s[0] - 1e-9


def test_plain_zeni_is_worse_than_refined(real_results: dict) -> None:
    # The bias correction is what brings HS under 20 ms: plain Zeni lands 30–60 ms early.
    name = "btkdata_FunctionalWalk.c3d"
    plain, trial = metrics_from_c3d(
        DATA / name, event_options=EventOptions(hs_refine="none"), events="detect"
    )
    refined = real_results[name][0]
    e_plain = compare_events(plain.events, trial.events)["heel_strike"]
    e_ref = compare_events(refined.events, trial.events)["heel_strike"]
    assert e_plain["median_abs_ms"] > 40.0
    assert e_ref["median_abs_ms"] < 0.5 * e_plain["median_abs_ms"]


def _synthetic_walk(
    *, stride_s: float = 1.2, n_strides: int = 8, rate_hz: float = 100.0, step_m: float = 0.6
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Treadmill-like walk: heel/toe move sinusoidally fore-aft around a fixed pelvis.

    The foot is rigid (toe 0.2 m ahead of the heel): the heel is furthest ahead at phase 0 (its
    heel strike), the toe furthest behind at phase 0.5 (its toe off); the right foot lags by
    half a stride.
    """
    t = np.arange(0, n_strides * stride_s, 1 / rate_hz)
    kp = np.zeros((len(t), 19, 3))
    kp[:, 17:] = np.nan  # no calcaneus, as a pose session: the ankle is the foot's rear point
    kp[:, KP["pelvis"]] = [0, 0, 1.0]
    kp[:, KP["neck"]] = [0.05, 0, 1.5]
    truth = {}
    for side, lag in (("left", 0.0), ("right", 0.5)):
        p = skeleton.SIDE_PREFIX[side]
        phase = t / stride_s - lag
        y = 0.1 if side == "left" else -0.1
        heel_x = 0.5 * step_m * np.cos(2 * np.pi * phase)
        toe_x = heel_x + 0.2
        kp[:, KP[p + "ankle"]] = np.stack([heel_x, np.full_like(t, y), 0.05 + 0 * t], axis=1)
        kp[:, KP[p + "toe"]] = np.stack([toe_x + 0.0 * t, np.full_like(t, y), 0.03 + 0 * t], axis=1)
        kp[:, KP[p + "hip"]] = [0, y, 0.95]
        kp[:, KP[p + "knee"]] = np.stack([0.5 * heel_x, np.full_like(t, y), 0.5 + 0 * t], axis=1)
        k = np.arange(-1, n_strides + 2)
        truth[f"{side}_hs"] = (k + lag) * stride_s
        truth[f"{side}_to"] = (k + lag + 0.5) * stride_s
    return t, kp, truth


def test_zeni_known_answer_constructed() -> None:
    t, kp, truth = _synthetic_walk()
    frame = find_local_frame(t, kp)
    assert not frame.travelling
    np.testing.assert_allclose(frame.vertical, [0, 0, 1])
    np.testing.assert_allclose(frame.progression, [1, 0, 0])
    ev = detect_events(t, kp, frame, options=EventOptions(hs_refine="none", lowpass_hz=0))
    for side in skeleton.SIDES:
        for kind, key in (("heel_strike", "hs"), ("toe_off", "to")):
            got = ev[(ev.side == side) & (ev.kind == kind) & ~ev.near_edge].time_s.to_numpy()
            want = truth[f"{side}_{key}"]
            want = want[(want > t[0] + 0.1) & (want < t[-1] - 0.1)]
            assert len(got) == len(want)
            # Sub-frame (parabolic) interpolation: well under one 10 ms frame.
            np.testing.assert_allclose(got, want, atol=1e-3)


def test_spurious_extremum_removed_and_gap_flagged() -> None:
    t, kp, _ = _synthetic_walk()
    i = KP["l_ankle"]
    # A noise blip 80 ms after a left heel strike (a second, weaker maximum)
    blip = (t > 2.46) & (t < 2.50)
    kp[blip, i, 0] += 0.02
    frame = find_local_frame(t, kp)
    ev = detect_events(t, kp, frame, options=EventOptions(hs_refine="none", lowpass_hz=0))
    hs = ev[ev.kind == "heel_strike"].sort_values("time_s")
    sides = hs.side.to_numpy()
    assert all(a != b for a, b in itertools.pairwise(sides))
    # A long gap in the right foot's rear point: the events next to it are flagged.
    from gaitlab.gait.feet import rear_foot_index

    rear = rear_foot_index(kp, "right")
    gap = (t > 4.0) & (t < 4.6)
    long_gaps = np.zeros((len(t), 19), dtype=bool)
    long_gaps[gap, rear] = True
    kp2 = kp.copy()
    kp2[gap, rear] = np.nan
    ev2 = detect_events(t, kp2, frame, options=EventOptions(hs_refine="none"), long_gaps=long_gaps)
    flagged = ev2[ev2.near_gap]  # any event beside a gap of a keypoint events rest on
    assert len(flagged) >= 1
    assert ((flagged.time_s > 3.8) & (flagged.time_s < 4.8)).all()  # beside the gap only
    margin = EventOptions().gap_margin_s
    at_edges = ev2[ev2.near_edge].time_s
    assert ((at_edges < t[0] + margin) | (at_edges > t[-1] - margin)).all()
    assert not (ev2.near_gap & ev2.near_edge).any()  # no edge here is beside the gap


@pytest.mark.parametrize("method", ["velocity", "zeni+velocity"])
def test_velocity_methods_on_real_files(method: str) -> None:
    # The optional foot-velocity detector (after Ghoussayni 2004) finds every labelled event;
    # it is less accurate than the default here (measured: 8–50 ms median).
    for name in REAL:
        result, trial = metrics_from_c3d(
            DATA / name, event_options=EventOptions(method=method, hs_refine="none"),
            events="detect",
        )
        ev = compare_events(result.events, trial.events)
        for kind in skeleton.EVENT_KINDS:
            assert ev[kind]["missed"] == 0
            assert ev[kind]["median_abs_ms"] < 60.0


def test_bad_options() -> None:
    with pytest.raises(InputError, match="event method"):
        EventOptions(method="magic")
    with pytest.raises(InputError, match="hs_refine"):
        EventOptions(hs_refine="guess")


def test_event_options_for_pose_estimates_correct_zeni_by_its_lead() -> None:
    from gaitlab.errors import InputError
    from gaitlab.gait.events import ZENI_HEEL_STRIKE_LEAD_S, EventOptions, event_options_for

    lead = event_options_for("zeni", hs_correction="zeni_lead")
    assert (lead.hs_refine, lead.hs_bias_s) == ("none", -ZENI_HEEL_STRIKE_LEAD_S)
    assert event_options_for("zeni", hs_correction="heel_landing") == EventOptions()
    assert event_options_for("velocity", hs_correction="zeni_lead") == EventOptions(
        method="velocity")
    with pytest.raises(InputError, match="hs_correction must be one of zeni_lead, heel_landing"):
        event_options_for("zeni", hs_correction="landing")
