"""Link quality from sequence numbers, duplicates, late packets; mission progress evidence."""

from __future__ import annotations

import pytest

from hybridnet_nodes.mavlink.link_monitor import LinkQuality, MissionProgress


def packet(seq: int, body: bytes = b"x") -> bytes:
    return bytes([0xFD, seq]) + body


def test_gaps_are_losses_and_quality_is_the_fraction_that_arrived() -> None:
    q = LinkQuality(window=100)
    assert q.quality is None
    for seq in range(0, 100, 2):  # every other packet lost
        assert not q.observe(seq, packet(seq), now=seq * 0.01).late
    assert q.lost == 49 and q.received == 50
    assert q.quality == pytest.approx(50 / 99)


def test_sequence_numbers_wrap_at_256() -> None:
    q = LinkQuality()
    for i in range(600):
        q.observe(i % 256, packet(i % 256, i.to_bytes(2, "big")), now=i * 0.01)
    assert (q.lost, q.late, q.duplicates) == (0, 0, 0) and q.quality == 1.0


def test_a_duplicate_is_dropped_and_a_late_packet_is_marked_and_not_lost() -> None:
    q = LinkQuality()
    q.observe(10, packet(10), now=1.0)
    assert q.observe(10, packet(10), now=1.0).duplicate and q.duplicates == 1
    q.observe(13, packet(13), now=1.01)  # 11 and 12 missing so far
    assert q.lost == 2
    fate = q.observe(11, packet(11), now=1.02)  # 11 was only late
    assert fate.late and not fate.duplicate
    assert q.lost == 1 and q.late == 1
    assert q.is_duplicate(packet(11)) and not q.is_duplicate(packet(12))


def test_the_window_bounds_the_memory_and_old_numbers_after_a_pause_are_new() -> None:
    q = LinkQuality(window=8)
    for seq in range(20):
        q.observe(seq, packet(seq), now=0.0)
    assert q.observe(5, packet(5, b"reordered"), now=0.1).late  # behind, moments later
    # 200 packets lost in an outage: the next number is 181 "ahead", i.e. behind by 75.
    assert not q.observe(200, packet(200), now=2.0).late
    assert not q.observe(201, packet(201), now=2.01).late
    # A reboot restarts the numbers: behind by a few, but long after: a new run.
    assert not q.observe(3, packet(3, b"rebooted"), now=9.0).late
    assert len(q._history) == 8
    with pytest.raises(ValueError, match="window=0"):
        LinkQuality(window=0)


def test_progress_counts_restarts_but_not_jumps_the_ground_station_asked_for() -> None:
    p = MissionProgress()
    for seq in (0, 1, 2, 3):
        p.on_current(seq, active=True)
    p.expect_current(1)
    p.on_current(1, active=True)  # asked for
    p.on_current(2, active=True)
    p.on_current(0, active=True)  # not asked for: a restart
    assert (p.restarts, p.highest_current) == (1, 3)
    p.on_current(0, active=False)  # a mission not flown does not count
    assert p.restarts == 1
    p.on_current(7, active=False, complete=True)  # the last item, mission complete
    assert p.highest_current == 7
    p.on_reached(2)
    p.restore([0, 1], 5, 2)
    assert p.reached == [0, 1, 2] and p.restarts == 3 and p.highest_current == 7
    p.reset()
    assert (p.reached, p.highest_current, p.restarts) == ([], None, 0)
