"""BVH joint namings (CMU, Mixamo, Unity, Xsens, Rokoko, Blender), units and up axis from the file.

Small synthetic BVH files are written into tmp_path by gaitlab's own writer from a parametric
walk of known cadence: every joint carries position channels (no rotations), so the file's
joints are exactly the walk's keypoints. Each must be recognised, read back in metres Z up
whatever its units and vertical, and drive the simulator with the walk's own cadence (2 %).
The two real CMU files must give the simulator the cadence of their own foot motion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitlab.gait.motion import read_motion
from gaitlab.gait.validation import cycle_timing
from gaitlab.mocap.axes import turn_z_up
from gaitlab.mocap.bvh import BvhJoint, write_bvh
from gaitlab.simulate import Scenario, generate_motion
from gaitlab.simulate.recorded import detect_events, recorded_motion
from gaitlab.skeleton import KEYPOINT_INDEX, SIDES
from gaitlab.skeleton import POSE_KEYPOINTS as KEYPOINTS  # a BVH has joints, no calcaneus

K = KEYPOINT_INDEX
REAL = Path(__file__).resolve().parents[1] / "data" / "mocap"

_CMU_MB = {
    "pelvis": "Hips", "l_hip": "LeftUpLeg", "l_knee": "LeftLeg", "l_ankle": "LeftFoot",
    "l_toe": "LeftToeBase", "r_hip": "RightUpLeg", "r_knee": "RightLeg", "r_ankle": "RightFoot",
    "r_toe": "RightToeBase", "mid_spine": "Spine1", "neck": "Neck", "l_shoulder": "LeftArm",
    "l_elbow": "LeftForeArm", "l_wrist": "LeftHand", "r_shoulder": "RightArm",
    "r_elbow": "RightForeArm", "r_wrist": "RightHand",
}  # fmt: skip
_CMU_MAX = {
    "pelvis": "Hips", "l_hip": "LeftHip", "l_knee": "LeftKnee", "l_ankle": "LeftAnkle",
    "l_toe": "LeftToe", "r_hip": "RightHip", "r_knee": "RightKnee", "r_ankle": "RightAnkle",
    "r_toe": "RightToe", "mid_spine": "Chest", "neck": "Neck", "l_shoulder": "LeftShoulder",
    "l_elbow": "LeftElbow", "l_wrist": "LeftWrist", "r_shoulder": "RightShoulder",
    "r_elbow": "RightElbow", "r_wrist": "RightWrist",
}  # fmt: skip
_UNITY = {
    "pelvis": "Hips", "l_hip": "UpperLeg_L", "l_knee": "LowerLeg_L", "l_ankle": "Foot_L",
    "l_toe": "Toes_L", "r_hip": "UpperLeg_R", "r_knee": "LowerLeg_R", "r_ankle": "Foot_R",
    "r_toe": "Toes_R", "mid_spine": "Chest", "neck": "Neck", "l_shoulder": "UpperArm_L",
    "l_elbow": "LowerArm_L", "l_wrist": "Hand_L", "r_shoulder": "UpperArm_R",
    "r_elbow": "LowerArm_R", "r_wrist": "Hand_R",
}  # fmt: skip
_UNITY_HUMANOID = {
    "pelvis": "Hips", "l_hip": "LeftUpperLeg", "l_knee": "LeftLowerLeg", "l_ankle": "LeftFoot",
    "l_toe": "LeftToes", "r_hip": "RightUpperLeg", "r_knee": "RightLowerLeg",
    "r_ankle": "RightFoot", "r_toe": "RightToes", "mid_spine": "Chest", "neck": "Neck",
    "l_shoulder": "LeftUpperArm", "l_elbow": "LeftLowerArm", "l_wrist": "LeftHand",
    "r_shoulder": "RightUpperArm", "r_elbow": "RightLowerArm", "r_wrist": "RightHand",
}  # fmt: skip
_ROKOKO = {
    "pelvis": "Hips", "l_hip": "LeftThigh", "l_knee": "LeftShin", "l_ankle": "LeftFoot",
    "l_toe": "LeftToe", "r_hip": "RightThigh", "r_knee": "RightShin", "r_ankle": "RightFoot",
    "r_toe": "RightToe", "mid_spine": "Spine1", "neck": "Neck", "l_shoulder": "LeftArm",
    "l_elbow": "LeftForeArm", "l_wrist": "LeftHand", "r_shoulder": "RightArm",
    "r_elbow": "RightForeArm", "r_wrist": "RightHand",
}  # fmt: skip
_BLENDER = {
    "pelvis": "hips", "l_hip": "thigh.L", "l_knee": "shin.L", "l_ankle": "foot.L",
    "l_toe": "toe.L", "r_hip": "thigh.R", "r_knee": "shin.R", "r_ankle": "foot.R",
    "r_toe": "toe.R", "mid_spine": "chest", "neck": "neck", "l_shoulder": "upper_arm.L",
    "l_elbow": "forearm.L", "l_wrist": "hand.L", "r_shoulder": "upper_arm.R",
    "r_elbow": "forearm.R", "r_wrist": "hand.R",
}  # fmt: skip

#: case → (naming, set key, prefix, metres per unit, up axis, extra joints, toe as End Site)
CASES = {
    "cmu_motionbuilder_cm_y": (_CMU_MB, "bvh_cmu_motionbuilder", "", 0.01, "y", (), False),
    "cmu_3dsmax_inches_y": (_CMU_MAX, "bvh_cmu_3dsmax", "", 0.0254, "y", (), False),
    "mixamo_cm_y_end_sites": (_CMU_MB, "bvh_mixamo", "mixamorig:", 0.01, "y", (), True),
    "unity_m_y": (_UNITY, "bvh_unity", "", 1.0, "y", (), False),
    "unity_humanoid_m_y": (_UNITY_HUMANOID, "bvh_unity_humanoid", "", 1.0, "y", (), False),
    "xsens_cm_y": (_CMU_MAX, "bvh_xsens", "", 0.01, "y", ("Chest2", "Chest3", "Chest4"), False),
    "rokoko_m_z": (_ROKOKO, "bvh_rokoko_blender", "", 1.0, "z", (), False),
    "blender_m_z_end_sites": (_BLENDER, "bvh_blender_rig", "", 1.0, "z", (), True),
}

_PARENT = {
    "l_hip": "pelvis", "l_knee": "l_hip", "l_ankle": "l_knee", "l_toe": "l_ankle",
    "r_hip": "pelvis", "r_knee": "r_hip", "r_ankle": "r_knee", "r_toe": "r_ankle",
    "mid_spine": "pelvis", "neck": "mid_spine", "l_shoulder": "neck", "l_elbow": "l_shoulder",
    "l_wrist": "l_elbow", "r_shoulder": "neck", "r_elbow": "r_shoulder", "r_wrist": "r_elbow",
}  # fmt: skip
_POS = ("Xposition", "Yposition", "Zposition")


@pytest.fixture(scope="module")
def walk() -> tuple[np.ndarray, np.ndarray, float]:
    """A parametric walk in the world (Z up, m) at 100 Hz and its cadence, steps/min."""
    truth = generate_motion(Scenario(seed=4, duration_s=6.0, speed_drift=0.0,
                                     stride_variability=0.0))  # fmt: skip
    t = np.arange(0.0, 6.0, 0.01)
    kp = truth.sample(t)
    kp[..., 0] += truth.sample_walker_pose(t)[:, None, 0]
    return t, kp, float(truth.cycles.cadence_steps_per_min.mean())


def _file_axes(world_m: np.ndarray, up: str) -> np.ndarray:
    """Z-up points → the file's axes (Y up: x, z, −y)."""
    if up == "z":
        return world_m
    return np.stack([world_m[..., 0], world_m[..., 2], -world_m[..., 1]], axis=-1)


def write_position_bvh(path: Path, world_m: np.ndarray, frame_time_s: float, case: tuple) -> None:
    """Every joint with position channels only: joint position = parent + OFFSET + channels."""
    naming, _, prefix, unit_m, up, extra, toe_end = case
    pts = _file_axes(world_m, up) / unit_m
    order = [k for k in _depth_first("pelvis") if not (toe_end and k.endswith("_toe"))]
    joints: list[BvhJoint] = []
    cols = []
    index: dict[str, int] = {}
    for name in order:
        parent = _PARENT.get(name)
        pos = pts[:, K[name]]
        rel = pos if parent is None else pos - pts[:, K[parent]]
        offset = rel[0].copy()
        joints.append(
            BvhJoint(prefix + naming[name], -1 if parent is None else index[parent], offset, _POS)
        )
        index[name] = len(joints) - 1
        cols.append(rel - offset)
    for name in extra:  # zero-offset filler joints (Xsens's Chest2 … Chest4)
        joints.append(BvhJoint(name, index["mid_spine"], np.zeros(3), ()))
    if toe_end:
        for side in ("l", "r"):
            off = pts[0, K[f"{side}_toe"]] - pts[0, K[f"{side}_ankle"]]
            joints.append(BvhJoint(f"{naming[side + '_ankle']}_end", index[f"{side}_ankle"], off,
                                   (), end_site=True))  # fmt: skip
    write_bvh(path, joints=joints, frame_time_s=frame_time_s, values=np.concatenate(cols, axis=1))


def _depth_first(name: str) -> list[str]:
    """The keypoints below ``name`` in the order BVH lists them (a parent, then each subtree)."""
    out = [name]
    for child in (k for k, p in _PARENT.items() if p == name):
        out += _depth_first(child)
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_naming_read_and_drives_the_simulator(
    case: str, walk: tuple[np.ndarray, np.ndarray, float], tmp_path: Path
) -> None:
    _, world, cadence = walk
    spec = CASES[case]
    path = tmp_path / f"{case}.bvh"
    write_position_bvh(path, world, 0.01, spec)
    motion = read_motion(path)
    assert motion.info["marker_set_key"] == spec[1]
    assert motion.info["vertical"].startswith(f"+{spec[4].upper()} up")
    kp = motion.keypoints_m
    check = [K[k] for k in KEYPOINTS if not (spec[6] and k.endswith("_toe"))]
    # the writer keeps 6 decimals of the file unit per channel, summed down a chain of 5 joints
    np.testing.assert_allclose(kp[:, check], world[:, check], atol=5e-6 * spec[3] + 1e-9)
    if spec[6]:  # no toe joint: the foot's End Site is the toe
        assert motion.info["sources"]["l_toe"] == [spec[2] + spec[0]["l_ankle"] + "_end"]
    assert set(motion.info["heel_fallback"]) == set(SIDES)  # BVH has no heel: the ankle
    m = recorded_motion(Scenario(seed=1, duration_s=4.0, motion_file=str(path)))
    assert m.cycles.cadence_steps_per_min.mean() == pytest.approx(cadence, rel=0.02)


@pytest.mark.parametrize(
    "name", ["bvh_cmu_mb_02_01_walk.bvh", "bvh_cmu_3dsmax_131_01_start_walk_stop.bvh"]
)
def test_real_cmu_files_drive_the_simulator_at_their_own_cadence(name: str) -> None:
    motion = read_motion(REAL / name)
    assert motion.info["units"].startswith("CMU units")
    kp = motion.keypoints_m
    # the file's own foot motion: Zeni events on the recording turned to face +x
    pelvis = kp[:, K["pelvis"], :2]
    heading = np.arctan2(*(pelvis[-1] - pelvis[0])[::-1])
    c, s = np.cos(heading), np.sin(heading)
    faced = kp @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]).T
    own = cycle_timing(detect_events(motion.time_s, faced))
    # longer than the file: the simulator loops over its whole cycles
    duration_s = float(motion.time_s[-1]) + 1.0
    m = recorded_motion(Scenario(seed=1, duration_s=duration_s, motion_file=str(REAL / name)))
    # each simulated cycle that does not cross the loop's joint is one of the file's own cycles
    # (the start–walk–stop file's cadence varies from cycle to cycle: compare cycle by cycle)
    matched = 0
    for side, start, end, cadence in m.cycles[
        ["side", "start_s", "end_s", "cadence_steps_per_min"]
    ].itertuples(index=False):
        src = np.interp([start, end], m.time_s, m.source_time_s)
        if src[1] - src[0] < 0.9 * (end - start):  # crosses the loop's joint
            continue
        mine = own[(own.side == side) & (np.abs(own.start_s - src[0]) < 0.02)]
        assert len(mine) == 1, (side, src)
        assert cadence == pytest.approx(float(mine.cadence_steps_per_min.iloc[0]), rel=0.02)
        matched += 1
    assert matched >= 2


def test_units_and_axis_can_be_given(walk: tuple, tmp_path: Path) -> None:
    world = walk[1]
    path = tmp_path / "cm.bvh"
    write_position_bvh(path, world, 0.01, CASES["cmu_motionbuilder_cm_y"])
    given = read_motion(path, bvh_scale_m=0.01, bvh_up_axis="y")
    assert given.info["units"] == "0.01 m per unit (given)"
    np.testing.assert_allclose(given.keypoints_m, read_motion(path).keypoints_m)
    from gaitlab.errors import InputError

    with pytest.raises(InputError, match=r"up axis \(--bvh-up\) must be 'x', 'y' or 'z', got 'xy'"):
        read_motion(path, bvh_up_axis="xy")  # not a substring of "xyz" taken as x
    np.testing.assert_allclose(turn_z_up(np.array([[1.0, 2.0, 3.0]]), axis=1), [[1.0, -3.0, 2.0]])


def test_unknown_naming_is_one_line_naming_the_option(tmp_path: Path, walk: tuple) -> None:
    world = walk[1]
    naming = {k: f"J{i}" for i, k in enumerate(KEYPOINTS)}
    path = tmp_path / "odd.bvh"
    write_position_bvh(path, world, 0.01, (naming, "", "", 1.0, "y", (), False))
    from gaitlab.errors import MotionFileError

    with pytest.raises(MotionFileError, match=r"no known BVH joint naming.*--markers FILE"):
        read_motion(path)
    mapping = {k: f"J{i}" for i, k in enumerate(KEYPOINTS)}
    motion = read_motion(path, mapping=mapping)
    np.testing.assert_allclose(motion.keypoints_m[:, :17], world[:, :17], atol=1e-5)


def test_a_leg_without_length_is_refused_naming_the_units(tmp_path: Path) -> None:
    from gaitlab.errors import MotionFileError

    text = (REAL / "bvh_cmu_mb_02_01_walk.bvh").read_text().splitlines()
    flat = [ln.split("OFFSET")[0] + "OFFSET 0 0 0" if "OFFSET" in ln else ln for ln in text]
    path = tmp_path / "flat.bvh"
    path.write_text("\n".join(flat) + "\n")
    with pytest.raises(MotionFileError, match=r"rest-pose leg .* has length 0.*bvh_scale_m"):
        read_motion(path)


def test_cli_bvh_units_and_axis(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from gaitlab.cli import app

    path = REAL / "bvh_cmu_mb_02_01_walk.bvh"
    runner = CliRunner()
    res = runner.invoke(app, ["metrics", str(path), "--show-markers", "--bvh-scale", "0.0564",
                              "--bvh-up", "y"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "units: 0.0564 m per unit (given)" in res.output and "Y up (given)" in res.output
    res = runner.invoke(app, ["metrics", str(path), "--bvh-scale", "-1", "-o", str(tmp_path / "a")])
    assert res.exit_code == 2 and "--bvh-scale" in res.output and not (tmp_path / "a").exists()
    res = runner.invoke(app, ["metrics", str(REAL / "trc_btk_gait.trc"), "--bvh-up", "y"])
    assert res.exit_code == 2 and "apply to a BVH file" in res.output


# --- a rest pose lying down, stood up by the root's rotation ---------------------------------

_ROOT_ROT = ("Zrotation", "Xrotation", "Yrotation")


def write_rotated_root_bvh(
    path: Path, world_m: np.ndarray, frame_time_s: float, root_zxy_deg: tuple[float, ...]
) -> None:
    """A Unity humanoid BVH (m, Y up) whose root carries a constant rotation.

    The children's OFFSETs and position channels are in the root's frame, so the rest pose is
    the posed body turned back by the root's rotation: ``(90, 0, 0)`` (90° about Z) has the
    rest-pose legs along −X, and the posed body (what the file's motion draws) upright along Y.
    """
    pts = _file_axes(world_m, "y")
    rot = Rotation.from_euler("ZXY", root_zxy_deg, degrees=True).as_matrix()
    rest = pts @ rot  # each row R^T p: the root's frame
    joints: list[BvhJoint] = []
    cols = []
    index: dict[str, int] = {}
    for name in _depth_first("pelvis"):
        parent = _PARENT.get(name)
        if parent is None:
            joints.append(BvhJoint(_UNITY_HUMANOID[name], -1, np.zeros(3), _POS + _ROOT_ROT))
            angles = np.broadcast_to(np.asarray(root_zxy_deg, float), (len(pts), 3))
            cols.append(np.concatenate([pts[:, K[name]], angles], axis=1))
        else:
            rel = rest[:, K[name]] - rest[:, K[parent]]
            joints.append(BvhJoint(_UNITY_HUMANOID[name], index[parent], rel[0].copy(), _POS))
            cols.append(rel - rel[0])
        index[name] = len(joints) - 1
    write_bvh(path, joints=joints, frame_time_s=frame_time_s, values=np.concatenate(cols, axis=1))


def test_rest_pose_lying_down_is_stood_up_by_its_root_rotation(
    walk: tuple[np.ndarray, np.ndarray, float], tmp_path: Path
) -> None:
    _, world, cadence = walk
    path = tmp_path / "unity_rest_along_minus_x.bvh"
    write_rotated_root_bvh(path, world, 0.01, (90.0, 0.0, 0.0))
    from gaitlab.mocap.bvh import read_bvh, rest_up_axis

    bvh = read_bvh(path)
    names = bvh.names
    chain = [names.index(n) for n in ("LeftUpperLeg", "LeftLowerLeg", "LeftFoot")]
    assert rest_up_axis(bvh, leg_chain=chain) == (0, 1.0)  # the rest pose says +X up
    motion = read_motion(path)
    assert motion.info["marker_set_key"] == "bvh_unity_humanoid"
    assert motion.info["vertical"].startswith("+Y up (posed body")
    np.testing.assert_allclose(motion.keypoints_m[:, :17], world[:, :17], atol=1e-5)
    # the simulator's body stands: pelvis a leg above the floor, the feet on it
    m = recorded_motion(Scenario(seed=1, duration_s=4.0, motion_file=str(path)))
    kp = m.keypoints_walker_m
    leg = np.median(
        np.linalg.norm(kp[:, K["l_knee"]] - kp[:, K["l_hip"]], axis=1)
        + np.linalg.norm(kp[:, K["l_ankle"]] - kp[:, K["l_knee"]], axis=1)
    )
    pelvis_z = np.median(kp[:, K["pelvis"], 2])
    assert 0.85 * leg < pelvis_z < 1.15 * leg, (pelvis_z, leg)
    feet = kp[:, [K["l_ankle"], K["r_ankle"], K["l_toe"], K["r_toe"]], 2]
    assert feet.min() > -1e-6 and np.percentile(feet.min(axis=1), 50) < 0.05
    assert m.cycles.cadence_steps_per_min.mean() == pytest.approx(cadence, rel=0.02)


def test_a_body_not_upright_is_refused_in_one_line(
    walk: tuple[np.ndarray, np.ndarray, float], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from gaitlab.errors import InputError

    world = walk[1]
    upright = tmp_path / "upright.bvh"
    write_rotated_root_bvh(upright, world, 0.01, (90.0, 0.0, 0.0))
    # the user's vertical for it is wrong: the body would lie along the floor
    with pytest.raises(InputError, match=r"upright\.bvh: the recorded body is not upright.*"
                       r"--bvh-up x"):  # fmt: skip
        recorded_motion(Scenario(seed=1, duration_s=4.0, motion_file=str(upright)),
                        bvh_up_axis="x")  # fmt: skip
    # a body leaning along the diagonal of the file's axes is upright along none of them
    lean, _ = Rotation.align_vectors([[1.0, 1.0, 1.0]], [[0.0, 0.0, 1.0]])
    leaning = lean.apply(world.reshape(-1, 3)).reshape(world.shape)
    tilted = tmp_path / "tilted.bvh"
    write_rotated_root_bvh(tilted, leaning, 0.01, (0.0, 0.0, 0.0))
    with pytest.raises(InputError, match=r"tilted\.bvh: .*not upright.*0\.6 leg lengths") as err:
        recorded_motion(Scenario(seed=1, duration_s=4.0, motion_file=str(tilted)))
    assert "\n" not in str(err.value)
    from gaitlab.cli import main

    out = tmp_path / "m.bag"
    assert main(["simulate", str(out), "--image-size", "64x48", "--duration", "1", "--quiet",
                 "--motion", str(tilted)]) == 2  # fmt: skip
    msg = capsys.readouterr().err
    assert msg.startswith("error: ") and "tilted.bvh" in msg and msg.count("\n") == 1
    assert not out.exists()
