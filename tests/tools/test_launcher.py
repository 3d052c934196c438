"""hybridnet-launch with a fake node registry: start, status, SIGINT, a dying node, orphans."""

from __future__ import annotations

import importlib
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
    if role == "crasher":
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
        wait_for(path.exists, 20, f"{name} to start")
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
        # The fakes first; then this checkout if PYTHONPATH names one (a worktree).
        path = os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH")) if p)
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


def test_a_dying_node_stops_the_launch(launch) -> None:
    run = launch("--nodes", "alpha,crasher")
    alpha = run.record("alpha")
    assert run.finish() == 1
    err = "".join(run.stderr)
    assert "crasher" in err and "exited(3)" in err, err
    assert "crasher: exited(3)" in "".join(run.stdout)
    assert not alive(alpha["pid"]) and not alive(run.record("crasher")["pid"])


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


def test_supervisor_direct_with_python_children() -> None:
    code = "import time\ntry:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    pass\n"
    specs = [launcher.ChildSpec(f"c{i}", [sys.executable, "-c", code]) for i in range(2)]
    lines: list[str] = []

    class Sink:
        def write(self, text: str) -> None:
            lines.append(text)

        def flush(self) -> None:
            pass

    sup = launcher.Supervisor(specs, sigint_timeout_s=2.0, out=Sink())  # type: ignore[arg-type]
    stop = threading.Event()
    timer = threading.Timer(0.5, stop.set)
    timer.start()
    assert sup.run(stop) is None
    assert sup.statuses == {"c0": "exited(0)", "c1": "exited(0)"}
    assert not [pid for pid in sup.pids.values() if alive(pid)]
    assert sum("running" in line for line in lines) == 2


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
