"""``gaitlab simulate`` and ``gaitlab demo``: in-process runs, exit codes and one-line errors."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from gaitlab.cli import main
from gaitlab.cli._app import app
from gaitlab.simulate.session import load_truth

SMALL = ["--image-size", "64x48", "--duration", "1"]


def test_simulate_writes_bag_and_truth_with_the_options(tmp_path):
    out = tmp_path / "s.bag"
    result = CliRunner().invoke(app, [
        "simulate", str(out), *SMALL, "--speed", "0.3", "--height", "1.6", "--path", "right",
        "--impairment", "stiff_knee=0.8", "--impairment", "wide_base", "--seed", "5",
        "--camera-offset", "10", "--drop-rate", "0.1", "--workers", "1",
    ])
    assert result.exit_code == 0, result.output
    assert "ground truth" in result.output and "frames" in result.output
    truth = load_truth(out)
    sc = truth.scenario
    assert (sc.speed_m_s, sc.height_m, sc.path, sc.seed) == (0.3, 1.6, "right", 5)
    assert sc.impairments == {"stiff_knee": 0.8, "wide_base": 0.5}
    assert sc.camera_offset_ms == 10.0 and sc.drop_rate == 0.1
    assert truth.meta["image_size"] == [64, 48] and truth.meta["format"] == "ros1"


def test_ros2_compressed_and_mounting(tmp_path):
    out = tmp_path / "r2.bag"
    result = CliRunner().invoke(app, [
        "simulate", str(out), *SMALL, "--ros2", "--storage", "sqlite3", "--compressed",
        "--posture-height", "1.4", "--gait-pitch", "-50", "--quiet", "--no-odometry",
    ])
    assert result.exit_code == 0, result.output
    assert result.output == ""
    folder = tmp_path / "r2"
    assert folder.is_dir() and (tmp_path / "r2.truth").is_dir()
    truth = load_truth(folder)
    assert truth.meta["compressed"] and truth.meta["format"] == "sqlite3"
    assert truth.rig.posture.walker_from_camera[2, 3] == pytest.approx(1.4)
    assert "/odom" not in truth.meta["frame_counts"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--speed", "5"], "--speed: speed_m_s must be between 0.1 and 1.5"),
        (["--height", "1.2"], "--height: height_m must be between 1.45 and 2.0"),
        (["--path", "zigzag"], "--path: path must be one of straight, left, right"),
        (["--impairment", "limp"], "unknown --impairment 'limp' (known: stiff_knee"),
        (["--impairment", "shuffling=2"], "--impairment shuffling must be between 0.0 and 1.0"),
        (["--storage", "mcap3"], "--storage must be one of mcap, sqlite3"),
        (["--image-size", "big"], "--image-size must be WIDTHxHEIGHT"),
        (["--posture-pitch", "95"], "--posture-pitch must be between -80.0 and 80.0"),
        (["--workers", "0"], "--workers must be at least 1"),
    ],
)
def test_bad_parameters_are_one_line_errors(tmp_path, capsys, args, message):
    out = tmp_path / "bad.bag"
    code = main(["simulate", str(out), *SMALL, "--quiet", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("error: ") and "\n" not in err and message in err
    assert list(tmp_path.iterdir()) == []


def test_existing_output_unwritable_path_and_bad_motion_files(tmp_path, capsys):
    out = tmp_path / "x.bag"
    out.write_bytes(b"keep")
    assert main(["simulate", str(out), *SMALL, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "exists (pass --overwrite" in err and err.count("\n") == 1
    assert out.read_bytes() == b"keep"
    # --overwrite replaces a simulated bag only, never a recording gaitlab did not simulate
    assert main(["simulate", str(out), *SMALL, "--quiet", "--overwrite", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "not a simulated bag" in err and err.count("\n") == 1
    assert out.read_bytes() == b"keep"
    sim = tmp_path / "sim.bag"
    assert main(["simulate", str(sim), *SMALL, "--quiet", "--workers", "1"]) == 0
    assert main(["simulate", str(sim), *SMALL, "--quiet", "--overwrite", "--workers", "1"]) == 0
    assert load_truth(sim).meta["frame_slots"] > 0
    capsys.readouterr()

    blocker = tmp_path / "afile"
    blocker.write_text("")
    assert main(["simulate", str(blocker / "y.bag"), *SMALL, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(blocker) in err and err.count("\n") == 1

    assert main(["simulate", str(tmp_path / "m.bag"), *SMALL, "--quiet",
                 "--motion", str(tmp_path / "missing.c3d")]) == 2
    err = capsys.readouterr().err
    assert "--motion" in err and "missing.c3d" in err and err.count("\n") == 1
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(bytes(range(256)) * 4)
    assert main(["simulate", str(tmp_path / "m.bag"), *SMALL, "--quiet",
                 "--motion", str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "junk.c3d" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "junk.c3d", "sim.bag",
                                                          "sim.truth", "x.bag"]


def test_recorded_motion_drives_the_body(tmp_path, test_data):
    c3d = test_data / "c3d" / "btkdata_FunctionalWalk.c3d"
    out = tmp_path / "rec.bag"
    assert main(["simulate", str(out), *SMALL, "--quiet", "--workers", "1",
                 "--motion", str(c3d)]) == 0
    truth = load_truth(out)
    assert truth.scenario.motion_file == str(c3d)
    assert len(truth.trajectories_walker) > 20
