"""`radar-diffusion play`: publish a rosbag2 into the live ROS 2 graph (no rosbag2 needed)."""

from __future__ import annotations

import argparse

from radar_diffusion_ros.commands._bag_args import add_strict_argument, input_bag


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "play",
        help="publish a rosbag2's messages into ROS 2 with their recorded timing",
        description=(
            "Publishes the stored serialized messages unchanged (raw rclpy publishing) at their "
            "recorded time offsets divided by --rate. QoS: reliable and volatile unless the bag "
            "recorded other offers; /tf_static is transient-local. Ctrl-C stops playback."
        ),
    )
    p.add_argument("bag", metavar="BAG", help="rosbag2 folder (mcap or sqlite3)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1.0)")
    p.add_argument("--loop", action="store_true", help="start over at the end until Ctrl-C")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="only these")
    p.add_argument(
        "--start-delay", type=float, default=0.0, metavar="S", help="seconds before the first"
    )
    p.add_argument(
        "--wait-for",
        nargs="+",
        default=(),
        metavar="TOPIC",
        help="first wait (up to --wait-timeout) until each TOPIC has a subscriber",
    )
    p.add_argument("--wait-timeout", type=float, default=30.0, metavar="S")
    p.add_argument(
        "--ack-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="at the end, wait up to S s until reliable subscribers acknowledged everything",
    )
    add_strict_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.ros.play import BagPlayer, ros_node, stop_on_signals

    if not args.ack_timeout >= 0:  # checked before playing, not after the whole bag
        raise InputError(f"--ack-timeout must be >= 0 s, got {args.ack_timeout}")

    with (
        input_bag(args) as bag,
        stop_on_signals() as stop,
        ros_node("radar_diffusion_player") as node,
    ):
        player = BagPlayer(node, bag, topics=args.topics)
        for topic, why in player.skipped.items():
            print(f"not playing {topic}: {why}", file=sys.stderr)
        try:
            player.wait_for_subscribers(
                {t: 1 for t in args.wait_for}, timeout=args.wait_timeout, stop=stop
            )
            summary = player.play(
                rate=args.rate,
                loop=args.loop,
                start_delay=args.start_delay,
                stop=stop,
                progress=not args.quiet,
            )
            if not summary.stopped:
                for topic in player.wait_for_acks(args.ack_timeout):
                    print(f"{topic}: not every message acknowledged", file=sys.stderr)
        finally:
            player.close()
    counts = ", ".join(f"{t} {n}" for t, n in summary.messages.items())
    how = "stopped" if summary.stopped else "done"
    print(f"{how} after {summary.seconds:.1f} s, {summary.loops} full pass(es): {counts}")
    return 0
