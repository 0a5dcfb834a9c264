"""Writing a rosbag2 atomically: the bag appears at its path only once it is complete.

Every tool that writes a bag (vod2bag, enhance-bag, record, the demo's scoring bag) writes it
as ``.<name>.tmp-<pid>/<name>`` beside the target and renames it on success, so an error or
Ctrl-C leaves nothing half-written; rosbags names the storage file after its folder, so the
final bag holds ``<name>/<name>.mcap``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from types import TracebackType
from typing import Any

from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.io_utils import remove_stale_temporaries, replace_into

__all__ = ["STORAGES", "AtomicBag", "copy_connection", "storage_plugin"]

STORAGES = ("mcap", "sqlite3")


def storage_plugin(storage: str) -> Any:
    """The rosbags StoragePlugin of ``storage`` (mcap or sqlite3), or InputError."""
    from rosbags.rosbag2 import StoragePlugin

    if storage not in STORAGES:
        raise InputError(f"storage {storage!r}: expected one of {STORAGES}")
    return StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3


class AtomicBag:
    """A rosbag2 Writer for ``out`` (which must not exist) that ``commit`` renames into place.

    As a context manager it yields the open Writer, commits on a clean exit and discards on
    any exception; long-lived users (the recorder) call ``open``/``commit``/``discard``.
    """

    def __init__(self, out: str | Path, storage: str = "mcap") -> None:
        self.out = Path(out)
        if self.out.exists():
            raise InputError(f"{self.out}: output already exists")
        self._plugin = storage_plugin(storage)
        self._tmp = self.out.parent / f".{self.out.name}.tmp-{os.getpid()}"
        self.writer: Any = None

    def open(self) -> Any:
        from rosbags.rosbag2 import Writer

        remove_stale_temporaries(self.out)  # what a killed run into the same OUT left
        shutil.rmtree(self._tmp, ignore_errors=True)
        self._tmp.mkdir(parents=True)
        self.writer = Writer(self._tmp / self.out.name, version=9, storage_plugin=self._plugin)
        self.writer.open()
        return self.writer

    def commit(self) -> Path:
        """Close the writer and move the finished bag to ``out``."""
        try:
            self.writer.close()
            replace_into(self._tmp / self.out.name, self.out)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        return self.out

    def discard(self) -> None:
        """Throw the partial bag away."""
        try:
            if self.writer is not None:
                self.writer.close()
        except Exception:  # a broken partial bag need not close cleanly: it is deleted anyway
            pass
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> Any:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def copy_connection(writer: Any, conn: Any, ts: Any) -> Any:
    """The same topic, type, definition, hash, format and offered QoS in the new bag (a
    bag without stored definitions gets them from the typestore)."""
    ext = conn.ext
    msgdef = conn.msgdef.data if conn.msgdef and conn.msgdef.data else None
    rihs01 = conn.digest if conn.digest and conn.digest.startswith("RIHS01_") else None
    if msgdef is None or rihs01 is None:
        if conn.msgtype not in ts.types:
            raise DatasetError(
                f"topic {conn.topic}: type {conn.msgtype} has no stored definition and is not "
                "a ROS 2 Jazzy type; cannot copy it"
            )
        msgdef = rihs01 = None
    return writer.add_connection(
        conn.topic,
        conn.msgtype,
        typestore=ts,
        msgdef=msgdef,
        rihs01=rihs01,
        serialization_format=getattr(ext, "serialization_format", "cdr"),
        offered_qos_profiles=getattr(ext, "offered_qos_profiles", ()),
    )
