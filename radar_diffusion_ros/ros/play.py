"""Play a rosbag2 into the live ROS 2 graph without rosbag2: rosbags reads, rclpy publishes.

The stored CDR bytes are published as they are (``Publisher.publish(bytes)`` is a raw
publish), so subscribers receive exactly what was recorded; nothing is deserialised. Timing
follows the bag's receive stamps, scaled by ``rate``. QoS follows what the recording offered
where the bag says so, else reliable/volatile, and ``/tf_static`` is always transient-local
(a late subscriber still gets the static transforms), as rosbag2 does.
"""

from __future__ import annotations

import contextlib
import importlib
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.topics import TF_STATIC_TOPIC

__all__ = [
    "BagPlayer",
    "PlaySummary",
    "message_class",
    "playback_qos",
    "require_rclpy",
    "ros_node",
    "stop_on_signals",
]

LATCHED_TOPICS = (TF_STATIC_TOPIC,)
DEFAULT_DEPTH = 10


def message_class(msgtype: str) -> type:
    """``pkg/msg/Type`` -> the rclpy message class (its rosidl Python module must be installed)."""
    pkg, sep, name = msgtype.rpartition("/")
    if not sep or not pkg or not name:
        raise InputError(f"message type {msgtype!r}: expected pkg/msg/Type")
    try:
        return getattr(importlib.import_module(pkg.replace("/", ".")), name)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"message type {msgtype}: no rosidl Python module installed") from exc


def require_rclpy() -> None:
    """InputError saying how to get rclpy, instead of an ImportError traceback."""
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        raise InputError(
            "this needs ROS 2 Jazzy's rclpy: pip install '.[ros]', or source "
            f"/opt/ros/jazzy/setup.bash ({exc})"
        ) from exc


@contextlib.contextmanager
def ros_node(name: str, domain_id: int | None = None) -> Iterator[Any]:
    """A node in a ROS context of its own (on ``domain_id``, default: $ROS_DOMAIN_ID), shut
    down on exit. A non-default context gets no rclpy signal handlers, so the caller decides
    what SIGINT and SIGTERM do."""
    require_rclpy()
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node(name, context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


@contextlib.contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An Event set by SIGINT or SIGTERM (instead of raising), so the work in progress can
    finish cleanly; the previous handlers come back on exit."""
    stop = threading.Event()
    signums = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in signums}
    try:
        yield stop
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@dataclass
class PlaySummary:
    """Messages published per topic, completed passes over the bag, and wall seconds."""

    messages: dict[str, int] = field(default_factory=dict)
    loops: int = 0
    seconds: float = 0.0
    stopped: bool = False  # ended by ``stop`` rather than by the end of the bag


def playback_qos(topic: str, offered: Sequence[Any], count: int) -> Any:
    """QoS for republishing ``topic``: reliable unless every recorded publisher was best
    effort, transient-local when every one was (or for /tf_static), keeping enough history
    that a late subscriber to a latched topic gets all its messages."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    names = [(q.reliability.name, q.durability.name) for q in offered]
    best_effort = bool(names) and all(r == "BEST_EFFORT" for r, _ in names)
    latched = topic in LATCHED_TOPICS or (
        bool(names) and all(d == "TRANSIENT_LOCAL" for _, d in names)
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(DEFAULT_DEPTH, min(count, 1000)) if latched else DEFAULT_DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class BagPlayer:
    """Publishers for a bag's topics on ``node``; ``play`` sends the messages in time order.

    Publishing needs no executor: the middleware's own threads do discovery and delivery.
    """

    def __init__(self, node: Any, bag: str | Path, topics: Sequence[str] | None = None) -> None:
        from rosbags.highlevel import AnyReader

        self.bag = Path(bag)
        self._node = node
        self.publishers: dict[str, Any] = {}
        self.skipped: dict[str, str] = {}  # topic -> why it is not played
        if not self.bag.exists():
            raise DatasetError(f"{self.bag}: no such bag")
        try:
            self._reader = AnyReader([self.bag])
            self._reader.open()
        except Exception as exc:  # rosbags raises several unrelated types for bad bags
            raise DatasetError(f"{self.bag}: not a readable rosbag2 ({exc})") from exc
        conns = self._reader.connections
        available = sorted({c.topic for c in conns})
        if topics:
            wanted = {node.resolve_topic_name(t) for t in topics}
            missing = sorted(wanted - set(available))
            if missing:
                self._reader.close()
                raise InputError(
                    f"{self.bag}: no topic {', '.join(missing)}; it has {', '.join(available)}"
                )
            conns = [c for c in conns if c.topic in wanted]
        self.connections = conns
        try:
            for topic in sorted({c.topic for c in conns}):
                same = [c for c in conns if c.topic == topic]
                types = {c.msgtype for c in same}
                if len(types) > 1:
                    raise InputError(f"{self.bag}: topic {topic} has several types {sorted(types)}")
                msgtype = types.pop()
                try:
                    cls = message_class(msgtype)
                except InputError as exc:
                    if topics:  # asked for by name: say so
                        raise InputError(f"{self.bag}: cannot play {topic}: {exc}") from exc
                    self.skipped[topic] = str(exc)
                    continue
                offered = [q for c in same for q in getattr(c.ext, "offered_qos_profiles", [])]
                qos = playback_qos(topic, offered, sum(c.msgcount for c in same))
                self.publishers[topic] = node.create_publisher(cls, topic, qos)
            self.connections = [c for c in conns if c.topic in self.publishers]
        except BaseException:
            self.close()
            raise

    def wait_for_subscribers(
        self,
        counts: Mapping[str, int],
        timeout: float = 30.0,
        stop: threading.Event | None = None,
        settle: float = 0.5,
    ) -> None:
        """Block until each topic's publisher has matched at least ``counts[topic]``
        subscriptions, then ``settle`` seconds more: the publisher sees a match before the
        subscriber has matched it back, and a volatile subscriber loses what comes earlier."""
        if not counts:
            return
        end = time.monotonic() + timeout
        for topic, n in counts.items():
            key = self._node.resolve_topic_name(topic)
            if key not in self.publishers:
                raise InputError(f"{self.bag}: cannot wait for {topic}: it is not played")
            while self.publishers[key].get_subscription_count() < n:
                if stop is not None and stop.is_set():
                    return
                if time.monotonic() > end:
                    got = self.publishers[key].get_subscription_count()
                    raise InputError(
                        f"{key}: {got} of {n} subscriber(s) after {timeout:g} s of waiting"
                    )
                time.sleep(0.02)
        if stop is not None:
            stop.wait(settle)
        else:
            time.sleep(settle)

    def play(
        self,
        rate: float = 1.0,
        loop: bool = False,
        start_delay: float = 0.0,
        stop: threading.Event | None = None,
        progress: bool = False,
        before_publish: Callable[[str], None] | None = None,
    ) -> PlaySummary:
        """Publish every message at its recorded time offset divided by ``rate``; with
        ``loop``, start over at the end until ``stop`` is set. Late messages are sent at
        once (playback never skips; it catches up). ``before_publish(topic)`` runs just
        before each message goes out: a caller can hold playback back there (pacing)."""
        from tqdm import tqdm

        if not rate > 0:
            raise InputError(f"rate must be > 0, got {rate}")
        if start_delay < 0:
            raise InputError(f"start delay must be >= 0, got {start_delay}")
        stop = stop or threading.Event()
        summary = PlaySummary(messages={t: 0 for t in self.publishers})
        total = sum(c.msgcount for c in self.connections)
        if total == 0:
            return summary
        t_start = time.monotonic()
        if stop.wait(start_delay):
            summary.stopped = True
            return summary
        with tqdm(total=total, desc="play", unit="msg", disable=not progress) as bar:
            while not stop.is_set():
                wall0, bag0 = time.monotonic(), None
                for conn, stamp, raw in self._reader.messages(connections=self.connections):
                    bag0 = stamp if bag0 is None else bag0
                    delay = wall0 + (stamp - bag0) / 1e9 / rate - time.monotonic()
                    if (delay > 0 and stop.wait(delay)) or stop.is_set():
                        break
                    if before_publish is not None:
                        before_publish(conn.topic)
                    self.publishers[conn.topic].publish(bytes(raw))
                    summary.messages[conn.topic] += 1
                    bar.update()
                else:
                    summary.loops += 1
                    if loop:
                        bar.reset()
                        continue
                    break
            summary.stopped = stop.is_set()
        summary.seconds = time.monotonic() - t_start
        return summary

    def wait_for_acks(self, timeout: float = 5.0) -> list[str]:
        """Block until every reliable publisher's messages are acknowledged by every matched
        subscription (at most ``timeout`` s in all), as rosbag2's ``--wait-for-all-acked``:
        closing a publisher drops what is still in flight. Returns the topics not acked."""
        from rclpy.duration import Duration
        from rclpy.qos import ReliabilityPolicy

        if not timeout >= 0:
            raise InputError(f"ack timeout must be >= 0 s, got {timeout}")
        end = time.monotonic() + timeout
        unacked = []
        for topic, pub in self.publishers.items():
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                continue  # best effort is never acknowledged
            left = max(0.0, end - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                unacked.append(topic)
        return unacked

    def close(self) -> None:
        """Destroy the publishers and close the bag."""
        for pub in self.publishers.values():
            self._node.destroy_publisher(pub)
        self.publishers = {}
        self._reader.close()
