"""`--overwrite` replaces only what gaitlab wrote: never an input, never a user's files.

Each case is one a user met or could meet: an output folder that holds the recording, a folder of
documents, a file added to a session folder after the analysis, a real recording at a
simulation's output path, an export onto its own input.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.cli import main
from gaitlab.errors import OutputError
from gaitlab.io.atomic import (
    OUTPUT_MARKER,
    atomic_path,
    check_output_path,
    foreign_files,
    note_outputs,
    owned_outputs,
    written_by_gaitlab,
)


def _config(models: Path) -> AnalyzeConfig:
    return AnalyzeConfig(model_dir=str(models), conf_threshold=0.0, report_formats=())


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err


# --- the two cases a user reported -----------------------------------------------------------


def test_an_output_folder_holding_the_recording_is_refused_and_kept(
    short_session: Path, tiny_models: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = tmp_path / "t"
    t.mkdir()
    bag = t / "visit2.bag"
    shutil.copy(short_session, bag)
    (t / "notes.txt").write_text("patient's notes")
    before = _tree(t)
    code = main(["analyze", str(bag), "--out", str(t), "--overwrite", "--no-report",
                 "--model-dir", str(tiny_models), "--conf-threshold", "0", "--quiet"])
    assert code == 2
    assert "holds the input" in _one_line_error(capsys)
    assert _tree(t) == before


def test_a_folder_of_documents_is_not_emptied(
    short_session: Path, tiny_models: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    docs = tmp_path / "mydocs"
    (docs / "letters").mkdir(parents=True)
    (docs / "cv.pdf").write_bytes(b"%PDF")
    (docs / "letters" / "a.txt").write_text("dear")
    before = _tree(docs)
    code = main(["analyze", str(short_session), "--out", str(docs), "--overwrite", "--no-report",
                 "--model-dir", str(tiny_models), "--conf-threshold", "0", "--quiet"])
    assert code == 2
    err = _one_line_error(capsys)
    assert "gaitlab did not write" in err and "cv.pdf" in err
    assert _tree(docs) == before


# --- what may be replaced ---------------------------------------------------------------------


def test_a_session_folder_is_replaced_until_the_user_adds_a_file(
    short_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    out = tmp_path / "s.gaitlab"
    analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    assert written_by_gaitlab(out)
    listed = json.loads((out / OUTPUT_MARKER).read_text())["files"]
    assert "run.json" in listed and "trajectories.csv" in listed
    analyze_session(short_session, out, config=_config(tiny_models), progress=False,
                    overwrite=True)
    (out / "physio_notes.txt").write_text("knee pain on the left")
    with pytest.raises(OutputError, match=r"physio_notes\.txt"):
        analyze_session(short_session, out, config=_config(tiny_models), progress=False,
                        overwrite=True)
    assert (out / "physio_notes.txt").read_text() == "knee pain on the left"


def test_a_report_written_later_is_gaitlabs_own(
    short_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    out = tmp_path / "s.gaitlab"
    analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    with atomic_path(out / "report_anonymized.html") as tmp:  # as write_report writes it
        tmp.write_text("<html></html>")
    assert "report_anonymized.html" in json.loads((out / OUTPUT_MARKER).read_text())["files"]
    analyze_session(short_session, out, config=_config(tiny_models), progress=False,
                    overwrite=True)


def test_an_output_inside_a_bag_folder_or_equal_to_an_input_is_refused(tmp_path: Path) -> None:
    ros2 = tmp_path / "rec"
    ros2.mkdir()
    (ros2 / "metadata.yaml").write_text("rosbag2_bagfile_information: {}")
    with pytest.raises(OutputError, match="lies inside the input"):
        check_output_path(ros2 / "out", overwrite=True, inputs=[ros2])
    walk = tmp_path / "walk.c3d"
    walk.write_bytes(b"c3d")
    with pytest.raises(OutputError, match="is the input"):
        check_output_path(walk, overwrite=True, file=True, inputs=[walk])
    with pytest.raises(OutputError, match="is the input"):  # through a link as well
        (tmp_path / "link.c3d").symlink_to(walk)
        check_output_path(tmp_path / "link.c3d", overwrite=True, file=True, inputs=[walk])
    assert walk.read_bytes() == b"c3d"


def test_an_empty_folder_is_taken_without_overwrite(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    check_output_path(tmp_path / "empty", overwrite=False)
    with atomic_path(tmp_path / "empty", directory=True) as tmp:
        (tmp / "summary.json").write_text("{}")
    assert (tmp_path / "empty" / "summary.json").is_file()
    assert written_by_gaitlab(tmp_path / "empty")


def test_a_users_file_is_never_replaced_by_an_output_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mine = tmp_path / "thesis.docx"
    mine.write_bytes(b"my thesis")
    for overwrite in (False, True):
        with pytest.raises(OutputError, match="is a file, not a folder"):
            check_output_path(mine, overwrite=overwrite, what="metrics folder", folder=True)
    # the atomic layer refuses it too, whoever called it, and keeps the file
    with pytest.raises(OutputError, match="is a file, not a folder"):
        with atomic_path(mine, directory=True) as tmp:
            (tmp / "x.csv").write_text("1")
    assert mine.read_bytes() == b"my thesis"
    c3d = Path(__file__).resolve().parents[1] / "data" / "c3d" / "kineticstoolkit_walk.c3d"
    assert main(["metrics", str(c3d), "--out", str(mine), "--overwrite"]) == 2
    assert "is a file, not a folder" in _one_line_error(capsys)
    assert mine.read_bytes() == b"my thesis"


def test_a_swap_left_by_a_killed_run_does_not_stop_the_next(tmp_path: Path) -> None:
    out = tmp_path / "session.gaitlab"
    for _ in range(2):
        with atomic_path(out, directory=True) as tmp:
            (tmp / "summary.json").write_text("{}")
    # what a run killed between its two renames leaves beside the folder
    left = tmp_path / f".session.gaitlab.old-{os.getpid()}"
    left.mkdir()
    (left / "summary.json").write_text("{}")
    with atomic_path(out, directory=True) as tmp:
        (tmp / "summary.json").write_text('{"new": 1}')
    assert json.loads((out / "summary.json").read_text()) == {"new": 1}


def test_foreign_files_reads_nested_markers_and_links(tmp_path: Path) -> None:
    outer = tmp_path / "demo-output"
    outer.mkdir()
    with atomic_path(outer / "session.gaitlab", directory=True) as tmp:
        (tmp / "sub").mkdir()
        (tmp / "sub" / "a.csv").write_text("a")
        (tmp / "run.json").write_text("{}")
    assert foreign_files(outer / "session.gaitlab") == []
    # the outer folder has no marker: everything in it is foreign to it
    assert foreign_files(outer) == [
        f"session.gaitlab/{OUTPUT_MARKER}", "session.gaitlab/run.json", "session.gaitlab/sub/a.csv"
    ]
    note_outputs(outer, ["session.gaitlab"])  # listed: its own marker answers for it
    assert foreign_files(outer) == []
    (tmp_path / "elsewhere.txt").write_text("x")
    (outer / "session.gaitlab" / "link").symlink_to(tmp_path / "elsewhere.txt")
    assert foreign_files(outer / "session.gaitlab") == ["link"]
    assert foreign_files(outer) == ["session.gaitlab/link"]


def test_a_file_added_while_the_run_went_on_stops_the_replacement(tmp_path: Path) -> None:
    out = tmp_path / "s.gaitlab"
    with atomic_path(out, directory=True) as tmp:
        (tmp / "run.json").write_text("old")
    check_output_path(out, overwrite=True)
    with pytest.raises(OutputError, match="not replaced"), atomic_path(out, directory=True) as tmp:
        (tmp / "run.json").write_text("new")
        (out / "added.txt").write_text("the user's")  # after the check, before the rename
    assert (out / "run.json").read_text() == "old" and (out / "added.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.gaitlab"]


# --- simulate, metrics, calibrate -------------------------------------------------------------


def test_simulate_never_replaces_a_recording_it_did_not_simulate(tmp_path: Path) -> None:
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    recording = tmp_path / "walk.bag"
    recording.write_bytes(b"a real recording of the walker")
    with pytest.raises(OutputError, match="not a simulated bag"):
        simulate_session(recording, Scenario(duration_s=1.0), overwrite=True, progress=False,
                         workers=1, render_size=(64, 48))
    assert recording.read_bytes() == b"a real recording of the walker"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.bag"]

    ros2 = tmp_path / "ros2rec"  # a ROS2 bag folder recorded elsewhere
    ros2.mkdir()
    (ros2 / "metadata.yaml").write_text("rosbag2_bagfile_information: {}")
    with pytest.raises(OutputError, match="gaitlab did not write"):
        simulate_session(ros2, Scenario(duration_s=1.0), fmt="mcap", overwrite=True,
                         progress=False, workers=1, render_size=(64, 48))
    assert (ros2 / "metadata.yaml").exists()


def test_a_simulated_ros2_bag_is_marked_and_replaced(tmp_path: Path) -> None:
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    bag = tmp_path / "sim"
    simulate_session(bag, Scenario(duration_s=1.0), fmt="mcap", progress=False, workers=1,
                     render_size=(64, 48))
    assert written_by_gaitlab(bag) and written_by_gaitlab(tmp_path / "sim.truth")
    simulate_session(bag, Scenario(duration_s=1.0, seed=3), fmt="mcap", overwrite=True,
                     progress=False, workers=1, render_size=(64, 48))
    scenario = json.loads((tmp_path / "sim.truth" / "scenario.json").read_text())
    assert scenario["scenario"]["seed"] == 3  # replaced, not kept


def test_a_failed_simulation_keeps_a_users_empty_folder(tmp_path: Path, monkeypatch) -> None:
    """The clean-up after a failure removes only what the run published, never the folder the
    user gave (empty, so taken without --overwrite) nor a file put in it meanwhile."""
    import gaitlab.simulate.session as session
    from gaitlab.simulate.scenario import Scenario

    mine = tmp_path / "mine"
    mine.mkdir()

    def fail(*_args, **_kwargs):
        (mine / "notes.txt").write_text("mine")
        raise RuntimeError("render failed")

    monkeypatch.setattr(session, "_frames", fail)
    with pytest.raises(RuntimeError, match="render failed"):
        session.simulate_session(mine, Scenario(duration_s=1.0), fmt="mcap", progress=False,
                                 workers=1, render_size=(64, 48))
    assert (mine / "notes.txt").read_text() == "mine"


def test_metrics_refuses_a_foreign_folder_and_its_own_input(
    tmp_path: Path, test_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    c3d = sorted((test_data / "c3d").glob("*.c3d"))[0]
    walk = tmp_path / "walk.c3d"
    shutil.copy(c3d, walk)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "cycles.csv").write_text("the lab's own table")
    assert main(["metrics", str(walk), "--out", str(docs), "--overwrite"]) == 2
    assert "gaitlab did not write" in _one_line_error(capsys)
    assert (docs / "cycles.csv").read_text() == "the lab's own table"
    assert main(["metrics", str(walk), "--out", str(tmp_path / "m"),
                 "--export-c3d", str(walk), "--overwrite"]) == 2
    assert "is the input" in _one_line_error(capsys)
    assert walk.read_bytes() == c3d.read_bytes()
    assert main(["metrics", str(walk), "--out", str(tmp_path), "--overwrite"]) == 2
    assert "holds the input" in _one_line_error(capsys)


def test_the_demo_folder_lists_its_outputs(tmp_path: Path) -> None:
    out = tmp_path / "demo-output"
    out.mkdir()
    (out / "session.bag").write_text("bag")
    note_outputs(out, ["session.bag"])
    assert owned_outputs(out) == {"session.bag"}
    os.remove(out / "session.bag")
    (out / "session.bag").symlink_to(tmp_path / "nowhere")
    assert owned_outputs(out) == set()


# --- one writer per output ------------------------------------------------------------------


def test_a_second_run_on_an_output_being_written_is_refused(
    short_session: Path, tiny_models: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import subprocess
    import sys

    out = tmp_path / "visit.gaitlab"
    # another process writing `out`: it holds the claim until told to stop
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys; from gaitlab.io.atomic import output_claim\n"
         f"with output_claim({str(out)!r}, wait=False) as held:\n"
         "    print(held, flush=True); sys.stdin.readline()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "True"
        code = main(["analyze", str(short_session), "--out", str(out), "--no-report",
                     "--model-dir", str(tiny_models), "--conf-threshold", "0", "--quiet"])
        assert code == 2
        assert f"another gaitlab run is writing {out}" in _one_line_error(capsys)
        assert not out.exists()
    finally:
        holder.communicate("\n", timeout=30)
    # once it has ended, the output is free (and its claim file gone)
    analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    assert (out / "run.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["visit.gaitlab"]
