"""Helpers of the cross-process tests: this test run's environment, processes, waiting."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hybridnet_nodes.dds import stays_on_host

BIN = Path(sys.executable).parent
#: The small scenario of the cross-process runs: 3 UAVs of which 3 fly, short missions.
SMALL = {
    "seed": 5,
    "area": {"width_m": 1500, "height_m": 1500},
    "terrain": {"source": "synthetic", "relief_m": 60, "seed": 4},
    "gds": {"count": 40},
    "eoc": {"x_m": 0, "y_m": 0},
    "params": {"fleet_size": 3, "moead_pop_size": 12, "moead_generations": 10},
}
REPO = Path(__file__).resolve().parents[2]


def env() -> dict[str, str]:
    """This test's environment (its ROS_DOMAIN_ID, DDS on this host)."""
    e = dict(os.environ)
    assert stays_on_host(e) and "ROS_DOMAIN_ID" in e
    return e


def tool(name: str, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    script = BIN / name
    assert script.is_file(), f"{script} missing: pip install -e . --no-deps"
    return subprocess.run(
        [str(script), *args], env=env(), capture_output=True, text=True, timeout=timeout
    )


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (zombies do not count)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@dataclass
class Proc:
    """A process in its own session whose output is collected by threads."""

    popen: subprocess.Popen[str]
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)

    @classmethod
    def start(cls, argv: list[str]) -> Proc:
        popen = subprocess.Popen(
            argv, env=env(), text=True, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, start_new_session=True,
        )  # fmt: skip
        proc = cls(popen)
        for stream, lines in ((popen.stdout, proc.stdout), (popen.stderr, proc.stderr)):
            threading.Thread(target=lambda s=stream, ls=lines: ls.extend(s), daemon=True).start()
        return proc

    def kill_group(self) -> None:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
        self.popen.wait(timeout=10)
