"""`radar-diffusion record`: record live ROS 2 topics into a rosbag2 (no rosbag2 needed)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "record",
        help="record live ROS 2 topics into a rosbag2 (mcap or sqlite3) until Ctrl-C",
        description=(
            "Subscribes each TOPIC as soon as a publisher of it appears (type from the graph, "
            "QoS adapted to the publishers) and stores the serialized messages unchanged, "
            "stamped with their receive time. Stops on Ctrl-C, SIGTERM or after --duration; "
            "OUT appears only once the bag is closed, so it is always complete."
        ),
    )
    p.add_argument("out", metavar="OUT", help="output bag folder (must not exist)")
    p.add_argument("--topics", nargs="+", required=True, metavar="TOPIC", help="topics to record")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="default mcap")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument("--qos-depth", type=int, default=100, help="subscription queue depth")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.ros.play import ros_node, stop_on_signals
    from radar_diffusion_ros.ros.record import BagRecorder, spin_until

    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration must be > 0, got {args.duration}")

    def subscribed(topic: str, msgtype: str) -> None:
        print(f"subscribed {topic} ({msgtype})", flush=True)

    with stop_on_signals() as stop, ros_node("radar_diffusion_recorder") as node:
        recorder = BagRecorder(
            node, args.out, args.topics, args.storage, args.qos_depth, on_subscribe=subscribed
        )
        print(f"recording {len(args.topics)} topic(s) to {args.out}; Ctrl-C to stop", flush=True)
        try:
            spin_until(node, stop, args.duration)
        except BaseException:
            recorder.abort()
            raise
        summary = recorder.close()
    counts = ", ".join(f"{t} {n}" for t, n in summary.messages.items()) or "nothing"
    print(f"wrote {summary.out}: {counts}")
    for topic in summary.never_seen:
        print(f"{topic}: no publisher appeared; not recorded", file=sys.stderr)
    for topic, why in summary.unsupported.items():
        print(f"{topic}: not recorded: {why}", file=sys.stderr)
    return 0
