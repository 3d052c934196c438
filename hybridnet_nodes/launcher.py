"""``hybridnet-launch``: start the hybridnet nodes, supervise them, stop them all together.

The PyPI ROS 2 wheels have no ``launch`` / ``launch_ros``, so this is the stack's own
launcher. By default every node runs as its own process, in its own process group so
that a shutdown reaches anything it spawned; ``--in-process`` runs the node classes in
this process on one ``MultiThreadedExecutor`` instead.

The nodes come from a registry, ``{name: ("module:Class", command)}``, where ``command``
is a console script name or an argv list. :data:`NODES` is the stack's registry;
``--registry MODULE:ATTR`` (or ``$HYBRIDNET_LAUNCH_REGISTRY``) swaps in another one.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from hybridnet_nodes.dds import ensure_loopback_profile, loopback_profile_env

#: Node name -> (``module:Class`` for ``--in-process``, console script or argv prefix).
NODES: dict[str, tuple[str, str | Sequence[str]]] = {
    "gd-registry": ("hybridnet_nodes.nodes.gd_registry:GdRegistryNode", "hybridnet-gd-registry"),
    "d2d-clustering": (
        "hybridnet_nodes.nodes.d2d_clustering:D2dClusteringNode",
        "hybridnet-d2d-clustering",
    ),
    "tdcc-election": (
        "hybridnet_nodes.nodes.tdcc_election:TdccElectionNode",
        "hybridnet-tdcc-election",
    ),
    "network-configurator": (
        "hybridnet_nodes.nodes.network_configurator:NetworkConfiguratorNode",
        "hybridnet-network-configurator",
    ),
    "uav-assignment": (
        "hybridnet_nodes.nodes.uav_assignment:UavAssignmentNode",
        "hybridnet-uav-assignment",
    ),
    "path-planner": (
        "hybridnet_nodes.nodes.path_planner:PathPlannerNode",
        "hybridnet-path-planner",
    ),
}

#: The nodes ``--sim-uavs`` adds: the EOC's ground station (and, with ``--report``, the
#: report that ends the run); the simulated fleet itself is a plain process
#: (:mod:`hybridnet_nodes.launch_sim`).
SIM_NODES: dict[str, tuple[str, str | Sequence[str]]] = {
    "mavlink-bridge": (
        "hybridnet_nodes.nodes.mavlink_bridge:MavlinkBridgeNode",
        "hybridnet-mavlink-bridge",
    ),
}
REPORT_NODE = "flight-report"
REPORT_ENTRY = ("hybridnet_nodes.nodes.flight_report:FlightReportNode", "hybridnet-flight-report")
SIM_FLEET = "sim-fleet"
SIM_FLEET_COMMAND = "hybridnet-sim-uav"

#: Environment variable naming a replacement registry, ``MODULE:ATTR``.
REGISTRY_ENV = "HYBRIDNET_LAUNCH_REGISTRY"
#: Default ``--params-file``, relative to the working directory or to the repository.
DEFAULT_PARAMS = Path("ros2_ws") / "config" / "hybridnet.yaml"

PROG = "hybridnet-launch"


class LaunchError(Exception):
    """A user-facing launch failure (bad registry, node name or file)."""


@dataclass
class ChildSpec:
    """One process to supervise.

    Attributes
    ----------
    name
        Node name used in status lines.
    argv
        Full command line.
    """

    name: str
    argv: list[str]


@dataclass
class _Child:
    spec: ChildSpec
    proc: subprocess.Popen[bytes] | None = None
    status: str = "pending"
    returncode: int | None = field(default=None)


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM it if the launcher dies without cleaning up."""
    if sys.platform.startswith("linux"):
        try:
            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
        except (OSError, AttributeError):
            pass


class Supervisor:
    """Start child processes, report their status, and stop them all.

    Each child leads its own process group (``start_new_session``), so signals go to the
    whole group and no grandchild outlives a shutdown.

    Parameters
    ----------
    specs
        The processes to run.
    env
        Their environment (default: this process's).
    sigint_timeout_s, sigterm_timeout_s
        How long a group gets after SIGINT, then after SIGTERM, before the next signal.
    out
        Where status lines go.
    """

    def __init__(
        self,
        specs: Sequence[ChildSpec],
        env: Mapping[str, str] | None = None,
        *,
        sigint_timeout_s: float = 5.0,
        sigterm_timeout_s: float = 3.0,
        out: TextIO | None = None,
    ) -> None:
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise LaunchError(f"duplicate node names in {names}")
        self._children = [_Child(spec) for spec in specs]
        self._env = dict(os.environ if env is None else env)
        self.sigint_timeout_s = sigint_timeout_s
        self.sigterm_timeout_s = sigterm_timeout_s
        self._out = out

    @property
    def pids(self) -> dict[str, int]:
        """Pid (= process group id) of every started child."""
        return {c.spec.name: c.proc.pid for c in self._children if c.proc is not None}

    @property
    def statuses(self) -> dict[str, str]:
        """``running``, ``exited(code)`` (negative: killed by that signal) or ``pending``."""
        return {c.spec.name: c.status for c in self._children}

    def _report(self, child: _Child, status: str) -> None:
        child.status = status
        pid = f" (pid {child.proc.pid})" if child.proc is not None else ""
        out = self._out if self._out is not None else sys.stdout
        print(f"[{PROG}] {child.spec.name}: {status}{pid}", file=out, flush=True)

    def start(self) -> None:
        """Start every child; on a failure to start one, stop the others and raise.

        Raises
        ------
        LaunchError
            A command cannot be executed.
        """
        for child in self._children:
            try:
                child.proc = subprocess.Popen(
                    child.spec.argv,
                    env=self._env,
                    stdin=subprocess.DEVNULL,
                    start_new_session=True,
                    preexec_fn=_die_with_parent,
                )
            except OSError as exc:
                self.shutdown()
                raise LaunchError(f"cannot start {child.spec.name}: {exc}") from exc
            self._report(child, "running")

    def poll(self) -> list[tuple[str, int]]:
        """Children that exited since the last call, as ``(name, returncode)``."""
        exited = []
        for child in self._children:
            if child.proc is None or child.returncode is not None:
                continue
            code = child.proc.poll()
            if code is not None:
                child.returncode = code
                self._report(child, f"exited({code})")
                exited.append((child.spec.name, code))
        return exited

    @staticmethod
    def _group_alive(child: _Child) -> bool:
        """Whether any process of the child's group is left (its leader reaped first)."""
        assert child.proc is not None
        child.proc.poll()  # reap the leader, else its zombie counts as a member
        try:
            os.killpg(child.proc.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    @staticmethod
    def _signal_group(child: _Child, sig: int) -> None:
        assert child.proc is not None
        try:
            os.killpg(child.proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def shutdown(self) -> None:
        """SIGINT every process group, then SIGTERM, then SIGKILL, each after its timeout."""
        started = [c for c in self._children if c.proc is not None]
        steps = (
            (signal.SIGINT, self.sigint_timeout_s),
            (signal.SIGTERM, self.sigterm_timeout_s),
            (signal.SIGKILL, 5.0),
        )
        for sig, timeout_s in steps:
            live = [c for c in started if self._group_alive(c)]
            if not live:
                break
            for child in live:
                self._signal_group(child, sig)
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and any(self._group_alive(c) for c in live):
                time.sleep(0.02)
        for child in started:
            try:
                child.proc.wait(timeout=1.0)  # type: ignore[union-attr]
            except subprocess.TimeoutExpired:
                pass
        self.poll()

    def run(self, stop: threading.Event, poll_s: float = 0.1) -> tuple[str, int] | None:
        """Start the children and supervise until ``stop`` is set or one exits.

        Parameters
        ----------
        stop
            Set it (e.g. from a signal handler) to shut down.
        poll_s
            Period of the exit checks.

        Returns
        -------
        tuple of (str, int) or None
            The first child that exited on its own and its return code; ``None`` when
            ``stop`` was set. All children are stopped in either case.
        """
        self.start()
        died = None
        try:
            while not stop.wait(poll_s):
                exited = self.poll()
                if exited:
                    died = exited[0]
                    break
        finally:
            self.shutdown()
        return died


# --- registry and command lines ---------------------------------------------------------


def load_registry(spec: str | None) -> dict[str, tuple[str, str | Sequence[str]]]:
    """The node registry: :data:`NODES`, or the ``MODULE:ATTR`` that ``spec`` names.

    Raises
    ------
    LaunchError
        ``spec`` cannot be imported or is not a mapping.
    """
    if not spec:
        return dict(NODES)
    module_name, _, attr = spec.partition(":")
    try:
        registry = getattr(importlib.import_module(module_name), attr or "NODES")
    except (ImportError, AttributeError) as exc:
        raise LaunchError(f"cannot load node registry {spec!r}: {exc}") from exc
    if not isinstance(registry, Mapping):
        raise LaunchError(f"node registry {spec!r} is not a mapping")
    return dict(registry)


def select_nodes(registry: Mapping[str, Any], nodes: str | None) -> list[str]:
    """The ``--nodes`` subset (all when ``None``); ``hybridnet-`` prefixes are accepted.

    Raises
    ------
    LaunchError
        A name is not in the registry, or the list is empty.
    """
    if nodes is None:
        return list(registry)
    chosen = []
    for raw in nodes.split(","):
        name = raw.strip()
        if not name:
            continue
        if name not in registry and name.removeprefix("hybridnet-") in registry:
            name = name.removeprefix("hybridnet-")
        if name not in registry:
            raise LaunchError(f"unknown node {raw.strip()!r}; known: {', '.join(registry)}")
        if name not in chosen:
            chosen.append(name)
    if not chosen:
        raise LaunchError("--nodes selects no node")
    return chosen


def ros_arguments(params_file: Path | None, scenario: Path | None) -> list[str]:
    """``--ros-args`` for every node: the parameter file and the scenario override."""
    args: list[str] = []
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    if scenario is not None:
        args += ["-p", f"scenario:={scenario}"]
    return ["--ros-args", *args] if args else []


def command_of(entry: str | Sequence[str]) -> list[str]:
    """argv prefix of a registry command: a console script (next to this Python first)."""
    if not isinstance(entry, str):
        return list(entry)
    # The venv's bin/ need not be on PATH (`.venv/bin/hybridnet-launch` run directly).
    local = Path(sys.executable).parent / entry
    if local.is_file() and os.access(local, os.X_OK):
        return [str(local)]
    found = shutil.which(entry)
    if found is None:
        raise LaunchError(f"console script {entry!r} not found (pip install -e . ?)")
    return [found]


def child_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The children's environment: DDS on loopback unless the user chose a profile."""
    env = dict(os.environ if base is None else base)
    loopback_profile_env(env)
    return env


def default_params_file() -> Path | None:
    """``ros2_ws/config/hybridnet.yaml`` in the working directory or the repository."""
    for root in (Path.cwd(), Path(__file__).resolve().parents[1]):
        candidate = root / DEFAULT_PARAMS
        if candidate.is_file():
            return candidate.resolve()
    return None


def import_node_class(target: str) -> Callable[[], Any]:
    """The class that ``module:Class`` names, imported only now (``--in-process``)."""
    module_name, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise LaunchError(f"cannot import node class {target!r}: {exc}") from exc


# --- the two modes ----------------------------------------------------------------------


def _install_stop_handlers(stop: threading.Event) -> dict[int, Any]:
    """SIGINT / SIGTERM set ``stop`` (instead of raising inside a wait); old handlers."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, lambda *_: stop.set())
    return previous


def run_processes(
    registry: Mapping[str, tuple[str, str | Sequence[str]]],
    names: Sequence[str],
    ros_args: Sequence[str],
    args: argparse.Namespace,
    extra: Sequence[ChildSpec] = (),
) -> int:
    """One process per node (and per ``extra`` spec) until Ctrl-C or one exits; the exit code.

    The flight report's exit is the expected end of a ``--report`` run: its code is the
    launcher's.
    """
    specs = [ChildSpec(n, command_of(registry[n][1]) + list(ros_args)) for n in names]
    specs += list(extra)
    supervisor = Supervisor(
        specs,
        child_env(),
        sigint_timeout_s=args.sigint_timeout_s,
        sigterm_timeout_s=args.sigterm_timeout_s,
    )
    stop = threading.Event()
    previous = _install_stop_handlers(stop)
    try:
        died = supervisor.run(stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if died is not None and died[0] == REPORT_NODE:
        print(f"[{PROG}] {REPORT_NODE} exited({died[1]}); stopped the others", flush=True)
        return died[1]
    if died is not None:
        name, code = died
        print(
            f"{PROG}: node {name} exited({code}) unexpectedly; stopped the others", file=sys.stderr
        )
        return 1
    print(
        f"[{PROG}] stopped: " + ", ".join(f"{n}={s}" for n, s in supervisor.statuses.items()),
        flush=True,
    )
    return 0


def run_in_process(
    registry: Mapping[str, tuple[str, str | Sequence[str]]],
    names: Sequence[str],
    ros_args: Sequence[str],
) -> int:
    """All nodes in this process on one ``MultiThreadedExecutor``; the exit code.

    The ``--ros-args`` go to ``rclpy.init``, so each node class, constructed with no
    arguments, reads the parameter file and the scenario override from the context.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    classes = {name: import_node_class(registry[name][0]) for name in names}
    rclpy.init(args=[PROG, *ros_args])
    executor = MultiThreadedExecutor()
    nodes = []
    try:
        for name, cls in classes.items():
            try:
                node = cls()
            except Exception as exc:
                print(f"{PROG}: node {name} failed to start: {exc!r}", file=sys.stderr)
                return 1
            nodes.append(node)
            executor.add_node(node)
            print(f"[{PROG}] {name}: running (in-process)", flush=True)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        print(f"[{PROG}] stopped: " + ", ".join(f"{n}=stopped" for n in names), flush=True)
        return 0
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hybridnet-launch``."""
    parser = argparse.ArgumentParser(prog=PROG, description="Launch the hybridnet ROS 2 nodes.")
    parser.add_argument("--scenario", type=Path, help="scenario YAML (-p scenario:=FILE)")
    parser.add_argument(
        "--params",
        type=Path,
        help=f"ROS 2 parameter file (default: {DEFAULT_PARAMS} if present)",
    )
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="run all nodes in this process on a MultiThreadedExecutor",
    )
    parser.add_argument("--nodes", help="comma-separated subset of the nodes (default: all)")
    parser.add_argument(
        "--sim-uavs",
        action="store_true",
        help="also start the MAVLink bridge and the simulated fleet (one UAV per fleet member)",
    )
    parser.add_argument(
        "--speedup",
        type=float,
        default=50.0,
        help="real-time factor of the simulated UAVs (default: 50)",
    )
    parser.add_argument(
        "--sim-base-port",
        type=int,
        default=None,
        metavar="PORT",
        help="with --sim-uavs: UAV j listens on 127.0.0.1:PORT+j and the bridge is wired to "
        "it (default: the bridge's vehicles parameter, 14541+j)",
    )
    parser.add_argument(
        "--sim-log",
        type=Path,
        metavar="DIR",
        help="with --sim-uavs: each simulated UAV writes its flown trajectory to "
        "DIR/trajectory-sys<N>.npz when it stops",
    )
    parser.add_argument(
        "--report",
        type=Path,
        metavar="DIR",
        help="with --sim-uavs: write the flight report into DIR when every mission has "
        "ended, then stop; exit 0 only if every mission completed",
    )
    parser.add_argument(
        "--registry",
        default=os.environ.get(REGISTRY_ENV),
        help=f"node registry MODULE:ATTR instead of the stack's (default: ${REGISTRY_ENV})",
    )
    parser.add_argument("--list", action="store_true", help="print the node names and exit")
    parser.add_argument(
        "--sigint-timeout-s",
        type=float,
        default=5.0,
        help="seconds after SIGINT before SIGTERM (default: 5)",
    )
    parser.add_argument(
        "--sigterm-timeout-s",
        type=float,
        default=3.0,
        help="seconds after SIGTERM before SIGKILL (default: 3)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hybridnet-launch``.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 after a requested stop (Ctrl-C, SIGTERM); 1 when a node exited on its own or
        failed to start; 2 on a usage error.
    """
    # Before any rclpy.init (in-process) and inherited by every child.
    ensure_loopback_profile()
    args = build_parser().parse_args(argv)
    try:
        registry = dict(load_registry(args.registry))
        names = select_nodes(registry, args.nodes)
        if args.report is not None and not args.sim_uavs:
            raise LaunchError("--report needs --sim-uavs")
        if args.sim_uavs:
            if args.in_process:
                raise LaunchError("--sim-uavs runs every node as a process; drop --in-process")
            if not args.speedup > 0:
                raise LaunchError(f"--speedup must be > 0 (got {args.speedup})")
            registry.update(SIM_NODES)
            names += [n for n in SIM_NODES if n not in names]
            if args.report is not None:
                registry[REPORT_NODE] = REPORT_ENTRY
                names.append(REPORT_NODE)
        if args.list:
            print("\n".join(names))
            return 0
        params = args.params if args.params is not None else default_params_file()
        for label, path in (("--params", params), ("--scenario", args.scenario)):
            if path is not None and not path.is_file():
                raise LaunchError(f"{label} file not found: {path}")
        ros_args = ros_arguments(
            params.resolve() if params else None,
            args.scenario.resolve() if args.scenario else None,
        )
        if args.in_process:
            return run_in_process(registry, names, ros_args)
        extra = []
        if args.sim_uavs:
            from hybridnet_nodes.launch_sim import sim_fleet_argv

            try:
                argv, vehicles = sim_fleet_argv(
                    command_of(SIM_FLEET_COMMAND),
                    args.scenario.resolve() if args.scenario else None,
                    params.resolve() if params else None,
                    args.speedup,
                    args.sim_base_port,
                )
            except ValueError as exc:  # a bad scenario or port: a usage error
                raise LaunchError(str(exc)) from None
            if args.sim_log is not None:
                args.sim_log.mkdir(parents=True, exist_ok=True)
                argv += ["--trajectory-log", str(args.sim_log.resolve() / "trajectory.npz")]
            extra.append(ChildSpec(SIM_FLEET, argv))
            overrides = [] if vehicles is None else ["-p", vehicles]
            if args.report is not None:
                # Node-scoped: the parameter file's own flight-report section would win
                # over a global -p.
                overrides += ["-p", f"hybridnet_flight_report:out_dir:={args.report.resolve()}"]
            if overrides:
                ros_args = [*(ros_args or ["--ros-args"]), *overrides]
        return run_processes(registry, names, ros_args, args, extra)
    except LaunchError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2 if not isinstance(exc.__cause__, OSError) else 1


if __name__ == "__main__":
    sys.exit(main())
