"""MAVProxy uploads a mission to the simulated UAV (``wp load``) and reads it back (``wp list``).

Skipped when MAVProxy is not installed: it is no project dependency (its requirements pull
in OpenCV and VTK); ``pip install --no-deps MAVProxy pyserial`` is enough for this test.
MAVProxy listens on ``udpin:127.0.0.1:P`` (a loopback socket; its ``udpout`` would send
from a wildcard-bound socket) and the simulator sends to it. Its commands go in on stdin
once it has seen the vehicle (``--cmd`` runs before the first heartbeat arrives, when a
udpin link cannot send yet).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sim_uav_gcs import five_items, free_udp_ports, sim_uav, stop
from test_mavsdk_interop import sockets_of

from hybridnet_nodes.mavlink.adapter import MissionItem

_found = Path(sys.executable).with_name("mavproxy.py")
MAVPROXY = _found if _found.exists() else Path(shutil.which("mavproxy.py") or "/nonexistent")

pytestmark = pytest.mark.skipif(
    not MAVPROXY.exists(), reason="MAVProxy (mavproxy.py) is not installed"
)


#: A line of MAVProxy's ``wp list`` listing: command frame lat lon alt p1=...
LISTED = re.compile(r"^(\d+) (\d+) (-?\d+\.\d{10}) (-?\d+\.\d{10}) (-?[\d.]+) p1=", re.M)


def write_wpl(path: Path, items: list[MissionItem]) -> None:
    """A ``QGC WPL 110`` mission file (MAVProxy's ``wp load`` / ``wp save`` format)."""
    rows = ["QGC WPL 110"]
    for it in items:
        fields = (
            it.seq, it.current, it.frame, it.command, it.param1, it.param2, it.param3,
            it.param4, f"{it.lat_deg:.7f}", f"{it.lon_deg:.7f}", it.z, it.autocontinue,
        )  # fmt: skip
        rows.append("\t".join(str(v) for v in fields))
    path.write_text("\n".join(rows) + "\n")


def read_wpl(path: Path) -> list[list[str]]:
    lines = path.read_text().splitlines()
    assert lines and lines[0].startswith("QGC WPL 110"), lines[:1]
    return [line.split("\t") for line in lines[1:] if line.strip()]


def wait_output(log: Path, text: str, timeout: float = 20.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in log.read_text(errors="replace"):
            return True
        time.sleep(0.1)
    return False


def test_mavproxy_uploads_and_reads_back_the_mission(tmp_path: Path) -> None:
    port = free_udp_ports()
    items, _ = five_items()
    mission = tmp_path / "mission.txt"
    write_wpl(mission, items)
    state = tmp_path / "mavproxy"
    state.mkdir()
    out = tmp_path / "mavproxy.out"
    # MAVProxy does not sign: unsigned packets from its system id (255) are allowed.
    interop = ["--allow-unsigned", "--gcs-sysid", "255"]
    with sim_uav("--connection", f"udpout:127.0.0.1:{port}", "--speedup", "50", *interop) as proc:
        cmd = [
            sys.executable, str(MAVPROXY), "--master", f"udpin:127.0.0.1:{port}",
            "--target-system", "1", "--target-component", "1", "--default-modules", "wp",
            "--state-basedir", str(state),
        ]  # fmt: skip
        with out.open("w") as sink:
            mp = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=sink, stderr=subprocess.STDOUT, cwd=state
            )
        try:
            assert wait_output(out, "Detected vehicle 1:1"), out.read_text()
            assert mp.stdin is not None
            mp.stdin.write(f"wp load {mission}\n".encode())
            mp.stdin.flush()
            assert wait_output(out, "Got MISSION_ACK: TYPE_MISSION: ACCEPTED"), out.read_text()
            mp.stdin.write(b"wp list\n")
            mp.stdin.flush()
            assert wait_output(out, f"Saved {len(items)} waypoints"), out.read_text()
            for proto, addr, p in sockets_of(mp.pid):
                assert addr == "127.0.0.1", (proto, addr, p)
        finally:
            mp.kill()  # (MAVProxy ignores SIGTERM and its "exit" does not end a piped run)
            mp.wait()
        code, err = stop(proc)
    assert code == 0, err
    assert "uploads 1" in err
    rows = read_wpl(state / "way.txt")
    assert len(rows) == len(items)
    for it, row in zip(items, rows, strict=True):
        assert [int(v) for v in row[:4]] == [it.seq, it.current, it.frame, it.command]
        assert [float(v) for v in row[4:8]] == [it.param1, it.param2, it.param3, it.param4]
        # (wp save writes 6 decimals: 1e-6 deg, ~0.1 m)
        assert float(row[8]) == pytest.approx(it.lat_deg, abs=5.1e-7)
        assert float(row[9]) == pytest.approx(it.lon_deg, abs=5.1e-7)
        assert float(row[10]) == pytest.approx(it.z, abs=1e-6)
        assert int(row[11]) == it.autocontinue
    # its console listing has 10 decimals: the upload through MAVProxy was exact
    listed = LISTED.findall(out.read_text(errors="replace"))
    assert len(listed) == len(items)
    for it, (command, frame, lat, lon, alt) in zip(items, listed, strict=True):
        assert (int(command), int(frame)) == (it.command, it.frame)
        assert round(float(lat) * 1e7) == it.x and round(float(lon) * 1e7) == it.y
        assert float(alt) == pytest.approx(it.z, abs=1e-6)
