"""Each simulated session's rig: drawn from its seed around the ASBGo mounting, written to the
bag and the truth, and refused when no walker could have it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitlab.bags.read import SessionReader
from gaitlab.calibration import (
    ASBGO_MOUNTING,
    DEFAULT_INTRINSICS,
    CameraCalibration,
    Rig,
    camera_mount,
    default_rig,
)
from gaitlab.cli import main
from gaitlab.errors import InputError
from gaitlab.simulate.rig import RIG_VARIATION, check_rig, draw_rig
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import plan_session, simulate_session


def _pitch_deg(t: np.ndarray) -> float:
    return float(np.degrees(np.arcsin(t[2, 2])))


def test_default_rig_is_the_measured_asbgo_mounting() -> None:
    rig = default_rig()
    gait = rig.gait.walker_from_camera
    assert gait[2, 3] == pytest.approx(0.90)
    assert _pitch_deg(gait) == pytest.approx(-40.5)
    assert _pitch_deg(rig.posture.walker_from_camera) == pytest.approx(8.0)


def test_rigs_at_the_edges_put_every_offset_at_its_full_range() -> None:
    signs = []
    for seed in range(12):
        _, mounting = draw_rig(np.random.default_rng([seed, 205]), at_edges=True, spread=0.5)
        for entry in mounting.values():
            for name, half in RIG_VARIATION.items():
                assert abs(entry["offsets"][name]) == pytest.approx(0.5 * half)
                signs.append(np.sign(entry["offsets"][name]))
    assert 0.3 < np.mean(np.array(signs) > 0) < 0.7  # both edges drawn


def test_roll_and_yaw_turn_the_camera_as_documented() -> None:
    level = camera_mount(x_m=0, y_m=0, z_m=1, pitch_deg=0)
    rolled = camera_mount(x_m=0, y_m=0, z_m=1, pitch_deg=0, roll_deg=90)
    # +90° roll: the image's +u axis turns to where +v (walker down) was.
    np.testing.assert_allclose(rolled[:3, 0], level[:3, 1], atol=1e-12)
    np.testing.assert_allclose(rolled[:3, 2], level[:3, 2], atol=1e-12)
    yawed = camera_mount(x_m=0, y_m=0, z_m=1, pitch_deg=0, yaw_deg=90)
    np.testing.assert_allclose(yawed[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)


def test_drawn_rigs_vary_within_the_stated_ranges_and_repeat_per_seed() -> None:
    heights, pitches = [], []
    for seed in range(40):
        _, mounting = draw_rig(np.random.default_rng([seed, 205]))
        for cam, entry in mounting.items():
            for name, half in RIG_VARIATION.items():
                assert abs(entry["offsets"][name]) <= half
                assert entry[name] == pytest.approx(ASBGO_MOUNTING[cam][name]
                                                    + entry["offsets"][name])
        heights.append(mounting["gait_camera"]["z_m"])
        pitches.append(mounting["gait_camera"]["pitch_deg"])
    assert np.ptp(heights) > 0.06 and np.ptp(pitches) > 10.0  # spread over most of the range
    a, _ = draw_rig(np.random.default_rng([7, 205]))
    b, _ = draw_rig(np.random.default_rng([7, 205]))
    np.testing.assert_array_equal(a.gait.walker_from_camera, b.gait.walker_from_camera)
    nominal, _ = draw_rig(np.random.default_rng(0), spread=0.0)
    np.testing.assert_allclose(nominal.gait.walker_from_camera,
                               default_rig().gait.walker_from_camera)


def test_the_bag_and_the_truth_carry_the_drawn_rig(tmp_path: Path) -> None:
    out = tmp_path / "s.bag"
    scenario = Scenario(duration_s=1.0, seed=21)
    simulate_session(out, scenario, render_size=(160, 120), workers=1, progress=False)
    meta = json.loads((tmp_path / "s.truth" / "scenario.json").read_text())
    assert meta["rig_mounting"]["source"] == "drawn"
    drawn = meta["rig_mounting"]["cameras"]["gait_camera"]
    plan, _ = plan_session(scenario, render_size=(160, 120))
    with SessionReader(out) as reader:
        np.testing.assert_allclose(reader.rig.gait.walker_from_camera,
                                   plan.rig.gait.walker_from_camera, atol=1e-6)
        assert reader.rig.gait.walker_from_camera[2, 3] == pytest.approx(drawn["z_m"], abs=1e-6)
        assert reader.rig.gait.intrinsics.width == 160
    assert meta["scenario"]["walker_distance_m"] == scenario.walker_distance_m


def _rig_with_gait(**mount: float) -> Rig:
    base = default_rig()
    gait = CameraCalibration(name="gait_camera", intrinsics=DEFAULT_INTRINSICS["gait_camera"],
                             walker_from_camera=camera_mount(**mount))
    return Rig(posture=base.posture, gait=gait)


@pytest.mark.parametrize(
    ("mount", "match"),
    [({"x_m": 0, "y_m": 0, "z_m": -0.1, "pitch_deg": -40}, "gait_camera height must be between"),
     ({"x_m": 0, "y_m": 0, "z_m": 0.9, "pitch_deg": -89}, "gait_camera pitch must be between"),
     ({"x_m": 0, "y_m": 0, "z_m": 0.9, "pitch_deg": -40, "yaw_deg": 180},
      "gait_camera must face the user"),
     ({"x_m": 3, "y_m": 0, "z_m": 0.9, "pitch_deg": -40}, "within 1 m of the walker's origin")],
)
def test_impossible_rigs_are_one_line_errors(mount: dict, match: str) -> None:
    with pytest.raises(InputError, match=match) as err:
        check_rig(_rig_with_gait(**mount))
    assert "\n" not in str(err.value)


def test_hands_out_of_reach_is_refused_by_name() -> None:
    with pytest.raises(InputError, match=r"walker_distance_m must be between .* hands reach"):
        Scenario(height_m=1.6, walker_distance_m=0.4)
    with pytest.raises(InputError, match=r"rig_variation must be between 0\.0 and 1\.0"):
        Scenario(rig_variation=2.0)


def test_cli_bad_rig_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.bag"
    assert main(["simulate", str(out), "--duration", "1", "--gait-height", "-0.2",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "--gait-height" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_draws_the_rig_unless_a_mounting_is_given(tmp_path: Path) -> None:
    common = ["--duration", "1", "--image-size", "80x60", "--workers", "1", "--quiet"]
    assert main(["simulate", str(tmp_path / "a.bag"), *common, "--seed", "3"]) == 0
    drawn = json.loads((tmp_path / "a.truth" / "scenario.json").read_text())["rig_mounting"]
    assert drawn["source"] == "drawn"
    assert any(abs(v) > 0 for v in drawn["cameras"]["gait_camera"]["offsets"].values())
    assert main(["simulate", str(tmp_path / "b.bag"), *common, "--rig-variation", "0"]) == 0
    nominal = json.loads((tmp_path / "b.truth" / "scenario.json").read_text())["rig_mounting"]
    assert all(v == 0 for v in nominal["cameras"]["gait_camera"]["offsets"].values())
    assert main(["simulate", str(tmp_path / "c.bag"), *common, "--gait-pitch", "-30"]) == 0
    given = json.loads((tmp_path / "c.truth" / "scenario.json").read_text())["rig_mounting"]
    assert given == {"source": "given"}


def test_a_forward_lean_moves_the_reachable_distances_back() -> None:
    upright = Scenario(height_m=1.72, seed=1)
    leaning = Scenario(height_m=1.72, seed=1, impairments={"forward_lean": 1.0})
    assert leaning.distance_m > upright.distance_m + 0.1
    Scenario(height_m=1.72, impairments={"forward_lean": 1.0}, walker_distance_m=1.4)
