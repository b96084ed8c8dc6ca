"""Atomic outputs: nothing half-written, and finished outputs carry the umask's permissions."""

from __future__ import annotations

import contextlib
import json
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from gaitlab.io.atomic import atomic_path, current_umask, write_text_atomic


@contextlib.contextmanager
def _umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_finished_outputs_follow_the_umask(tmp_path: Path, mask: int) -> None:
    with _umask(mask):
        assert current_umask() == mask
        write_text_atomic(tmp_path / "summary.json", "{}")
        with atomic_path(tmp_path / "session", directory=True) as tmp:
            (tmp / "cycles.csv").write_text("a\n")
    assert _mode(tmp_path / "summary.json") == 0o666 & ~mask
    assert _mode(tmp_path / "session") == 0o777 & ~mask
    assert _mode(tmp_path / "session" / "cycles.csv") == 0o666 & ~mask


def test_a_failed_write_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "index.html"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html"]


def test_analyze_outputs_are_readable_as_the_umask_allows(
    short_session: Path, tiny_models: Path, tmp_path: Path
) -> None:
    from gaitlab.analyze import AnalyzeConfig, analyze_session

    out = tmp_path / "s.gaitlab"
    with _umask(0o022):
        config = AnalyzeConfig(model_dir=str(tiny_models), report_formats=())
        analyze_session(short_session, out, config=config, progress=False)
    assert _mode(out) == 0o755
    for name in ("run.json", "trajectories.csv", "summary.json"):
        if (out / name).exists():
            assert _mode(out / name) == 0o644, name
    assert json.loads((out / "run.json").read_text())["frame_sets"]["analysed"] > 0


def test_an_output_claim_is_reentrant_by_any_path_and_leaves_no_file(tmp_path: Path) -> None:
    from gaitlab.io.atomic import claim_path, output_claim

    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    out = tmp_path / "real" / "visit.gaitlab"
    with output_claim(out, wait=False) as held:
        assert held and claim_path(out).is_file()
        with output_claim(tmp_path / "link" / "visit.gaitlab", wait=False) as again:
            assert again  # the same folder through a link: the same claim
    assert not claim_path(out).exists()


def test_an_output_claim_never_removes_a_file_it_did_not_create(tmp_path: Path) -> None:
    from gaitlab.io.atomic import claim_path, output_claim

    out = tmp_path / "visit.gaitlab"
    for text in ("the user's own notes\n", ""):
        claim_path(out).write_text(text)
        with output_claim(out, wait=False) as held:
            assert held
        assert claim_path(out).read_text() == text
