"""run.json read back: typed fields, None where absent or malformed, one error for a bad file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gaitlab import layout
from gaitlab.errors import InputError, ReportError
from gaitlab.run_record import RunRecord


def test_fields_are_typed_and_none_where_absent_or_malformed() -> None:
    run = RunRecord.of({
        "gaitlab_version": "0.1.0", "mean_conf": 0.42, "min_cycle_conf": "high",
        "models": [{"name": "a", "sha256": "bb"}, "aa", 3, {"name": "b"}],
        "session": {"patient_id": 17, "session_date": "", "duration_s": float("inf")},
        "warnings": ["one", None, 2], "time_origin_ns": 1.7e18, "config": [1, 2],
        "metrics_error": "", "event_method": "zeni",
    })
    assert run.gaitlab_version == "0.1.0" and run.mean_conf == 0.42
    assert run.min_cycle_conf is None  # a text where a number belongs
    assert run.model_sha256s == ["aa", "bb"]  # older records list the hashes alone
    assert [m["name"] for m in run.models] == ["a", "b"]
    assert run.session.patient_id == "17" and run.session.session_date is None
    assert run.session.duration_s is None
    assert run.warnings == ["one", "2"] and run.metrics_error is None
    assert run.time_origin_ns == 1_700_000_000_000_000_000 and run.config == {}
    assert run == {**run.raw} and run.get("event_method") == "zeni"  # a mapping
    assert RunRecord.of({"time_origin_ns": True}).time_origin_ns is None
    assert not RunRecord() and RunRecord().session.path is None


def test_reading_a_folder(tmp_path: Path) -> None:
    assert not RunRecord.read(tmp_path)  # a folder without one: an empty record
    assert RunRecord.try_read(tmp_path) is None
    with pytest.raises(InputError, match=r"has no run\.json"):
        RunRecord.read(tmp_path, required=True)
    (tmp_path / layout.RUN).write_text("{oops", encoding="utf-8")
    with pytest.raises(ReportError, match=r"run\.json: not valid JSON"):
        RunRecord.read(tmp_path, error=ReportError)
    assert RunRecord.try_read(tmp_path) is None
    (tmp_path / layout.RUN).write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(InputError, match="must hold a JSON object"):
        RunRecord.read(tmp_path)
    (tmp_path / layout.RUN).write_text(json.dumps({"input_sha256": "ab"}), encoding="utf-8")
    record = RunRecord.read(tmp_path)
    assert record.input_sha256 == "ab" and record.path == tmp_path / layout.RUN
