"""``hybridnet-record``: record the hybridnet graph's topics into an MCAP file.

Like ``ros2 bag record -s mcap``: the file follows the MCAP ``ros2`` profile (CDR messages,
``ros2msg`` schemas whose text is the message definition with its dependencies appended,
as rosbag2 writes them), so Foxglove, ``ros2 bag`` and ``mcap_ros2.reader`` read it.

By default every ``/hybridnet/*`` topic and ``/diagnostics`` that discovery finds is
recorded, including topics that appear while recording (the per-UAV paths appear once the
fleet is planned). Each subscription copies its publishers' reliability and durability
(:func:`hybridnet_nodes.tools.echo.choose_qos`), so the latched plan is recorded even when
it was published before the recorder started. Messages are taken serialized (the CDR
bytes ``rclpy.serialization.serialize_message`` would produce) and written unchanged.
Recording stops on SIGINT / SIGTERM or after ``--duration-s``; then a summary of the
messages per topic is printed.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hybridnet_nodes.dds import ensure_loopback_profile
from hybridnet_nodes.tools.echo import EchoError, choose_qos, get_message_class, normalize_type_name

#: Default selection: the hybridnet graph and its diagnostics.
DEFAULT_PREFIX = "/hybridnet/"
DEFAULT_TOPICS = ("/diagnostics",)
#: Subscription depth: a burst between two spins (diagnostics of six nodes) is not dropped.
QUEUE_DEPTH = 100
#: How often the graph is searched for new topics while recording, seconds.
DISCOVERY_PERIOD_S = 0.5

#: The separator rosbag2 puts between a definition and each dependency's definition.
DEFINITION_SEPARATOR = "=" * 80 + "\n"

_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip
_ARRAY = re.compile(r"\[[^\]]*\]$")
_BOUND = re.compile(r"<=\d+$")
_CONSTANT = re.compile(r"[A-Za-z_]\w*\s*=")


class RecordError(Exception):
    """A user-facing failure: unknown type, missing definition, unusable output file."""


# --- message definitions ----------------------------------------------------------------


def interface_prefixes() -> list[Path]:
    """Install prefixes that may hold ``share/<pkg>/msg/*.msg``.

    ``$AMENT_PREFIX_PATH`` (a sourced ROS 2) first, then this Python's prefix: the PyPI ROS 2
    wheels install their interface files under ``<venv>/share``.
    """
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for p in (sys.prefix, sys.base_prefix):
        if Path(p) not in prefixes:
            prefixes.append(Path(p))
    return prefixes


def find_msg_file(package: str, name: str, prefixes: Sequence[Path] | None = None) -> Path:
    """``share/<package>/msg/<name>.msg`` under the first prefix that has it.

    Raises
    ------
    RecordError
        No prefix has it.
    """
    searched = list(interface_prefixes() if prefixes is None else prefixes)
    for prefix in searched:
        candidate = prefix / "share" / package / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    where = ", ".join(str(p) for p in searched)
    raise RecordError(f"no definition of {package}/msg/{name} (share/{package}/msg in {where})")


def field_types(text: str, package: str) -> list[tuple[str, str]]:
    """The non-primitive field types of a ``.msg`` text, as ``(package, Type)`` in order.

    Constants (``TYPE NAME=value``) are primitive and skipped; ``Type`` without a package
    is of ``package`` (``Header`` is ``std_msgs/Header``, as in ROS 1 style files).
    """
    found: list[tuple[str, str]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        tokens = line.split(None, 1)
        if len(tokens) < 2 or _CONSTANT.match(tokens[1]):
            continue  # blank, comment, or a constant
        base = _BOUND.sub("", _ARRAY.sub("", tokens[0]))
        if base in _PRIMITIVES:
            continue
        parts = base.split("/")
        if len(parts) == 1:
            dep = ("std_msgs", "Header") if base == "Header" else (package, base)
        else:
            dep = (parts[0], parts[-1])  # pkg/Type or pkg/msg/Type
        if dep not in found:
            found.append(dep)
    return found


def message_definition(type_name: str, prefixes: Sequence[Path] | None = None) -> str:
    """The full ``ros2msg`` definition of a type, dependencies appended rosbag2's way.

    Parameters
    ----------
    type_name
        ``pkg/msg/Type`` or ``pkg/Type``.
    prefixes
        Install prefixes to search (default: :func:`interface_prefixes`).

    Returns
    -------
    str
        The type's ``.msg`` text, then for every type it uses (depth first, each once) a
        line of 80 ``=``, ``MSG: pkg/Type`` and that type's ``.msg`` text.

    Raises
    ------
    RecordError
        A ``.msg`` file of the type or one of its dependencies is not installed.
    """
    try:
        package, _, name = normalize_type_name(type_name)
    except EchoError as exc:
        raise RecordError(str(exc)) from exc
    texts: dict[tuple[str, str], str] = {}

    def visit(key: tuple[str, str]) -> None:
        if key in texts:
            return
        texts[key] = find_msg_file(*key, prefixes=prefixes).read_text()
        for dep in field_types(texts[key], key[0]):
            visit(dep)

    visit((package, name))
    root, *deps = texts.items()
    parts = [root[1].rstrip("\n") + "\n"]
    for (pkg, dep), text in deps:
        parts.append(f"{DEFINITION_SEPARATOR}MSG: {pkg}/{dep}\n{text.rstrip(chr(10))}\n")
    return "".join(parts)


# --- recording --------------------------------------------------------------------------


def selected(topic: str, topics: Sequence[str] | None) -> bool:
    """Whether ``topic`` is recorded: listed in ``topics``, or by default a hybridnet topic."""
    if topics is not None:
        return topic in topics
    return topic.startswith(DEFAULT_PREFIX) or topic in DEFAULT_TOPICS


@dataclass
class _Channel:
    channel_id: int
    type_name: str
    count: int = 0


class McapRecorder:
    """Subscribe to the selected topics of a node's graph and write them into an MCAP file.

    Parameters
    ----------
    node
        The rclpy node that subscribes.
    output
        The MCAP file (overwritten).
    topics
        Exact topic names, or ``None`` for the default selection (:func:`selected`).
    """

    def __init__(self, node: Any, output: Path, topics: Sequence[str] | None = None) -> None:
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from mcap.writer import CompressionType, Writer

        self._node = node
        self._topics = topics
        self._schema_encoding = SchemaEncoding.ROS2
        self._message_encoding = MessageEncoding.CDR
        self._file = open(output, "wb")  # closed in finish()
        # mcap_ros2's Writer would re-encode message objects with its own CDR encoder;
        # the wire bytes are already CDR, so the plain MCAP writer stores them unchanged.
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="hybridnet-record")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._skipped: dict[str, str] = {}
        self._lock = threading.Lock()
        self._finished = False

    @property
    def counts(self) -> dict[str, tuple[str, int]]:
        """Topic -> (type, messages written), for every subscribed topic."""
        return {t: (c.type_name, c.count) for t, c in self._channels.items()}

    @property
    def skipped(self) -> dict[str, str]:
        """Selected topics that could not be recorded, with the reason."""
        return dict(self._skipped)

    def discover(self) -> list[str]:
        """Subscribe to selected topics that have a publisher now; the newly subscribed."""
        new = []
        for topic, types in self._node.get_topic_names_and_types():
            if (
                topic in self._channels
                or topic in self._skipped
                or not selected(topic, self._topics)
            ):
                continue
            publishers = self._node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: the publisher's QoS is not known yet
            if len(types) != 1:
                self._skip(topic, f"several types {types}")
                continue
            try:
                self._subscribe(topic, types[0], [p.qos_profile for p in publishers])
            except (RecordError, EchoError) as exc:
                self._skip(topic, str(exc))
                continue
            new.append(topic)
        return new

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped[topic] = reason
        print(f"hybridnet-record: not recording {topic}: {reason}", file=sys.stderr)

    def _subscribe(self, topic: str, type_name: str, qos: Sequence[Any]) -> None:
        msg_class = get_message_class(type_name)
        if type_name not in self._schemas:
            text = message_definition(type_name)
            self._schemas[type_name] = self._writer.register_schema(
                type_name, self._schema_encoding, text.encode()
            )
        channel_id = self._writer.register_channel(
            topic, self._message_encoding, self._schemas[type_name]
        )
        channel = _Channel(channel_id, type_name)
        self._channels[topic] = channel
        self._node.create_subscription(
            msg_class,
            topic,
            lambda data: self._write(channel, data),
            choose_qos(qos, depth=QUEUE_DEPTH),
            raw=True,  # the serialized CDR bytes, without a decode and re-encode
        )

    def _write(self, channel: _Channel, data: bytes) -> None:
        now = time.time_ns()
        with self._lock:
            if self._finished:
                return
            self._writer.add_message(
                channel_id=channel.channel_id,
                log_time=now,
                publish_time=now,
                sequence=channel.count,
                data=data,
            )
            channel.count += 1

    def finish(self) -> None:
        """Write the MCAP summary and close the file (idempotent)."""
        with self._lock:
            if self._finished:
                return
            self._finished = True
            self._writer.finish()
            self._file.close()


def format_summary(counts: dict[str, tuple[str, int]], duration_s: float) -> str:
    """``topic [type]: N messages`` lines sorted by topic, then the total."""
    lines = [f"{t} [{ty}]: {n} messages" for t, (ty, n) in sorted(counts.items())]
    total = sum(n for _, n in counts.values())
    lines.append(f"total: {total} messages on {len(counts)} topics in {duration_s:.1f} s")
    return "".join(line + "\n" for line in lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hybridnet-record``."""
    parser = argparse.ArgumentParser(
        prog="hybridnet-record", description="Record ROS 2 topics into an MCAP file."
    )
    parser.add_argument("output", type=Path, help="the MCAP file to write, e.g. run.mcap")
    parser.add_argument(
        "--topics",
        nargs="+",
        help=f"topics to record (default: every {DEFAULT_PREFIX}* topic and /diagnostics)",
    )
    parser.add_argument(
        "--duration-s", type=float, help="stop after T seconds (default: until Ctrl-C)"
    )
    parser.add_argument(
        "--force", action="store_true", help="overwrite the output file if it exists"
    )
    return parser


def record(args: argparse.Namespace, ros_args: Sequence[str], stop: threading.Event) -> int:
    """Record until ``stop`` is set or the duration is over; the body of :func:`main`.

    Raises
    ------
    RecordError
        The output file exists (without ``--force``) or its folder is missing.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    out: Path = args.output
    if out.exists() and not args.force:
        raise RecordError(f"{out} exists (use --force to overwrite)")
    if not out.parent.is_dir():
        raise RecordError(f"folder {out.parent} does not exist")
    topics = None if args.topics is None else [_absolute(t) for t in args.topics]
    context = Context()
    # Our own SIGINT handler stops the loop; rclpy's would shut the context mid-write.
    rclpy.init(args=list(ros_args), context=context, signal_handler_options=SignalHandlerOptions.NO)
    recorder = None
    start = time.monotonic()
    try:
        node = rclpy.create_node(
            "hybridnet_record", context=context, start_parameter_services=False
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        recorder = McapRecorder(node, out, topics)
        deadline = None if args.duration_s is None else start + args.duration_s
        next_discovery = start
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            if time.monotonic() >= next_discovery:
                for topic in recorder.discover():
                    print(f"hybridnet-record: recording {topic}", file=sys.stderr, flush=True)
                next_discovery = time.monotonic() + DISCOVERY_PERIOD_S
            executor.spin_once(timeout_sec=0.05)
        executor.remove_node(node)
        node.destroy_node()
    finally:
        if recorder is not None:
            recorder.finish()
        if context.ok():
            rclpy.shutdown(context=context)
    counts = recorder.counts
    for topic in topics or ():
        counts.setdefault(topic, ("not found", 0))
    sys.stdout.write(format_summary(counts, time.monotonic() - start))
    sys.stdout.flush()
    return 0


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hybridnet-record``.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``); ``--ros-args``
        and what follows go to rclpy.

    Returns
    -------
    int
        0 after a requested stop (duration, SIGINT, SIGTERM); 1 on a usage failure
        (existing output, missing folder).
    """
    # Before rclpy.init: DDS must never leave loopback unless the user says so.
    ensure_loopback_profile()
    from rclpy.utilities import remove_ros_args

    args_all = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(remove_ros_args(args_all))
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return record(args, args_all, stop)
    except RecordError as exc:
        print(f"hybridnet-record: {exc}", file=sys.stderr)
        return 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
