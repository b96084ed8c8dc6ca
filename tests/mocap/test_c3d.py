"""C3D input/output: the real files in tests/data/c3d and constructed ones."""

from __future__ import annotations

import logging
from pathlib import Path

import ezc3d
import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.errors import MotionFileError
from gaitlab.gait.joint_centres import harrington_hip_centres
from gaitlab.gait.motion import mocap_to_keypoints
from gaitlab.mocap.c3d import read_c3d, write_c3d

DATA = Path(__file__).resolve().parents[1] / "data" / "c3d"
FILES = {
    "kineticstoolkit_walk.c3d": (100.0, 153, 8),
    "gaitalytics_test_small.c3d": (100.0, 249, 13),
    "btkdata_FunctionalWalk.c3d": (120.0, 480, 11),
}

PIG = ("LASI", "RASI", "LPSI", "RPSI", "LKNE", "RKNE", "LHEE", "RHEE", "LTOE", "RTOE")


def _write_markers(
    path: Path,
    markers: dict[str, np.ndarray],
    *,
    rate_hz: float = 100.0,
    units: str = "mm",
    events: list[tuple[list[float], str, str]] = (),  # type: ignore[assignment]
    first_frame: int = 1,
) -> None:
    """Write a C3D with ezc3d directly (markers given in `units`)."""
    c3d = ezc3d.c3d()
    names = list(markers)
    n = next(iter(markers.values())).shape[0]
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = names
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    data = np.ones((4, len(names), n))
    for i, name in enumerate(names):
        data[:3, i, :] = markers[name].T
    c3d["data"]["points"] = data
    c3d["header"]["points"]["first_frame"] = first_frame - 1
    for time, context, label in events:
        c3d.add_event(time=time, context=context, label=label)
    c3d.write(str(path))


def _standing_markers(n: int = 50) -> dict[str, np.ndarray]:
    """A subject facing +x, lab frame in metres, walking at 1 m/s."""
    x = np.linspace(0, 0.49, n)[:, None]
    base = {
        "LASI": (0.10, 0.12, 1.00),
        "RASI": (0.10, -0.12, 1.00),
        "LPSI": (-0.08, 0.05, 1.02),
        "RPSI": (-0.08, -0.05, 1.02),
        "LKNE": (0.05, 0.15, 0.50),
        "RKNE": (0.05, -0.15, 0.50),
        "LHEE": (-0.02, 0.10, 0.05),
        "RHEE": (-0.02, -0.10, 0.05),
        "LTOE": (0.15, 0.10, 0.03),
        "RTOE": (0.15, -0.10, 0.03),
    }
    return {k: np.asarray(v)[None, :] + np.hstack([x, 0 * x, 0 * x]) for k, v in base.items()}


@pytest.mark.parametrize("name", sorted(FILES))
def test_real_files_read(name: str) -> None:
    rate, first, n_events = FILES[name]
    trial = read_c3d(DATA / name)
    assert trial.rate_hz == rate
    assert trial.first_frame == first
    assert trial.time_s[0] == pytest.approx((first - 1) / rate)
    assert len(trial.events) == n_events
    assert set(trial.events["side"]) == {"left", "right"}
    assert set(trial.events["kind"]) == {"heel_strike", "toe_off"}
    assert trial.events["time_s"].between(trial.time_s[0], trial.time_s[-1]).all()
    # mm in the file → metres: a heel marker is within 0.3 m of the floor at some time.
    heel_z = trial.markers["LHEE"][:, 2]
    assert 0.0 < np.nanmin(heel_z) < 0.3
    assert "LKneeAngles" in trial.angles
    time_s, kp, info = mocap_to_keypoints(trial)
    assert kp.shape == (trial.n_frames, 19, 3)
    assert np.array_equal(time_s, trial.time_s)
    # Thigh and shank lengths of an adult.
    thigh = np.nanmedian(np.linalg.norm(kp[:, 13] - kp[:, 14], axis=1))
    assert 0.3 < thigh < 0.5
    assert info["hip_centre_method"].startswith("Harrington")


def test_btkdata_events_all_in_span_and_alternate() -> None:
    trial = read_c3d(DATA / "btkdata_FunctionalWalk.c3d")
    hs = trial.events[trial.events.kind == "heel_strike"]
    # Heel strikes alternate left/right once sorted (the file's 1D EVENT:TIMES read as pairs).
    assert all(a != b for a, b in zip(hs.side[:-1], hs.side[1:], strict=True))
    assert hs.time_s.iloc[0] == pytest.approx(4.525, abs=1e-4)


def test_hip_centres_close_to_the_labs() -> None:
    # The gaitalytics file carries Plug-in Gait's femur origins (LFEP = hip joint centre).
    trial = read_c3d(DATA / "gaitalytics_test_small.c3d")
    _, kp, _ = mocap_to_keypoints(trial)
    for idx, ref in ((13, "LFEP"), (9, "RFEP")):
        err = np.nanmedian(np.linalg.norm(kp[:, idx] - trial.markers[ref], axis=1))
        assert err < 0.025  # Harrington vs Davis (PiG): ≈ 1–2 cm apart


def test_harrington_known_answer() -> None:
    # Pelvis width 0.24 m, depth 0.18 m, facing +x, z up.
    lasi = np.array([[0.0, 0.12, 1.0]])
    rasi = np.array([[0.0, -0.12, 1.0]])
    psis = np.array([[-0.18, 0.0, 1.0]])
    left, right, lateral = harrington_hip_centres(lasi, rasi, psis)
    x = (-0.24 * 180 - 9.9) / 1e3
    z_up = (-0.30 * 240 - 10.9) / 1e3
    lat = (0.33 * 240 + 7.3) / 1e3
    np.testing.assert_allclose(left[0], [x, lat, 1.0 + z_up], atol=1e-12)
    np.testing.assert_allclose(right[0], [x, -lat, 1.0 + z_up], atol=1e-12)
    np.testing.assert_allclose(lateral[0], [0, -1, 0], atol=1e-12)


def test_mm_and_m_files_agree(tmp_path: Path) -> None:
    markers = _standing_markers()
    _write_markers(tmp_path / "m.c3d", markers, units="m")
    _write_markers(tmp_path / "mm.c3d", {k: 1e3 * v for k, v in markers.items()}, units="mm")
    a = read_c3d(tmp_path / "m.c3d")
    b = read_c3d(tmp_path / "mm.c3d")
    for name in markers:
        np.testing.assert_allclose(a.markers[name], markers[name], atol=1e-6)
        np.testing.assert_allclose(b.markers[name], markers[name], atol=1e-6)


def test_not_a_c3d(tmp_path: Path) -> None:
    path = tmp_path / "walk.c3d"
    path.write_text("time_s,pelvis_x\n0,1\n")
    with pytest.raises(MotionFileError, match="not a C3D"):
        read_c3d(path)
    with pytest.raises(MotionFileError, match="does not exist"):
        read_c3d(tmp_path / "absent.c3d")
    truncated = tmp_path / "truncated.c3d"
    truncated.write_bytes(bytes([2, 0x50]) + bytes(100))
    with pytest.raises(MotionFileError, match=r"truncated\.c3d"):
        read_c3d(truncated)


def test_missing_core_markers_listed(tmp_path: Path) -> None:
    markers = _standing_markers()
    del markers["LHEE"], markers["LPSI"], markers["RPSI"]
    _write_markers(tmp_path / "few.c3d", markers, units="m")
    trial = read_c3d(tmp_path / "few.c3d")
    with pytest.raises(MotionFileError) as info:
        mocap_to_keypoints(trial)
    msg = str(info.value)
    # without a heel marker the foot's rear point is the ankle; this file has neither
    assert "l_heel or l_ankle (needs LHEE or LANK or LMED)" in msg
    assert "LASI and RASI and LPSI and RPSI or LASI and RASI and SACR" in msg
    assert "found markers: LASI, LKNE" in msg
    assert "--markers FILE" in msg and "\n" not in msg


def test_absent_upper_body_is_nan_with_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    markers = _standing_markers()
    markers["SACR"] = 0.5 * (markers.pop("LPSI") + markers.pop("RPSI"))
    markers["C7"] = markers["LASI"] + [-0.15, -0.12, 0.45]
    _write_markers(tmp_path / "lower.c3d", markers, units="m")
    with caplog.at_level(logging.WARNING):
        _, kp, info = mocap_to_keypoints(read_c3d(tmp_path / "lower.c3d"))
    assert "l_shoulder" in info["missing"] and "neck" not in info["missing"]
    assert np.isnan(kp[:, skeleton.KEYPOINT_INDEX["l_shoulder"]]).all()
    assert not np.isnan(kp[:, skeleton.KEYPOINT_INDEX["neck"]]).any()
    assert "their columns are NaN" in caplog.text
    # A mapping override: the neck from the left shoulder marker instead.
    markers["LSHO"] = markers["C7"] + [0, 0.18, 0]
    _write_markers(tmp_path / "lower2.c3d", markers, units="m")
    _, kp2, info2 = mocap_to_keypoints(
        read_c3d(tmp_path / "lower2.c3d"), mapping={"neck": [["LSHO"]]}
    )
    np.testing.assert_allclose(kp2[:, 2], markers["LSHO"], atol=1e-6)
    assert info2["sources"]["neck"] == ["LSHO"]


def test_events_labels_contexts_and_malformed(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    markers = {k: 1e3 * v for k, v in _standing_markers(100).items()}  # 1.0–1.99 s
    events = [
        ([0, 1.2], "Left", "Foot Strike"),
        ([0, 1.5], "General", "Right Foot Off"),  # whole name in LABELS
        ([0, 1.7], "Right", "Foot Strike"),
        ([1.25, 0], "Left", "Foot Off"),  # seconds in the minutes slot → 75 s
        ([0, 0.0], "Left", "Foot Strike"),  # placeholder at 0 s
        ([0, 1.3], "General", "Event"),  # not a foot event
    ]
    _write_markers(tmp_path / "ev.c3d", markers, events=events, first_frame=101)
    with caplog.at_level(logging.WARNING):
        trial = read_c3d(tmp_path / "ev.c3d")
    assert trial.time_s[0] == pytest.approx(1.0)
    expected = skeleton.events_table(
        [(1.2, "left", "heel_strike"), (1.5, "right", "toe_off"), (1.7, "right", "heel_strike")]
    )
    pd.testing.assert_frame_equal(trial.events, expected, atol=1e-6)
    assert len(trial.dropped_events) == 3
    assert "75 s: outside the trial's time span 1–1.99 s" in caplog.text
    assert "'General'/'Event'" in caplog.text


def test_write_read_roundtrip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    time_s = 2.0 + np.arange(60) / 30.0
    kp = rng.normal(0, 0.5, (60, 19, 3))
    kp[10:15, 4] = np.nan
    events = skeleton.events_table(
        [(2.1, "left", "heel_strike"), (2.5, "right", "toe_off"), (3.0, "right", "heel_strike")]
    )
    out = tmp_path / "gaitlab.c3d"
    write_c3d(out, time_s, kp, events)
    back = read_c3d(out)
    assert back.rate_hz == pytest.approx(30.0)
    np.testing.assert_allclose(back.time_s, time_s, atol=1e-9)
    got = np.stack([back.markers[k] for k in skeleton.KEYPOINTS], axis=1)
    np.testing.assert_allclose(got, kp, atol=1e-6, equal_nan=True)
    pd.testing.assert_frame_equal(back.events, events, atol=1e-5)
    raw = ezc3d.c3d(str(out))
    assert list(raw["parameters"]["EVENT"]["LABELS"]["value"]) == [
        "Foot Strike",
        "Foot Off",
        "Foot Strike",
    ]
    assert list(raw["parameters"]["EVENT"]["CONTEXTS"]["value"]) == ["Left", "Right", "Right"]
    with pytest.raises(Exception, match="exists"):
        write_c3d(out, time_s, kp, events)


def test_subject_prefixed_labels(tmp_path: Path) -> None:
    markers = {f"Bob:{k}": v for k, v in _standing_markers().items()}
    _write_markers(tmp_path / "prefixed.c3d", markers, units="m")
    trial = read_c3d(tmp_path / "prefixed.c3d")
    assert "LASI" in trial.markers and "Bob:LASI" not in trial.markers
    _, kp, _ = mocap_to_keypoints(trial)
    assert not np.isnan(kp[:, skeleton.KEYPOINT_INDEX["l_heel"]]).any()
