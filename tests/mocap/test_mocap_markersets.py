"""Marker-set recognition and joint centres on constructed files; the user's --markers mapping."""

from __future__ import annotations

import json
import math
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from typer.testing import CliRunner

from gaitlab.cli import app
from gaitlab.errors import InputError, MotionFileError
from gaitlab.gait.joint_centres import davis_hip_centres, virtual_heel
from gaitlab.gait.motion import read_motion
from gaitlab.mocap.mapping import parse_expression, parse_mapping, read_mapping_file
from gaitlab.mocap.markersets import marker_sets, normalise_label, recognise
from gaitlab.skeleton import KEYPOINT_INDEX

K = KEYPOINT_INDEX
N = 40


def _points(names: dict[str, tuple[float, float, float]]) -> dict[str, np.ndarray]:
    """Static markers (m, Z up, facing +x) moving at 1 m/s along +x."""
    x = np.linspace(0.0, 0.39, N)[:, None]
    return {k: np.asarray(v)[None, :] + np.hstack([x, 0 * x, 0 * x]) for k, v in names.items()}


def _write_c3d(path: Path, markers: dict[str, np.ndarray], processing: dict | None = None) -> None:
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(markers)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, len(markers), N))
    for i, v in enumerate(markers.values()):
        data[:3, i, :] = 1e3 * v.T
    c3d["data"]["points"] = data
    for key, value in (processing or {}).items():
        c3d.add_parameter("PROCESSING", key, [value])
    c3d.write(str(path))


# A standing body in one lab's naming: (x anterior, y left, z up), m.
_BODY = {
    "asis": {"left": (0.10, 0.12, 1.0), "right": (0.10, -0.12, 1.0)},
    "psis": {"left": (-0.08, 0.05, 1.02), "right": (-0.08, -0.05, 1.02)},
    "knee_lat": {"left": (0.05, 0.16, 0.5), "right": (0.05, -0.16, 0.5)},
    "knee_med": {"left": (0.05, 0.06, 0.5), "right": (0.05, -0.06, 0.5)},
    "ankle_lat": {"left": (0.0, 0.14, 0.08), "right": (0.0, -0.14, 0.08)},
    "ankle_med": {"left": (0.0, 0.07, 0.08), "right": (0.0, -0.07, 0.08)},
    "heel": {"left": (-0.05, 0.10, 0.04), "right": (-0.05, -0.10, 0.04)},
    "toe": {"left": (0.15, 0.10, 0.03), "right": (0.15, -0.10, 0.03)},
}
_CAST = {
    "asis": "{S}_IAS", "psis": "{S}_IPS", "knee_lat": "{S}_FLE", "knee_med": "{S}_FME",
    "ankle_lat": "{S}_FAL", "ankle_med": "{S}_TAM", "heel": "{S}_FCC", "toe": "{S}_FM2",
}  # fmt: skip


def _named(template: dict[str, str], *, subject: str = "") -> dict[str, np.ndarray]:
    out = {}
    for role, name in template.items():
        for side, xyz in _BODY[role].items():
            out[subject + name.replace("{S}", side[0].upper())] = xyz
    return _points(out)


def test_labels_normalised() -> None:
    assert normalise_label("Bob:L_IAS") == "lias"
    assert normalise_label("L.Knee.Medial") == "lkneemedial"
    assert normalise_label("thigh.L") == normalise_label("LThigh") == "lthigh"
    assert normalise_label("mixamorig:LeftUpLeg") == "leftupleg"
    assert normalise_label("UpperLeg_L") == "lupperleg"


def test_every_set_in_the_table_is_well_formed() -> None:
    sets = marker_sets()
    assert len({s.key for s in sets}) == len(sets) >= 15
    for s in sets:
        assert s.detect and s.label and s.family
        assert s.hip_method in ("", "harrington", "davis")


def test_cast_ior_recognised_with_joint_centres(tmp_path: Path) -> None:
    markers = _named(_CAST, subject="Pat:")
    _write_c3d(tmp_path / "cast.c3d", markers)
    motion = read_motion(tmp_path / "cast.c3d")
    assert motion.info["marker_set_key"] == "cast_ior"
    kp = motion.keypoints_m
    # knees at mid-epicondyles, heels from the calcaneus marker, toes from FM2
    np.testing.assert_allclose(kp[0, K["l_knee"]], [0.05, 0.11, 0.5], atol=1e-6)
    np.testing.assert_allclose(kp[0, K["r_heel"]], [-0.05, -0.10, 0.04], atol=1e-6)
    assert not motion.info.get("heel_fallback")


def test_knee_from_lateral_marker_and_knee_width(tmp_path: Path) -> None:
    pig = {"asis": "{S}ASI", "psis": "{S}PSI", "knee_lat": "{S}KNE", "ankle_lat": "{S}ANK",
           "heel": "{S}HEE", "toe": "{S}TOE"}  # fmt: skip
    _write_c3d(tmp_path / "pig.c3d", _named(pig), {"LKneeWidth": 120.0})
    motion = read_motion(tmp_path / "pig.c3d")
    # left: 60 mm medial (its width); right: half the default 100 mm
    np.testing.assert_allclose(motion.keypoints_m[0, K["l_knee"], 1], 0.16 - 0.06, atol=1e-6)
    np.testing.assert_allclose(motion.keypoints_m[0, K["r_knee"], 1], -0.16 + 0.05, atol=1e-6)
    assert "120 mm" in motion.info["sources"]["l_knee"][0]


def test_davis_known_answer() -> None:
    # Pelvis width 0.24 m, leg length 0.9 m, marker radius 7 mm, facing +x, z up.
    lasi, rasi = np.array([[0.0, 0.12, 1.0]]), np.array([[0.0, -0.12, 1.0]])
    sacrum = np.array([[-0.18, 0.0, 1.0]])
    left, right, _ = davis_hip_centres(lasi, rasi, sacrum, leg_length_m=0.9)
    c = 0.115 * 900 - 15.3
    d = 0.1288 * 900 - 48.56
    th, be = math.radians(28.4), math.radians(18.0)
    x = (c * math.cos(th) * math.sin(be) - (d + 7) * math.cos(be)) / 1e3
    z = (-c * math.cos(th) * math.cos(be) - (d + 7) * math.sin(be)) / 1e3
    y = 0.12 - c * math.sin(th) / 1e3
    np.testing.assert_allclose(left[0], [x, y, 1.0 + z], atol=1e-12)
    np.testing.assert_allclose(right[0], [x, -y, 1.0 + z], atol=1e-12)


def test_virtual_heel_scales_with_the_foot() -> None:
    ankle = np.array([[0.0, 0.0, 0.08]])
    toe = np.array([[0.15, 0.0, 0.08]])
    np.testing.assert_allclose(
        virtual_heel(ankle, toe), [[-0.275 * 0.15, 0.0, 0.08 - 0.24 * 0.15]], atol=1e-12
    )


def test_xsens_points_recognised(tmp_path: Path) -> None:
    names = {
        "Pelvis": (0.0, 0.0, 0.95), "LeftUpperLeg": (0.0, 0.09, 0.92),
        "RightUpperLeg": (0.0, -0.09, 0.92), "LeftLowerLeg": (0.02, 0.1, 0.5),
        "RightLowerLeg": (0.02, -0.1, 0.5), "LeftFoot": (0.0, 0.1, 0.08),
        "RightFoot": (0.0, -0.1, 0.08), "LeftToe": (0.15, 0.1, 0.02),
        "RightToe": (0.15, -0.1, 0.02), "L5": (0.0, 0.0, 1.05),
    }  # fmt: skip
    _write_c3d(tmp_path / "mvn.c3d", _points(names))
    motion = read_motion(tmp_path / "mvn.c3d")
    assert motion.info["marker_set_key"] == "xsens_mvn"
    assert "foot" in motion.info["heel_fallback"]["left"].lower() or "LeftFoot" in str(
        motion.info["heel_fallback"]
    )
    np.testing.assert_allclose(motion.keypoints_m[0, K["l_hip"]], [0.0, 0.09, 0.92], atol=1e-6)


def test_mapping_file_toml_and_json(tmp_path: Path) -> None:
    odd = {"P1": (0.10, 0.12, 1.0), "P2": (0.10, -0.12, 1.0), "P3": (-0.08, 0.0, 1.02),
           "KL": (0.05, 0.11, 0.5), "KR": (0.05, -0.11, 0.5), "AL": (0.0, 0.1, 0.08),
           "AR": (0.0, -0.1, 0.08), "TL": (0.15, 0.1, 0.03), "TR": (0.15, -0.1, 0.03),
           "HL1": (-0.05, 0.09, 0.04), "HL2": (-0.05, 0.11, 0.04)}  # fmt: skip
    _write_c3d(tmp_path / "odd.c3d", _points(odd))
    with pytest.raises(MotionFileError, match=r"no known marker set.*--markers FILE"):
        read_motion(tmp_path / "odd.c3d")
    toml = tmp_path / "lab.toml"
    toml.write_text(
        'pelvis = "mid(P1, P2)"\nl_hip = "P1"\nr_hip = "P2"\nl_knee = "KL"\nr_knee = "KR"\n'
        'l_heel = ["NOPE", "mid(HL1, HL2)"]\nr_heel = "AR"\nl_toe = "TL"\nr_toe = "TR + TR"\n'
    )
    motion = read_motion(tmp_path / "odd.c3d", mapping=read_mapping_file(toml))
    np.testing.assert_allclose(motion.keypoints_m[0, K["l_heel"]], [-0.05, 0.10, 0.04], atol=1e-6)
    np.testing.assert_allclose(motion.keypoints_m[0, K["pelvis"]], [0.10, 0.0, 1.0], atol=1e-6)
    assert motion.info["marker_set"] == "user mapping"
    js = tmp_path / "lab.json"
    js.write_text(json.dumps({"keypoints": read_mapping_file(toml)}))
    again = read_motion(tmp_path / "odd.c3d", mapping=read_mapping_file(js))
    np.testing.assert_allclose(again.keypoints_m, motion.keypoints_m)


def test_mapping_errors(tmp_path: Path) -> None:
    assert parse_expression("mid(A, B)", where="x") == ("A", "B")
    assert parse_expression(" A + B ", where="x") == ("A", "B")
    with pytest.raises(InputError, match="not a marker name or an expression"):
        parse_expression("mid(A, (B))", where="x")
    with pytest.raises(InputError, match="'ankle' is not a gaitlab keypoint"):
        parse_mapping({"ankle": "LANK"})
    assert parse_mapping({"l_heel": [["A", "B"]]}) == {"l_heel": (("A", "B"),)}
    with pytest.raises(InputError, match="'' is not a marker name"):
        parse_mapping({"l_heel": [["", "A"]]})  # a list of names is checked as a string is
    with pytest.raises(InputError, match="must list marker names, not expressions"):
        parse_mapping({"l_heel": [["mid(A, B)"]]})
    bad = tmp_path / "bad.toml"
    bad.write_text("l_heel = [")
    with pytest.raises(InputError, match="is not valid TOML"):
        read_mapping_file(bad)
    with pytest.raises(InputError, match="does not exist"):
        read_mapping_file(tmp_path / "none.toml")
    _write_c3d(tmp_path / "cast.c3d", _named(_CAST))
    with pytest.raises(MotionFileError, match=r"missing l_knee \(the mapping's NOPE: not in the"):
        read_motion(tmp_path / "cast.c3d", mapping={"l_knee": "NOPE"})


def test_cli_show_markers_and_unknown_set(tmp_path: Path) -> None:
    _write_c3d(tmp_path / "cast.c3d", _named(_CAST))
    runner = CliRunner()
    res = runner.invoke(app, ["metrics", str(tmp_path / "cast.c3d"), "--show-markers"])
    assert res.exit_code == 0, res.output
    assert "marker set: CAST / IOR" in res.output
    assert "l_knee" in res.output and "L_FLE+L_FME (midpoint)" in res.output
    assert "MISSING" in res.output  # no upper body in this file
    _write_c3d(tmp_path / "odd.c3d", _points({"A": (0, 0, 1.0), "B": (0, 0, 0.1)}))
    res = runner.invoke(app, ["metrics", str(tmp_path / "odd.c3d")])
    assert res.exit_code == 2
    err = res.stderr if hasattr(res, "stderr") else res.output
    line = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(line) == 1 and "no known marker set" in line[0] and "--markers" in line[0]
    assert "found markers: A, B" in line[0]


def test_recognise_prefers_the_specific_set() -> None:
    pig = ["LASI", "RASI", "LKNE", "RKNE", "LANK", "RANK", "LHEE", "RHEE", "LTOE", "RTOE"]
    assert recognise(pig).key == "plugin_gait"  # type: ignore[union-attr]
    assert recognise([*pig, "LTHAP", "RTHAP"]).key == "cgm2"  # type: ignore[union-attr]
    assert recognise([*pig, "VSAC"]).key == "helen_hayes"  # type: ignore[union-attr]
    assert recognise(["X", "Y"]) is None
