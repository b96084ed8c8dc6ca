"""Recorded motion: the BVH reader/writer, and C3D/BVH files driving the simulated subject."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError, MotionFileError
from gaitlab.mocap.bvh import BvhJoint, read_bvh, write_bvh
from gaitlab.simulate import Scenario, generate_motion
from gaitlab.simulate.recorded import bvh_keypoints, detect_events, recorded_motion
from gaitlab.skeleton import KEYPOINT_INDEX, SIDES

ROOT = Path(__file__).resolve().parents[2]
C3D_DIR = ROOT / "tests" / "data" / "c3d"
C3D_FILES = sorted(C3D_DIR.glob("*.c3d"))
K = KEYPOINT_INDEX


def _rx(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


SMALL_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Thigh
  {
    OFFSET 10 0 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.01
0 0 0 0 0 0 0 0 0
5 6 7 30 20 10 15 25 35
"""


def test_bvh_forward_kinematics_known_answer(tmp_path):
    path = tmp_path / "small.bvh"
    path.write_text(SMALL_BVH)
    bvh = read_bvh(path)
    assert bvh.names == ["Hips", "Thigh", "Thigh_end"]
    assert bvh.rate_hz == pytest.approx(100.0)
    assert bvh.joints[2].end_site and bvh.joints[2].parent == 1
    pos = bvh.positions(scale_m=0.01)
    # frame 0: rest pose, offsets only
    assert np.allclose(pos[0], 0.01 * np.array([[1, 2, 3], [11, 2, 3], [11, -38, 3]]))
    # frame 1, by hand: root at offset + translation, R_root = Rz Rx Ry, R_thigh = Rx Ry Rz
    root = np.array([1 + 5, 2 + 6, 3 + 7])
    r_root = _rz(30) @ _rx(20) @ _ry(10)
    thigh = root + r_root @ np.array([10, 0, 0])
    end = thigh + r_root @ _rx(15) @ _ry(25) @ _rz(35) @ np.array([0, -40, 0])
    assert np.allclose(pos[1], 0.01 * np.stack([root, thigh, end]), atol=1e-12)


def test_bvh_write_read_round_trip(tmp_path):
    joints = [
        BvhJoint("Hips", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition", "Yrotation")),
        BvhJoint("Knee", 0, np.array([0.0, -45.0, 2.0]), ("Zrotation", "Yrotation", "Xrotation")),
        BvhJoint("Knee_end", 1, np.array([0.0, -40.0, 0.0]), (), end_site=True),
        BvhJoint("Chest", 0, np.array([0.0, 30.0, 0.0]), ("Xrotation",)),
    ]
    rng = np.random.default_rng(0)
    values = rng.uniform(-40, 40, (7, 8))
    write_bvh(tmp_path / "w.bvh", joints=joints, frame_time_s=1 / 60, values=values)
    back = read_bvh(tmp_path / "w.bvh")
    assert back.names == ["Hips", "Knee", "Knee_end", "Chest"]
    assert [j.channels for j in back.joints] == [j.channels for j in joints]
    assert [j.parent for j in back.joints] == [-1, 0, 1, 0]
    assert np.allclose(back.values, values, atol=1e-6)
    assert back.frame_time_s == pytest.approx(1 / 60)
    # knee below the hips by its rotated offset
    pos = back.positions()
    expect = values[:, :3] + np.stack([_ry(a) @ np.array([0.0, -45.0, 2.0]) for a in values[:, 3]])
    assert np.allclose(pos[:, 1], expect, atol=1e-5)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("hello", "does not start with HIERARCHY"),
        (
            SMALL_BVH.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation"),
            "unknown channel 'Wrotation'",
        ),
        (SMALL_BVH.replace("Frames: 2", "Frames: 3"), "expected 3 frames × 9 channels"),
        (SMALL_BVH.replace("OFFSET 10 0 0", "OFFSET 10 zero 0"), "expected a number"),
        (SMALL_BVH.split("MOTION")[0], "expected MOTION"),
        (SMALL_BVH.replace("Frame Time: 0.01", "Frame Time: 0"), "Frame Time must be positive"),
    ],
)
def test_bad_bvh_files(tmp_path, text, match):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(MotionFileError, match=match) as err:
        read_bvh(path)
    assert "bad.bvh" in str(err.value)


def test_missing_bvh_file(tmp_path):
    with pytest.raises(MotionFileError, match="does not exist"):
        read_bvh(tmp_path / "nope.bvh")


# --- a walking BVH written from a known motion ---------------------------------------------

# joint name, keypoint at its origin, parent joint (dummies of zero offset fan out the root)
_CHAINS = [
    ("Hips", "pelvis", None),
    ("LHipJoint", None, "Hips"),
    ("LeftUpLeg", "l_hip", "LHipJoint"),
    ("LeftLeg", "l_knee", "LeftUpLeg"),
    ("LeftFoot", "l_ankle", "LeftLeg"),
    ("LeftToeBase", "l_toe", "LeftFoot"),
    ("RHipJoint", None, "Hips"),
    ("RightUpLeg", "r_hip", "RHipJoint"),
    ("RightLeg", "r_knee", "RightUpLeg"),
    ("RightFoot", "r_ankle", "RightLeg"),
    ("RightToeBase", "r_toe", "RightFoot"),
    ("LowerBack", None, "Hips"),
    ("Spine1", "mid_spine", "LowerBack"),
    ("Neck", "neck", "Spine1"),
    ("LShoulderJoint", None, "Neck"),
    ("LeftArm", "l_shoulder", "LShoulderJoint"),
    ("LeftForeArm", "l_elbow", "LeftArm"),
    ("LeftHand", "l_wrist", "LeftForeArm"),
    ("RShoulderJoint", None, "Neck"),
    ("RightArm", "r_shoulder", "RShoulderJoint"),
    ("RightForeArm", "r_elbow", "RightArm"),
    ("RightHand", "r_wrist", "RightForeArm"),
]


def _swing(a: np.ndarray, b: np.ndarray) -> Rotation:
    """Per-frame minimal rotations taking unit vectors a (3,) onto b (n, 3)."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    axis = np.cross(np.broadcast_to(a, b.shape), b)
    sin = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sin, b @ a)
    axis = np.where(sin[:, None] > 1e-12, axis / np.maximum(sin, 1e-12)[:, None], 0.0)
    return Rotation.from_rotvec(axis * angle[:, None])


def write_walking_bvh(path: Path, keypoints_world_m: np.ndarray, frame_time_s: float) -> None:
    """Encode z-up world keypoints as a Y-up, centimetre, rotation-driven BVH (test-side)."""
    kp = keypoints_world_m * 100.0
    kp = np.stack([kp[..., 0], kp[..., 2], -kp[..., 1]], axis=-1)  # z-up → y-up
    n = len(kp)
    names = [c[0] for c in _CHAINS]
    pos: dict[str, np.ndarray] = {}
    for name, key, parent in _CHAINS:
        pos[name] = kp[:, K[key]] if key else pos[parent]  # dummies sit on their parent
    children = {name: [c[0] for c in _CHAINS if c[2] == name] for name in names}
    glob: dict[str, Rotation] = {}
    for name in names:
        kids = children[name]
        dummies = {c[0] for c in _CHAINS if c[1] is None}
        if not kids or kids[0] in dummies:  # fans out through zero-offset dummies
            glob[name] = Rotation.identity(n)
        else:
            child = kids[0]
            glob[name] = _swing(pos[child][0] - pos[name][0], pos[child] - pos[name])
    joints: list[BvhJoint] = []
    cols: list[np.ndarray] = []
    for name, _, parent in _CHAINS:
        if parent is None:
            joints.append(
                BvhJoint(
                    name,
                    -1,
                    np.zeros(3),
                    ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
                )
            )
            cols += [pos[name], np.zeros((n, 3))]
            continue
        local = glob[parent].inv() * glob[name]
        offset = pos[name][0] - pos[parent][0]
        joints.append(
            BvhJoint(name, names.index(parent), offset, ("Zrotation", "Xrotation", "Yrotation"))
        )
        cols.append(local.as_euler("ZXY", degrees=True))
    # hierarchy order must put each parent before its children and End Sites after leaves
    write_bvh(path, joints=joints, frame_time_s=frame_time_s, values=np.concatenate(cols, axis=1))


@pytest.fixture(scope="module")
def walking(tmp_path_factory):
    sc = Scenario(seed=3, duration_s=6.0, speed_drift=0.0, stride_variability=0.0)
    truth = generate_motion(sc)
    t = np.arange(0.0, 6.0, 1 / 100)
    kp = truth.sample(t)
    world = kp.copy()
    pose = truth.sample_walker_pose(t)
    world[..., 0] += pose[:, None, 0]
    path = tmp_path_factory.mktemp("bvh") / "walk.bvh"
    write_walking_bvh(path, world, 0.01)
    return truth, t, world, path


def test_walking_bvh_reads_back_the_keypoints(walking):
    _, t, world, path = walking
    time_s, kp, sources = bvh_keypoints(path)
    assert "LeftFoot" in sources["l_ankle"] and sources["pelvis"] == "Hips"
    assert np.allclose(time_s, t)
    # 1e-6 cm rounding in the file; units inferred; a BVH has no calcaneus
    assert np.allclose(kp[:, :17], world[:, :17], atol=1e-5)
    assert np.isnan(kp[:, 17:]).all()
    _, kp_m, _ = bvh_keypoints(path, scale_m=0.01)
    assert np.allclose(kp_m, kp, equal_nan=True)


def test_walking_bvh_drives_the_subject(walking):
    truth, _, _, path = walking
    m = generate_motion(Scenario(seed=1, duration_s=20.0, motion_file=str(path),
                                 walker_distance_m=1.05))
    assert m.source == str(path)
    assert m.time_s[-1] == pytest.approx(20.0)
    kp = m.keypoints_walker_m
    # progression removed: the pelvis stays ≈ walker_distance behind on the centre line
    assert kp[:, K["pelvis"], 0].mean() == pytest.approx(-1.05, abs=0.01)
    assert abs(kp[:, K["pelvis"], 1].mean()) < 0.01
    # the walker moves at the recorded speed; the recorded gait comes back
    assert m.walker_twist[0, 0] == pytest.approx(0.5, rel=0.02)
    assert m.cycles.stride_time_s.mean() == pytest.approx(
        truth.cycles.stride_time_s.mean(), rel=0.01
    )
    assert m.cycles.step_length_m.mean() == pytest.approx(
        truth.cycles.step_length_m.mean(), abs=0.01
    )
    assert m.cycles.knee_rom_deg.mean() == pytest.approx(truth.cycles.knee_rom_deg.mean(), abs=1.5)
    assert m.cycles.step_width_m.mean() == pytest.approx(truth.cycles.step_width_m.mean(), abs=0.01)
    # events detected (BVH has none) near the instants the motion was built with
    for side in SIDES:
        for kind, tol in (("heel_strike", 0.05), ("toe_off", 0.06)):
            built = truth.events[
                (truth.events.side == side) & (truth.events.kind == kind)
            ].time_s.to_numpy()
            found = m.events[(m.events.side == side) & (m.events.kind == kind)].time_s.to_numpy()
            src = np.interp(found, m.time_s, m.source_time_s)
            first_lap = found < m.time_s[np.argmax(np.diff(m.source_time_s) < 0)]
            near = [np.min(np.abs(built - s)) for s in src[first_lap]]
            assert len(near) >= 1 and max(near) < tol, (side, kind, near)
    # the stance heel stays planted in the world across the loops
    heel_world = kp[:, K["r_ankle"], 0] + m.walker_pose_world[:, 0]
    speed = np.abs(np.gradient(heel_world, m.time_s))
    assert np.percentile(speed, 20) < 0.01


def test_detect_events_on_the_parametric_motion():
    m = generate_motion(Scenario(seed=5, duration_s=15.0))
    found = detect_events(m.time_s, m.keypoints_walker_m)
    for side in SIDES:
        built = m.events[
            (m.events.side == side) & (m.events.kind == "heel_strike")
        ].time_s.to_numpy()
        got = found[(found.side == side) & (found.kind == "heel_strike")].time_s.to_numpy()
        assert abs(len(got) - len(built)) <= 1
        assert np.median([np.min(np.abs(built - g)) for g in got]) < 0.05


def test_bad_recorded_motion_input(tmp_path, walking):
    _, _, world, path = walking
    other = tmp_path / "walk.txt"
    other.write_text("x")
    with pytest.raises(InputError, match=r"must be a \.c3d, \.trc or \.bvh"):
        generate_motion(Scenario(motion_file=str(other), duration_s=5.0))
    with pytest.raises(InputError, match="recorded walks are replayed on a straight path"):
        generate_motion(Scenario(motion_file=str(path), duration_s=5.0, path="left"))
    with pytest.raises(InputError, match=r"needs scenario\.motion_file"):
        recorded_motion(Scenario(duration_s=5.0))
    with pytest.raises(MotionFileError, match="no BVH joints for keypoints"):
        bvh_keypoints(path, mapping={"l_ankle": "Nowhere"})
    with pytest.raises(InputError, match="not a gaitlab keypoint"):
        bvh_keypoints(path, mapping={"ankle": "LeftFoot"})
    # walking in place (treadmill): no progression to remove
    in_place = world.copy()
    in_place[..., 0] -= in_place[:, :1, 0]
    write_walking_bvh(tmp_path / "treadmill.bvh", in_place, 0.01)
    with pytest.raises(MotionFileError, match=r"progresses at 0\.00 m/s"):
        generate_motion(Scenario(motion_file=str(tmp_path / "treadmill.bvh"), duration_s=5.0))


# --- the real C3D files --------------------------------------------------------------------


@pytest.mark.parametrize("path", C3D_FILES, ids=lambda p: p.stem)
def test_c3d_drives_the_subject_with_its_own_events(path):
    from gaitlab.mocap.c3d import read_c3d

    trial = read_c3d(path)
    labelled = trial.events
    m = generate_motion(Scenario(seed=2, duration_s=10.0, motion_file=str(path),
                                 walker_distance_m=1.05))
    frame = 1.0 / trial.rate_hz
    # every truth heel strike maps back onto a labelled heel strike of the same side
    wrap = np.flatnonzero(np.diff(m.source_time_s) < 0)
    loop_s = m.time_s[wrap[0] + 1] - (m.source_time_s[wrap[0] + 1] - m.source_time_s[0])
    for side in SIDES:
        lab = labelled[(labelled.side == side) & (labelled.kind == "heel_strike")].time_s.to_numpy()
        ours = m.events[(m.events.side == side) & (m.events.kind == "heel_strike")].time_s
        assert len(ours) >= 5
        for t in ours:
            in_file = m.source_time_s[0] + np.mod(t + 1e-9, loop_s) - 1e-9
            assert np.min(np.abs(lab - in_file)) <= frame, (side, t, in_file, lab)
    # behind the walker, feet on or above the floor, all 17 keypoints present
    kp = m.keypoints_walker_m
    assert np.all(np.isfinite(kp))
    assert kp[:, K["pelvis"], 0].mean() == pytest.approx(-1.05, abs=0.01)
    assert kp[:, [K["l_ankle"], K["r_ankle"], K["l_toe"], K["r_toe"]], 2].min() >= 0.0
    # a recorded overground walk of healthy adults: plausible truth values
    c = m.cycles
    assert len(c) >= 8
    assert c.speed_m_s.between(0.6, 1.6).all()
    assert c.stance_pct.between(50, 72).all()
    # Vicon's own knee angles span 43° (left) and 51° (right) over this whole trial
    assert c.knee_rom_deg.between(30, 80).all()
    assert c.step_length_m.between(0.35, 0.85).all()
    # the walker's speed is the recorded progression speed of the pelvis
    assert m.walker_twist[0, 0] == pytest.approx(c.speed_m_s.mean(), rel=0.08)


def test_c3d_clipped_when_long_enough():
    path = C3D_DIR / "gaitalytics_test_small.c3d"
    m = generate_motion(Scenario(seed=2, duration_s=2.0, motion_file=str(path)))
    assert np.allclose(np.diff(m.source_time_s), np.diff(m.time_s))  # no loop
    from gaitlab.mocap.c3d import read_c3d

    trial = read_c3d(path)
    lab = trial.events
    for t, side, kind in m.events.itertuples(index=False):
        file_t = t + m.source_time_s[0]
        same = lab[(lab.side == side) & (lab.kind == kind)].time_s.to_numpy()
        assert np.min(np.abs(same - file_t)) < 1e-6


def test_c3d_mapping_is_overridable():
    path = C3D_DIR / "kineticstoolkit_walk.c3d"
    sc = Scenario(seed=2, duration_s=4.0, motion_file=str(path))
    base = recorded_motion(sc)
    heel = recorded_motion(sc, c3d_mapping={"l_ankle": [["LHEE"]], "r_ankle": [["RHEE"]]})
    z_ankle = base.keypoints_walker_m[:, K["l_ankle"], 2].min()
    z_heel = heel.keypoints_walker_m[:, K["l_ankle"], 2].min()
    assert z_heel < z_ankle - 0.02  # the ankle put on the heel marker, which sits lower
    # the labelled events do not depend on the mapping
    assert np.allclose(base.events.time_s, heel.events.time_s)
    with pytest.raises(InputError, match="not a gaitlab keypoint"):
        recorded_motion(sc, c3d_mapping={"ankle": [["LANK"]]})


def test_bvh_mapping_through_recorded_motion(walking):
    _, _, _, path = walking
    sc = Scenario(seed=1, duration_s=3.0, motion_file=str(path))
    swapped = recorded_motion(sc, bvh_mapping={"l_toe": "LeftFoot", "l_ankle": "LeftToeBase"})
    normal = recorded_motion(sc)
    assert swapped.source == normal.source
    lt = swapped.keypoints_walker_m[:, K["l_toe"]] - swapped.keypoints_walker_m[:, K["l_ankle"]]
    assert np.mean(lt[:, 0]) < 0  # toe now behind the heel: the mapping was used
    assert generate_motion(Scenario(seed=1, duration_s=3.0)).source_time_s is None


def test_bvh_tabs_crlf_and_two_end_sites(tmp_path):
    text = (
        "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 0 0 0\r\n"
        "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n"
        "\tEnd Site\r\n\t{\r\n\t\tOFFSET 0 1 0\r\n\t}\r\n"
        "\tEnd Site\r\n\t{\r\n\t\tOFFSET 0 2 0\r\n\t}\r\n}\r\n"
        "MOTION\r\nFrames:\t1\r\nFrame Time:\t0.0333333\r\n1 2 3 90 0 0\r\n"
    )
    (tmp_path / "t.bvh").write_bytes(text.encode())
    bvh = read_bvh(tmp_path / "t.bvh")
    assert bvh.names == ["Hips", "Hips_end", "Hips_end2"]
    # Zrotation 90°: the End Sites' +y offsets turn to −x
    assert np.allclose(bvh.positions()[0], [[1, 2, 3], [0, 2, 3], [-1, 2, 3]], atol=1e-12)


def test_a_motion_without_legs_is_refused_in_one_line() -> None:
    from gaitlab.simulate.recorded import _require_upright

    kp = np.full((20, len(K), 3), np.nan)
    with pytest.raises(InputError, match=r"odd\.c3d: no leg to stand the body on"):
        _require_upright(kp, source=Path("odd.c3d"), given_up=None)
