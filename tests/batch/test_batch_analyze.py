"""The batch with the real analyze on simulated bags (ROS1 and ROS2), locally and on Dask.

The models are the suite's tiny untrained ones (conftest ``tiny_models``): the pipeline runs
for real (bag reading, sync, ONNX, filter, atomic session folder, run.json), but the gait
metrics cannot be computed from their keypoints, so each session ends "no gait metrics"
(reported as failed). The history and the index are tested on session folders with known
cycles in test_batch_run.py / test_batch_history.py.
"""

from __future__ import annotations

import json
import shutil
import signal
import threading
from pathlib import Path

import psutil
import pytest
from support.batch import local_dask_cluster, wait_for

from gaitlab.analyze import AnalyzeConfig
from gaitlab.batch.resume import input_checksum
from gaitlab.batch.run import BatchResult, run_batch
from gaitlab.cli import main
from gaitlab.io.atomic import note_outputs

IDENTICAL_FILES = ("trajectories.csv", "trajectories_raw.csv", "keypoints_2d.csv")


@pytest.fixture(scope="module")
def ros2_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    out = tmp_path_factory.mktemp("ros2") / "visit"
    simulate_session(out, Scenario(duration_s=1.5, seed=23), fmt="mcap", compressed=True,
                     progress=False, workers=1)
    return out


def _config(models: Path) -> AnalyzeConfig:
    return AnalyzeConfig(model_dir=str(models), conf_threshold=0.0, report_formats=())


def _make_input(src: Path, short_session: Path, ros2_session: Path) -> Path:
    """p1: two ROS2 visits (copies told apart by a file inside), p2: a ROS1 bag and a corrupt
    one (the ROS1 bag's header and nothing after it: a bag cut later is read as far as it goes),
    with sidecars."""
    for i, date in enumerate(("2026-04-01", "2026-04-08")):
        visit = src / "p1" / f"visit{i + 1}"
        shutil.copytree(ros2_session, visit)
        (visit / "clinic-note.txt").write_text(f"visit {i + 1}\n")
        (src / "p1" / f"visit{i + 1}.json").write_text(
            json.dumps({"patient_id": "P1", "session_date": date, "protocol": "straight_0.5"})
        )
    (src / "p2").mkdir(parents=True)
    shutil.copy(short_session, src / "p2" / "a.bag")
    data = short_session.read_bytes()
    (src / "p2" / "b_corrupt.bag").write_bytes(data[:6000])
    for name in ("a", "b_corrupt"):
        (src / "p2" / f"{name}.bag.json").write_text(
            json.dumps({"patient_id": "P2", "session_date": "2026-04-02"})
        )
    return src


@pytest.fixture(scope="module")
def batch_input(
    tmp_path_factory: pytest.TempPathFactory, short_session: Path, ros2_session: Path
) -> Path:
    return _make_input(tmp_path_factory.mktemp("batch") / "in", short_session, ros2_session)


@pytest.fixture(scope="module")
def local_run(
    batch_input: Path, tiny_models: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, BatchResult]:
    out = tmp_path_factory.mktemp("local") / "out"
    return out, run_batch(batch_input, out, config=_config(tiny_models), jobs=2, progress=False)


def _by_name(result: BatchResult) -> dict[str, tuple[str, str]]:
    return {o.name: (o.status, o.reason) for o in result.outcomes}


@pytest.mark.slow
def test_batch_with_real_analyze_local_then_resume(
    batch_input: Path, tiny_models: Path, local_run: tuple[Path, BatchResult]
) -> None:
    out, first = local_run
    config = _config(tiny_models)
    status = _by_name(first)
    assert sorted(status) == ["p1/visit1", "p1/visit2", "p2/a", "p2/b_corrupt"]
    state, reason = status["p2/b_corrupt"]
    assert state == "failed" and "b_corrupt.bag" in reason and "\n" not in reason
    assert not reason.startswith("internal error"), reason
    for name in ("p1/visit1", "p1/visit2", "p2/a"):
        # Untrained models: the pipeline ran, the metrics could not (see module notes).
        assert status[name][0] == "failed" and status[name][1].startswith("no gait metrics:")
    folders = {o.name: out / "sessions" / o.key for o in first.outcomes if o.key}
    for name in ("p1/visit1", "p1/visit2", "p2/a"):
        run = json.loads((folders[name] / "run.json").read_text())
        src = batch_input / (name + ".bag" if name == "p2/a" else name)
        assert run["input_sha256"] == input_checksum(src)  # same definition as analyze's
        assert run["config_fingerprint"] == config.fingerprint()
        assert run["threads"]["inference"] == 1  # 2 cores / 2 jobs
    visit1 = json.loads((folders["p1/visit1"] / "run.json").read_text())
    assert visit1["session"]["patient_id"] == "P1"
    assert visit1["session"]["protocol"] == {"name": "straight_0.5", "path": "straight",
                                             "speed_m_s": 0.5}
    assert not (out / "sessions" / "P2" / "2026-04-02_p2__b_corrupt").exists()
    assert not [p for p in out.rglob(".*partial*")]
    stamps = {n: (f / "run.json").read_bytes() for n, f in folders.items() if f.exists()}

    second = run_batch(batch_input, out, config=config, jobs=2, progress=False)
    status = _by_name(second)
    for name in ("p1/visit1", "p1/visit2", "p2/a"):
        assert status[name][1].startswith("no gait metrics (unchanged, not redone)")
        assert (folders[name] / "run.json").read_bytes() == stamps[name]
    assert status["p2/b_corrupt"][0] == "failed"


def test_worker_killed_mid_analysis_is_redone(
    short_session: Path, ros2_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    src = _make_input(tmp_path / "in", short_session, ros2_session)
    shutil.rmtree(src / "p1" / "visit2")
    (src / "p2" / "b_corrupt.bag").unlink()
    out = tmp_path / "out"
    me = psutil.Process()
    killed: list[int] = []

    def kill_first_worker() -> None:
        def workers() -> list[psutil.Process]:
            servers = [c for c in me.children() if "forkserver" in " ".join(c.cmdline())]
            return [w for s in servers for w in s.children()]
        for _ in range(5):  # a worker that ends before the signal is let go; take the next
            victim = wait_for(workers, timeout_s=60, what="a worker process")[0]
            threading.Event().wait(0.3)  # inside its analysis (≈ 2 s here)
            try:
                victim.send_signal(signal.SIGKILL)
            except psutil.NoSuchProcess:
                continue
            killed.append(victim.pid)
            return

    killer = threading.Thread(target=kill_first_worker, daemon=True)
    killer.start()
    result = run_batch(src, out, config=_config(tiny_models), jobs=1, progress=False)
    killer.join(timeout=5)
    assert killed
    again = [o for o in result.outcomes if o.attempts == 2]
    assert len(again) == 1
    assert again[0].reason.startswith("no gait metrics:")  # redone to the end
    assert len(list(out.rglob("run.json"))) == 2
    assert not [p for p in out.rglob(".*partial*")]


@pytest.mark.slow
def test_dask_run_gives_the_same_results_as_the_local_run(
    batch_input: Path, tiny_models: Path, tmp_path: Path, local_run: tuple[Path, BatchResult]
) -> None:
    config = _config(tiny_models)
    local_out, local = local_run
    with local_dask_cluster(tmp_path, n_workers=2) as address:
        dask = run_batch(batch_input, tmp_path / "dask", config=config, scheduler=address,
                         progress=False)
    assert dask.executor == f"dask {address}"
    assert _by_name(dask) == _by_name(local)
    keys = sorted(o.key for o in local.outcomes if o.key and o.name != "p2/b_corrupt")
    assert len(keys) == 3
    for key in keys:
        a, b = local_out / "sessions" / key, tmp_path / "dask" / "sessions" / key
        for name in IDENTICAL_FILES:
            assert (a / name).read_bytes() == (b / name).read_bytes(), (key, name)
        run_a, run_b = (json.loads((f / "run.json").read_text()) for f in (a, b))
        for field in ("input_sha256", "config_fingerprint", "models", "frame_sets", "session",
                      "mean_conf", "metrics_error", "threads"):
            assert run_a[field] == run_b[field], (key, field)
        assert run_a["session"]["path"] == run_b["session"]["path"]


def test_cli_batch_exit_codes_and_summary(
    short_session: Path, tiny_models: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(short_session, src / "a.bag")
    args = ["batch", str(src), "--out", str(out), "--model-dir", str(tiny_models),
            "--conf-threshold", "0", "--no-report", "--quiet"]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 1  # no gait metrics with untrained models: not a success
    assert "0 done, 0 skipped, 1 failed" in err and "failed a: no gait metrics" in err
    assert "missing metadata a: no patient_id and no session_date" in err
    assert main(["batch", str(tmp_path / "nowhere"), "--out", str(out)]) == 2
    assert "error: batch input" in capsys.readouterr().err
    assert main(["batch", str(src), "--out", str(out), "--model-dir",
                 str(tmp_path / "no-models"), "--quiet"]) == 2
    assert "model file" in capsys.readouterr().err


def test_full_disk_mid_session_is_a_one_line_failure(
    short_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    import os
    import subprocess

    from gaitlab.batch.task import SessionTask, run_session_task

    if os.geteuid() != 0:
        pytest.skip("needs root to mount a small tmpfs")
    # The disk is sized from what the session writes: half of it, so the disk fills mid-session.
    measured = tmp_path / "measured"
    done = run_session_task(SessionTask(key="P/new", input_path=str(short_session),
                                        out_dir=str(measured), config=_config(tiny_models)))
    assert done.ok, done.reason
    written_b = sum(p.stat().st_size for p in measured.rglob("*") if p.is_file())
    page_b = 4096
    disk_b = max(2 * page_b, written_b // 2 // page_b * page_b)
    assert disk_b < written_b
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={disk_b}", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        (disk / "P").mkdir()
        (disk / "P" / "old").mkdir()
        (disk / "P" / "old" / "run.json").write_text("{}")
        note_outputs(disk / "P" / "old", ["run.json"])  # a session folder gaitlab wrote
        task = SessionTask(key="P/old", input_path=str(short_session),
                           out_dir=str(disk / "P" / "old"), config=_config(tiny_models))
        result = run_session_task(task)
        assert not result.ok
        assert result.reason == (
            f"cannot write session folder {disk / 'P' / 'old'}: No space left on device"
        )
        assert sorted(p.name for p in (disk / "P").iterdir()) == ["old"]  # nothing half-written
        assert (disk / "P" / "old" / "run.json").read_text() == "{}"  # the old result stands
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_smart_walker_trial_in_a_batch(tiny_models: Path, tmp_path: Path) -> None:
    """A trial written in the database's layout is found once (the raw folder, not its
    processed twin), named after its participant, and analysed (depth only)."""
    import numpy as np

    from gaitlab.bags.swdb import write_swdb_trial
    from gaitlab.calibration import default_rig

    n = 40
    rng = np.random.default_rng(0)
    frames = [rng.integers(300, 8000, (480, 640)).astype(np.uint16) for _ in range(2 * n)]
    root = tmp_path / "database"
    write_swdb_trial(
        root, participant="participant07", rig=default_rig(),
        time_ns=1589712345 * 10**9 + np.arange(n) * 33_333_333,
        posture_depth_mm=frames[:n], gait_depth_mm=frames[n:],
    )
    result = run_batch(root, tmp_path / "out", config=_config(tiny_models), progress=False)
    (outcome,) = result.outcomes
    assert outcome.key is not None and outcome.key.startswith("participant07/undated_raw_data")
    assert outcome.missing_metadata == ("session_date",)  # the writer leaves no sync stamp
    assert outcome.reason.startswith(("analysed", "no gait metrics:")), outcome.reason
    run = json.loads((tmp_path / "out" / "sessions" / outcome.key / "run.json").read_text())
    assert run["frame_sets"]["analysed"] == n
    assert run["session"]["protocol"] == {
        "name": "straight_0.5/corner1", "path": "straight", "speed_m_s": 0.5
    }
    assert run["session"]["patient_id"] == "participant07"
