"""Reading a recording that was cut short: every complete message of a bag without its index.

A walker's battery dies or the recorder is killed, and the bag is left as it was on disk: a
ROS1 bag without its index (its header still says where the index would be, or nothing), an
mcap file without its summary and footer, a sqlite3 database whose last pages never reached the
disk. rosbags refuses all three. The readers here read them the way the data were written —
front to back — and stop at the first record that is not complete:

* **ROS1** (:class:`RecoveredRosbag1`): the records are scanned from the bag header on
  (chunk, connection and message records; ROS bag format 2.0); the chunks' messages are indexed
  as they are found. A chunk cut by the end of the file gives the messages that lie complete
  before the cut (uncompressed chunks; bz2/lz4 chunks as far as their stream decompresses).
* **mcap** (:class:`RecoveredMcap`): the records are scanned from the header on (schemas,
  channels, messages, chunks — MCAP specification, "Records"); the summary is not needed. A
  torn last chunk gives its complete messages when uncompressed.
* **sqlite3** (:class:`RecoveredSqlite3`): the database is opened read-only through a VFS
  that reports the file's real length in the header's page count (SQLite refuses a file
  shorter than its header says, even where the pages it needs are all there), and the message
  rows are read in insertion order until the first page that is missing.

rosbags does the deserialisation as usual: these classes stand in for its storage readers
(:func:`open_recovered`), which is why they subclass rosbags' own readers and fill the same
attributes (rosbags ≥ 0.10, the version pinned in pyproject.toml; a change there is caught by
tests/bags/test_truncated_bags.py).
"""

from __future__ import annotations

import bz2
import contextlib
import functools
import logging
import os
import struct
from collections import defaultdict
from collections.abc import Collection, Generator, Iterator
from io import BytesIO
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection, ConnectionExtRosbag1, MessageDefinition
from rosbags.interfaces import MessageDefinitionFormat as _DefFormat
from rosbags.rosbag1.reader import (
    Chunk,
    ChunkInfo,
    Header,
    IndexData,
    ReaderError,
    RecordType,
    decompressors,
    normalize,
)
from rosbags.rosbag1.reader import Reader as Reader1
from rosbags.rosbag2.storage_mcap import Channel, McapReader, Schema, get_msgdef, get_qos
from rosbags.typesys.msg import normalize_msgtype

__all__ = ["RecoveredMcap", "RecoveredRosbag1", "RecoveredSqlite3", "open_recovered"]

log = logging.getLogger(__name__)

_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _span(metadata: Any, first_ns: int, last_ns: int, n: int, /) -> Any:
    """Storage metadata (rosbags') of ``n`` messages recorded from ``first_ns`` to ``last_ns``."""
    return metadata._replace(
        duration=last_ns - first_ns + 1 if n else 0,
        start_time=first_ns if n else 2**63 - 1,
        end_time=last_ns + 1 if n else 0,
        message_count=n,
    )


def _window(
    connections: Collection[Connection], start: int | None, stop: int | None, /
) -> tuple[dict[int, Connection], int, int]:
    """The connections by id and the [start, stop) record-time window of a ``messages`` call."""
    return ({c.id: c for c in connections}, start if start is not None else 0,
            stop if stop is not None else 2**63 - 1)


# --- ROS1 --------------------------------------------------------------------------------------


def _partial_decompress(compression: str, data: bytes) -> bytes:
    """What a torn chunk's bytes decompress to, as far as they go."""
    if compression == "none":
        return data
    if compression == "bz2":
        out = BytesIO()
        with contextlib.suppress(OSError, EOFError, ValueError):
            out.write(bz2.BZ2Decompressor().decompress(data))
        return out.getvalue()
    if compression == "lz4":
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
        try:
            return bytes(dec.decompress(data))
        except RuntimeError:
            return b""
    return b""


def _records(data: bytes) -> Iterator[tuple[Header, int, int, int]]:
    """``(header, record_start, data_start, data_size)`` of each complete record in ``data``."""
    bio = BytesIO(data)
    size = len(data)
    while bio.tell() < size:
        start = bio.tell()
        try:
            header = Header.read(bio)
            (length,) = _U32.unpack(bio.read(4))
        except (ReaderError, struct.error):
            return
        data_start = bio.tell()
        if data_start + length > size:
            return
        bio.seek(length, os.SEEK_CUR)
        yield header, start, data_start, length


class RecoveredRosbag1(Reader1):
    """A ROS1 bag read front to back, without its index (rosbags' reader otherwise).

    Attributes
    ----------
    bytes_read : int
        Where the last complete record ends (the usable part of the file), bytes.
    file_bytes : int
        Size of the file, bytes.
    torn_chunk : bool
        The file ends inside a chunk (its complete messages were kept).
    """

    def open(self) -> None:
        """Scan the bag's records and index its messages (no index needed)."""
        if self.bio is not None:
            raise ReaderError("Reader is already open.")
        self.bio = self.path.open("rb")
        try:
            self._scan()
        except BaseException:
            with contextlib.suppress(Exception):
                self.close()
            raise

    def _scan(self) -> None:
        assert self.bio
        bio = self.bio
        self.file_bytes = os.fstat(bio.fileno()).st_size
        if not bio.readline().startswith(b"#ROSBAG V2.0"):
            raise ReaderError("File magic is invalid.")
        Header.read(bio, RecordType.BAGHEADER)
        bio.seek(_U32.unpack(bio.read(4))[0], os.SEEK_CUR)  # the header's padding
        connections: dict[int, Connection] = {}
        indexes: dict[int, list[IndexData]] = defaultdict(list)
        self.chunks, self.chunk_infos, self.torn_chunk = {}, [], False
        self.bytes_read = bio.tell()
        while True:
            pos = bio.tell()
            try:
                header = Header.read(bio)
                (length,) = _U32.unpack(bio.read(4))
            except (ReaderError, struct.error):
                break
            op = header.get_uint8("op")
            data_pos = bio.tell()
            available = min(length, self.file_bytes - data_pos)
            if op == RecordType.CHUNK:
                if not self._chunk(header, pos, data_pos, length, available, connections,
                                   indexes):
                    break
            elif available < length:
                break
            elif op == RecordType.CONNECTION:
                bio.seek(pos)
                conn = self.read_connection()
                connections.setdefault(conn.id, conn)
            bio.seek(data_pos + length)
            self.bytes_read = data_pos + length
        self.indexes = {cid: sorted(indexes[cid]) for cid in connections}
        self.connections = [
            Connection(*c[0:5], len(self.indexes[c.id]), *c[6:]) for c in connections.values()
        ]

    def _chunk(
        self,
        header: Header,
        pos: int,
        data_pos: int,
        length: int,
        available: int,
        connections: dict[int, Connection],
        indexes: dict[int, list[IndexData]],
    ) -> bool:
        """Index the messages of one chunk record (all of it, or what a torn one holds).

        Returns whether the chunk was whole: a chunk cut by the end of the file, or one whose
        data do not decompress (damaged), gives what decompresses of it and ends the scan.
        """
        assert self.bio
        compression = header.get_string("compression")
        raw = self.bio.read(available)
        whole = available == length
        if whole:
            try:
                data = decompressors[compression](raw)
            except (KeyError, OSError, EOFError, ValueError, RuntimeError):  # lz4: RuntimeError
                whole = False  # a damaged chunk: its messages that decompress, then the end
        if whole:
            self.chunks[pos] = Chunk(length, data_pos, decompressors[compression])
            self.bytes_read = data_pos + length
        else:
            data = _partial_decompress(compression, raw)
            self.torn_chunk = True
            self.chunks[pos] = Chunk(available, data_pos,
                                     functools.partial(_partial_decompress, compression))
        times: list[int] = []
        counts: dict[int, int] = defaultdict(int)
        for rec, start, rec_data, rec_len in _records(data):
            op = rec.get_uint8("op")
            if op == RecordType.CONNECTION:
                inner = BytesIO(data[rec_data - 4 : rec_data + rec_len])  # length + fields
                cid = rec.get_uint32("conn")
                if cid not in connections:
                    connections[cid] = self._connection(rec, Header.read(inner))
            elif op == RecordType.MSGDATA:
                cid, time_ns = rec.get_uint32("conn"), rec.get_time("time")
                indexes[cid].append(IndexData(time_ns, pos, start))
                times.append(time_ns)
                counts[cid] += 1
        if times:
            self.chunk_infos.append(ChunkInfo(pos, min(times), max(times) + 1, dict(counts)))
        return whole

    def _connection(self, rec: Header, info: Header) -> Connection:
        """A connection record found inside a chunk (rosbags reads those of the index only)."""
        return Connection(
            rec.get_uint32("conn"),
            normalize(rec.get_string("topic")),
            normalize_msgtype(info.get_string("type")),
            MessageDefinition(_DefFormat.MSG, info.get_string("message_definition")),
            info.get_string("md5sum"),
            0,
            ConnectionExtRosbag1(
                info.get_string("callerid") if "callerid" in info else None,
                int(info.get_string("latching")) if info.get("latching") not in (None, b"")
                else None,
            ),
            self,
        )


# --- mcap --------------------------------------------------------------------------------------


class RecoveredMcap(McapReader):
    """An mcap file read front to back, without its summary or footer (rosbags' otherwise).

    Attributes
    ----------
    bytes_read, file_bytes : int
        Where the last complete record ends, and the file's size, bytes.
    torn_chunk : bool
        The file ends inside a chunk.
    """

    def _open(self) -> None:
        assert self.bio
        self.file_bytes = os.fstat(self.bio.fileno()).st_size
        if self.bio.read(8) != _MCAP_MAGIC:
            raise ReaderError("File magic is invalid.")
        self.data_start = 8
        self.data_end = self.file_bytes
        self.chunks = []  # no chunk index: messages() scans (see messages)
        self.torn_chunk = False
        self.bytes_read = 8
        counts: dict[int, int] = defaultdict(int)
        start_ns, end_ns, n = 2**63 - 1, 0, 0
        for cid, time_ns, _ in self._scan(want_data=False):
            counts[cid] += 1
            start_ns, end_ns, n = min(start_ns, time_ns), max(end_ns, time_ns), n + 1
        self.connections = [c._replace(msgcount=counts.get(c.id, 0)) for c in self.connections]
        self.metadata = _span(self.metadata, start_ns, end_ns, n)

    def _scan(self, *, want_data: bool) -> Iterator[tuple[int, int, bytes]]:
        """``(channel_id, log_time_ns, data)`` of every complete message, in file order."""
        assert self.bio
        bio = self.bio
        bio.seek(self.data_start)
        while True:
            pos = bio.tell()
            head = bio.read(9)
            if len(head) < 9:
                if head == _MCAP_MAGIC:  # the closing magic of a complete file
                    self.bytes_read = pos + len(head)
                return
            op, (length,) = head[0], _U64.unpack(head[1:])
            available = min(length, self.file_bytes - pos - 9)
            if op == 0x06:
                body = bio.read(available)
                yield from self._chunk_messages(body, complete=available == length,
                                                want_data=want_data)
                if available < length:
                    self.torn_chunk = True
                    return
            elif available < length:
                return
            elif op == 0x05:
                body = bio.read(length)
                yield self._message(body, want_data)
            elif op in (0x03, 0x04):
                self._meta(op, bio.read(length))
            else:
                bio.seek(length, os.SEEK_CUR)
            self.bytes_read = pos + 9 + length

    @staticmethod
    def _message(body: bytes, want_data: bool) -> tuple[int, int, bytes]:
        cid = int.from_bytes(body[0:2], "little")
        (log_time,) = _U64.unpack(body[6:14])
        return cid, log_time, body[22:] if want_data else b""

    def _chunk_messages(
        self, body: bytes, *, complete: bool, want_data: bool
    ) -> Iterator[tuple[int, int, bytes]]:
        """The messages of a chunk record's body (all, or those a torn one holds whole)."""
        from rosbags.rosbag2.storage_mcap import decompress

        if len(body) < 32:
            return
        (uncompressed,) = _U64.unpack(body[16:24])
        crc = int.from_bytes(body[24:28], "little")
        name_len = int.from_bytes(body[28:32], "little")
        compression = body[32 : 32 + name_len].decode()
        at = 32 + name_len
        (size,) = _U64.unpack(body[at : at + 8]) if len(body) >= at + 8 else (0,)
        records = body[at + 8 : at + 8 + size]
        if complete:
            records = decompress(records, compression, uncompressed, crc)
        elif compression:
            return  # a torn compressed chunk cannot be read
        inner = BytesIO(records)
        while True:
            head = inner.read(9)
            if len(head) < 9:
                return
            op, (length,) = head[0], _U64.unpack(head[1:])
            rec = inner.read(length)
            if len(rec) < length:
                return
            if op == 0x05:
                yield self._message(rec, want_data)
            elif op in (0x03, 0x04):
                self._meta(op, rec)

    def _meta(self, op: int, body: bytes) -> None:
        """A schema or channel record: what rosbags' own scan makes of it."""
        rec = BytesIO(body)
        (key,) = struct.unpack("<H", rec.read(2))

        def text() -> str:
            return rec.read(_U32.unpack(rec.read(4))[0]).decode()

        if op == 0x03:
            self.schemas[key] = Schema(key, text(), text(), text())
            return
        if key in self.channels:
            return
        (schema_id,) = struct.unpack("<H", rec.read(2))
        schema = self.schemas.get(schema_id)
        topic, encoding = text(), text()
        metadata = rec.read(_U32.unpack(rec.read(4))[0])
        name = schema.name if schema else "__schemaless__"
        self.channels[key] = Channel(key, name, topic, encoding, metadata)
        from rosbags.interfaces import ConnectionExtRosbag2

        self.connections.append(Connection(
            key, topic, name, get_msgdef(schema), "", 0,
            ConnectionExtRosbag2(encoding, get_qos(metadata)), self,
        ))

    def messages(
        self,
        connections: Collection[Connection],
        start: int | None = None,
        stop: int | None = None,
    ) -> Generator[tuple[Connection, int, bytes], None, None]:
        """The complete messages of ``connections``, in file order, within [start, stop)."""
        cmap, lo, hi = _window(connections, start, stop)
        for cid, time_ns, data in self._scan(want_data=True):
            if cid in cmap and lo <= time_ns < hi:
                yield cmap[cid], time_ns, data


# --- sqlite3 -----------------------------------------------------------------------------------


_VFS_NAME = "gaitlab-recover"
_VFS: Any = None


def _recovering_vfs() -> str:
    """Register (once) the VFS that reports a short file's real page count; its name."""
    global _VFS
    if _VFS is None:
        import apsw

        class _File(apsw.VFSFile):
            def xRead(self, amount: int, offset: int) -> bytes:
                data = super().xRead(amount, offset)
                if offset == 0 and len(data) >= 32:
                    # bytes 16–17: page size (1 means 65536); 28–31: the database's page count
                    page = int.from_bytes(data[16:18], "big")
                    page = 65536 if page == 1 else page
                    pages = min(int.from_bytes(data[28:32], "big"), self.xFileSize() // page)
                    data = data[:28] + pages.to_bytes(4, "big") + data[32:]
                return bytes(data)

        class _Vfs(apsw.VFS):
            def __init__(self) -> None:
                super().__init__(_VFS_NAME, "")

            def xOpen(self, name: Any, flags: Any) -> _File:
                return _File("", name, flags)

        _VFS = _Vfs()
    return _VFS_NAME


class RecoveredSqlite3:
    """A rosbag2 sqlite3 database whose last pages are missing, read in insertion order.

    Implements the storage-reader interface rosbags' readers use (``connections``,
    ``metadata``, ``open``, ``messages``, ``close``). The message rows are read by rowid until
    the first that lies on a missing page; ``messages`` reads that range again, in rowid order.

    Attributes
    ----------
    bytes_read, file_bytes : int
        The bytes of the file's complete pages, and the file's size.
    torn_chunk : bool
        Always False (sqlite3 has no chunks).
    last_id : int
        Rowid of the last readable message.
    """

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2.metadata import ReaderMetadata

        self.path = path
        self.dbconn: Any = None
        self.connections: list[Connection] = []
        self.metadata = ReaderMetadata(0, 2**63 - 1, 0, 0, None, None, None, None)
        self.file_bytes = self.bytes_read = 0
        self.torn_chunk = False
        self.last_id = 0

    def open(self) -> None:
        """Open the database read-only and count the messages that can be read."""
        import apsw

        self.file_bytes = self.path.stat().st_size
        try:
            self.dbconn = apsw.Connection(
                f"file:{self.path}?vfs={_recovering_vfs()}",
                flags=apsw.SQLITE_OPEN_READONLY | apsw.SQLITE_OPEN_URI,
            )
            topics = self._topics()
            counts, first, last, n = self._count()
        except apsw.Error as err:
            raise ReaderError(f"Cannot open database {self.path}: {err}") from err
        self.connections = [c._replace(msgcount=counts.get(c.id, 0)) for c in topics]
        self.bytes_read = min(self.file_bytes, self.file_bytes // 4096 * 4096)
        self.metadata = _span(self.metadata, first, last, n)

    def _topics(self) -> list[Connection]:
        from rosbags.interfaces import ConnectionExtRosbag2
        from rosbags.rosbag2.metadata import parse_qos

        cur = self.dbconn.cursor()
        tables = {r[0] for r in cur.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"messages", "topics"} <= tables:
            raise ReaderError(f"{self.path} has no messages and topics tables")
        defs: dict[str, MessageDefinition] = {}
        if "message_definitions" in tables:
            fmt = {"ros2msg": _DefFormat.MSG, "ros2idl": _DefFormat.IDL}
            for name, enc, text in cur.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                if enc in fmt:
                    defs[name] = MessageDefinition(fmt[enc], text)
        columns = {r[1] for r in cur.execute("PRAGMA table_info(topics)")}
        qos = "offered_qos_profiles" if "offered_qos_profiles" in columns else "''"
        digest = "type_description_hash" if "type_description_hash" in columns else "''"
        out = []
        for cid, topic, msgtype, ser, profiles, hash_ in cur.execute(
            f"SELECT id, name, type, serialization_format, {qos}, {digest} FROM topics "
            "ORDER BY id"
        ):
            msgdef = defs.get(msgtype, MessageDefinition(_DefFormat.NONE, ""))
            out.append(Connection(cid, topic, msgtype, msgdef, hash_ or "", 0,
                                  ConnectionExtRosbag2(ser, parse_qos(profiles or "")), self))
        return out

    def _count(self) -> tuple[dict[int, int], int, int, int]:
        """Per topic id the readable messages, their first and last timestamps and number."""
        import apsw

        counts: dict[int, int] = defaultdict(int)
        first, last, n = 2**63 - 1, 0, 0
        cur = self.dbconn.cursor()
        try:
            for rowid, topic_id, stamp in cur.execute(
                "SELECT id, topic_id, timestamp FROM messages ORDER BY id"
            ):
                counts[topic_id] += 1
                first, last, n = min(first, stamp), max(last, stamp), n + 1
                self.last_id = rowid
        except apsw.CorruptError:
            pass  # the first missing page: what lies before it is all there is
        return dict(counts), first, last, n

    def messages(
        self,
        connections: Collection[Connection],
        start: int | None = None,
        stop: int | None = None,
    ) -> Generator[tuple[Connection, int, bytes], None, None]:
        """The readable messages of ``connections``, in rowid order, within [start, stop)."""
        cmap, lo, hi = _window(connections, start, stop)
        import apsw

        rows = self.dbconn.cursor().execute(
            "SELECT id, topic_id, timestamp, data FROM messages WHERE id <= ? ORDER BY id",
            (self.last_id,),
        )
        while True:
            try:
                rowid, topic_id, stamp, data = next(rows)
            except StopIteration:
                return
            except apsw.CorruptError:
                return  # stepping past the last readable row touches the first missing page
            if topic_id in cmap and lo <= stamp < hi:
                yield cmap[topic_id], stamp, data
            if rowid >= self.last_id:
                return

    def close(self) -> None:
        """Close the database."""
        if self.dbconn is not None:
            self.dbconn.close()
            self.dbconn = None


def open_recovered(path: Path, /) -> tuple[AnyReader, Any]:
    """Open a damaged bag with the recovering readers; ``(reader, storage)``.

    ``storage`` is the recovering reader inside (its ``bytes_read``, ``file_bytes``,
    ``torn_chunk``). Raises what rosbags raises when even that fails.
    """
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    if path.is_file() and path.suffix == ".bag":
        reader = AnyReader([path], default_typestore=store)
        storage: Any = RecoveredRosbag1(path)
        reader.readers = [storage]  # rosbags builds its own reader per path; use ours instead
        reader.open()
        return reader, storage
    data = _ros2_storage_file(path)
    reader = AnyReader([data], default_typestore=store)
    storage = RecoveredMcap(data) if data.suffix == ".mcap" else RecoveredSqlite3(data)
    reader.readers[0].storage = storage  # type: ignore[union-attr]
    reader.open()
    return reader, storage


def _ros2_storage_file(path: Path) -> Path:
    """The one storage file of a ROS2 bag folder (or the file itself)."""
    if path.is_file():
        return path
    files = sorted(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
    if len(files) != 1:
        raise ReaderError(
            f"expected one .mcap or .db3 file in {path}, found {len(files)}"
        )
    return files[0]
