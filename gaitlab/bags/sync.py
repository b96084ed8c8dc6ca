"""Synchronising the four image streams of a session into frame sets, streaming.

A *frame set* is the four images of one instant — posture colour, posture depth, gait colour,
gait depth — matched by header stamp. The posture camera's depth stream is the reference (its
stamp is the frame set's time; the gait camera's depth when only the gait camera is read): each
reference image takes, in every other stream, the image nearest in stamp within a tolerance
(default half the nominal frame period). An image is used at most once; images with no partner
are dropped and counted.

Messages arrive in bag (record) order, which is not always stamp order. Each stream passes
through a small reorder buffer (``reorder_depth`` messages): a message that arrives out of order
but within the buffer is put back in place (counted as *reordered*); one that arrives later than
that is dropped (*late*); a repeated stamp is dropped (*duplicate*). A stamp that goes back by more
than ``clock_jump_s`` is a clock jump: what is pending is matched and emitted, and matching starts
afresh on the new time base. Forward gaps longer than ``clock_jump_s`` are counted too (they are
pauses or forward jumps; matching needs nothing special for them).

Memory is bounded: at most ``reorder_depth`` messages per stream wait for reordering and at most
``max_pending`` reference images (twice that per other stream) wait for a partner; nothing else
is held.
"""

from __future__ import annotations

import heapq
import itertools
import logging
from collections import deque
from collections.abc import Generator, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from gaitlab.bags import images
from gaitlab.bags.read import STREAMS
from gaitlab.errors import BagError, InputError

if TYPE_CHECKING:
    from gaitlab.bags.read import SessionReader

__all__ = [
    "FrameSet",
    "FrameSetStream",
    "StreamStats",
    "SyncStats",
    "Synchronizer",
    "iter_frame_sets",
]

log = logging.getLogger(__name__)

DEFAULT_PERIOD_NS = 33_333_333
"""Frame period assumed when a bag does not tell (30 fps, the Astra's)."""


@dataclass(frozen=True)
class FrameSet:
    """The four images of one instant.

    Attributes
    ----------
    index : int
        Running number of the frame set in the session (0, 1, …).
    time_ns : int
        The reference stamp (posture depth; gait depth when only the gait camera is read), ns.
    posture_color, gait_color : ndarray of uint8, shape (H, W, 3) RGB or (H, W) gray, or None
        Gray for mono8 cameras or when asked for (``gray=True``); ``None`` where the stream is
        not read (depth only, one camera). A JPEG read with ``jpeg_half=True`` is gray at half
        the depth image's width and height.
    posture_depth, gait_depth : ndarray of uint16, shape (H, W), mm, or None
        0 = no reading. ``None`` where the camera is missing.
    stamps : dict of str to int
        Header stamp of each image used, by stream key (``posture_color`` …), ns.

    Notes
    -----
    Arrays may be read-only views into the bag's message buffers: copy before writing to them.
    """

    index: int
    time_ns: int
    posture_color: np.ndarray | None
    posture_depth: np.ndarray | None
    gait_color: np.ndarray | None
    gait_depth: np.ndarray | None
    stamps: dict[str, int] = field(default_factory=dict)

    def image(self, stream: str, /) -> np.ndarray | None:
        """The image of a stream key (``posture_color``, …, ``gait_depth``)."""
        if stream not in STREAMS:
            raise InputError(f"stream must be one of {', '.join(STREAMS)}, got {stream!r}")
        value: np.ndarray | None = getattr(self, stream)
        return value


@dataclass
class StreamStats:
    """Counts for one stream (all in messages)."""

    received: int = 0
    matched: int = 0
    unmatched: int = 0
    duplicates: int = 0
    reordered: int = 0
    late: int = 0
    clock_jumps: int = 0
    gaps: int = 0
    max_gap_ns: int = 0

    def to_dict(self) -> dict[str, int]:
        """The counts as a dict."""
        return dict(self.__dict__)


@dataclass
class SyncStats:
    """What synchronisation did: per-stream counts, frame sets, the achieved rate."""

    reference: str
    tolerance_ns: int
    streams: dict[str, StreamStats]
    frame_sets: int = 0
    first_time_ns: int | None = None
    last_time_ns: int | None = None

    @property
    def clock_jumps(self) -> int:
        """Backward clock jumps (the largest count over the streams)."""
        return max((s.clock_jumps for s in self.streams.values()), default=0)

    @property
    def dropped(self) -> int:
        """Images dropped for any reason (unmatched, duplicate, late), all streams."""
        return sum(s.unmatched + s.duplicates + s.late for s in self.streams.values())

    @property
    def duration_s(self) -> float:
        """Span between the first and last frame set, s."""
        if self.first_time_ns is None or self.last_time_ns is None:
            return 0.0
        return (self.last_time_ns - self.first_time_ns) / 1e9

    @property
    def achieved_rate_hz(self) -> float:
        """Frame sets per second of recording (NaN with fewer than two frame sets)."""
        if self.frame_sets < 2 or self.duration_s <= 0:
            return float("nan")
        return (self.frame_sets - 1) / self.duration_s

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (for ``run.json``)."""
        return {
            "reference": self.reference,
            "tolerance_ms": self.tolerance_ns / 1e6,
            "frame_sets": self.frame_sets,
            "achieved_rate_hz": None
            if np.isnan(self.achieved_rate_hz)
            else round(self.achieved_rate_hz, 3),
            "duration_s": round(self.duration_s, 6),
            "dropped": self.dropped,
            "clock_jumps": self.clock_jumps,
            "streams": {k: v.to_dict() for k, v in self.streams.items()},
        }


Match = tuple[int, dict[str, tuple[int, Any]]]
"""A matched frame set: reference time and ``{stream: (stamp_ns, payload)}``."""


class _Stream:
    __slots__ = ("heap", "high", "in_heap", "last", "queue", "stats")

    def __init__(self) -> None:
        self.heap: list[tuple[int, int, Any]] = []
        self.in_heap: set[int] = set()
        self.high: int | None = None  # highest stamp pushed since the last clock jump
        self.last: int | None = None  # last stamp released from the reorder buffer
        self.queue: deque[tuple[int, Any]] = deque()
        self.stats = StreamStats()


class Synchronizer:
    """Match streams of stamped items into frame sets (payload-agnostic, streaming).

    Parameters
    ----------
    streams : sequence of str
        Stream keys; ``reference`` among them.
    reference : str
        The stream whose stamps define the frame sets.
    tolerance_ns : int
        Largest allowed |stamp − reference stamp|, ns.
    reorder_depth : int
        Messages held per stream to put out-of-order arrivals back in order.
    clock_jump_ns : int
        A stamp this far behind the stream's latest is a clock jump.
    max_pending : int
        Most reference items waiting for partners; beyond it the oldest is decided as if its
        partners' streams had ended. Other streams hold at most twice as many.

    Examples
    --------
    >>> sync = Synchronizer(["a", "b"], reference="a", tolerance_ns=5)
    >>> sync.push("a", 100, "A") + sync.push("b", 102, "B") + sync.finish()
    [(100, {'a': (100, 'A'), 'b': (102, 'B')})]
    """

    def __init__(
        self,
        streams: Sequence[str],
        /,
        *,
        reference: str,
        tolerance_ns: int,
        reorder_depth: int = 8,
        clock_jump_ns: int = 1_000_000_000,
        max_pending: int = 32,
    ) -> None:
        if reference not in streams:
            raise InputError(f"reference stream {reference!r} is not among {list(streams)}")
        if tolerance_ns <= 0:
            raise InputError(f"tolerance must be positive, got {tolerance_ns} ns")
        if reorder_depth < 0 or max_pending < 1:
            raise InputError("reorder_depth must be ≥ 0 and max_pending ≥ 1")
        self.names = list(streams)
        self.reference = reference
        self.others = [s for s in self.names if s != reference]
        self.tolerance_ns = int(tolerance_ns)
        self.reorder_depth = int(reorder_depth)
        self.clock_jump_ns = int(clock_jump_ns)
        self.max_pending = int(max_pending)
        self._s = {name: _Stream() for name in self.names}
        self._seq = itertools.count()
        self._epoch_start = True
        self.stats = SyncStats(
            reference=reference,
            tolerance_ns=self.tolerance_ns,
            streams={name: self._s[name].stats for name in self.names},
        )

    def push(self, stream: str, stamp_ns: int, payload: Any) -> list[Match]:
        """Add one item; return the frame sets it completes (possibly none)."""
        st = self._s.get(stream)
        if st is None:
            raise InputError(f"unknown stream {stream!r} (expected one of {self.names})")
        stamp = int(stamp_ns)
        st.stats.received += 1
        out: list[Match] = []
        if st.high is not None and st.high - stamp > self.clock_jump_ns:
            st.stats.clock_jumps += 1
            log.warning("%s: clock jump back by %.3f s", stream, (st.high - stamp) / 1e9)
            out.extend(self._drain(final=True))
            for other in self._s.values():
                other.high = other.last = None
        if stamp in st.in_heap or (st.last is not None and stamp == st.last):
            st.stats.duplicates += 1
            return out
        if st.last is not None and stamp < st.last:
            st.stats.late += 1
            return out
        if st.high is not None and stamp < st.high:
            st.stats.reordered += 1
        st.high = stamp if st.high is None else max(st.high, stamp)
        heapq.heappush(st.heap, (stamp, next(self._seq), payload))
        st.in_heap.add(stamp)
        while len(st.heap) > self.reorder_depth:
            self._release(st)
        out.extend(self._match(final=False))
        return out

    def finish(self) -> list[Match]:
        """Match what is left at the end of the input."""
        return self._drain(final=True)

    def _drain(self, *, final: bool) -> list[Match]:
        for st in self._s.values():
            while st.heap:
                self._release(st)
        out = self._match(final=final)
        for st in self._s.values():
            st.stats.unmatched += len(st.queue)
            st.queue.clear()
        return out

    def _release(self, st: _Stream) -> None:
        stamp, _, payload = heapq.heappop(st.heap)
        st.in_heap.discard(stamp)
        if st.last is not None:
            gap = stamp - st.last
            st.stats.max_gap_ns = max(st.stats.max_gap_ns, gap)
            if gap > self.clock_jump_ns:
                st.stats.gaps += 1
        st.last = stamp
        st.queue.append((stamp, payload))

    def _match(self, *, final: bool) -> list[Match]:
        out: list[Match] = []
        ref = self._s[self.reference]
        tol = self.tolerance_ns
        while ref.queue:
            t = ref.queue[0][0]
            force = final or len(ref.queue) > self.max_pending
            picks: dict[str, int] = {}
            ready = True
            for name in self.others:
                st = self._s[name]
                q = st.queue
                if force:  # a stalled stream's last images may still sit in its reorder buffer
                    while st.heap and st.heap[0][0] <= t + tol:
                        self._release(st)
                while q and q[0][0] < t - tol:
                    q.popleft()
                    st.stats.unmatched += 1
                if not force and (st.last is None or st.last <= t + tol):
                    ready = False  # a closer partner may still come
                    break
                best, best_d = -1, tol + 1
                for i, (stamp, _) in enumerate(q):
                    if stamp > t + tol:
                        break
                    d = abs(stamp - t)
                    if d < best_d:
                        best, best_d = i, d
                if best >= 0:
                    picks[name] = best
            if not ready:
                break
            t_ref, payload = ref.queue.popleft()
            if len(picks) < len(self.others):
                ref.stats.unmatched += 1
                continue
            items: dict[str, tuple[int, Any]] = {self.reference: (t_ref, payload)}
            ref.stats.matched += 1
            for name, idx in picks.items():
                st = self._s[name]
                for _ in range(idx):  # earlier candidates are farther from every later reference
                    st.queue.popleft()
                    st.stats.unmatched += 1
                items[name] = st.queue.popleft()
                st.stats.matched += 1
            ordered = {k: items[k] for k in self.names}
            out.append((t_ref, ordered))
            stats = self.stats
            stats.frame_sets += 1
            if stats.first_time_ns is None:
                stats.first_time_ns = t_ref
            stats.last_time_ns = t_ref
        # A partner queue that overflows loses its oldest image. Its bound is twice the
        # reference's, so that references forced out by the reference bound still find theirs.
        for name in self.others:
            q = self._s[name].queue
            while len(q) > 2 * self.max_pending:
                q.popleft()
                self._s[name].stats.unmatched += 1
        return out


class FrameSetStream(Iterator[FrameSet]):
    """Iterator of :class:`FrameSet` from a :class:`SessionReader`; see :func:`iter_frame_sets`.

    Attributes
    ----------
    stats : SyncStats
        Counts, filled as the iteration goes (complete when it is exhausted).
    """

    def __init__(
        self,
        reader: SessionReader,
        *,
        tolerance_s: float | None,
        reorder_depth: int,
        clock_jump_s: float,
        decode: bool,
        threads: int,
        resize_color: bool,
        max_pending: int,
        gray: bool = False,
        jpeg_half: bool = False,
    ) -> None:
        self.reader = reader
        self.gray = gray
        self.jpeg_half = jpeg_half and gray
        streams = list(reader.streams)
        reference = next((s for s in ("posture_depth", "gait_depth") if s in streams), None)
        if reference is None:
            raise BagError(f"{reader.name}: no depth stream to synchronise on")
        if tolerance_s is None:
            period = reader.nominal_period_ns(reference) or DEFAULT_PERIOD_NS
            tolerance_ns = period // 2
        else:
            if not tolerance_s > 0:
                raise InputError(f"sync tolerance must be positive, got {tolerance_s} s")
            tolerance_ns = round(tolerance_s * 1e9)
        if threads < 1:
            raise InputError(f"decode threads must be ≥ 1, got {threads}")
        self.sync = Synchronizer(
            streams,
            reference=reference,
            tolerance_ns=tolerance_ns,
            reorder_depth=reorder_depth,
            clock_jump_ns=round(clock_jump_s * 1e9),
            max_pending=max_pending,
        )
        self.stats = self.sync.stats
        self.decode = decode
        self.threads = threads
        self.resize_color = resize_color
        self._index = itertools.count()
        self._checked: set[str] = set()
        self._it: Generator[FrameSet, None, None] = self._run()

    def __iter__(self) -> FrameSetStream:
        return self

    def __next__(self) -> FrameSet:
        return next(self._it)

    def close(self) -> None:
        """Stop early (frees the decode threads)."""
        self._it.close()

    def _matches(self) -> Iterator[Match]:
        push = self.sync.push
        for stream, stamp, msg in self.reader.messages():
            yield from push(stream, stamp, msg)
        yield from self.sync.finish()

    def _run(self) -> Generator[FrameSet, None, None]:
        if self.threads == 1:
            for match in self._matches():
                yield self._build(match, next(self._index))
            return
        # OpenCV's decoders release the GIL: a few frame sets decode in parallel while the
        # next are read. At most 2 × threads frame sets are in flight.
        pending: deque[Future[FrameSet]] = deque()
        with ThreadPoolExecutor(self.threads, thread_name_prefix="gaitlab-decode") as pool:
            try:
                for match in self._matches():
                    # The running number is taken here, in order, not in the threads.
                    pending.append(pool.submit(self._build, match, next(self._index)))
                    if len(pending) >= 2 * self.threads:
                        yield pending.popleft().result()
                while pending:
                    yield pending.popleft().result()
            finally:
                for fut in pending:
                    fut.cancel()

    def _build(self, match: Match, index: int) -> FrameSet:
        t, items = match
        imgs: dict[str, np.ndarray | None] = dict.fromkeys(STREAMS)
        if self.decode:
            for stream, (_, msg) in items.items():
                imgs[stream] = self._decode(stream, msg)
            for cam in ("posture", "gait"):
                self._check_sizes(cam, imgs)
        return FrameSet(
            index=index,
            time_ns=t,
            posture_color=imgs["posture_color"],
            posture_depth=imgs["posture_depth"],
            gait_color=imgs["gait_color"],
            gait_depth=imgs["gait_depth"],
            stamps={k: v[0] for k, v in items.items()},
        )

    def _decode(self, stream: str, msg: Any) -> np.ndarray:
        if self.jpeg_half and stream.endswith("_color") and not hasattr(msg, "encoding"):
            where = f"{self.reader.stream_topic(stream)} in {self.reader.name}"
            return images.decode_compressed_color(msg, where=where, gray=True, jpeg_half=True)
        return self.reader.decode(stream, msg, gray=self.gray)

    def _check_sizes(self, cam: str, imgs: dict[str, np.ndarray | None]) -> None:
        color, depth = imgs[f"{cam}_color"], imgs[f"{cam}_depth"]
        if color is None or depth is None or color.shape[:2] == depth.shape:
            return
        if self.jpeg_half and color.shape == images.half_size(depth.shape):
            return
        if not self.resize_color:
            raise BagError(
                f"{self.reader.name}: colour ({self.reader.stream_topic(f'{cam}_color')}, "
                f"{color.shape[1]}×{color.shape[0]}) and depth "
                f"({self.reader.stream_topic(f'{cam}_depth')}, {depth.shape[1]}×{depth.shape[0]})"
                f" of the {cam} camera differ in size; pass resize_color=True / --resize-color "
                "to resize colour to the depth image"
            )
        if cam not in self._checked:
            self._checked.add(cam)
            log.warning(
                "%s: %s colour %dx%d resized to depth %dx%d",
                self.reader.name,
                cam,
                color.shape[1],
                color.shape[0],
                depth.shape[1],
                depth.shape[0],
            )
        imgs[f"{cam}_color"] = cv2.resize(
            np.ascontiguousarray(color),
            (depth.shape[1], depth.shape[0]),
            interpolation=cv2.INTER_AREA,
        )


def iter_frame_sets(
    reader: SessionReader,
    /,
    *,
    tolerance_s: float | None = None,
    reorder_depth: int = 8,
    clock_jump_s: float = 1.0,
    decode: bool = True,
    threads: int = 1,
    resize_color: bool = False,
    max_pending: int = 32,
    gray: bool = False,
    jpeg_half: bool = False,
) -> FrameSetStream:
    """Synchronised frame sets of an open session, streamed with bounded memory.

    Parameters
    ----------
    reader : SessionReader
        An open session.
    tolerance_s : float, optional
        Largest stamp difference to the reference image, s; half the reference stream's nominal
        period (from its message count and the bag's span) when not given.
    reorder_depth : int
        Messages per stream held to restore stamp order (see the module notes).
    clock_jump_s : float
        A stamp going back by more than this is a clock jump, s.
    decode : bool
        Decode images (False: FrameSets carry stamps only, for a quick count).
    threads : int
        Decode threads (≥ 2 pays off on compressed bags).
    resize_color : bool
        When a camera's colour and depth differ in size, resize colour to the depth image
        (area interpolation) instead of raising :class:`BagError`.
    max_pending : int
        Most images per stream waiting for a partner.
    gray : bool
        Decode colour straight to grayscale (H, W) — what the pose models take; faster on
        compressed images (docs/measurements.md).
    jpeg_half : bool
        With ``gray``, decode JPEG colour at half width and height
        (:func:`gaitlab.bags.images.decode_compressed_color`): enough for the pose models' input,
        which is smaller still, and cheaper. Raw and PNG colour stay full size.

    Returns
    -------
    FrameSetStream
        Iterate it for :class:`FrameSet`; its ``stats`` (:class:`SyncStats`) is complete when it
        is exhausted.
    """
    return FrameSetStream(
        reader,
        tolerance_s=tolerance_s,
        reorder_depth=reorder_depth,
        clock_jump_s=clock_jump_s,
        decode=decode,
        threads=threads,
        resize_color=resize_color,
        max_pending=max_pending,
        gray=gray,
        jpeg_half=jpeg_half,
    )
