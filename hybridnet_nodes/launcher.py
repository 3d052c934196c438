"""``hybridnet-launch``: start the hybridnet nodes, supervise them, stop them all together.

The PyPI ROS 2 wheels have no ``launch`` / ``launch_ros``, so this is the stack's own
launcher. By default every node runs as its own process, in its own process group so
that a shutdown reaches anything it spawned; ``--in-process`` runs the node classes in
this process on one ``MultiThreadedExecutor`` instead.

A node process that dies is started again with a bounded back-off and a restart budget
(:mod:`hybridnet_nodes.launch_supervisor`; ``--no-respawn``: a dying node stops the
launch); the simulated fleet is never restarted. The launcher reports every child on
``/diagnostics`` (:mod:`hybridnet_nodes.launch_diagnostics`). Policy, statuses and exit
codes: ``docs/ros_interface.md``, "Supervision".

The nodes come from a registry, ``{name: ("module:Class", command)}``, where ``command``
is a console script name or an argv list. :data:`NODES` is the stack's registry;
``--registry MODULE:ATTR`` (or ``$HYBRIDNET_LAUNCH_REGISTRY``) swaps in another one.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from hybridnet_nodes.dds import ensure_loopback_profile, loopback_profile_env
from hybridnet_nodes.launch_diagnostics import LaunchDiagnostics
from hybridnet_nodes.launch_supervisor import (
    GAVE_UP,
    PROG,
    ChildSpec,
    LaunchError,
    Outcome,
    RespawnPolicy,
    Supervisor,
)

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
#: The flight report's own exits (report written: every mission complete, or not).
REPORT_CODES = (0, 1)
#: Least time the flight report gets after SIGINT to write its partial report, s.
REPORT_SIGINT_TIMEOUT_S = 30.0
#: Pause between publishing a given-up node's ERROR and stopping everything, s: the
#: flight report names it in its partial report.
ABORT_NOTICE_S = 0.2
SIM_FLEET = "sim-fleet"
SIM_FLEET_COMMAND = "hybridnet-sim-uav"
SIM_LINKS = "sim-links"
IMPAIR_COMMAND = "hybridnet-udp-impair"
#: The node that gets a SQLite store for the run when it is respawned and has none.
REGISTRY_NODE = "gd-registry"

#: Environment variable naming a replacement registry, ``MODULE:ATTR``.
REGISTRY_ENV = "HYBRIDNET_LAUNCH_REGISTRY"
#: Default ``--params-file``, relative to the working directory or to the repository.
DEFAULT_PARAMS = Path("ros2_ws") / "config" / "hybridnet.yaml"

# The supervisor's names stay importable from here, where they used to live.
__all__ = [
    "NODES",
    "ChildSpec",
    "LaunchError",
    "Outcome",
    "RespawnPolicy",
    "Supervisor",
    "main",
]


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


def registry_store_configured(params_file: Path | None) -> bool:
    """Whether the parameter file gives the GD registry a ``store_path`` of its own."""
    from hybridnet_nodes.launch_sim import node_parameters

    if params_file is None:
        return False
    try:
        values = node_parameters(params_file, "hybridnet_gd_registry")
    except (OSError, yaml.YAMLError, AttributeError):  # the nodes will say what is wrong
        return False
    return bool(values.get("store_path"))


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
    previous: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, lambda *_: stop.set())
    return previous


def node_specs(
    registry: Mapping[str, tuple[str, str | Sequence[str]]],
    names: Sequence[str],
    ros_args: Sequence[str],
    args: argparse.Namespace,
) -> list[ChildSpec]:
    """The children of the nodes: respawned unless ``--no-respawn``.

    The flight report ends the run when it exits by itself (0 or 1: its report is
    written) and gets time enough after SIGINT to write a partial one.
    """
    specs = []
    for name in names:
        spec = ChildSpec(name, command_of(registry[name][1]) + list(ros_args), args.respawn)
        if name == REPORT_NODE:
            spec.end_codes = REPORT_CODES
            spec.sigint_timeout_s = max(args.sigint_timeout_s, REPORT_SIGINT_TIMEOUT_S)
        specs.append(spec)
    return specs


def run_processes(
    registry: Mapping[str, tuple[str, str | Sequence[str]]],
    names: Sequence[str],
    ros_args: Sequence[str],
    args: argparse.Namespace,
    extra: Sequence[ChildSpec] = (),
) -> int:
    """One process per node (and per ``extra`` spec) until Ctrl-C or the end; the exit code.

    The flight report's exit is the expected end of a ``--report`` run: its code is the
    launcher's, also after Ctrl-C (the partial report's 130). Giving up on a node, or a
    node dying with ``--no-respawn``, exits 1.
    """
    specs = node_specs(registry, names, ros_args, args) + list(extra)
    policy = RespawnPolicy(
        initial_delay_s=args.respawn_delay_s,
        max_delay_s=args.respawn_max_delay_s,
        max_restarts=args.max_restarts,
        window_s=args.restart_window_s,
    )
    supervisor = Supervisor(
        specs,
        child_env(),
        sigint_timeout_s=args.sigint_timeout_s,
        sigterm_timeout_s=args.sigterm_timeout_s,
        policy=policy,
    )
    stop = threading.Event()
    previous = _install_stop_handlers(stop)
    diagnostics = LaunchDiagnostics.start()

    def on_tick(sup: Supervisor) -> None:
        if diagnostics is None:
            return
        diagnostics.update(sup)
        if any(c.state == GAVE_UP for c in sup.children()):
            time.sleep(ABORT_NOTICE_S)  # the ERROR reaches the report before the SIGINT

    try:
        outcome = supervisor.run(stop, on_tick=on_tick)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if diagnostics is not None:
            diagnostics.update(supervisor, force=True)  # the final states
            diagnostics.close()
    return exit_code(outcome, supervisor)


def exit_code(outcome: Outcome, supervisor: Supervisor) -> int:
    """The launcher's exit code for how the run ended, with its status line."""
    name, code = outcome.name, outcome.code
    if outcome.reason == "ended":
        print(f"[{PROG}] {name} exited({code}); stopped the others", flush=True)
        return int(code or 0)
    if outcome.reason == "gave-up":
        budget = f"{supervisor.policy.max_restarts} restarts in {supervisor.policy.window_s:g} s"
        print(
            f"{PROG}: node {name} exited({code}) past its restart budget ({budget}); "
            "gave up and stopped the operation",
            file=sys.stderr,
        )
        return 1
    if outcome.reason == "died":
        print(
            f"{PROG}: node {name} exited({code}) unexpectedly; stopped the others", file=sys.stderr
        )
        return 1
    print(
        f"[{PROG}] stopped: " + ", ".join(f"{n}={s}" for n, s in supervisor.statuses.items()),
        flush=True,
    )
    report = next((c for c in supervisor.children() if c.name == REPORT_NODE), None)
    if report is None:
        return 0
    # Stopped before every mission ended: the report's own verdict (130 for its partial
    # report after SIGINT); killed before it could write one: 1.
    code = report.last_exit
    return code if code is not None and code >= 0 else 1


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
        "--sim-link-drop",
        type=float,
        default=0.0,
        metavar="P",
        help="with --sim-uavs: a hybridnet-udp-impair proxy per UAV between the bridge and "
        "the fleet drops this fraction of the datagrams each way (default: 0, no proxy)",
    )
    parser.add_argument(
        "--sim-link-seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the --sim-link-drop proxies (default: 0)",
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
    respawn = parser.add_argument_group("supervision (docs/ros_interface.md, Supervision)")
    respawn.add_argument(
        "--respawn",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="start a node again when it dies (default: on); --no-respawn: a dying node "
        "stops the launch",
    )
    defaults = RespawnPolicy()
    for flag, dest, kind, default, text in (
        ("--respawn-delay-s", "respawn_delay_s", float, defaults.initial_delay_s,
         "back-off before the first restart, s"),
        ("--respawn-max-delay-s", "respawn_max_delay_s", float, defaults.max_delay_s,
         "the back-off doubles per restart up to this, s"),
        ("--max-restarts", "max_restarts", int, defaults.max_restarts,
         "restarts of one node allowed in --restart-window-s; one more death stops the run"),
        ("--restart-window-s", "restart_window_s", float, defaults.window_s,
         "window of the restart budget, s"),
    ):  # fmt: skip
        respawn.add_argument(flag, dest=dest, type=kind, default=default,
                             help=f"{text} (default: {default:g})")  # fmt: skip
    return parser


def check_supervision(args: argparse.Namespace) -> None:
    """Refuse back-off and budget numbers that cannot work.

    Raises
    ------
    LaunchError
        A delay that is not > 0, a maximum below the first delay, a negative budget.
    """
    if not 0 < args.respawn_delay_s <= args.respawn_max_delay_s:
        raise LaunchError(
            f"need 0 < --respawn-delay-s ({args.respawn_delay_s:g}) <= "
            f"--respawn-max-delay-s ({args.respawn_max_delay_s:g})"
        )
    if args.max_restarts < 0 or not args.restart_window_s > 0:
        raise LaunchError("--max-restarts must be >= 0 and --restart-window-s > 0")


def _sim_children(
    args: argparse.Namespace, params: Path | None, scratch: Path
) -> tuple[list[ChildSpec], list[str]]:
    """The simulated fleet (and its lossy link proxies) and the bridge's overrides."""
    from hybridnet_nodes.launch_sim import fleet_links, sim_fleet_argv

    try:
        argv, vehicles = sim_fleet_argv(
            command_of(SIM_FLEET_COMMAND),
            args.scenario.resolve() if args.scenario else None,
            params.resolve() if params else None,
            args.speedup,
            args.sim_base_port,
        )
        argv, overrides, impair = fleet_links(
            argv,
            scratch,
            drop=args.sim_link_drop,
            seed=args.sim_link_seed,
            impair_command=command_of(IMPAIR_COMMAND),
        )
    except ValueError as exc:  # a bad scenario, port or drop rate: a usage error
        raise LaunchError(str(exc)) from None
    if args.sim_log is not None:
        args.sim_log.mkdir(parents=True, exist_ok=True)
        argv += ["--trajectory-log", str(args.sim_log.resolve() / "trajectory.npz")]
    # Never respawned: a new simulator would be new vehicles on the ground. Its death is
    # the loss of its UAVs, which the bridge and the graph handle.
    children = [ChildSpec(SIM_FLEET, argv, respawn=False, critical=False)]
    if impair is not None:
        # The simulated radio links: a restarted proxy is the links coming back.
        children.append(ChildSpec(SIM_LINKS, impair, respawn=True, critical=False))
    elif vehicles is not None:
        overrides = ["-p", vehicles, *overrides]
    if args.report is not None:
        # Node-scoped: the parameter file's own flight-report section would win over a
        # global -p.
        overrides += ["-p", f"hybridnet_flight_report:out_dir:={args.report.resolve()}"]
    return children, overrides


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hybridnet-launch``.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 after a requested stop (Ctrl-C, SIGTERM); with ``--report``, the flight
        report's code (0 only if every mission completed; 130 for its partial report after
        Ctrl-C); 1 when a node failed to start, died past its restart budget, or died
        with ``--no-respawn``; 2 on a usage error.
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
        check_supervision(args)
        if args.sim_link_drop and not args.sim_uavs:
            raise LaunchError("--sim-link-drop needs --sim-uavs")
        extra = []
        overrides: list[str] = []
        with contextlib.ExitStack() as cleanup:
            # The run's private files (keys, the bridge's state, the registry's store),
            # removed with it.
            scratch = Path(
                cleanup.enter_context(tempfile.TemporaryDirectory(prefix="hybridnet-launch-"))
            )
            if args.sim_uavs:
                extra, overrides = _sim_children(args, params, scratch)
            if args.respawn and REGISTRY_NODE in names and not registry_store_configured(params):
                # A respawned registry reloads this run's GDs, not the scenario's.
                store = scratch / "gd_registry.sqlite"
                overrides += ["-p", f"hybridnet_gd_registry:store_path:={store}"]
            if overrides:
                ros_args = [*(ros_args or ["--ros-args"]), *overrides]
            return run_processes(registry, names, ros_args, args, extra)
    except LaunchError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2 if not isinstance(exc.__cause__, OSError) else 1


if __name__ == "__main__":
    sys.exit(main())
