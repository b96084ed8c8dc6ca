"""Recordings cut short: ROS1 without index, mcap without summary, sqlite3 with torn pages.

Each simulated bag is cut at 10, 50, 90 and 99 % of its bytes (of its storage file for ROS2).
A frame set "lies before the cut" when its four images were completely written before it: the
last 64 bytes of an image's message (noisy colour or depth pixels, unique to the message) are
in the cut file. The bag read as recovered must give at least 95 % of those frame sets, with
the very same images (so the same trajectories: every stage after decoding is deterministic),
and analyze must say in run.json how much was recovered and where the recording ends.
"""

from __future__ import annotations

import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gaitlab.bags.read import SessionReader
from gaitlab.bags.sync import iter_frame_sets

CUTS = (0.10, 0.50, 0.90, 0.99)
FORMATS = ("ros1", "mcap", "sqlite3")


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """A 1.5 s session at 160×120 in each format."""
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    root = tmp_path_factory.mktemp("cut_bags")
    out = {}
    for fmt in FORMATS:
        path = root / (f"{fmt}.bag" if fmt == "ros1" else fmt)
        simulate_session(path, Scenario(duration_s=1.5, seed=5), fmt=fmt, render_size=(160, 120),
                         progress=False, workers=1)
        out[fmt] = path
    return out


def _storage_file(bag: Path) -> Path:
    return bag if bag.is_file() else next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))


def _cut(bag: Path, fraction: float, dst: Path) -> Path:
    """A copy of the bag whose (storage) file ends at ``fraction`` of its bytes."""
    if bag.is_dir():
        shutil.copytree(bag, dst)
    else:
        shutil.copy(bag, dst)
    data = _storage_file(dst)
    size = data.stat().st_size
    with data.open("r+b") as fh:
        fh.truncate(int(size * fraction))
    return dst


def _frame_sets(bag: Path) -> dict[int, tuple[tuple[np.ndarray, ...], dict[str, int]]]:
    """Per frame set stamp: its four images and the stamp of each stream."""
    with SessionReader(bag) as reader:
        return {
            fs.time_ns: ((fs.posture_color, fs.posture_depth, fs.gait_color, fs.gait_depth),
                         dict(fs.stamps))
            for fs in iter_frame_sets(reader)
        }


def _written_before_cut(bag: Path, cut_file: Path, full: dict, fmt: str) -> set[int]:
    """Stamps of the full bag's frame sets whose four images were written before the cut.

    ROS1 and mcap store a message's bytes in one piece: an image was written when all of it is
    in the cut file. sqlite3 spreads an image over overflow pages, allocated in the order the
    rows were inserted: a frame set was written when the posture colour image that follows it
    was (the tail of a colour image, its noisy last pixels, is unique to it).
    """
    from rosbags.highlevel import AnyReader

    from gaitlab.bags.read import stream_name

    kept = cut_file.read_bytes()
    written: set[tuple[str, int]] = set()
    with AnyReader([bag]) as reader:
        images = [c for c in reader.connections if c.msgtype.endswith("/Image")]
        for conn, _, raw in reader.messages(connections=images):
            kind = "depth" if "depth" in conn.topic else "color"
            if fmt == "sqlite3":
                if kind == "depth" or bytes(raw[-256:]) not in kept:
                    continue
            elif bytes(raw) not in kept:
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)
            written.add((stream_name(conn.topic.split("/")[1], kind), stamp))
    times = sorted(full)
    if fmt == "sqlite3":
        return {t for t, nxt in itertools.pairwise(times)
                if ("posture_color", full[nxt][1]["posture_color"]) in written}
    return {t for t in times if all(key in written for key in full[t][1].items())}


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_cut_bag_gives_the_frame_sets_written_before_the_cut(bags, fmt, tmp_path):
    full = _frame_sets(bags[fmt])
    for fraction in CUTS:
        name = f"{fmt}_{round(fraction * 100)}" + (".bag" if fmt == "ros1" else "")
        cut = _cut(bags[fmt], fraction, tmp_path / name)
        before = _written_before_cut(bags[fmt], _storage_file(cut), full, fmt)
        with SessionReader(cut) as reader:
            assert reader.recovery is not None and reader.recovery["messages_recovered"] > 0
            assert any(w.startswith("recording cut short") for w in reader.warnings)
            got = {fs.time_ns: (fs.posture_color, fs.posture_depth, fs.gait_color, fs.gait_depth)
                   for fs in iter_frame_sets(reader)}
        assert before, (fmt, fraction)
        share = len(before & set(got)) / len(before)
        assert share >= 0.95, (fmt, fraction, len(before), len(got))
        for t, images in got.items():  # the same images, hence the same trajectories
            assert t in full, (fmt, fraction, t)
            for a, b in zip(images, full[t][0], strict=True):
                np.testing.assert_array_equal(a, b)


def test_analyze_of_a_cut_bag_records_what_was_recovered(short_session, tiny_models, tmp_path):
    import pandas as pd

    from gaitlab.analyze import AnalyzeConfig, analyze_session

    config = AnalyzeConfig(model_dir=str(tiny_models), conf_threshold=0.0, report_formats=(),
                           rig_check=False)
    whole = analyze_session(short_session, tmp_path / "whole", config=config, progress=False)
    cut = _cut(short_session, 0.5, tmp_path / "half.bag")
    part = analyze_session(cut, tmp_path / "half", config=config, progress=False)
    rec = part.run["recording"]
    assert whole.run["recording"] == {"complete": True}
    assert rec["complete"] is False and rec["format"] == "ros1"
    assert 0 < rec["bytes_read"] <= rec["file_bytes"]
    assert 0.6 < rec["ends_at_s"] < 0.9  # half of a 1.5 s walk
    assert any(w.startswith("recording cut short") for w in part.run["warnings"])
    raw_whole = pd.read_csv(tmp_path / "whole" / "trajectories_raw.csv")
    raw_part = pd.read_csv(tmp_path / "half" / "trajectories_raw.csv")
    assert part.run["time_origin_ns"] == whole.run["time_origin_ns"]
    n = len(raw_part)
    assert n >= 0.95 * (raw_whole["time_s"] <= rec["ends_at_s"]).sum() - 1
    pd.testing.assert_frame_equal(raw_part, raw_whole.iloc[:n])
    saved = json.loads((tmp_path / "half" / "run.json").read_text())
    assert saved["recording"]["messages_recovered"] == rec["messages_recovered"]


def test_a_file_that_is_no_bag_is_still_refused_in_one_line(tmp_path):
    from gaitlab.errors import BagError

    fake = tmp_path / "junk.bag"
    fake.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 10)
    with pytest.raises(BagError) as err:
        SessionReader(fake).open()
    assert "\n" not in str(err.value) and "junk.bag" in str(err.value)


def test_inspect_says_where_a_cut_recording_ends_and_a_folder_without_metadata_is_read(
    bags, tmp_path, capsys
):
    from gaitlab.cli import main

    cut = _cut(bags["ros1"], 0.5, tmp_path / "half.bag")
    assert main(["inspect", str(cut), "--no-scan"]) == 0
    out = capsys.readouterr().out
    assert "recording: cut short:" in out and "floor:" in out
    # a recorder killed before it wrote metadata.yaml: the mcap file itself is complete
    folder = tmp_path / "no_metadata"
    shutil.copytree(bags["mcap"], folder)
    (folder / "metadata.yaml").unlink()
    with SessionReader(folder) as reader:
        assert reader.recovery is not None and reader.recovery["file_complete"]
        assert reader.warnings[-1].startswith("recording read front to back")
        n = sum(1 for _ in iter_frame_sets(reader))
    assert n == len(_frame_sets(bags["mcap"]))


def test_a_bag_cut_before_its_camera_info_says_so_in_one_line(bags, tmp_path):
    from gaitlab.errors import CalibrationError

    cut = _cut(bags["ros1"], 0.005, tmp_path / "early.bag")  # a few messages, no camera_info yet
    with pytest.raises(CalibrationError) as err:
        SessionReader(cut).open()
    text = str(err.value)
    assert "\n" not in text and "early.bag" in text
    assert "camera_info has no message before the recording was cut" in text


def _lz4_copy(src: Path, dst: Path) -> int:
    """An lz4-compressed ROS1 copy of a bag in 200 kB chunks; its number of messages."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer

    with AnyReader([src]) as reader:
        writer = Writer(dst)
        writer.set_compression(Writer.CompressionFormat.LZ4)
        writer.chunk_threshold = 200_000
        writer.open()
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             md5sum=c.digest) for c in reader.connections}
        total = 0
        for conn, stamp, raw in reader.messages():
            writer.write(conns[conn.id], stamp, raw)
            total += 1
        writer.close()
    return total


def _overwrite(data: bytearray, at: int, n: int = 2000) -> bytes:
    """``data`` with ``n`` bytes from ``at`` on garbled (a chunk overwritten on disk)."""
    data[at : at + n] = bytes(b ^ 0x5A for b in data[at : at + n])
    return bytes(data)


def test_a_cut_lz4_bag_with_a_damaged_chunk_is_read_up_to_that_chunk(bags, tmp_path):
    total = _lz4_copy(bags["ros1"], tmp_path / "lz4.bag")
    data = bytearray((tmp_path / "lz4.bag").read_bytes())
    data = data[: int(len(data) * 0.6)]  # cut: no index
    middle = int(len(data) * 0.5)
    damaged = tmp_path / "damaged.bag"
    damaged.write_bytes(_overwrite(data, middle))
    with SessionReader(damaged) as reader:
        assert reader.recovery is not None and not reader.recovery["file_complete"]
        assert 0 < reader.recovery["messages_recovered"] < total
        assert reader.recovery["bytes_read"] <= middle  # nothing read from the damaged chunk on
        assert sum(1 for _ in iter_frame_sets(reader)) > 0


def test_an_indexed_lz4_bag_with_a_damaged_chunk_is_one_line(bags, tmp_path):
    from gaitlab.errors import BagError

    _lz4_copy(bags["ros1"], tmp_path / "lz4.bag")
    data = bytearray((tmp_path / "lz4.bag").read_bytes())
    damaged = tmp_path / "damaged.bag"
    damaged.write_bytes(_overwrite(data, len(data) // 2))  # the index intact
    with pytest.raises(BagError, match="LZ4F_decompress failed") as err:
        with SessionReader(damaged) as reader:
            for _ in iter_frame_sets(reader):
                pass
    assert "\n" not in str(err.value) and "damaged.bag" in str(err.value)


def test_an_mcap_cut_just_after_its_magic_is_one_line(bags, tmp_path):
    from gaitlab.errors import BagError

    cut = tmp_path / "magic_only"
    shutil.copytree(bags["mcap"], cut)
    data = _storage_file(cut)
    data.write_bytes(data.read_bytes()[:8])
    with pytest.raises(BagError, match="cannot open ROS2 bag") as err:
        SessionReader(cut).open()
    assert "\n" not in str(err.value) and "magic_only" in str(err.value)
