"""A manifest's walker speed reaches the session's run.json and the report's protocol line."""

from __future__ import annotations

from pathlib import Path

import pytest
from support.batch import FakeConfig, fake_analyze, write_fake_bag

from gaitlab.batch.manifest import read_manifest
from gaitlab.batch.run import run_batch
from gaitlab.report.render import build_context
from gaitlab.report.session import load_session

HEADER = "session,patient_id,session_date,protocol,notes,walker_speed_m_s\n"


def _manifest(tmp_path: Path, rows: str) -> Path:
    for name in ("a", "b", "c"):
        write_fake_bag(tmp_path / "bags" / f"{name}.bag", cadence=100)
    path = tmp_path / "manifest.csv"
    path.write_text(HEADER + rows, encoding="utf-8")
    return path


def test_manifest_walker_speed_column(tmp_path: Path) -> None:
    manifest = _manifest(
        tmp_path,
        "bags/a.bag,P1,2026-03-01,6MWT,,0.4\n"
        "bags/b.bag,P1,2026-03-08,straight_0.5,,0.3 m/s\n"
        "bags/c.bag,P1,2026-03-15,6MWT,,fast\n",
    )
    a, b, c = read_manifest(manifest)
    assert a.problem is None and a.metadata.to_dict()["protocol"] == {
        "name": "6MWT", "speed_m_s": 0.4,
    }
    # the column wins over the speed in the protocol's name
    assert b.metadata.to_dict()["protocol"] == {
        "name": "straight_0.5", "path": "straight", "speed_m_s": 0.3,
    }
    assert c.problem is not None and "row 4" in c.problem and "walker_speed_m_s" in c.problem


@pytest.mark.parametrize("cell", ["0", "-0.2", "5", "nan", "0.5 km/h"])
def test_implausible_walker_speed_is_a_row_problem(tmp_path: Path, cell: str) -> None:
    (spec,) = read_manifest(_manifest(tmp_path, f"bags/a.bag,P1,2026-03-01,6MWT,,{cell}\n"))
    assert spec.problem is not None and "m/s" in spec.problem


def test_walker_speed_from_manifest_in_the_report(tmp_path: Path) -> None:
    manifest = _manifest(tmp_path, "bags/a.bag,P1,2026-03-01,6MWT,,0.4\n")
    result = run_batch(manifest, tmp_path / "out", config=FakeConfig(),
                       task_fn=fake_analyze, progress=False)  # type: ignore[arg-type]
    (outcome,) = result.outcomes
    assert outcome.analysed and outcome.key is not None, outcome.reason
    ctx = build_context(load_session(tmp_path / "out" / "sessions" / outcome.key))
    assert ctx["header"]["protocol_speed"] == "0.40 m/s"
