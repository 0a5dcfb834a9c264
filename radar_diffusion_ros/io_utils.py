"""Atomic file output: a result appears at its path complete, or not at all.

Every writer of the package (reports, CSVs, PNGs, plots, checkpoints, exported models,
caches, datasets) writes through :func:`atomic_path`: the data goes to a hidden temporary
name beside the target (same folder, so the final rename cannot cross file systems), and
only a clean exit renames it over the target. An exception or Ctrl-C removes the temporary
file and leaves an existing target as it was. Bags have their own, folder-shaped variant,
``bags.writing.AtomicBag``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "remove_stale_temporaries",
    "replace_into",
    "save_figure",
]


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Delete what a killed writer of ``path`` left beside it: the hidden temporaries of
    :func:`atomic_path` (``.<stem>.tmp<pid><suffix>``), ``AtomicBag``
    (``.<name>.tmp-<pid>``) and :func:`replace_into` (``.<name>.old<pid>``) whose process is
    gone (SIGKILL, power loss). A live writer's temporaries are left alone. Returns what was
    removed."""
    path = Path(path)
    parent = path.parent
    if not parent.is_dir():
        return []
    patterns = (
        (f".{path.stem}.tmp", path.suffix),
        (f".{path.name}.tmp-", ""),
        (f".{path.name}.old", ""),
    )
    removed = []
    for entry in parent.iterdir():
        for prefix, suffix in patterns:
            name = entry.name
            if not name.startswith(prefix) or not name.endswith(suffix):
                continue
            pid = name[len(prefix) : len(name) - len(suffix) if suffix else None]
            if not pid.isdigit():
                continue
            if int(pid) != os.getpid() and not _pid_alive(int(pid)):
                _remove(entry)
                removed.append(entry)
            break
    return removed


def replace_into(tmp: str | Path, path: str | Path) -> Path:
    """Rename the finished ``tmp`` (a file or a folder) to ``path``. An existing folder at
    ``path`` is moved aside first and deleted after, since a rename cannot replace one."""
    tmp, path = Path(tmp), Path(path)
    old = None
    if tmp.is_dir() and path.is_dir():
        old = path.with_name(f".{path.name}.old{os.getpid()}")
        _remove(old)
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        _remove(old)
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix, so writers that infer the
    format from it, such as matplotlib, cv2 or numpy, still work); write it in the block.
    On a clean exit it is renamed to ``path``; on any exception it is deleted. The parent
    folder is created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    _remove(tmp)
    try:
        yield tmp
        replace_into(tmp, path)
    finally:
        _remove(tmp)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def save_figure(fig: Any, path: str | Path, dpi: int = 90) -> Path:
    """Save a matplotlib figure to ``path`` atomically and close it (also on failure)."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)
