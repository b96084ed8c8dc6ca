"""A real recording as it comes: no /tf_static (the cameras' pose from their floor), the rig
self-check of every session, and ``gaitlab calibrate``.

The session is the suite's short simulated bag (640×480, a rig drawn at random); "no tf" is the
same bag with its /tf_static left out, as the walker's own recorder writes it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.bags.calibration_files import load_calibration
from gaitlab.calibration import camera_mount
from gaitlab.cli import main
from gaitlab.floor import mounting_of
from gaitlab.simulate.session import load_truth
from gaitlab.skeleton import GAIT_CAMERA, POSTURE_CAMERA


def _copy(src, dst, *, skip=("/tf_static",), zero_depth=None):
    """A ROS1 copy of a bag without some topics, optionally with a depth topic all zeros."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer

    with AnyReader([src]) as reader, Writer(dst) as writer:
        conns = {}
        for c in reader.connections:
            if c.topic not in skip:
                conns[c.id] = writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                                    md5sum=c.digest)
        wanted = [c for c in reader.connections if c.id in conns]
        for conn, stamp, raw in reader.messages(connections=wanted):
            if conn.topic == zero_depth:  # the pixels are the message's last bytes
                n = 640 * 480 * 2
                raw = bytes(raw[:-n]) + bytes(n)
            writer.write(conns[conn.id], stamp, raw)
    return dst


@pytest.fixture(scope="module")
def no_tf_bag(short_session, tmp_path_factory):
    return _copy(short_session, tmp_path_factory.mktemp("no_tf") / "no_tf.bag")


def _tiny(models, **kw):
    return AnalyzeConfig(model_dir=str(models), conf_threshold=0.0, report_formats=(), **kw)


def test_calibrate_writes_the_floor_rig_in_the_format_calibration_reads(
    short_session, no_tf_bag, tmp_path, capsys
):
    truth = load_truth(short_session)
    out = tmp_path / "rig.json"
    assert main(["calibrate", str(no_tf_bag), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "posture_camera sees no floor" in printed and f"wrote {out}" in printed
    rig = load_calibration(out)
    fit = mounting_of(rig.gait.walker_from_camera)
    true = mounting_of(truth.rig.gait.walker_from_camera)
    assert fit["height_m"] == pytest.approx(true["height_m"], abs=0.01)
    assert fit["pitch_deg"] == pytest.approx(true["pitch_deg"], abs=1.0)
    assert fit["roll_deg"] == pytest.approx(true["roll_deg"], abs=1.0)
    record = json.loads(out.read_text())["gaitlab_calibration"]
    assert record["documented_mounting"] == [POSTURE_CAMERA]
    assert record["cameras"][GAIT_CAMERA]["frames_used"] == 12
    # an existing file is refused in one line; the posture camera can follow a measured transform
    assert main(["calibrate", str(no_tf_bag), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    scenario = truth.truth_dir / "scenario.json"
    assert main(["calibrate", str(no_tf_bag), "--out", str(out), "--overwrite",
                 "--posture-from-gait", str(scenario)]) == 0
    np.testing.assert_allclose(load_calibration(out).posture_from_gait, truth.rig.posture_from_gait,
                               atol=1e-9)


def test_analyze_without_tf_takes_the_pose_from_the_floor_and_says_so(no_tf_bag, tiny_models,
                                                                      tmp_path):
    result = analyze_session(no_tf_bag, tmp_path / "out", config=_tiny(tiny_models),
                             progress=False)
    run = result.run
    assert run["input"]["calibration_source"] == "floor"
    floor = run["input"]["floor_calibration"]
    assert floor["cameras"][GAIT_CAMERA]["frames_used"] == 12
    assert floor["documented_mounting"] == [POSTURE_CAMERA]
    assert run["rig_check"]["cameras"][GAIT_CAMERA]["status"] == "from floor"
    notes = [w for w in run["warnings"] if w.startswith("calibration:")]
    assert any("sees no floor" in w and "--posture-from-gait" in w for w in notes)
    assert any("come from the floor it sees" in w for w in notes)


def test_no_floor_and_no_tf_is_one_line_and_exit_2(short_session, tiny_models, tmp_path,
                                                   capsys):
    blind = _copy(short_session, tmp_path / "blind.bag",
                  zero_depth="/gait_camera/depth/image_raw")
    code = main(["analyze", str(blind), "--model-dir", str(tiny_models), "--no-report",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("error:") and "\n" not in err
    assert "floor could not be found" in err and "--calibration" in err and "blind.bag" in err


@pytest.mark.parametrize("shift, flagged", [({"z_m": 0.03}, True), ({"pitch_deg": 3.0}, True),
                                            ({"z_m": 0.005, "pitch_deg": 0.5}, False)])
def test_analyze_flags_a_calibration_the_floor_disagrees_with(short_session, tiny_models,
                                                              tmp_path, shift, flagged):
    truth = load_truth(short_session)
    mount = {k: v for k, v in truth.meta["rig_mounting"]["cameras"][GAIT_CAMERA].items()
             if k != "offsets"}
    rig = truth.rig.to_dict()
    shifted = camera_mount(**{k: v + shift.get(k, 0.0) for k, v in mount.items()})
    rig[GAIT_CAMERA]["walker_from_camera"] = shifted.tolist()
    calib = tmp_path / "rig.json"
    calib.write_text(json.dumps(rig))
    run = analyze_session(short_session, tmp_path / "out",
                          config=_tiny(tiny_models, calibration=(str(calib),)),
                          progress=False).run
    entry = run["rig_check"]["cameras"][GAIT_CAMERA]
    assert entry["status"] == ("flagged" if flagged else "ok"), entry["check"]["difference"]
    warned = [w for w in run["warnings"] if w.startswith("rig self-check")]
    assert bool(warned) == flagged
    if flagged:
        assert "rig.json" in warned[0] and "gait_camera" in warned[0]


def test_without_tf_the_trajectories_stay_within_1_5_times_the_true_calibrations_mpjpe(
    short_session, no_tf_bag, tmp_path
):
    """Issue 15's target, with the shipped models; the posture camera sees no floor, so its pose
    relative to the gait camera is given (the recorder's measured transform; here the truth's).
    Without it the documented mounting stands in (measured: docs/floor-calibration.md)."""
    from gaitlab.evaluation.accuracy import compare_to_truth

    truth_dir = short_session.with_suffix(".truth")
    figures = {}
    for name, bag, extra in (
        ("true", short_session, {}),
        ("floor", no_tf_bag, {"posture_from_gait": str(truth_dir / "scenario.json")}),
    ):
        out = tmp_path / name
        analyze_session(bag, out, config=AnalyzeConfig(report_formats=(), **extra),
                        progress=False)
        figures[name] = compare_to_truth(out, truth_dir)["filtered"]["mpjpe_mm"]
    assert figures["floor"] <= 1.5 * figures["true"], figures


def test_the_report_shows_the_self_check_and_the_cut_in_its_data_quality_section(tmp_path):
    from support.report_fixtures import write_session

    from gaitlab.report import write_report

    flag = ("rig self-check: the gait_camera is not where its calibration (bag) puts it — "
            "height 0.900 m vs floor 0.930 m (+3.0 cm)")
    cut = "recording cut short: s.bag could not be read as written (no index)"
    folder = write_session(tmp_path / "s", warnings=[flag, cut])
    run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    fit = {"height_m": 0.9021, "pitch_deg": -40.43, "roll_deg": 1.6, "frames_used": 12,
           "frames_tried": 12}
    run["input"] = {**run.get("input", {}), "floor_calibration": {
        "cameras": {GAIT_CAMERA: fit}, "documented_mounting": [POSTURE_CAMERA]}}
    (folder / "run.json").write_text(json.dumps(run), encoding="utf-8")
    html = write_report(folder, formats=("html",)).html_path.read_text(encoding="utf-8")
    quality = html[html.index('<section id="data-quality">'):]
    quality = quality[: quality.index("</section>")]
    assert "rig self-check: the gait_camera" in quality and "recording cut short" in quality
    method = html[html.index('<section id="method">'):]
    method = method[: method.index("</section>")]
    assert "Calibration:" in method and "height 0.902 m, pitch -40.4°" in method
    assert "12 of 12 depth frames" in method and "posture (upper): no floor in view" in method


def test_no_floor_with_a_calibration_is_a_self_check_warning_and_calibrate_refuses(
    short_session, tiny_models, tmp_path, capsys
):
    blind = _copy(short_session, tmp_path / "blind_tf.bag", skip=(),
                  zero_depth="/gait_camera/depth/image_raw")
    run = analyze_session(blind, tmp_path / "out", config=_tiny(tiny_models), progress=False).run
    assert run["rig_check"]["cameras"][GAIT_CAMERA]["status"] == "no floor"
    warned = [w for w in run["warnings"] if w.startswith("rig self-check not done")]
    assert len(warned) == 1 and "floor could not be found" in warned[0]
    assert main(["calibrate", str(blind), "--out", str(tmp_path / "rig.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "floor could not be found" in err
    assert not (tmp_path / "rig.json").exists()
