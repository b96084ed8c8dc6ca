"""Frame-set synchronisation: known answers on synthetic stamp streams and on a bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support.bags import STAMP0, frames, small_rig

from gaitlab.bags.read import STREAMS, SessionReader
from gaitlab.bags.sync import Synchronizer, iter_frame_sets
from gaitlab.bags.write import SessionBagWriter
from gaitlab.errors import InputError

P = 33_333_333  # ns, 30 fps
TOL = P // 2


def run(sync: Synchronizer, events: list[tuple[str, int]]) -> list[tuple[int, dict]]:
    out = []
    for stream, stamp in events:
        out.extend(sync.push(stream, stamp, (stream, stamp)))
    return out + sync.finish()


def interleave(stamps: dict[str, list[int]]) -> list[tuple[str, int]]:
    """Arrival order = stamp order across streams (what a recorder sees)."""
    ev = [(s, t) for s, ts in stamps.items() for t in ts]
    return sorted(ev, key=lambda e: e[1])


def make(**kw) -> Synchronizer:
    return Synchronizer(STREAMS, reference="posture_depth", tolerance_ns=TOL, **kw)


def test_jitter_and_offset_all_matched() -> None:
    rng = np.random.default_rng(1)
    n = 300
    base = STAMP0 + np.arange(n) * P
    stamps = {
        "posture_depth": list(base + rng.integers(-2_000_000, 2_000_000, n)),
        "posture_color": list(base + rng.integers(-2_000_000, 2_000_000, n)),
        "gait_depth": list(base + 5_000_000 + rng.integers(-2_000_000, 2_000_000, n)),
        "gait_color": list(base + 5_000_000 + rng.integers(-2_000_000, 2_000_000, n)),
    }
    sync = make()
    out = run(sync, interleave(stamps))
    assert len(out) == n
    for i, (t, items) in enumerate(out):
        assert t == stamps["posture_depth"][i]
        assert items["gait_color"][0] == stamps["gait_color"][i]
        assert list(items) == list(STREAMS)
    assert sync.stats.dropped == 0
    assert sync.stats.streams["gait_depth"].matched == n
    assert sync.stats.streams["gait_depth"].max_gap_ns < P + 4_000_001


def test_dropped_frames_are_counted() -> None:
    n = 60
    base = [STAMP0 + i * P for i in range(n)]
    drop_gait = {5, 6, 30}
    drop_posture_color = {10}
    stamps = {
        "posture_depth": base,
        "posture_color": [t for i, t in enumerate(base) if i not in drop_posture_color],
        "gait_depth": [t for i, t in enumerate(base) if i not in drop_gait],
        "gait_color": base,
    }
    sync = make()
    out = run(sync, interleave(stamps))
    times = [t for t, _ in out]
    assert times == [t for i, t in enumerate(base) if i not in drop_gait | drop_posture_color]
    st = sync.stats.streams
    assert st["posture_depth"].unmatched == 4
    # The images left without partners in the streams that were complete are dropped too.
    assert st["gait_color"].unmatched == 4
    assert st["posture_color"].unmatched == 3
    assert st["gait_depth"].unmatched == 1
    assert sync.stats.frame_sets == n - 4
    assert sync.stats.achieved_rate_hz == pytest.approx((n - 5) / ((n - 1) * P / 1e9), rel=1e-9)


def test_tolerance_is_respected() -> None:
    sync = make()
    ev = [("posture_depth", STAMP0), ("posture_color", STAMP0), ("gait_color", STAMP0)]
    ev.append(("gait_depth", STAMP0 + TOL + 1))  # just outside
    ev += [(s, STAMP0 + 10 * P) for s in STREAMS]
    out = run(sync, ev)
    assert [t for t, _ in out] == [STAMP0 + 10 * P]
    assert sync.stats.streams["posture_depth"].unmatched == 1


def test_nearest_partner_wins() -> None:
    sync = Synchronizer(["a", "b"], reference="a", tolerance_ns=TOL)
    ev = [("a", STAMP0), ("b", STAMP0 - 10_000_000), ("b", STAMP0 + 3_000_000)]
    ev += [("a", STAMP0 + P), ("b", STAMP0 + P + 1_000_000)]
    out = run(sync, sorted(ev, key=lambda e: e[1]))
    assert [(t, items["b"][0]) for t, items in out] == [
        (STAMP0, STAMP0 + 3_000_000),
        (STAMP0 + P, STAMP0 + P + 1_000_000),
    ]
    assert sync.stats.streams["b"].unmatched == 1


def test_duplicates_and_out_of_order() -> None:
    n = 40
    base = [STAMP0 + i * P for i in range(n)]
    ev = interleave({s: base for s in STREAMS})
    # Duplicate three gait_color messages, and swap posture_depth 10 ↔ 12 in arrival order.
    dups = [e for e in ev if e[0] == "gait_color"][5:8]
    for d in dups:
        ev.insert(ev.index(d) + 1, d)
    i10, i12 = ev.index(("posture_depth", base[10])), ev.index(("posture_depth", base[12]))
    ev[i10], ev[i12] = ev[i12], ev[i10]
    # One message arrives far too late for the reorder buffer (20 frames).
    late = ("gait_depth", base[3])
    ev.remove(late)
    ev.insert(ev.index(("posture_depth", base[23])), late)
    sync = make(reorder_depth=4)
    out = run(sync, ev)
    st = sync.stats.streams
    assert st["gait_color"].duplicates == 3
    assert st["posture_depth"].reordered == 2  # 11 and 10 arrive after 12
    assert st["gait_depth"].late == 1
    assert [t for t, _ in out] == [t for i, t in enumerate(base) if i != 3]
    assert st["posture_depth"].unmatched == 1


def test_clock_jump_back() -> None:
    first = [STAMP0 + i * P for i in range(30)]
    second = [STAMP0 - 3_600 * 10**9 + i * P for i in range(30)]  # the clock is set back 1 h
    ev = interleave({s: first for s in STREAMS}) + interleave({s: second for s in STREAMS})
    sync = make()
    out = run(sync, ev)
    assert [t for t, _ in out] == first + second
    assert sync.stats.clock_jumps == 1
    assert sync.stats.dropped == 0


def test_forward_gap_is_counted_not_a_problem() -> None:
    stamps = [STAMP0 + i * P for i in range(10)] + [STAMP0 + 5 * 10**9 + i * P for i in range(10)]
    sync = make()
    out = run(sync, interleave({s: stamps for s in STREAMS}))
    assert len(out) == 20
    assert sync.stats.streams["posture_depth"].gaps == 1
    assert sync.stats.streams["posture_depth"].max_gap_ns == 5 * 10**9 - 9 * P


def test_memory_is_bounded_when_a_stream_dies() -> None:
    sync = make(max_pending=16, reorder_depth=4)
    n = 2000
    for i in range(n):
        t = STAMP0 + i * P
        for s in STREAMS:
            if s == "gait_depth" and i > 100:
                continue  # the gait camera's depth stops after 100 frames
            sync.push(s, t, None)
        assert all(len(st.queue) <= 33 and len(st.heap) <= 4 for st in sync._s.values())
    sync.finish()
    assert sync.stats.frame_sets == 101
    assert sync.stats.streams["posture_depth"].unmatched == n - 101


def test_bad_parameters() -> None:
    with pytest.raises(InputError, match="reference stream"):
        Synchronizer(["a"], reference="b", tolerance_ns=1)
    with pytest.raises(InputError, match="tolerance must be positive"):
        Synchronizer(["a"], reference="a", tolerance_ns=0)
    with pytest.raises(InputError, match="unknown stream"):
        Synchronizer(["a"], reference="a", tolerance_ns=1).push("z", 1, None)


def test_out_of_order_frames_in_a_bag(tmp_path: Path) -> None:
    """Record times later than the stamps and shuffled: the frame sets come back in order."""
    rig = small_rig()
    path = tmp_path / "ooo.bag"
    n = 12
    rng = np.random.default_rng(3)
    with SessionBagWriter(path, rig=rig) as bag:
        for i in range(n):
            f = frames(i)
            for cam in ("posture", "gait"):
                for kind in ("color", "depth"):
                    stamp = STAMP0 + i * P
                    # Latency up to 2.5 frames: arrivals out of stamp order across frames.
                    record = stamp + int(rng.integers(0, 5 * P // 2))
                    bag.write_image(
                        f"{cam}_camera", kind, stamp, f[f"{cam}_{kind}"], record_ns=record
                    )
        # A duplicate of frame 4's gait depth, recorded late.
        bag.write_image(
            "gait_camera",
            "depth",
            STAMP0 + 4 * P,
            frames(4)["gait_depth"],
            record_ns=STAMP0 + 6 * P,
        )
    with SessionReader(path) as reader:
        arrivals = [(s, t) for s, t, _ in reader.messages(["posture_depth"])]
        assert [t for _, t in arrivals] != sorted(t for _, t in arrivals)
        stream = iter_frame_sets(reader)
        got = list(stream)
    assert [fs.time_ns for fs in got] == [STAMP0 + i * P for i in range(n)]
    for i, fs in enumerate(got):
        np.testing.assert_array_equal(fs.gait_depth, frames(i)["gait_depth"])
        np.testing.assert_array_equal(fs.posture_color, frames(i)["posture_color"])
    st = stream.stats.streams
    assert st["gait_depth"].duplicates == 1
    assert sum(s.reordered for s in st.values()) > 0
    assert stream.stats.dropped == 1
    assert stream.stats.to_dict()["frame_sets"] == n


def test_tolerance_option_on_a_bag(tmp_path: Path) -> None:
    """Gait stamps 20 ms after posture: nearest is the previous gait frame, 13.3 ms before."""
    rig = small_rig()
    path = tmp_path / "offset.bag"
    with SessionBagWriter(path, rig=rig) as bag:
        for i in range(6):
            f = frames(i)
            for cam, offset in (("posture", 0), ("gait", 20_000_000)):
                for kind in ("color", "depth"):
                    stamp = STAMP0 + i * P + offset
                    bag.write_image(f"{cam}_camera", kind, stamp, f[f"{cam}_{kind}"])
    with SessionReader(path) as reader:
        default = iter_frame_sets(reader)
        got = list(default)
        assert default.stats.tolerance_ns == P // 2
        assert [fs.time_ns for fs in got] == [STAMP0 + i * P for i in range(1, 6)]
        assert got[0].stamps["gait_depth"] == STAMP0 + 20_000_000
        np.testing.assert_array_equal(got[0].gait_depth, frames(0)["gait_depth"])
        narrow = iter_frame_sets(reader, tolerance_s=0.010, decode=False)
        assert list(narrow) == []
        assert narrow.stats.streams["posture_depth"].unmatched == 6
        with pytest.raises(InputError, match="sync tolerance must be positive"):
            iter_frame_sets(reader, tolerance_s=0)


def test_clock_jump_in_a_bag(tmp_path: Path) -> None:
    """The cameras' clock is set back by an hour mid-session; record times run on."""
    rig = small_rig()
    path = tmp_path / "jump.bag"
    stamps = [STAMP0 + i * P for i in range(5)] + [STAMP0 - 3600 * 10**9 + i * P for i in range(5)]
    with SessionBagWriter(path, rig=rig) as bag:
        for i, stamp in enumerate(stamps):
            f = frames(i)
            for cam in ("posture", "gait"):
                for kind in ("color", "depth"):
                    key = f"{cam}_{kind}"
                    bag.write_image(f"{cam}_camera", kind, stamp, f[key], record_ns=STAMP0 + i * P)
    with SessionReader(path) as reader:
        stream = iter_frame_sets(reader)
        got = list(stream)
    assert [fs.time_ns for fs in got] == stamps
    assert stream.stats.clock_jumps == 1 and stream.stats.dropped == 0
    np.testing.assert_array_equal(got[7].gait_color, frames(7)["gait_color"])
