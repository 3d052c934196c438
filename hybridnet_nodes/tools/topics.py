"""``hybridnet-topics``: list the topics of the ROS 2 graph with their types.

Like ``ros2 topic list -t``: one ``topic [type]`` line per topic, sorted by name.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from hybridnet_nodes.dds import ensure_loopback_profile


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hybridnet-topics``."""
    parser = argparse.ArgumentParser(
        prog="hybridnet-topics", description="List the ROS 2 topics with their types."
    )
    parser.add_argument(
        "--wait-s",
        type=float,
        default=1.5,
        help="seconds to wait for discovery before listing (default: 1.5)",
    )
    parser.add_argument(
        "--no-types", action="store_true", help="print topic names only, without [type]"
    )
    return parser


def format_topics(names_and_types: Sequence[tuple[str, Sequence[str]]], types: bool = True) -> str:
    """``topic [type]`` lines, sorted by topic name.

    Parameters
    ----------
    names_and_types
        As returned by ``Node.get_topic_names_and_types()``.
    types
        Append ``[type, ...]`` to each name.

    Returns
    -------
    str
        One line per topic, each ending in a newline (empty for no topics).
    """
    lines = []
    for name, type_names in sorted(names_and_types, key=lambda item: item[0]):
        lines.append(f"{name} [{', '.join(type_names)}]" if types else name)
    return "".join(line + "\n" for line in lines)


def wait_for_graph(node: Any, wait_s: float, settle_s: float = 0.5) -> list[Any]:
    """The node's view of the topics after discovery has had ``wait_s`` seconds.

    The graph fills in asynchronously and there is no "discovery done" signal; so wait
    ``wait_s``, and longer while it still changes (until it has been stable ``settle_s``,
    at most ``wait_s + 4 * settle_s`` in all), since a late answer often has company.

    Parameters
    ----------
    node
        An rclpy node.
    wait_s
        Minimum wait.
    settle_s
        Quiet time after the last change.

    Returns
    -------
    list
        ``node.get_topic_names_and_types()`` at the end of the wait.
    """
    start = time.monotonic()
    wait_s = max(wait_s, 0.0)
    current = node.get_topic_names_and_types()
    changed = start
    while True:
        now = time.monotonic()
        if now - start >= wait_s and (
            now - changed >= settle_s or now - start >= wait_s + 4 * settle_s
        ):
            return current
        time.sleep(0.05)
        latest = node.get_topic_names_and_types()
        if latest != current:
            current, changed = latest, time.monotonic()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hybridnet-topics``.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``); ``--ros-args``
        and what follows go to rclpy.

    Returns
    -------
    int
        0 on success, 130 when interrupted.
    """
    # Before rclpy.init: DDS must never leave loopback unless the user says so.
    ensure_loopback_profile()
    import rclpy
    from rclpy.context import Context
    from rclpy.utilities import remove_ros_args

    args_all = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(remove_ros_args(args_all))
    context = Context()
    rclpy.init(args=args_all, context=context)
    try:
        node = rclpy.create_node(
            "hybridnet_topics", context=context, start_parameter_services=False
        )
        try:
            names_and_types = wait_for_graph(node, args.wait_s)
        finally:
            node.destroy_node()
    except KeyboardInterrupt:
        return 130
    finally:
        if context.ok():
            rclpy.shutdown(context=context)
    sys.stdout.write(format_topics(names_and_types, types=not args.no_types))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
