"""The loopback UDP impairment proxy: drop, duplicate, reorder, counters, loopback only."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from hybridnet_nodes.mavlink.adapter import free_loopback_port_block
from hybridnet_nodes.tools.udp_impair import UdpImpairProxy

CLI = [sys.executable, "-m", "hybridnet_nodes.tools.udp_impair"]


@pytest.fixture
def target() -> Iterator[socket.socket]:
    """The far end: a loopback socket on a free port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.3)  # a datagram still to come is due well within this
    yield s
    s.close()


@pytest.fixture
def client() -> Iterator[socket.socket]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.3)
    yield s
    s.close()


def port_of(s: socket.socket) -> int:
    return int(s.getsockname()[1])


def receive_all(s: socket.socket) -> list[bytes]:
    """Everything that arrives until the socket has been quiet for its timeout."""
    out = []
    while True:
        try:
            out.append(s.recvfrom(65535)[0])
        except TimeoutError:
            return out


def send_numbered(c: socket.socket, port: int, n: int, gap_s: float = 0.0) -> list[bytes]:
    sent = [f"pkt-{i:03d}".encode() for i in range(n)]
    for data in sent:
        c.sendto(data, ("127.0.0.1", port))
        if gap_s:
            time.sleep(gap_s)  # keep the order of arrival at the proxy unambiguous
    return sent


def test_clean_proxy_forwards_everything_in_order_both_ways(target, client) -> None:
    with UdpImpairProxy(0, port_of(target)) as proxy:
        sent = send_numbered(client, proxy.listen_port, 50)
        got = receive_all(target)
        assert got == sent
        # replies go back to the last client
        target.sendto(b"reply", ("127.0.0.1", proxy.source_port))
        assert client.recvfrom(100)[0] == b"reply"
        stats = proxy.stats()
    assert stats["to_target"].forwarded == 50 and stats["to_target"].dropped == 0
    assert stats["to_client"].forwarded == 1


def test_drop_all_forwards_nothing(target, client) -> None:
    with UdpImpairProxy(0, port_of(target), drop=1.0) as proxy:
        send_numbered(client, proxy.listen_port, 20)
        assert receive_all(target) == []
        stats = proxy.stats()["to_target"]
    assert (stats.received, stats.dropped, stats.forwarded) == (20, 20, 0)


def test_duplicate_all_doubles(target, client) -> None:
    with UdpImpairProxy(0, port_of(target), duplicate=1.0) as proxy:
        sent = send_numbered(client, proxy.listen_port, 10)
        got = receive_all(target)
        stats = proxy.stats()["to_target"]
    assert got == [d for d in sent for _ in range(2)]
    assert (stats.forwarded, stats.duplicated) == (20, 10)


def test_reorder_swaps_neighbours(target, client) -> None:
    # a long hold so that the packet after a held one always releases it
    with UdpImpairProxy(0, port_of(target), reorder=1.0, reorder_hold_s=1.0) as proxy:
        sent = send_numbered(client, proxy.listen_port, 6, gap_s=0.01)
        got = receive_all(target)
        stats = proxy.stats()["to_target"]
    assert got == [sent[1], sent[0], sent[3], sent[2], sent[5], sent[4]]
    assert stats.reordered == 3


def test_lone_held_packet_is_released_after_the_hold(target, client) -> None:
    with UdpImpairProxy(0, port_of(target), reorder=1.0, reorder_hold_s=0.05) as proxy:
        sent = send_numbered(client, proxy.listen_port, 1)
        assert receive_all(target) == sent


def test_counters_add_up_and_seed_repeats(target, client) -> None:
    def run(seed: int) -> tuple[list[bytes], dict]:
        with UdpImpairProxy(
            0, port_of(target), drop=0.3, duplicate=0.2, reorder=0.2, seed=seed
        ) as proxy:
            send_numbered(client, proxy.listen_port, 200, gap_s=0.001)
            got = receive_all(target)
            time.sleep(0.1)  # a held packet is released by its timer
            got += receive_all(target)
        return got, proxy.stats()["to_target"]

    got, stats = run(3)
    assert stats.received == 200
    assert stats.dropped + stats.forwarded - stats.duplicated == stats.received
    assert len(got) == stats.forwarded
    assert 0 < stats.dropped < 200 and stats.duplicated > 0 and stats.reordered > 0
    got2, stats2 = run(3)
    assert sorted(got2) == sorted(got)  # same fates for the same seed
    assert stats2 == stats


def test_directions_impair_independently(target, client) -> None:
    with UdpImpairProxy(0, port_of(target), drop=(0.0, 1.0)) as proxy:
        sent = send_numbered(client, proxy.listen_port, 5)
        assert receive_all(target) == sent
        target.sendto(b"reply", ("127.0.0.1", proxy.source_port))
        assert receive_all(client) == []
        stats = proxy.stats()
    assert stats["to_target"].forwarded == 5
    assert stats["to_client"].dropped == 1


@pytest.mark.parametrize("host", ["any.invalid", "gcs.invalid", "localhost.invalid"])
def test_non_loopback_host_is_refused(host: str) -> None:
    with pytest.raises(ValueError, match=host.replace(".", r"\.")):
        UdpImpairProxy(14600, 14541, host=host)


def test_bad_probability_is_refused() -> None:
    with pytest.raises(ValueError, match="drop"):
        UdpImpairProxy(0, 14541, drop=1.5)


def test_cli_runs_until_sigint_and_prints_counters(target, client) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        listen = port_of(s)
    proc = subprocess.Popen(
        [*CLI, "--listen", str(listen), "--target", str(port_of(target)), "--drop", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert "127.0.0.1" in proc.stdout.readline()  # bound and running
        send_numbered(client, listen, 3)
        assert len(receive_all(target)) == 3
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "to_target: received=3 forwarded=3" in out


def test_cli_refuses_non_loopback() -> None:
    proc = subprocess.run(
        [*CLI, "--listen", "14600", "--target", "14541", "--host", "0.0.0.0"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert proc.returncode == 2
    assert "0.0.0.0" in proc.stderr


def test_count_runs_one_proxy_per_vehicle_port() -> None:
    base = free_loopback_port_block(2)  # the proxies need consecutive target ports
    targets = []
    for port in (base, base + 1):
        t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t.bind(("127.0.0.1", port))
        targets.append(t)
    ports = [base, base + 1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybridnet_nodes.tools.udp_impair", "--listen", "0",
         "--target", str(ports[0]), "--count", "2", "--seed", "1"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        listen = []
        for _ in range(2):
            line = proc.stdout.readline()  # type: ignore[union-attr]
            listen.append(int(line.split("127.0.0.1:")[1].split()[0]))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as c:
            for i, port in enumerate(listen):
                c.sendto(f"to {i}".encode(), ("127.0.0.1", port))
            for i, t in enumerate(targets):
                t.settimeout(5.0)
                assert t.recvfrom(100)[0] == f"to {i}".encode()
    finally:
        proc.terminate()
        proc.wait(10)
        for t in targets:
            t.close()
    bad = subprocess.run(
        [sys.executable, "-m", "hybridnet_nodes.tools.udp_impair", "--listen", "0",
         "--target", "9", "--count", "0"], capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "--count=0" in bad.stderr
