"""Record live ROS 2 topics into a rosbag2 without rosbag2: raw rclpy subscriptions, rosbags.

Each requested topic is subscribed once a publisher of it appears (types come from the graph,
QoS adapts to the publishers' offers, as rosbag2 does); the serialized CDR bytes are written
unchanged with their receive time. The bag grows under a hidden temporary name beside OUT
and is renamed only when the writer has closed cleanly, so OUT is always a complete bag.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from radar_diffusion_ros.bags.writing import AtomicBag
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.ros.play import message_class

__all__ = ["BagRecorder", "RecordSummary", "subscription_qos"]

DISCOVERY_PERIOD_S = 0.1


@dataclass
class RecordSummary:
    """What a recording wrote: messages per subscribed topic, and topics never seen."""

    out: Path
    messages: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    never_seen: list[str] = field(default_factory=list)
    unsupported: dict[str, str] = field(default_factory=dict)  # topic -> why not recorded


def subscription_qos(publisher_qos: Sequence[Any], depth: int) -> Any:
    """A subscription QoS every current publisher is compatible with: reliable only if all
    publishers are reliable, transient-local only if all are (then the latched samples
    arrive too)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in publisher_qos)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in publisher_qos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _offered(qos: Any) -> Any:
    """rclpy QoSProfile -> the rosbags Qos stored as a connection's offered profile."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def t(d: Any) -> QosTime:
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return QosTime(sec=sec, nsec=nsec)

    return Qos(
        history=QosHistory[qos.history.name],
        depth=int(qos.depth),
        reliability=QosReliability[qos.reliability.name],
        durability=QosDurability[qos.durability.name],
        deadline=t(qos.deadline),
        lifespan=t(qos.lifespan),
        liveliness=QosLiveliness[qos.liveliness.name],
        liveliness_lease_duration=t(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


class BagRecorder:
    """Subscribes ``topics`` on ``node`` as they appear and writes them to a bag at ``out``.

    Needs the node to be spun (a discovery timer and the subscriptions run there). Call
    ``close`` once spinning has stopped: it closes the writer and moves the bag into place.
    """

    def __init__(
        self,
        node: Any,
        out: str | Path,
        topics: Sequence[str],
        storage: str = "mcap",
        depth: int = 100,
        on_subscribe: Callable[[str, str], None] | None = None,
    ) -> None:
        from rosbags.typesys import Stores, get_typestore

        if not topics:
            raise InputError("record: no topic given")
        self._bag = AtomicBag(out, storage)  # checks the storage and that out is free
        self.out = self._bag.out
        self._node = node
        self._depth = int(depth)
        self._on_subscribe = on_subscribe
        self._topics = [node.resolve_topic_name(t) for t in topics]
        self._ts = get_typestore(Stores.ROS2_JAZZY)
        self._lock = threading.Lock()
        self._subs: dict[str, Any] = {}
        self._conns: dict[str, Any] = {}
        self.summary = RecordSummary(out=self.out)
        self._writer = self._bag.open()
        self._closed = False
        self._timer = node.create_timer(DISCOVERY_PERIOD_S, self.discover)
        self.discover()

    @property
    def subscribed(self) -> list[str]:
        return sorted(self._subs)

    def discover(self) -> None:
        """Subscribe every requested topic that now has a publisher."""
        if self._closed:
            return
        graph = dict(self._node.get_topic_names_and_types())
        for topic in self._topics:
            if topic in self._subs or topic in self.summary.unsupported or topic not in graph:
                continue
            pubs = self._node.get_publishers_info_by_topic(topic)
            if not pubs:  # only subscribers so far: wait, so the QoS can match the publishers
                continue
            msgtype = graph[topic][0]
            if len(graph[topic]) > 1:
                self._node.get_logger().warning(
                    f"{topic} has several types {graph[topic]}: recording {msgtype}"
                )
            try:
                if msgtype not in self._ts.types:
                    raise InputError(f"type {msgtype} is not in the ROS 2 Jazzy typestore")
                cls = message_class(msgtype)
            except InputError as exc:  # keep recording the others; reported at close
                self.summary.unsupported[topic] = str(exc)
                self._node.get_logger().error(f"not recording {topic}: {exc}")
                continue
            qos = subscription_qos([p.qos_profile for p in pubs], self._depth)
            with self._lock:
                self._conns[topic] = self._writer.add_connection(
                    topic, msgtype, typestore=self._ts, offered_qos_profiles=[_offered(qos)]
                )
            self.summary.messages[topic] = 0
            self.summary.types[topic] = msgtype
            self._subs[topic] = self._node.create_subscription(
                cls,
                topic,
                lambda raw, topic=topic: self._write(topic, raw),
                qos,
                raw=True,
            )
            if self._on_subscribe is not None:
                self._on_subscribe(topic, msgtype)

    def _write(self, topic: str, raw: bytes) -> None:
        stamp = self._node.get_clock().now().nanoseconds
        with self._lock:
            if self._closed:
                return
            self._writer.write(self._conns[topic], stamp, raw)
            self.summary.messages[topic] += 1

    def close(self) -> RecordSummary:
        """Stop subscribing, close the writer, rename the bag to ``out``."""
        if self._closed:
            return self.summary
        with self._lock:
            self._closed = True
        self._node.destroy_timer(self._timer)
        for sub in self._subs.values():
            self._node.destroy_subscription(sub)
        self._bag.commit()
        self.summary.never_seen = [
            t for t in self._topics if t not in self._subs and t not in self.summary.unsupported
        ]
        return self.summary

    def abort(self) -> None:
        """Throw the partial bag away (after an error)."""
        with self._lock:
            self._closed = True
        self._bag.discard()


def spin_until(
    node: Any,
    stop: threading.Event,
    duration: float | None = None,
) -> None:
    """Spin ``node`` until ``stop`` is set, ``duration`` wall seconds pass, or its context
    shuts down."""
    import time

    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    end = None if duration is None else time.monotonic() + duration
    try:
        while not stop.is_set() and node.context.ok():
            if end is not None and time.monotonic() >= end:
                break
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(node)
        executor.shutdown()
