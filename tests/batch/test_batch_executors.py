"""The two executors with a trivial task: local worker processes and a real Dask cluster."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import pytest
from support.batch import EchoTask, echo_task, local_dask_cluster, wait_for

from gaitlab.batch.pool import run_local
from gaitlab.batch.task import TaskResult


def _killer(pid_dir: Path, key: str, *, after_s: float = 0.3) -> threading.Thread:
    """Kill (SIGKILL) the first process that starts task ``key``, once it has run a little."""

    def kill() -> None:
        pid_file = wait_for(lambda: sorted(pid_dir.glob(f"{key}.*.pid")), timeout_s=60,
                            what=f"task {key} to start")[0]
        threading.Event().wait(after_s)
        os.kill(int(pid_file.read_text()), signal.SIGKILL)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread


def test_local_pool_runs_every_task_in_its_own_process(tmp_path: Path) -> None:
    results: list[TaskResult] = []
    starts: list[tuple[str, int]] = []
    tasks = [EchoTask(f"s{i}", sleep_s=0.2, pid_dir=str(tmp_path)) for i in range(4)]
    tasks.append(EchoTask("bad", fail="corrupt bag (test)", pid_dir=str(tmp_path)))
    run_local(echo_task, tasks, jobs=2, on_result=results.append,
              on_start=lambda t, a: starts.append((t.key, a)))
    by_key = {r.key: r for r in results}
    assert sorted(by_key) == ["bad", "s0", "s1", "s2", "s3"]
    assert all(by_key[f"s{i}"].ok for i in range(4))
    assert not by_key["bad"].ok and by_key["bad"].reason == "corrupt bag (test)"
    pids = {p.name.split(".")[1] for p in tmp_path.glob("*.pid")}
    assert len(pids) == 5 and str(os.getpid()) not in pids
    assert sorted(starts) == sorted((t.key, 1) for t in tasks)


def test_local_pool_redoes_a_session_whose_worker_is_killed(tmp_path: Path) -> None:
    results: list[TaskResult] = []
    starts: list[tuple[str, int]] = []
    tasks = [EchoTask(k, sleep_s=1.0, pid_dir=str(tmp_path)) for k in ("a", "victim", "c")]
    killer = _killer(tmp_path, "victim")
    run_local(echo_task, tasks, jobs=2, on_result=results.append,
              on_start=lambda t, a: starts.append((t.key, a)))
    killer.join(timeout=5)
    assert sorted(r.key for r in results) == ["a", "c", "victim"]
    assert all(r.ok for r in results)
    assert ("victim", 2) in starts  # started again after the kill
    assert len(list(tmp_path.glob("victim.*.pid"))) == 2


def test_local_pool_gives_up_on_a_session_that_always_kills_its_worker(tmp_path: Path) -> None:
    results: list[TaskResult] = []
    run_local(echo_task, [EchoTask("crash", crash=True), EchoTask("fine")], jobs=1,
              on_result=results.append, max_attempts=2)
    by_key = {r.key: r for r in results}
    assert by_key["fine"].ok
    assert not by_key["crash"].ok
    assert by_key["crash"].reason == "worker process exited with code 3 (attempt 2 of 2)"


@pytest.fixture(scope="module")
def dask_address(tmp_path_factory: pytest.TempPathFactory) -> object:
    with local_dask_cluster(tmp_path_factory.mktemp("dask"), n_workers=2) as address:
        yield address


@pytest.mark.slow
def test_dask_runs_the_same_tasks_on_separate_worker_processes(
    dask_address: str, tmp_path: Path
) -> None:
    from gaitlab.batch.cluster import cluster_thread_budget, connect, run_dask

    client = connect(dask_address)
    try:
        client.wait_for_workers(2, timeout=60)
        assert cluster_thread_budget(client) == max(1, (os.cpu_count() or 1) // 2)
        results: list[TaskResult] = []
        tasks = [EchoTask(f"s{i}", sleep_s=0.1, pid_dir=str(tmp_path)) for i in range(4)]
        tasks.append(EchoTask("bad", fail="corrupt bag (test)"))
        run_dask(echo_task, tasks, client=client, on_result=results.append)
    finally:
        client.close()
    by_key = {r.key: r for r in results}
    assert sorted(by_key) == ["bad", "s0", "s1", "s2", "s3"]
    assert not by_key["bad"].ok and by_key["bad"].reason == "corrupt bag (test)"
    pids = {int(p.read_text()) for p in tmp_path.glob("*.pid")}
    assert os.getpid() not in pids and len(pids) >= 1


def test_dask_redoes_a_session_whose_worker_is_killed(dask_address: str, tmp_path: Path) -> None:
    from gaitlab.batch.cluster import connect, run_dask

    client = connect(dask_address)
    try:
        results: list[TaskResult] = []
        tasks = [EchoTask(k, sleep_s=1.5, pid_dir=str(tmp_path)) for k in ("a", "victim")]
        killer = _killer(tmp_path, "victim")
        run_dask(echo_task, tasks, client=client, on_result=results.append)
        killer.join(timeout=5)
        # The killed worker's nanny restarts it; wait so later tests see two workers.
        client.wait_for_workers(2, timeout=60)
    finally:
        client.close()
    assert sorted(r.key for r in results) == ["a", "victim"]
    assert all(r.ok for r in results), [r.reason for r in results]
    assert len(list(tmp_path.glob("victim.*.pid"))) == 2


def test_connect_to_nothing_is_a_clear_error() -> None:
    from gaitlab.batch.cluster import connect
    from gaitlab.errors import InputError

    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        connect("127.0.0.1:1")
    with pytest.raises(InputError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"):
        connect("tcp://127.0.0.1:9", timeout_s=1.0)
