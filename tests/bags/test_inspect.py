"""``gaitlab inspect`` and inspect_session: what a session holds, in process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from support.bags import PERIOD, STAMP0, frames, one_camera_bag, small_rig

from gaitlab.bags.inspect import inspect_session
from gaitlab.bags.swdb import write_swdb_trial
from gaitlab.bags.write import SessionBagWriter
from gaitlab.cli import main
from gaitlab.errors import BagError


def gappy_bag(path: Path, *, fmt: str = "ros1") -> None:
    """12 frame sets with frames 5–7 missing (a 133 ms gap) and one out-of-order stamp."""
    rig = small_rig()
    with SessionBagWriter(path, fmt=fmt, rig=rig, compressed=True) as bag:
        for i in [*range(5), *range(8, 12)]:
            f = frames(i)
            for cam in ("posture", "gait"):
                stamp = STAMP0 + i * PERIOD
                record = stamp + (3 * PERIOD if (cam, i) == ("gait", 9) else 0)
                bag.write_image(f"{cam}_camera", "color", stamp, f[f"{cam}_color"])
                bag.write_image(
                    f"{cam}_camera", "depth", stamp, f[f"{cam}_depth"], record_ns=record
                )


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3"])
def test_inspect_session(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / ("g.bag" if fmt == "ros1" else "g")
    gappy_bag(path, fmt=fmt)
    info = inspect_session(path)
    assert info.problems == []
    assert info.kind == ("ros1" if fmt == "ros1" else "ros2 (sqlite3)")
    counts = {t["topic"]: t["count"] for t in info.topics}
    assert counts["/gait_camera/depth/image_raw/compressedDepth"] == 9
    assert counts["/tf_static"] == 1
    by = {s.stream: s for s in info.streams}
    assert list(by) == ["posture_color", "posture_depth", "gait_color", "gait_depth"]
    pd_ = by["posture_depth"]
    assert pd_.count == 9
    assert pd_.largest_gaps[0]["gap_s"] == pytest.approx(4 * PERIOD / 1e9)
    assert pd_.largest_gaps[0]["at_s"] == pytest.approx(4 * PERIOD / 1e9)
    assert pd_.rate_hz == pytest.approx(8 / (11 * PERIOD / 1e9))
    assert by["gait_depth"].out_of_order == 1 and by["posture_depth"].out_of_order == 0
    cams = info.calibration["cameras"]
    rig = small_rig()
    assert cams["gait_camera"]["height_m"] == pytest.approx(rig.gait.walker_from_camera[2, 3])
    assert cams["gait_camera"]["pitch_deg"] == pytest.approx(-40.0)  # small_rig
    assert cams["posture_camera"]["pitch_deg"] == pytest.approx(8.0)
    assert cams["posture_camera"]["fx"] == pytest.approx(rig.posture.intrinsics.fx)
    assert info.used["gait_depth"].startswith("/gait_camera/depth/image_raw/compressedDepth")
    assert "16.7 ms" in info.used["sync tolerance"]
    text = info.to_text()
    assert "133 ms at 0.13 s" in text and "1 out of order" in text
    assert "pitch -40.0°" in text


def test_cli_text_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "g.bag"
    gappy_bag(path)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "would use:" in out and "/posture_camera/color/image_raw/compressed" in out
    assert main(["inspect", str(path), "--json", "--no-scan"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["streams"] == [] and data["cameras"] == ["posture_camera", "gait_camera"]
    assert data["calibration"]["source"] == "bag"


def test_cli_reports_problems_and_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    half = tmp_path / "half.bag"
    one_camera_bag(half)
    assert main(["inspect", str(half)]) == 1  # shown, but analyze would refuse it
    out = capsys.readouterr().out
    assert "problem: half.bag has only the gait_camera" in out
    assert "/gait_camera/depth/image_raw" in out  # what was found is still listed
    assert main(["inspect", str(half), "--single-camera"]) == 0
    assert "posture_camera (analysed without it)" in capsys.readouterr().out
    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"not a bag at all")
    assert main(["inspect", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    with pytest.raises(BagError):
        inspect_session(bad)


def test_inspect_swdb_trial(tmp_path: Path) -> None:
    rig = small_rig()
    depth = [np.full((48, 64), 1000 + i, np.uint16) for i in range(4)]
    raw = write_swdb_trial(
        tmp_path,
        rig=rig,
        time_ns=STAMP0 + np.arange(4) * PERIOD,
        posture_depth_mm=depth,
        gait_depth_mm=depth,
    )
    info = inspect_session(raw)
    assert info.kind == "smart_walker_database_trial" and info.problems == []
    assert [s.count for s in info.streams] == [4, 4]
    assert info.duration_s == pytest.approx(3 * PERIOD / 1e9)
    assert "4 rows of synchronized_data_idx.csv" in info.to_text()


def test_example_runs() -> None:
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, str(root / "examples" / "inspect_bag.py")],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
        timeout=120,
    )
    assert "frame sets: 59, dropped images: 2" in out.stdout
    assert "would use:" in out.stdout
