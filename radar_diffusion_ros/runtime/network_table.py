"""Which network of a model file runs for a frame: one flat table, read once at load.

A model file may hold several networks (each with its own embedded config and operating
point) because the buffer's fill and the radar's mount are known before each call: a network
trained for full buffers, one for a high mount, one for the real drives of that mount. The
file says which runs where in one table of :class:`NetworkRoute` rows; the first row whose
frame range holds the buffer's fill and whose mount range holds the radar's height wins.
Files of the earlier nested layout (``inference.route_from_frames`` / ``route_from_mount``
with a ``full_buffer.ts`` inside) are converted to the same table at load
(:func:`table_from_nested`). Pure: no torch, no files.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from radar_diffusion_ros.errors import ModelError

__all__ = [
    "NetworkRoute",
    "check_table",
    "select",
    "table_from_function",
    "table_from_json",
    "table_from_nested",
    "table_text",
    "table_to_json",
]


@dataclass(frozen=True)
class NetworkRoute:
    """Network ``network`` (0: the file's outer one) runs for buffers of ``frames[0]`` to
    ``frames[1]`` radar frames (inclusive) from a radar ``mount[0]`` (inclusive) to
    ``mount[1]`` (exclusive; inf: no limit) m above the ground. ``name`` says what it is.
    ``newest``: the network is fed the buffer's newest frame alone (where no network of the
    file uses the history well: on real Astyx drives every one did worse with it,
    docs/decisions.md)."""

    network: int
    frames: tuple[int, int]
    mount: tuple[float, float]
    name: str = ""
    newest: bool = False

    def holds(self, frames: int, mount: float) -> bool:
        return self.frames[0] <= frames <= self.frames[1] and self.mount[0] <= mount < self.mount[1]

    def text(self) -> str:
        lo, hi = self.frames
        fill = f"{lo} frame{'s' if hi > 1 else ''}" if lo == hi else f"{lo}-{hi} frames"
        m0, m1 = self.mount
        if m0 == 0 and math.isinf(m1):
            where = "any mount"
        elif m0 == 0:
            where = f"below {m1:g} m"
        elif math.isinf(m1):
            where = f"from {m0:g} m"
        else:
            where = f"{m0:g}-{m1:g} m"
        alone = ", the newest frame alone" if self.newest else ""
        named = f" ({self.name})" if self.name else ""
        return f"{fill}, {where}: network {self.network}{alone}{named}"


def check_table(table: Sequence[NetworkRoute], networks: int, num_frames: int) -> None:
    """ModelError unless every fill 1..``num_frames`` at every mount has a row, every row
    names one of the ``networks`` networks, and a row that feeds the newest frame alone names
    the network the table runs for one frame at its mounts (so "the newest frame alone" is
    what a single frame gets, whichever fill it came from)."""
    for r in table:
        if not 0 <= r.network < networks:
            raise ModelError(f"network table: row {r} names network {r.network} of {networks}")
        if not (1 <= r.frames[0] <= r.frames[1]) or not (0 <= r.mount[0] < r.mount[1]):
            raise ModelError(f"network table: row {r} has an empty frame or mount range")
    cuts = sorted({0.0, *(m for r in table for m in r.mount if math.isfinite(m))})
    for mount in cuts:
        for n in range(1, num_frames + 1):
            if not any(r.holds(n, mount) for r in table):
                raise ModelError(f"network table: no network for {n} frames at {mount:g} m")
            row = select(table, n, mount)
            if row.newest and select(table, 1, mount).network != row.network:
                raise ModelError(
                    f"network table: {n} frames at {mount:g} m run network {row.network} on the "
                    f"newest frame alone, but one frame there runs network "
                    f"{select(table, 1, mount).network}"
                )


def select(table: Sequence[NetworkRoute], frames: int, mount: float) -> NetworkRoute:
    """The row that runs a buffer of ``frames`` frames from a radar ``mount`` m up."""
    for r in table:
        if r.holds(frames, mount):
            return r
    raise ModelError(f"network table: no network for {frames} frames at {mount:g} m")


def table_from_nested(
    routes: Sequence[tuple[int, float]], num_frames: int
) -> tuple[NetworkRoute, ...]:
    """The table of a nested file whose network k routes away (to k + 1) from
    ``routes[k] = (route_from_frames, route_from_mount)`` on (0: never; the last network has
    none): evaluated at every fill and between the mount cuts, equal neighbours merged."""

    def rule(frames: int, mount: float) -> tuple[int, str, bool]:
        k = 0
        while k < len(routes):
            by_frames, by_mount = routes[k]
            if not ((0 < by_frames <= frames) or (0 < by_mount <= mount)):
                break
            k += 1
        return k, "", False

    return table_from_function(rule, num_frames, [m for _, m in routes if m > 0])


def table_from_function(
    rule: Callable[[int, float], tuple[int, str, bool]],
    num_frames: int,
    cuts: Sequence[float],
) -> tuple[NetworkRoute, ...]:
    """The table of a routing rule ``rule(frames, mount) -> (network, name, newest)`` that
    changes only at the mount ``cuts``: evaluated at every fill between them, equal
    neighbours merged."""
    edges = [*sorted({0.0, *cuts}), math.inf]
    rows: list[NetworkRoute] = []
    for m0, m1 in itertools.pairwise(edges):
        start = 1
        for n in range(1, num_frames + 1):
            what = rule(n, m0)
            if n == num_frames or rule(n + 1, m0) != what:
                rows.append(NetworkRoute(what[0], (start, n), (m0, m1), what[1], what[2]))
                start = n + 1
    return tuple(rows)


def table_to_json(table: Sequence[NetworkRoute]) -> list[dict[str, Any]]:
    return [
        {"network": r.network, "frames": list(r.frames), "name": r.name, "newest": r.newest,
         "mount": [r.mount[0], None if math.isinf(r.mount[1]) else r.mount[1]]}
        for r in table
    ]  # fmt: skip


def table_from_json(rows: Any, what: str) -> tuple[NetworkRoute, ...]:
    """Rows of a file's table; ModelError naming ``what`` for a malformed one."""
    num: Callable[[Any], float] = lambda v: math.inf if v is None else float(v)  # noqa: E731
    try:
        return tuple(
            NetworkRoute(int(r["network"]), (int(r["frames"][0]), int(r["frames"][1])),
                         (float(r["mount"][0]), num(r["mount"][1])), str(r.get("name", "")),
                         bool(r.get("newest", False)))
            for r in rows
        )  # fmt: skip
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise ModelError(f"{what}: malformed network table ({exc!r})") from None


def table_text(table: Sequence[NetworkRoute]) -> str:
    """The table in words, one row after the other (the node's diagnostics)."""
    return "; ".join(r.text() for r in table)
