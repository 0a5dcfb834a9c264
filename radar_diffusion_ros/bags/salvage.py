"""Salvaging a rosbag2 whose recorder died: every complete message of a truncated MCAP or
sqlite3 file, without (or despite) its metadata.yaml, copied into a new, complete bag.

``ros2 bag reindex`` rebuilds the metadata of a bag that was not closed; a file cut short
(power loss, a killed recorder, a full disk) also loses the MCAP summary rosbags needs, or
leaves an sqlite database whose header promises pages that are not there. Here:

- MCAP: the ``mcap`` library's stream reader reads records from the start and stops at the
  first incomplete one (CRCs checked), so every chunk written whole before the cut is kept;
- sqlite3: a copy of the whole pages, its header's page count set to what is there, read by
  sqlite itself in message-id order until the first row that reaches a lost page.

Both are rewritten with rosbags' writer (atomically) and opened as any bag. The caller says
what was lost (:class:`SalvageReport`); ``strict`` callers refuse instead.
"""

from __future__ import annotations

import contextlib
import shutil
import sqlite3
import struct
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from radar_diffusion_ros.bags.writing import AtomicBag
from radar_diffusion_ros.errors import DatasetError

__all__ = ["SalvageReport", "readable_bag", "salvage_bag", "storage_file"]


@dataclass(frozen=True)
class SalvageReport:
    """What a salvage kept and lost."""

    source: Path  # the storage file read
    storage: str  # mcap or sqlite3
    messages: int  # complete messages recovered
    data_bytes: int  # their serialised size
    bytes_total: int  # size of the storage file
    bytes_lost: int | None  # MCAP: bytes after the last complete record (sqlite3: unknown)
    messages_lost: int | None  # known when the bag's metadata counted its messages
    skipped_topics: tuple[str, ...] = ()  # topics whose type could not be rebuilt

    def describe(self) -> str:
        lost = (
            f"{self.messages_lost} messages"
            if self.messages_lost is not None
            else "an unknown number of messages (no metadata)"
        )
        if self.bytes_lost is not None:
            share = 100.0 * self.bytes_lost / max(self.bytes_total, 1)
            tail = f"{self.bytes_lost} of {self.bytes_total} bytes ({share:.1f} %) after the last"
            tail += " complete record"
        else:
            tail = f"every row past the first unreadable page of its {self.bytes_total} bytes"
        text = (
            f"{self.source}: salvaged {self.messages} complete messages "
            f"({self.data_bytes} bytes); lost {lost} and {tail}"
        )
        if self.skipped_topics:
            text += f"; topics of unknown type left out: {', '.join(self.skipped_topics)}"
        return text


def storage_file(path: Path) -> tuple[Path, str] | None:
    """The bag's storage file and its kind (a bag folder, or the file itself)."""
    if path.is_file():
        candidates = [path]
    elif path.is_dir():
        candidates = sorted(path.glob("*.mcap")) + sorted(path.glob("*.db3"))
    else:
        return None
    for c in candidates:
        if c.suffix == ".mcap":
            return c, "mcap"
        if c.suffix == ".db3":
            return c, "sqlite3"
    return None


def _recorded_count(path: Path) -> int | None:
    meta = (path if path.is_dir() else path.parent) / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return int(info["message_count"])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return None


class _Copier:
    """Writes salvaged messages into ``writer``, one connection per topic and type."""

    def __init__(self, writer: Any) -> None:
        from radar_diffusion_ros.bags.reader import typestore

        self.writer, self.ts = writer, typestore()
        self.conns: dict[Any, Any] = {}
        self.skipped: set[str] = set()
        self.messages = 0
        self.data_bytes = 0

    def add_topic(self, key: Any, topic: str, msgtype: str) -> None:
        if msgtype not in self.ts.types:
            self.skipped.add(topic)
            return
        self.conns[key] = self.writer.add_connection(topic, msgtype, typestore=self.ts)

    def write(self, key: Any, timestamp: int, data: bytes) -> None:
        conn = self.conns.get(key)
        if conn is not None:
            self.writer.write(conn, int(timestamp), bytes(data))
            self.messages += 1
            self.data_bytes += len(data)


def _salvage_mcap(src: Path, copier: _Copier) -> int:
    """Copy every complete message; returns the file offset after the last complete record."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    good_end = 0
    with src.open("rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    copier.add_topic(record.id, record.topic, schemas.get(record.schema_id, ""))
                elif isinstance(record, Message):
                    copier.write(record.channel_id, record.log_time, record.data)
                good_end = f.tell()
        except Exception:  # the first incomplete or corrupt record: the cut
            pass
    return good_end


def _salvage_sqlite(src: Path, copier: _Copier, tmp: Path) -> None:
    """Copy every message row sqlite can still read, in id order."""
    data = src.read_bytes()
    if not data.startswith(b"SQLite format 3\x00"):
        raise DatasetError(f"{src}: not an sqlite3 database")
    (page_size,) = struct.unpack(">H", data[16:18])
    page_size = 65536 if page_size == 1 else page_size
    pages = len(data) // page_size
    fixed = bytearray(data[: pages * page_size])
    fixed[28:32] = struct.pack(">I", pages)  # the header's page count, as the file holds
    copy = tmp / "salvage.db3"
    copy.write_bytes(bytes(fixed))
    db = sqlite3.connect(f"file:{copy}?mode=ro", uri=True)
    try:
        try:
            topics = db.execute("SELECT id, name, type FROM topics").fetchall()
        except sqlite3.DatabaseError as exc:
            raise DatasetError(f"{src}: its table of topics is lost ({exc})") from exc
        for key, name, msgtype in topics:
            copier.add_topic(key, name, msgtype)
        query = (
            "SELECT id, topic_id, timestamp, data FROM messages WHERE id > ? ORDER BY id LIMIT ?"
        )
        last, batch = -1, 64
        while True:
            try:
                rows = db.execute(query, (last, batch)).fetchall()
            except sqlite3.DatabaseError:  # a row reaching a lost page
                if batch == 1:
                    break  # the cut: every later row is at or after it
                batch = 1  # read up to it one row at a time
                continue
            if not rows:
                break
            for _, topic_id, timestamp, blob in rows:
                copier.write(topic_id, timestamp, blob)
            last = rows[-1][0]
    finally:
        db.close()


def salvage_bag(path: str | Path, out: str | Path) -> SalvageReport:
    """Write every complete message of the (truncated, unindexed) bag ``path`` into the new
    bag ``out`` (MCAP); DatasetError when nothing of it can be read."""
    path, out = Path(path), Path(out)
    found = storage_file(path)
    if found is None:
        raise DatasetError(f"{path}: no .mcap or .db3 file to salvage")
    src, storage = found
    size = src.stat().st_size
    with AtomicBag(out, "mcap") as writer, tempfile.TemporaryDirectory() as tmp:
        copier = _Copier(writer)
        if storage == "mcap":
            lost_tail: int | None = size - _salvage_mcap(src, copier)
        else:
            _salvage_sqlite(src, copier, Path(tmp))
            lost_tail = None
        if not copier.conns:
            raise DatasetError(f"{src}: no complete topic definition survived; nothing to salvage")
    recorded = _recorded_count(path)
    lost = None if recorded is None else max(0, recorded - copier.messages)
    return SalvageReport(
        src,
        storage,
        copier.messages,
        copier.data_bytes,
        size,
        lost_tail,
        lost,
        tuple(sorted(copier.skipped)),
    )


@contextlib.contextmanager
def readable_bag(
    path: str | Path, strict: bool = False
) -> Iterator[tuple[Path, SalvageReport | None]]:
    """``(bag to read, report)``: ``path`` itself when rosbags opens it, else (not
    ``strict``) a salvaged copy in a temporary folder, removed on exit; with ``strict`` a
    bag that needs salvage is a DatasetError saying so."""
    from radar_diffusion_ros.bags.reader import open_bag

    path = Path(path)
    try:
        open_bag(path).close()
    except DatasetError as exc:
        if strict or storage_file(path) is None:
            hint = " (without --strict its complete messages are salvaged)" if strict else ""
            raise DatasetError(f"{exc}{hint}") from exc
    else:
        yield path, None
        return
    tmp = Path(tempfile.mkdtemp(prefix="rd_salvage_"))
    try:
        report = salvage_bag(path, tmp / "salvaged")
        yield tmp / "salvaged", report
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
