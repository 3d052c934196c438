"""hybridnet-launch with a fake node registry: start, status, SIGINT, a dying node, orphans."""

from __future__ import annotations

import importlib
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from hybridnet_nodes import dds, launcher

LAUNCH = Path(sys.executable).parent / "hybridnet-launch"

#: Subprocess-mode fake nodes: each records its pid, argv and DDS settings, then idles.
FAKE_NODES = """
import json, os, signal, subprocess, sys, time
from pathlib import Path

def _cmd(role):
    return [sys.executable, "-m", "fake_nodes", role]

NODES = {
    "alpha": ("fake_inproc:Alpha", _cmd("alpha")),
    "beta": ("fake_inproc:Beta", _cmd("beta")),
    "stubborn": ("fake_inproc:Alpha", _cmd("stubborn")),
    "crasher": ("fake_inproc:Alpha", _cmd("crasher")),
    "gd-registry": ("fake_inproc:Alpha", _cmd("registry")),
}

def main():
    role = sys.argv[1]
    info = {"pid": os.getpid(), "argv": sys.argv[2:],
            "range": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"),
            "profile": os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")}
    if role == "stubborn":  # ignores SIGINT and SIGTERM and has a child of its own
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        child = subprocess.Popen([sys.executable, "-c",
            "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)"])
        info["grandchild"] = child.pid
    out = Path(os.environ["FAKE_OUT"])
    (out / (role + ".tmp")).write_text(json.dumps(info))
    os.replace(out / (role + ".tmp"), out / (role + ".json"))
    if role == "crasher":  # every start is logged (monotonic clock: system-wide)
        with open(out / "crasher.starts", "a") as log:
            log.write(f"{os.getpid()} {time.monotonic()}\\n")
        time.sleep(0.5)
        sys.exit(3)
    try:
        while True:
            time.sleep(0.05)
    except KeyboardInterrupt:
        sys.exit(0)

if __name__ == "__main__":
    main()
"""

#: In-process fake nodes: rclpy nodes that record the parameters they were given.
FAKE_INPROC = """
import json, os
from pathlib import Path
from rclpy.node import Node

class _Recorder(Node):
    role = ""
    def __init__(self, **kwargs):
        super().__init__("fake_" + self.role, **kwargs)
        scenario = self.declare_parameter("scenario", "").value
        greeting = self.declare_parameter("greeting", "").value
        info = {"pid": os.getpid(), "scenario": scenario, "greeting": greeting}
        Path(os.environ["FAKE_OUT"], self.role + ".json").write_text(json.dumps(info))

class Alpha(_Recorder):
    role = "alpha"

class Beta(_Recorder):
    role = "beta"
"""


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie whose parent is gone does not count)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_for(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@dataclass
class Launch:
    """A running hybridnet-launch whose stdout and stderr are collected in threads."""

    proc: subprocess.Popen[str]
    out_dir: Path
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)

    def record(self, name: str) -> dict:
        path = self.out_dir / f"{name}.json"
        try:
            wait_for(path.exists, 20, f"{name} to start")
        except AssertionError:
            raise AssertionError("".join(self.stdout + self.stderr)) from None
        return json.loads(path.read_text())

    def finish(self, timeout: float = 20) -> int:
        return self.proc.wait(timeout=timeout)


@pytest.fixture
def launch(tmp_path: Path) -> Iterator[Callable[..., Launch]]:
    (tmp_path / "fake_nodes.py").write_text(FAKE_NODES)
    (tmp_path / "fake_inproc.py").write_text(textwrap.dedent(FAKE_INPROC))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    started: list[Launch] = []

    def start(*args: str, env_update: dict[str, str | None] | None = None) -> Launch:
        # The fake modules first, then whatever the test run imports the stack from.
        path = os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))
        env = dict(os.environ, PYTHONPATH=path, FAKE_OUT=str(out_dir))
        env[launcher.REGISTRY_ENV] = "fake_nodes:NODES"
        for key, value in (env_update or {}).items():
            if value is None:
                env.pop(key, None)
            else:
                env[key] = value
        assert LAUNCH.is_file(), f"{LAUNCH} missing: pip install -e . --no-deps"
        proc = subprocess.Popen(
            [str(LAUNCH), *args],
            env=env,
            text=True,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        run = Launch(proc, out_dir)
        for stream, lines in ((proc.stdout, run.stdout), (proc.stderr, run.stderr)):
            threading.Thread(target=lambda s=stream, ls=lines: ls.extend(s), daemon=True).start()
        started.append(run)
        return run

    yield start
    for run in started:  # a failed test must not leave a launcher (or its children) behind
        if run.proc.poll() is None:
            os.killpg(run.proc.pid, signal.SIGKILL)
            run.proc.wait()
    for record in out_dir.glob("*.json"):
        info = json.loads(record.read_text())
        for pid in (info["pid"], info.get("grandchild")):
            if pid and alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_sigint_stops_every_child_and_grandchild(launch, tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    greeting: hi\n")
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("{}\n")
    run = launch(
        "--nodes",
        "alpha,beta,stubborn",
        "--params",
        str(params),
        "--scenario",
        str(scenario),
        "--sigint-timeout-s",
        "0.5",
        "--sigterm-timeout-s",
        "0.5",
        env_update={"ROS_AUTOMATIC_DISCOVERY_RANGE": None, **dict.fromkeys(dds.PROFILE_VARS)},
    )
    records = {name: run.record(name) for name in ("alpha", "beta", "stubborn")}
    for info in records.values():
        assert info["argv"] == [
            "--ros-args",
            "--params-file",
            str(params),
            "-p",
            f"scenario:={scenario}",
        ]
        # Set by the launcher (unset in its environment): the loopback-only profile.
        assert (info["range"], info["profile"]) == ("SYSTEM_DEFAULT", str(dds.PROFILE))
    pids = [info["pid"] for info in records.values()] + [records["stubborn"]["grandchild"]]
    wait_for(lambda: sum("running" in line for line in run.stdout) == 3, 10, "status lines")
    assert not (tmp_path / "out" / "crasher.json").exists()  # --nodes selected a subset

    t0 = time.monotonic()
    run.proc.send_signal(signal.SIGINT)
    assert run.finish() == 0, "".join(run.stderr)
    # stubborn ignores SIGINT and SIGTERM, so it takes both timeouts and then SIGKILL.
    assert 1.0 <= time.monotonic() - t0 < 10
    assert not [pid for pid in pids if alive(pid)]
    text = "".join(run.stdout)
    assert "alpha: exited(0)" in text and "beta: exited(0)" in text
    assert f"stubborn: exited(-{int(signal.SIGKILL)})" in text


def test_a_dying_node_is_respawned_with_back_off_until_the_budget(launch) -> None:
    run = launch(
        "--nodes", "alpha,crasher", "--respawn-delay-s", "0.2", "--respawn-max-delay-s", "0.4",
        "--max-restarts", "3", "--restart-window-s", "60",
    )  # fmt: skip
    alpha = run.record("alpha")
    assert run.finish(timeout=30) == 1
    out, err = "".join(run.stdout), "".join(run.stderr)
    # 3 restarts after 0.2, 0.4 and 0.4 s (doubling, capped); the 4th death is past the
    # budget: the launch stops, naming the node.
    for k, delay in ((1, "0.2"), (2, "0.4"), (3, "0.4")):
        assert f"crasher: restart {k} in {delay} s" in out, out
        assert f"crasher: running, restart {k}" in out, out
    assert "restart 4" not in out
    assert "node crasher exited(3) past its restart budget (3 restarts in 60 s)" in err, err
    starts = [line.split() for line in (run.out_dir / "crasher.starts").read_text().splitlines()]
    assert len({pid for pid, _ in starts}) == len(starts) == 4  # a new process each time
    times = [float(t) for _, t in starts]
    # Each crasher lives 0.5 s, then waits out its back-off (plus the 0.1 s poll).
    for gap, delay in zip(np.diff(times), (0.2, 0.4, 0.4), strict=True):
        assert 0.5 + delay - 0.05 < gap < 0.5 + delay + 3.0, (times, gap)
    # The other node ran through all of it, once, and was stopped with the rest.
    assert out.count("alpha: running") == 1
    assert "alpha: exited(0)" in out
    assert not alive(alpha["pid"])


def test_no_respawn_a_dying_node_stops_the_launch(launch) -> None:
    run = launch("--nodes", "alpha,crasher", "--no-respawn")
    alpha = run.record("alpha")
    assert run.finish() == 1
    err = "".join(run.stderr)
    assert "node crasher exited(3) unexpectedly; stopped the others" in err, err
    assert "crasher: exited(3)" in "".join(run.stdout)
    assert "restart" not in "".join(run.stdout)
    assert not alive(alpha["pid"]) and not alive(run.record("crasher")["pid"])


def registry_store(info: dict) -> str | None:
    """The ``store_path`` the launcher gave the registry on its command line, if any."""
    argv = info["argv"]
    given = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "-p"]
    stores = [
        v.split(":=", 1)[1] for v in given if v.startswith("hybridnet_gd_registry:store_path")
    ]
    assert len(stores) <= 1, argv
    return stores[0] if stores else None


def test_a_respawned_registry_gets_a_store_for_the_run(launch, tmp_path: Path) -> None:
    run = launch("--nodes", "alpha,gd-registry")
    store = registry_store(run.record("registry"))
    assert store is not None and store.endswith("gd_registry.sqlite")
    folder = Path(store).parent
    assert folder.is_dir() and folder.name.startswith("hybridnet-launch-")
    run.proc.send_signal(signal.SIGINT)
    assert run.finish() == 0, "".join(run.stderr)
    assert not folder.exists()  # the run's store goes with the run

    # Not without respawn (nothing restarts), and never over the parameter file's own.
    (tmp_path / "out" / "registry.json").unlink()
    quiet = launch("--nodes", "gd-registry", "--no-respawn")
    assert registry_store(quiet.record("registry")) is None
    quiet.proc.send_signal(signal.SIGINT)
    assert quiet.finish() == 0
    (tmp_path / "out" / "registry.json").unlink()
    params = tmp_path / "params.yaml"
    params.write_text("hybridnet_gd_registry:\n  ros__parameters:\n    store_path: /x/r.sqlite\n")
    own = launch("--nodes", "gd-registry", "--params", str(params))
    assert registry_store(own.record("registry")) is None
    own.proc.send_signal(signal.SIGINT)
    assert own.finish() == 0


def test_without_ros_the_launcher_still_supervises(launch) -> None:
    run = launch(
        "--nodes", "alpha,crasher", "--max-restarts", "1", "--respawn-delay-s", "0.1",
        env_update={"ROS_DOMAIN_ID": "not-a-number"},  # rclpy.init fails in the launcher
    )  # fmt: skip
    assert run.finish() == 1
    err = "".join(run.stderr)
    assert "warning: no /diagnostics from the launcher" in err, err
    assert "crasher: running, restart 1" in "".join(run.stdout)
    assert "node crasher exited(3) past its restart budget" in err


def test_bad_supervision_numbers_are_usage_errors(launch) -> None:
    for args in (("--respawn-delay-s", "0"), ("--respawn-delay-s", "9"), ("--max-restarts", "-1")):
        run = launch("--nodes", "alpha", *args)
        assert run.finish() == 2, args
        err = "".join(run.stderr)
        assert "--respawn-delay-s" in err or "--max-restarts" in err, err
    assert not list((run.out_dir).glob("*.json"))  # nothing was started


def test_in_process_mode_passes_parameters(launch, tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    greeting: hi\n")
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("{}\n")
    run = launch(
        "--in-process",
        "--nodes",
        "alpha,beta",
        "--params",
        str(params),
        "--scenario",
        str(scenario),
    )
    alpha, beta = run.record("alpha"), run.record("beta")
    assert alpha["pid"] == beta["pid"] == run.proc.pid
    assert alpha["scenario"] == beta["scenario"] == str(scenario)
    assert alpha["greeting"] == beta["greeting"] == "hi"
    wait_for(lambda: sum("running" in line for line in run.stdout) == 2, 10, "status lines")
    run.proc.send_signal(signal.SIGINT)
    assert run.finish() == 0, "".join(run.stderr)


def test_usage_errors_exit_2(launch, tmp_path: Path) -> None:
    unknown = launch("--nodes", "alpha,nope")
    assert unknown.finish() == 2
    assert "unknown node 'nope'" in "".join(unknown.stderr)
    missing = launch("--params", str(tmp_path / "absent.yaml"))
    assert missing.finish() == 2
    assert "--params file not found" in "".join(missing.stderr)
    assert not list((tmp_path / "out").glob("*.json"))  # nothing was started


#: A child that idles until SIGINT, then exits 0.
IDLE = "import time\ntry:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    pass\n"


def python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def supervise(
    sup: launcher.Supervisor, until: Callable[[launcher.Supervisor], bool], timeout: float = 20
) -> launcher.Outcome:
    """Run ``sup`` until ``until(sup)`` holds (then stop it) or it ends by itself."""
    stop = threading.Event()
    deadline = time.monotonic() + timeout

    def tick(s: launcher.Supervisor) -> None:
        if until(s) or time.monotonic() > deadline:
            stop.set()

    outcome = sup.run(stop, poll_s=0.02, on_tick=tick)
    assert time.monotonic() <= deadline + 15, "the supervisor outlived its deadline"
    return outcome


def test_supervisor_direct_with_python_children() -> None:
    specs = [launcher.ChildSpec(f"c{i}", python(IDLE)) for i in range(2)]
    sink = io.StringIO()
    sup = launcher.Supervisor(specs, sigint_timeout_s=2.0, out=sink)
    stop = threading.Event()
    timer = threading.Timer(0.5, stop.set)
    timer.start()
    assert sup.run(stop) == launcher.Outcome("stopped")
    assert sup.statuses == {"c0": "exited(0)", "c1": "exited(0)"}
    assert not [pid for pid in sup.pids.values() if alive(pid)]
    assert sink.getvalue().count("running") == 2
    assert {c.state for c in sup.children()} == {"stopped"}


def test_supervisor_respawns_a_killed_child_and_keeps_the_others() -> None:
    specs = [launcher.ChildSpec(n, python(IDLE), respawn=True) for n in ("a", "b")]
    sink = io.StringIO()
    policy = launcher.RespawnPolicy(initial_delay_s=0.1, max_delay_s=0.1)
    sup = launcher.Supervisor(specs, out=sink, policy=policy)
    first: dict[str, int] = {}
    seen: list[str] = []

    def killed_and_back(s: launcher.Supervisor) -> bool:
        info = {c.name: c for c in s.children()}
        seen.append(info["a"].state)
        if not first:
            first.update(s.pids)
            os.kill(first["a"], signal.SIGKILL)
        return info["a"].state == "running" and info["a"].restarts == 1

    assert supervise(sup, killed_and_back) == launcher.Outcome("stopped")
    assert "restarting" in seen  # it waited out its back-off
    info = {c.name: c for c in sup.children()}
    assert info["a"].restarts == 1 and info["b"].restarts == 0
    assert sup.pids["a"] != first["a"] and sup.pids["b"] == first["b"]
    assert f"a: exited(-{int(signal.SIGKILL)})" in sink.getvalue()
    assert "a: restart 1 in 0.1 s" in sink.getvalue() and "a: running, restart 1" in sink.getvalue()
    assert not [pid for pid in [*first.values(), *sup.pids.values()] if alive(pid)]


def test_supervisor_a_child_not_respawned_is_reported_and_the_others_go_on() -> None:
    specs = [
        launcher.ChildSpec("node", python(IDLE), respawn=True),
        launcher.ChildSpec("fleet", python("raise SystemExit(4)"), respawn=False, critical=False),
    ]
    sink = io.StringIO()
    sup = launcher.Supervisor(specs, out=sink)
    t0 = time.monotonic()
    # The fleet is dead at once; the node must still be running a while later.
    outcome = supervise(sup, lambda s: time.monotonic() - t0 > 1.5)
    assert outcome == launcher.Outcome("stopped")
    info = {c.name: c for c in sup.children()}
    assert info["fleet"].state == "dead" and info["fleet"].last_exit == 4
    assert info["node"].state == "stopped" and info["node"].restarts == 0
    assert "fleet: exited(4); not restarted, the others go on" in sink.getvalue()
    assert "fleet: restart" not in sink.getvalue()


def test_supervisor_restart_budget_is_a_sliding_window() -> None:
    # Dies every ~0.2 s; 2 restarts allowed per 0.3 s: old restarts leave the window.
    dies = "import time; time.sleep(0.2); raise SystemExit(5)"
    policy = launcher.RespawnPolicy(0.05, 0.1, max_restarts=2, window_s=0.3)
    sup = launcher.Supervisor([launcher.ChildSpec("c", python(dies), respawn=True)], policy=policy)
    sup_out = supervise(sup, lambda s: s.children()[0].restarts >= 5)
    assert sup_out == launcher.Outcome("stopped"), sup_out
    # The same child with a budget that never empties in time: gave up.
    policy = launcher.RespawnPolicy(0.05, 0.1, max_restarts=2, window_s=60)
    sink = io.StringIO()
    sup = launcher.Supervisor(
        [launcher.ChildSpec("c", python(dies), respawn=True)], out=sink, policy=policy
    )
    assert supervise(sup, lambda s: False) == launcher.Outcome("gave-up", "c", 5)
    info = sup.children()[0]
    assert info.state == "gave-up" and info.restarts == 2
    assert "after 2 restarts in 60 s; gave up" in info.message


def test_supervisor_end_codes_end_the_run_other_exits_respawn() -> None:
    # First start: killed by a signal (respawned); second start: exits 1, an end code.
    flag = Path(os.environ.get("TMPDIR", "/tmp")) / f"end-codes-{os.getpid()}"
    flag.unlink(missing_ok=True)
    code = (
        "import os, signal, sys, time\n"
        f"flag = {str(flag)!r}\n"
        "if not os.path.exists(flag):\n"
        "    open(flag, 'w').close(); os.kill(os.getpid(), signal.SIGKILL)\n"
        "time.sleep(0.2); sys.exit(1)\n"
    )
    spec = launcher.ChildSpec("report", python(code), respawn=True, end_codes=(0, 1))
    policy = launcher.RespawnPolicy(0.05, 0.05)
    sup = launcher.Supervisor([spec], out=io.StringIO(), policy=policy)
    try:
        assert supervise(sup, lambda s: False) == launcher.Outcome("ended", "report", 1)
    finally:
        flag.unlink(missing_ok=True)
    info = sup.children()[0]
    assert info.restarts == 1 and info.state == "ended"


def test_shutdown_gives_a_child_its_own_sigint_timeout() -> None:
    # Writing a report after SIGINT takes a while: it must not be SIGTERMed meanwhile.
    slow = (
        "import signal, sys, time\n"
        "signal.signal(signal.SIGINT, lambda *_: (time.sleep(1.0), sys.exit(130)))\n"
        "signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))\n"
        "while True: time.sleep(0.05)\n"
    )
    specs = [
        launcher.ChildSpec(launcher.REPORT_NODE, python(slow), sigint_timeout_s=5.0),
        launcher.ChildSpec("other", python(slow)),
    ]
    sup = launcher.Supervisor(specs, sigint_timeout_s=0.2, sigterm_timeout_s=2.0)
    t0 = time.monotonic()
    assert supervise(sup, lambda s: time.monotonic() - t0 > 0.5) == launcher.Outcome("stopped")
    codes = {c.name: c.last_exit for c in sup.children()}
    assert codes == {launcher.REPORT_NODE: 130, "other": 143}
    # A stopped --report run exits with the report's code (its partial report's 130).
    assert launcher.exit_code(launcher.Outcome("stopped"), sup) == 130


def test_child_status_levels() -> None:
    from hybridnet_nodes.launch_diagnostics import child_status
    from hybridnet_nodes.launch_supervisor import ChildInfo
    from msgs_py.diagnostics import level_name

    def level(state: str, restarts: int = 0) -> str:
        return level_name(child_status(ChildInfo("n", state, 7, restarts, -9, "text")))

    assert level("running") == "OK" and level("running", 2) == "WARN"
    assert level("restarting", 1) == "WARN"
    assert level("gave-up", 5) == "ERROR" and level("dead") == "ERROR"
    assert level("stopped") == "OK" and level("ended") == "OK" and level("pending") == "STALE"
    status = child_status(ChildInfo("path-planner", "running", 42, 1, -9, "restarted"))
    assert status.name == "hybridnet_launcher: path-planner"
    assert {kv.key: kv.value for kv in status.values} == {
        "pid": "42",
        "restarts": "1",
        "last_exit": "-9",
    }


def test_stack_registry_shape() -> None:
    names = launcher.select_nodes(launcher.NODES, None)
    assert [launcher.NODES[n][1] for n in names] == [
        "hybridnet-gd-registry",
        "hybridnet-d2d-clustering",
        "hybridnet-tdcc-election",
        "hybridnet-network-configurator",
        "hybridnet-uav-assignment",
        "hybridnet-path-planner",
    ]
    assert launcher.select_nodes(launcher.NODES, "hybridnet-path-planner,gd-registry") == [
        "path-planner",
        "gd-registry",
    ]
    for name, (target, script) in launcher.NODES.items():
        assert script == f"hybridnet-{name}"
        module, _, cls = target.partition(":")
        assert module.startswith("hybridnet_nodes.nodes.") and cls


@pytest.mark.parametrize("name", list(launcher.NODES))
def test_stack_node_classes_exist(name: str) -> None:
    """Catches the registry drifting from hybridnet_nodes/nodes (skips until a node exists)."""
    module, _, cls = launcher.NODES[name][0].partition(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != module:
            raise
        pytest.skip(f"{module} not written yet")
    assert hasattr(mod, cls), f"{module} has no {cls}"


def test_launcher_statuses_on_diagnostics() -> None:
    """The launcher's node publishes one status per child; a restart is a WARN."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from hybridnet_nodes.launch_diagnostics import LaunchDiagnostics
    from msgs_py.diagnostics import level_name
    from msgs_py.qos import DIAGNOSTICS_QOS

    diagnostics = LaunchDiagnostics.start()
    assert diagnostics is not None
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("launcher_probe", context=context)
    seen: dict[str, list[tuple[str, dict[str, str]]]] = {}

    def on_msg(msg: DiagnosticArray) -> None:
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            seen.setdefault(s.name, []).append((level_name(s), values))

    node.create_subscription(DiagnosticArray, "/diagnostics", on_msg, DIAGNOSTICS_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    specs = [launcher.ChildSpec(n, python(IDLE), respawn=True) for n in ("a", "b")]
    policy = launcher.RespawnPolicy(initial_delay_s=0.1, max_delay_s=0.1)
    sup = launcher.Supervisor(specs, out=io.StringIO(), policy=policy)
    killed: list[int] = []

    def tick(s: launcher.Supervisor) -> None:
        diagnostics.update(s)
        # Once the probe hears the launcher, kill a; stop once its restart is on the topic.
        if not killed and seen:
            killed.append(s.pids["a"])
            os.kill(killed[0], signal.SIGKILL)

    stop = threading.Event()

    def until() -> None:
        wait_for(
            lambda: any(
                lvl == "WARN" and v["restarts"] == "1" and v["last_exit"] == "-9"
                for lvl, v in seen.get("hybridnet_launcher: a", [])
            ),
            20,
            "a restarted WARN status",
        )

    failed: list[AssertionError] = []

    def watch() -> None:
        try:
            until()
        except AssertionError as exc:
            failed.append(exc)
        finally:
            stop.set()

    watcher = threading.Thread(target=watch, daemon=True)
    try:
        watcher.start()
        outcome = sup.run(stop, poll_s=0.05, on_tick=tick)
        assert not failed, f"{failed[0]}: {seen}"
        diagnostics.update(sup, force=True)
        wait_for(
            lambda: (
                seen["hybridnet_launcher: b"][-1][0] == "OK"
                and seen["hybridnet_launcher: b"][-1][1]["pid"] == ""
            ),
            5,
            "b stopped",
        )
    finally:
        stop.set()
        diagnostics.close()
        executor.shutdown()
        spinner.join(timeout=5)
        node.destroy_node()
        context.try_shutdown()
    assert outcome == launcher.Outcome("stopped")
    b = seen["hybridnet_launcher: b"]
    assert b[0][0] == "OK" and b[0][1]["restarts"] == "0" and b[0][1]["pid"].isdigit()
    assert not [pid for pid in [*killed, *sup.pids.values()] if alive(pid)]
