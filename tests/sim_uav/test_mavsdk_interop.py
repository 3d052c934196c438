"""MAVSDK as the ground station of ``hybridnet-sim-uav`` (interoperability, issue item (b)).

MAVSDK >= 4 is the native binding: the MAVSDK C++ library runs inside this process
(no ``mavsdk_server``, no gRPC port). It listens on ``udpin://127.0.0.1:P``; the simulator
sends to it with ``--connection udpout:127.0.0.1:P``. The test also checks that every
socket either side opened is bound to 127.0.0.1, and that MAVSDK's are gone after
``destroy()``.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk", minversion="4")
from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle  # noqa: E402
from mavsdk.plugins.action.action import Action  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import MissionItem as RawItem  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw, MissionRawResult  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import Telemetry  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sim_uav_gcs import HOME, five_items, free_udp_ports, sim_uav, stop  # noqa: E402

from hybridnet_nodes.mavlink.adapter import MissionItem  # noqa: E402

FIELDS = (
    "seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
    "param4", "x", "y", "z", "mission_type",
)  # fmt: skip


def to_raw(item: MissionItem) -> RawItem:
    return RawItem(**{f: getattr(item, f) for f in FIELDS})


def from_raw(raw: RawItem) -> MissionItem:
    return MissionItem(**{f: getattr(raw, f) for f in FIELDS})


def sockets_of(pid: int | str) -> list[tuple[str, str, int]]:
    """(protocol, local address, port) of every inet socket process ``pid`` holds."""
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for proto in ("udp", "tcp", "udp6", "tcp6"):
        path = Path(f"/proc/net/{proto}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            cols = line.split()
            if cols[9] not in inodes:
                continue
            addr_hex, port_hex = cols[1].split(":")
            if proto.endswith("6"):
                raw = bytes.fromhex(addr_hex)
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                addr = socket.inet_ntop(socket.AF_INET6, words)
            else:
                addr = socket.inet_ntoa(bytes.fromhex(addr_hex)[::-1])
            out.append((proto, addr, int(port_hex, 16)))
    return out


def wait_for(cond, timeout: float = 5.0, step: float = 0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(step)
    return cond()


#: MAVSDK's system id as a ComponentType.GROUND_STATION.
MAVSDK_GCS_SYSID = 245


def test_mavsdk_connects_uploads_downloads_and_reads_position() -> None:
    port = free_udp_ports()
    before = set(sockets_of("self"))
    args = ["--connection", f"udpout:127.0.0.1:{port}", "--speedup", "50", "--sysid", "2"]
    # MAVSDK does not sign here; as a ground station it is system 245.
    args += ["--allow-unsigned", "--gcs-sysid", str(MAVSDK_GCS_SYSID)]
    with sim_uav(*args) as proc:
        drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            assert drone.add_any_connection(f"udpin://127.0.0.1:{port}") == 0  # SUCCESS
            system = drone.first_autopilot(10.0)
            assert system is not None, "MAVSDK found no autopilot"
            assert system.get_system_id() == 2 and system.has_autopilot()
            assert system.autopilot_type() == Autopilot.GENERIC
            assert system.vehicle_type() == Vehicle.MULTICOPTER

            items, _ = five_items()
            mission = MissionRaw(system)
            assert mission.upload_mission([to_raw(i) for i in items]) == MissionRawResult.SUCCESS
            back = [from_raw(r) for r in mission.download_mission()]
            assert len(back) == len(items)
            for sent, got in zip(items, back, strict=True):
                assert sent.differences(got, ignore=()) == [], sent.seq

            telemetry = Telemetry(system)

            def fix() -> object:
                p = telemetry.position()
                return p if math.isfinite(p.latitude_deg) else None

            pos = wait_for(fix)
            assert pos is not None, "no position from GLOBAL_POSITION_INT"
            assert pos.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
            assert pos.longitude_deg == pytest.approx(HOME[1], abs=1e-6)
            assert pos.absolute_altitude_m == pytest.approx(HOME[2], abs=0.05)
            assert Action(system).arm() is not None
            assert wait_for(telemetry.armed), "MAVSDK does not see the vehicle armed"

            # every socket MAVSDK (in this process) and the simulator opened is loopback
            ours = set(sockets_of("self")) - before
            theirs = sockets_of(proc.pid)
            assert ours and theirs
            for proto, addr, p in ours | set(theirs):
                assert addr == "127.0.0.1", (proto, addr, p)
        finally:
            drone.destroy()
        assert not [s for s in sockets_of("self") if s[2] == port]  # MAVSDK closed its port
        code, err = stop(proc)
    assert code == 0, err
