"""``hybridnet-sim-uav`` under hostile traffic (127.0.0.1 only, bounded in count and time).

The scenarios of /work/shared/repro (takeoff_repro.py, fuzz_sim.py) as tests: a sysid-200
client arming and commanding a take-off to 1e9 m, spoofed datagrams trying to redirect the
telemetry, and a garbage flood; all the while the real ground station's heartbeats must
keep arriving at their rate.
"""

from __future__ import annotations

import itertools
import random
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sim_uav_gcs import Gcs, free_udp_ports, make_keys, sim_uav, stop

from hybridnet_nodes.mavlink.adapter import Command, CommandResult, mavlink
from hybridnet_nodes.mavlink.signing import LinkSigner

#: The heartbeat interval the tests ask for, s; a gap of MAX_GAP_S means a stalled loop.
HEARTBEAT_S = 0.25
MAX_GAP_S = 1.0
OTHER_KEY = bytes(range(32))


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], dict[int, bytes]]:
    path, keys = make_keys(tmp_path_factory.mktemp("keys"), range(1, 3))
    return ["--key-file", str(path)], keys


class Hostile:
    """A client on its own loopback port that sends whatever it likes to one vehicle."""

    def __init__(self, port: int, sysid: int = 200, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.target = ("127.0.0.1", port)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
        if key is not None:
            LinkSigner(key).attach(self.mav)
        self.sent = 0

    def send(self, msg: Any) -> bytes:
        buf = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        self.raw(buf)
        return buf

    def raw(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.target)
        except OSError:  # (a full socket buffer under the flood: that datagram is lost)
            pass
        self.sent += 1

    def received(self, duration: float) -> list[bytes]:
        """Every datagram that came back to us within ``duration`` s."""
        got: list[bytes] = []
        end = time.monotonic() + duration
        while time.monotonic() < end:
            try:
                got.append(self.sock.recvfrom(65535)[0])
            except TimeoutError:
                pass
        return got

    def close(self) -> None:
        self.sock.close()


def heartbeat_fast(gcs: Gcs) -> None:
    """Connect and ask for a heartbeat every HEARTBEAT_S (finer than 1 Hz: stalls show)."""
    gcs.connect()
    interval_us = HEARTBEAT_S * 1e6
    result = gcs.command(
        Command.SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_HEARTBEAT, interval_us
    )
    assert result == CommandResult.ACCEPTED


def heartbeats_while(gcs: Gcs, action: Callable[[], None], after_s: float = 1.0) -> list[float]:
    """Run ``action`` on a thread; the arrival times of our heartbeats during it and after."""
    times: list[float] = []
    done = threading.Event()

    def run() -> None:
        try:
            action()
        finally:
            done.set()

    worker = threading.Thread(target=run, daemon=True)
    start = time.monotonic()
    worker.start()
    end: float | None = None
    while end is None or time.monotonic() < end:
        hb = gcs.recv("HEARTBEAT", timeout=0.3)
        if hb is not None:
            times.append(time.monotonic())
        if end is None and done.is_set():
            end = time.monotonic() + after_s
        assert time.monotonic() - start < 20.0, "the hostile action did not end"
    worker.join(5.0)
    return [start, *times, time.monotonic()]


def max_gap(times: list[float]) -> float:
    return max(b - a for a, b in itertools.pairwise(times))


@pytest.fixture
def signed_sim(keys: tuple[list[str], dict[int, bytes]]) -> Iterator[tuple[Any, int, Gcs]]:
    port = free_udp_ports()
    args = ["--connection", f"udpin:127.0.0.1:{port}", "--speedup", "20", *keys[0]]
    with sim_uav(*args) as proc:
        gcs = Gcs(port, key=keys[1][1])
        try:
            heartbeat_fast(gcs)
            yield proc, port, gcs
        finally:
            gcs.close()


def test_sysid_200_arm_and_takeoff_1e9_are_ignored_and_heartbeats_keep_coming(
    signed_sim: tuple[Any, int, Gcs], keys: tuple[list[str], dict[int, bytes]]
) -> None:
    proc, port, gcs = signed_sim
    unsigned = Hostile(port)
    forged = Hostile(port, key=OTHER_KEY)
    insider = Hostile(port, key=keys[1][1])  # the right key, but not the GCS's system id
    arm = mavlink.MAVLink_command_long_message(1, 1, Command.COMPONENT_ARM_DISARM, 0, 1, *[0] * 6)
    takeoff = mavlink.MAVLink_command_long_message(1, 1, Command.NAV_TAKEOFF, 0, *[0] * 6, 1e9)
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)

    def attack() -> None:
        for h in (unsigned, forged, insider):
            for msg in (hb, arm, takeoff):
                h.send(msg)
            time.sleep(0.3)

    try:
        times = heartbeats_while(gcs, attack)
        assert max_gap(times) < MAX_GAP_S, times
        for h in (unsigned, forged, insider):
            assert h.received(0.5) == []  # no ACK, no telemetry: not even an answer
        # The GCS's own take-offs to 1e9 / 2e5 m: DENIED at once, nothing flown.
        for alt in (1e9, 2e5):
            t0 = time.monotonic()
            assert gcs.command(Command.NAV_TAKEOFF, *[0.0] * 6, alt) == CommandResult.DENIED
            assert time.monotonic() - t0 < 1.5
        beat = gcs.recv("HEARTBEAT", 1.0)
        assert beat is not None and not beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        for h in (unsigned, forged, insider):
            h.close()
    code, err = stop(proc)
    assert code == 0, err
    assert "not from the GCS 2," in err  # the insider's ARM and take-off
    assert "unsigned dropped 3," in err and "bad signature 3," in err


def test_spoofed_datagrams_do_not_redirect_the_telemetry(signed_sim: tuple[Any, int, Gcs]) -> None:
    proc, port, gcs = signed_sim
    spoofer = Hostile(port, sysid=255)  # claims to be the GCS
    forged = Hostile(port, sysid=255, key=OTHER_KEY)
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    try:
        # A genuine signed packet of the GCS, captured and replayed from another port.
        genuine = bytes(hb.pack(gcs.mav))
        gcs.mav.seq = (gcs.mav.seq + 1) % 256
        gcs.conn.write(genuine)
        time.sleep(0.1)

        def spoof() -> None:
            for _ in range(3):
                spoofer.send(hb)
                forged.send(hb)
                spoofer.raw(genuine)
                time.sleep(0.2)

        times = heartbeats_while(gcs, spoof)
        assert len(times) >= 6 and max_gap(times) < MAX_GAP_S, times
        assert spoofer.received(0.6) == [] and forged.received(0.1) == []
        assert gcs.recv("GLOBAL_POSITION_INT", 1.0) is not None
    finally:
        spoofer.close()
        forged.close()
    code, err = stop(proc)
    assert code == 0, err
    assert "replayed 3," in err and "bad signature 3," in err and "unsigned dropped 3," in err


def test_unsigned_mode_only_the_gcs_sysid_sets_the_reply_address() -> None:
    port = free_udp_ports()
    args = ["--connection", f"udpin:127.0.0.1:{port}", "--speedup", "20", "--allow-unsigned"]
    with sim_uav(*args) as proc:
        gcs = Gcs(port)
        hostile = Hostile(port, sysid=200)
        try:
            gcs.connect()
            for _ in range(3):
                hostile.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            assert hostile.received(1.2) == []
            assert gcs.recv("HEARTBEAT", 1.5) is not None
        finally:
            gcs.close()
            hostile.close()
        code, err = stop(proc)
    assert code == 0, err
    assert "unsigned accepted" in err and "unsigned dropped 0," in err


def garbage(rnd: random.Random, good: bytes) -> bytes:
    """One hostile datagram, as fuzz_sim.py makes them."""
    kind = rnd.randrange(6)
    if kind == 0:
        return rnd.randbytes(rnd.randint(1, 300))
    if kind == 1:
        return b"\xfd" + rnd.randbytes(rnd.randint(1, 290))
    if kind == 2:
        return b"\xfe" + rnd.randbytes(rnd.randint(1, 270))
    if kind == 3:
        return good[: rnd.randint(1, len(good) - 1)]
    b = bytearray(good)
    if kind == 4:
        b[rnd.randrange(len(b))] ^= 1 << rnd.randrange(8)
    else:
        b[1], b[2] = rnd.randrange(256), rnd.randrange(256)  # length, incompat flags
    return bytes(b)


def test_garbage_flood_leaves_heartbeats_flowing_on_every_link(
    keys: tuple[list[str], dict[int, bytes]],
) -> None:
    base = free_udp_ports(2)
    args = ["--fleet", "2", "--connection", f"udpin:127.0.0.1:{base}", "--speedup", "20"]
    with sim_uav(*args, *keys[0]) as proc:
        links = [Gcs(base + i, target=i + 1, key=keys[1][i + 1]) for i in range(2)]
        flood = Hostile(base)  # vehicle 1's port
        rnd = random.Random(7)
        good = bytes(
            mavlink.MAVLink_command_long_message(1, 1, 512, 0, *[0] * 7).pack(
                mavlink.MAVLink(None, 200, 190)
            )
        )
        try:
            for gcs in links:
                heartbeat_fast(gcs)
            other: list[float] = []
            watcher = threading.Thread(
                target=lambda: other.extend(heartbeats_while(links[1], lambda: time.sleep(3.0))),
                daemon=True,
            )

            def attack() -> None:
                t0 = time.monotonic()
                for _ in range(5):
                    flood.raw(bytes(60000))  # oversize: dropped unparsed
                while flood.sent < 4000 and time.monotonic() - t0 < 2.5:
                    flood.raw(garbage(rnd, good))
                    if flood.sent % 4 == 0:
                        time.sleep(0.001)

            watcher.start()
            times = heartbeats_while(links[0], attack)
            watcher.join(10.0)
            assert flood.sent > 2000
            assert max_gap(times) < MAX_GAP_S, times
            assert max_gap(other) < MAX_GAP_S, other
            assert links[0].command(Command.GET_HOME_POSITION) == CommandResult.ACCEPTED
        finally:
            flood.close()
            for gcs in links:
                gcs.close()
        code, err = stop(proc)
    assert code == 0, err
    first = next(line for line in err.splitlines() if "sysid 1: received" in line)
    assert "malformed 0," not in first and "oversize datagrams 0" not in first
