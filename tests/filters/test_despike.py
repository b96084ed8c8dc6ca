"""The toes' spikes against their ankles (gaitlab.filters.despike)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.errors import InputError
from gaitlab.filters.despike import despike_segments
from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS

FPS = 30.0


def _walk(seconds: float = 6.0) -> tuple[np.ndarray, np.ndarray]:
    """Ankles moving forward and up and down, toes 0.15 m ahead pitching ±25° at 1 Hz."""
    t = np.arange(0.0, seconds, 1.0 / FPS)
    kp = np.full((len(t), N_KEYPOINTS, 3), np.nan)
    for s, phase in (("l_", 0.0), ("r_", np.pi)):
        ankle = np.stack([0.5 * t, np.full_like(t, 0.1 if s == "l_" else -0.1),
                          0.08 + 0.05 * np.maximum(0, np.sin(2 * np.pi * t + phase))], axis=1)
        pitch = np.radians(25.0) * np.sin(2 * np.pi * t + phase)
        toe = ankle + 0.15 * np.stack([np.cos(pitch), np.zeros_like(t), np.sin(pitch)], axis=1)
        kp[:, KEYPOINT_INDEX[s + "ankle"]] = ankle
        kp[:, KEYPOINT_INDEX[s + "toe"]] = toe
    return t, kp


def test_a_walking_foot_passes_unchanged() -> None:
    t, kp = _walk()
    out, replaced = despike_segments(t, kp)
    np.testing.assert_allclose(out, kp, atol=1e-12, equal_nan=True)
    assert replaced == {"l_toe": 0.0, "r_toe": 0.0}


def test_toe_spikes_are_put_back_on_the_foot() -> None:
    t, kp = _walk()
    toe = KEYPOINT_INDEX["r_toe"]
    truth = kp[:, toe].copy()
    spikes = np.array([20, 21, 77, 140])  # single frames and a pair
    kp[spikes, toe] += np.array([-0.10, 0.08, 0.06])  # 14 cm off: the other foot's tip
    out, replaced = despike_segments(t, kp)
    # back within the running median's lag of the truth (the foot pitches at up to 160°/s)
    assert np.linalg.norm(out[spikes, toe] - truth[spikes], axis=1).max() < 0.015
    assert replaced["r_toe"] == pytest.approx(len(spikes) / len(t))
    assert replaced["l_toe"] == 0.0
    untouched = np.setdiff1d(np.arange(len(t)), spikes)
    np.testing.assert_array_equal(out[untouched], kp[untouched])


def test_gaps_stay_gaps_and_short_tracks_are_left_alone() -> None:
    t, kp = _walk()
    kp[50:60, KEYPOINT_INDEX["l_toe"]] = np.nan
    out, _ = despike_segments(t, kp)
    assert np.isnan(out[50:60, KEYPOINT_INDEX["l_toe"]]).all()
    short_t, short = t[:4], kp[:4]
    np.testing.assert_array_equal(despike_segments(short_t, short)[0], short)


def test_bad_shapes_are_one_line_errors() -> None:
    t, kp = _walk()
    with pytest.raises(InputError, match="despike_segments needs"):
        despike_segments(t[:-1], kp)
