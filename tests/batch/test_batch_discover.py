from __future__ import annotations

import json
from pathlib import Path

import pytest

from gaitlab.batch.discover import discover, safe_name, scan_folder
from gaitlab.batch.manifest import read_manifest
from gaitlab.errors import InputError


def _touch(path: Path, text: str = "x") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _sidecar(path: Path, **values: object) -> None:
    path.write_text(json.dumps(values))


def test_scan_finds_ros1_ros2_and_smartwalker_sessions(tmp_path: Path) -> None:
    _touch(tmp_path / "p1" / "week1.bag")
    _sidecar(tmp_path / "p1" / "week1.bag.json", patient_id="P1", session_date="2026-03-02")
    ros2 = tmp_path / "p2" / "visit"
    _touch(ros2 / "metadata.yaml")
    _touch(ros2 / "visit_0.mcap")
    _sidecar(tmp_path / "p2" / "visit.json", patient_id="P2", session_date="2026-03-05T10:00")
    swd = tmp_path / "raw_data" / "participant03" / "participant03_straight_0.5" / (
        "participant03_straight_0.5_corner1"
    )
    for cam in ("posture_depth_registered", "gait_depth_registered"):
        _touch(swd / cam / f"{cam[:4]}_depth_0_1_2.png")
    _touch(swd / "sync_1650000000_123.stamp")
    # Not sessions: hidden, unfinished atomic writes, ground truth, other files.
    _touch(tmp_path / "p1" / ".week2.bag.partial-abc.bag")
    _touch(tmp_path / "p1" / "week1.truth" / "inner.bag")
    _touch(tmp_path / ".cache" / "x.bag")
    _touch(tmp_path / "p1" / "notes.txt")

    specs = scan_folder(tmp_path)
    by_name = {s.name: s for s in specs}
    assert sorted(by_name) == [
        "p1/week1",
        "p2/visit",
        "raw_data/participant03/participant03_straight_0.5/participant03_straight_0.5_corner1",
    ]
    assert all(s.problem is None for s in specs)
    ros1 = by_name["p1/week1"]
    assert ros1.kind == "ros1"
    assert (ros1.metadata.patient_id, ros1.metadata.session_date) == ("P1", "2026-03-02")
    assert ros1.metadata.sources["patient_id"] == "sidecar week1.bag.json"
    visit = by_name["p2/visit"]
    assert visit.kind == "ros2"
    assert visit.metadata.session_date == "2026-03-05"  # date part of an ISO date-time
    trial = next(s for s in specs if s.kind == "smartwalker")
    assert trial.metadata.patient_id == "participant03"
    assert trial.metadata.protocol == "straight_0.5/corner1"
    assert trial.metadata.session_date == "2022-04-15"  # UTC date of 1650000000
    assert "Smart Walker Database" in trial.metadata.sources["session_date"]


def test_missing_metadata_is_reported_not_guessed(tmp_path: Path) -> None:
    _touch(tmp_path / "2026-01-01" / "patientX.bag")  # names that look like metadata
    (spec,) = scan_folder(tmp_path)
    assert spec.problem is None
    assert spec.metadata.patient_id is None and spec.metadata.session_date is None
    assert spec.metadata.missing == ("patient_id", "session_date")


def test_sidecar_named_by_stem_inside_folder_and_ambiguous(tmp_path: Path) -> None:
    _touch(tmp_path / "a.bag")
    _sidecar(tmp_path / "a.json", patient_id=17, notes="first\nvisit", extra_field=[1, 2])
    _touch(tmp_path / "b.bag")
    _sidecar(tmp_path / "b.json", patient_id="B")
    _sidecar(tmp_path / "b.bag.json", patient_id="B")
    ros2 = tmp_path / "c"
    _touch(ros2 / "metadata.yaml")
    _sidecar(ros2 / "session.json", patient_id="C", protocol="6MWT")
    specs = {s.name: s for s in scan_folder(tmp_path)}
    assert specs["a"].metadata.patient_id == "17"
    assert specs["a"].metadata.notes == "first\nvisit"
    assert specs["a"].metadata.extra == {"extra_field": [1, 2]}
    assert specs["b"].problem is not None and "2 sidecars" in specs["b"].problem
    assert specs["c"].metadata.protocol == "6MWT"


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"session_date": "13/02/2026"}, "not an ISO date"),
        ({"patient_id": "P\x00"}, "control characters"),
        ({"patient_id": ["list"]}, "must be a string"),
        ({"patient_id": "x" * 200}, "at most 128"),
    ],
)
def test_malformed_sidecar_values_make_that_session_fail(
    tmp_path: Path, values: dict[str, object], message: str
) -> None:
    _touch(tmp_path / "s.bag")
    _sidecar(tmp_path / "s.bag.json", **values)
    (spec,) = scan_folder(tmp_path)
    assert spec.problem is not None and message in spec.problem
    assert "s.bag.json" in spec.problem


def test_sidecar_that_is_not_json(tmp_path: Path) -> None:
    _touch(tmp_path / "s.bag")
    _touch(tmp_path / "s.bag.json", "{not json")
    (spec,) = scan_folder(tmp_path)
    assert spec.problem is not None and "not readable JSON" in spec.problem


def test_manifest_rows_paths_and_problems(tmp_path: Path) -> None:
    _touch(tmp_path / "data" / "a.bag")
    _touch(tmp_path / "data" / "b.bag")
    _sidecar(tmp_path / "data" / "b.bag.json", patient_id="SOMEONE-ELSE")
    absolute = _touch(tmp_path / "elsewhere" / "c.bag")
    manifest = tmp_path / "lists" / "manifest.csv"
    manifest.parent.mkdir()
    manifest.write_text(
        "session,patient_id,session_date,protocol,notes,therapist\n"
        "../data/a.bag,P1,2026-02-01,10MWT,\"note, with comma\",Ana\n"
        "\n"
        "../data/missing.bag,P1,2026-02-08,,,\n"
        "../data/b.bag,P2,2026-02-08,,,\n"
        f"{absolute},P3,not-a-date,,,\n"
        "../data/a.bag,P1,2026-02-01,10MWT,,\n",
        encoding="utf-8",
    )
    specs = read_manifest(manifest)
    assert [s.origin for s in specs] == [
        "manifest.csv row 2",
        "manifest.csv row 4",
        "manifest.csv row 5",
        "manifest.csv row 6",
        "manifest.csv row 7",
    ]
    a, missing, b, c, again = specs
    assert a.problem is None and a.kind == "ros1"
    assert a.metadata.patient_id == "P1" and a.metadata.protocol == "10MWT"
    assert a.metadata.notes == "note, with comma"
    assert a.metadata.extra == {"therapist": "Ana"}
    assert a.metadata.sources["patient_id"] == "manifest.csv row 2"
    assert missing.problem is not None and "row 4" in missing.problem
    assert "does not exist" in missing.problem
    assert b.problem is not None and "SOMEONE-ELSE" in b.problem and "P2" in b.problem
    assert c.problem is not None and "not-a-date" in c.problem
    assert again.problem is None and again.path == a.path
    assert discover(manifest)[0].path == a.path


def test_manifest_without_session_column_is_an_error(tmp_path: Path) -> None:
    manifest = tmp_path / "m.csv"
    manifest.write_text("file,patient_id\nx.bag,P\n")
    with pytest.raises(InputError, match=r"m\.csv has no 'session' column \(found: file"):
        read_manifest(manifest)
    empty = tmp_path / "e.csv"
    empty.write_text("")
    with pytest.raises(InputError, match="empty"):
        read_manifest(empty)


def test_manifest_row_with_wrong_field_count(tmp_path: Path) -> None:
    manifest = tmp_path / "m.csv"
    manifest.write_text("session,patient_id\nx.bag,P,extra\n")
    (spec,) = read_manifest(manifest)
    assert spec.problem == "m.csv row 2: 3 fields, the header has 2"


def test_discover_rejects_what_is_no_input(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        discover(tmp_path / "nope")
    other = _touch(tmp_path / "x.txt")
    with pytest.raises(InputError, match="neither a folder"):
        discover(other)
    single = _touch(tmp_path / "one.bag")
    (spec,) = discover(single)
    assert spec.name == "one" and spec.kind == "ros1"


@pytest.mark.parametrize(
    "text", ["../../etc/passwd", "..", ".hidden", "a/b", "a\\b", "Müller", "", "ok-ID_1.2"]
)
def test_safe_name_never_leaves_its_folder(text: str, tmp_path: Path) -> None:
    name = safe_name(text)
    assert name and "/" not in name and "\\" not in name and ".." not in name
    assert not name.startswith((".", "-", "_"))
    assert (tmp_path / name).resolve().parent == tmp_path.resolve()


def test_safe_name_keeps_safe_names_and_separates_distinct_ones() -> None:
    assert safe_name("ok-ID_1.2") == "ok-ID_1.2"
    assert safe_name("a/b") != safe_name("a_b")
    assert safe_name("../x") != safe_name("x")
    assert safe_name("../x").startswith("x-")


@pytest.mark.parametrize(
    ("text", "record"),
    [
        ("straight_0.5", {"name": "straight_0.5", "path": "straight", "speed_m_s": 0.5}),
        ("left 0.3 m/s", {"name": "left 0.3 m/s", "path": "left", "speed_m_s": 0.3}),
        ("right_0.7/corner2", {"name": "right_0.7/corner2", "path": "right", "speed_m_s": 0.7}),
        ("6MWT", {"name": "6MWT"}),
        ("straightforward", {"name": "straightforward"}),
    ],
)
def test_protocol_record_for_the_report(text: str, record: dict[str, object]) -> None:
    from gaitlab.batch.discover import protocol_record, protocol_text

    assert protocol_record(text) == record
    assert protocol_text(protocol_record(text)) == text
    assert protocol_record(None) is None
