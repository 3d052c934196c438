"""The ground-station side of one MAVLink vehicle: telemetry, missions, commands.

:class:`VehicleLink` is what the EOC's bridge node holds per UAV. One receive thread per
link reads every datagram, keeps a :class:`Telemetry` snapshot up to date and hands the
protocol messages (``MISSION_*``, ``COMMAND_ACK``) to the blocking operations
(:meth:`VehicleLink.upload_mission`, :meth:`VehicleLink.command_long`, ...), which run
on the caller's thread and wait on a queue with the mission protocol's timeouts.

The mission protocol follows https://mavlink.io/en/services/mission.html: the vehicle
pulls items with ``MISSION_REQUEST_INT`` (or the legacy ``MISSION_REQUEST``, answered
with a legacy ``MISSION_ITEM``) in any order and as often as it likes; the ground
station re-sends ``MISSION_COUNT`` after ``timeout_s`` (1.5 s, the spec's default) and
the last requested item after ``item_timeout_s`` (250 ms, doubling per silent retry up
to ``timeout_s``), up to ``retries`` (5) times in a row, and cancels the transfer with
``MISSION_ACK(OPERATION_CANCELLED)`` when the retries run out.

Once a transfer sees loss (a timeout or a genuine repeat request), every item it sends
(upload) or requests (download) goes out twice, as does the first COUNT / REQUEST_LIST
of the next transfer: the spec has the receiver drop out-of-sequence copies ("not
treated as errors"), and a spec vehicle re-requests at once on a stale copy, which
turns a lost request into a short round trip instead of a 250 ms timeout. A repeat
request that arrives within 50 ms of our answer is the echo of our own second copy
and is not answered again (that would double the traffic at every item). A
``MISSION_ACK(INVALID_SEQUENCE)`` during an upload is ignored for the same reason.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import select
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from hybridnet_nodes.mavlink.adapter import (
    GCS_COMPONENT_ID,
    GCS_SYSTEM_ID,
    Command,
    CommandResult,
    MavlinkError,
    MavlinkTimeout,
    MissionItem,
    MissionResult,
    MissionType,
    connect,
    mavlink,
    result_name,
)
from hybridnet_nodes.mavlink.link_monitor import LinkQuality, MissionProgress

log = logging.getLogger(__name__)

#: Messages the blocking operations wait for; everything else is telemetry only.
PROTOCOL_TYPES = frozenset(
    {
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",
        "MISSION_ACK",
        "MISSION_COUNT",
        "MISSION_ITEM_INT",
        "MISSION_ITEM",
        "COMMAND_ACK",
    }
)
#: EXTENDED_SYS_STATE.landed_state values of a vehicle off the ground.
AIRBORNE_STATES = frozenset(
    {
        mavlink.MAV_LANDED_STATE_TAKEOFF,
        mavlink.MAV_LANDED_STATE_IN_AIR,
        mavlink.MAV_LANDED_STATE_LANDING,
    }
)
#: An unset uint16 cell voltage in BATTERY_STATUS.
_UINT16_UNSET = 0xFFFF
#: Longest the receive thread blocks in select(): bounds close() latency, costs no CPU.
_IDLE_WAKE_S = 0.2
#: Bound of the protocol queue: unsolicited protocol messages must not grow it forever.
_QUEUE_MAX = 4096
#: Most items a download accepts (a hybridnet mission has tens; the vehicle's count must
#: not size our work).
MAX_DOWNLOAD_ITEMS = 10000
#: A repeated request this soon after our answer is the echo of our own extra copy.
_REPEAT_GUARD_S = 0.05


def read_datagram(conn: Any) -> tuple[list[Any], int] | None:
    """Read one datagram from a pymavlink UDP link and parse every message in it.

    UDP carries whole packets, so bytes left in the parser after a datagram are a
    truncated packet: they are discarded (and counted) rather than glued to the next
    datagram, where they would swallow a good packet.

    Parameters
    ----------
    conn
        A ``mavutil.mavudp`` connection (non-blocking socket).

    Returns
    -------
    tuple or None
        ``(messages, malformed)``: the parsed messages without ``BAD_DATA`` and the
        number of malformed pieces (bad CRC, bad prefix, unknown id, truncated); None
        when no datagram was waiting.
    """
    try:
        data = conn.recv()  # keeps mavudp's client address book (udpin replies to it)
    except OSError:  # e.g. ECONNREFUSED surfacing from an earlier send
        return [], 0
    if not data:
        return None
    mav = conn.mav
    mav.robust_parsing = True  # bad packets become BAD_DATA instead of exceptions
    malformed = 0
    out = []
    try:
        parsed = mav.parse_buffer(data) or []
    except Exception:  # pymavlink raises on a few corrupt headers even when robust
        parsed = []
        malformed += 1
    for msg in parsed:
        if msg.get_type() == "BAD_DATA":
            malformed += 1
        else:
            out.append(msg)
    if mav.buf_len() > 0:
        malformed += 1
    # reset the parser between datagrams (see above)
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
    return out, malformed


@dataclass(frozen=True)
class Telemetry:
    """A snapshot of what the vehicle last reported; fields are None until received.

    Attributes
    ----------
    heartbeat_age_s
        Wall seconds since the vehicle's last HEARTBEAT (monotonic clock), None if never.
    armed, auto
        ``base_mode`` flags MAV_MODE_FLAG_SAFETY_ARMED and MAV_MODE_FLAG_AUTO_ENABLED.
    system_status
        HEARTBEAT.system_status (``MAV_STATE``).
    lat_deg, lon_deg, alt_amsl_m, relative_alt_m
        GLOBAL_POSITION_INT, in degrees and metres.
    velocity_m_s
        GLOBAL_POSITION_INT ``(vx, vy, vz)``: north, east, down, m/s.
    battery_remaining_pct, voltage_v, current_a, energy_consumed_j
        BATTERY_STATUS (voltage: sum of the reported cells; energy: hJ * 100); before
        any BATTERY_STATUS, SYS_STATUS supplies remaining, voltage and current.
    mission_current
        MISSION_CURRENT.seq.
    reached
        Every MISSION_ITEM_REACHED seq in the order received, without repeats; cleared
        by a successful upload or clear.
    home
        HOME_POSITION ``(lat_deg, lon_deg, alt_amsl_m)``.
    time_boot_s
        The vehicle's clock (``time_boot_ms`` of GLOBAL_POSITION_INT), seconds.
    airborne_since_s, landed_at_s
        The vehicle's clock when EXTENDED_SYS_STATE first said it was off the ground, and
        when it next said it was on the ground: the flight's take-off and landing (None
        until they happen). Request fast EXTENDED_SYS_STATE and GLOBAL_POSITION_INT
        streams (:meth:`VehicleLink.set_message_interval`) for precise times.
    ignored_foreign
        Packets from another system, and protocol messages addressed to another one.
    malformed
        Bad CRC, bad prefix, unknown message id or truncated packets.
    packet_age_s
        Wall seconds since any packet of the vehicle arrived (liveness that survives the
        loss of a few heartbeats), None if never.
    link_quality
        Fraction of the vehicle's recent packets that arrived (from their sequence
        numbers, :class:`~hybridnet_nodes.mavlink.link_monitor.LinkQuality`).
    lost_packets, duplicates, late
        Packets of the vehicle missing from its sequence numbers; duplicated datagrams
        (dropped); reordered packets (not used for state).
    signing_rejected
        Packets dropped by the signing check (unsigned, bad signature or replayed).
    mission_state
        MISSION_CURRENT.mission_state (``MISSION_STATE``), None until received.
    reached_log
        Every MISSION_ITEM_REACHED of the flight, repeats included (not cleared by an
        upload; :meth:`VehicleLink.new_flight` clears it).
    highest_current, restarts
        The highest current item while a mission was active, and the times the current
        item moved back without this ground station setting it.
    landed_state
        EXTENDED_SYS_STATE.landed_state, None until received.
    energy_time_s
        The vehicle's clock (its last position stamp) when the BATTERY_STATUS behind
        ``energy_consumed_j`` arrived: a flight's energy is final once this is at or
        after ``landed_at_s``.
    """

    heartbeat_age_s: float | None = None
    armed: bool = False
    auto: bool = False
    system_status: int | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_amsl_m: float | None = None
    relative_alt_m: float | None = None
    velocity_m_s: tuple[float, float, float] | None = None
    battery_remaining_pct: int | None = None
    voltage_v: float | None = None
    current_a: float | None = None
    energy_consumed_j: float | None = None
    mission_current: int | None = None
    reached: tuple[int, ...] = ()
    home: tuple[float, float, float] | None = None
    time_boot_s: float | None = None
    airborne_since_s: float | None = None
    landed_at_s: float | None = None
    ignored_foreign: int = 0
    malformed: int = 0
    packet_age_s: float | None = None
    link_quality: float | None = None
    lost_packets: int = 0
    duplicates: int = 0
    late: int = 0
    signing_rejected: int = 0
    mission_state: int | None = None
    reached_log: tuple[int, ...] = ()
    highest_current: int | None = None
    restarts: int = 0
    landed_state: int | None = None
    energy_time_s: float | None = None


class VehicleLink:
    """One MAVLink vehicle seen from the ground station.

    Parameters
    ----------
    url
        ``udpout:127.0.0.1:PORT`` (the vehicle listens) or ``udpin:127.0.0.1:PORT``;
        loopback only (:func:`~hybridnet_nodes.mavlink.adapter.connect` enforces it).
    target_system, target_component
        The vehicle's ids; packets from other systems are ignored and counted.
    source_system, source_component
        Our ground station's ids.
    timeout_s
        Protocol timeout: ``MISSION_COUNT`` / ``MISSION_REQUEST_LIST`` / clear /
        ``COMMAND_LONG`` re-sends, 1.5 s by default (the mission spec's default).
    item_timeout_s
        Wait for the next item request (upload) or item (download) before re-sending,
        250 ms by default (the spec's item timeout).
    retries
        Re-sends in a row without an answer before the operation fails.
    heartbeat_period_s
        Period of our GCS HEARTBEAT (vehicles use it to detect a lost ground station).
    on_reached
        Called from the receive thread with each new MISSION_ITEM_REACHED seq; keep it
        short (it delays the reading of the link).
    signer
        A :class:`~hybridnet_nodes.mavlink.signing.LinkSigner` with the vehicle's key:
        outgoing packets are signed and incoming ones it does not accept are dropped
        (``signing_rejected``). None: no signing (only where the peer cannot sign).

    Notes
    -----
    The blocking operations may be called from any thread; they are serialised by a
    lock, since a MAVLink peer runs one mission transfer at a time.
    """

    def __init__(
        self,
        url: str,
        target_system: int,
        *,
        target_component: int = 1,
        source_system: int = GCS_SYSTEM_ID,
        source_component: int = GCS_COMPONENT_ID,
        timeout_s: float = 1.5,
        item_timeout_s: float = 0.25,
        retries: int = 5,
        heartbeat_period_s: float = 1.0,
        on_reached: Callable[[int], None] | None = None,
        signer: Any = None,
    ) -> None:
        if not 1 <= target_system <= 255:
            raise ValueError(f"target_system={target_system}: must be in 1..255")
        if timeout_s <= 0 or item_timeout_s <= 0 or retries < 0:
            raise ValueError("timeouts must be > 0 and retries >= 0")
        self.url = url
        self.target_system = target_system
        self.target_component = target_component
        self.source_system = source_system
        self.source_component = source_component
        self.timeout_s = timeout_s
        self.item_timeout_s = item_timeout_s
        self.retries = retries
        self.heartbeat_period_s = heartbeat_period_s
        self.on_reached = on_reached
        #: Called from the receive thread after a take-off or a landing was seen (keep it
        #: short): the bridge saves the flight's evidence at once.
        self.on_flight_event: Callable[[], None] | None = None
        self.signer = signer

        self._conn: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._send_lock = threading.Lock()
        self._op_lock = threading.Lock()  # one blocking operation at a time
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=_QUEUE_MAX)
        self._cond = threading.Condition()  # guards the telemetry state below
        self._tel = Telemetry()
        self._last_heartbeat: float | None = None
        self._reached_set: set[int] = set()
        self._have_battery_status = False
        self._mission_current_count = 0  # MISSION_CURRENT messages seen (set_current)
        self._last_packet: float | None = None
        self._quality = LinkQuality()
        self._progress = MissionProgress()
        self._signing_rejected = 0
        #: Counters of the last upload / download (requests, resends, ...), for benchmarks.
        self.last_upload_stats: dict[str, int] = {}
        self.last_download_stats: dict[str, int] = {}
        #: The last transfer saw loss: the next one starts with redundant copies.
        self._lossy = False

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Open the connection and start the receive / heartbeat thread."""
        if self._thread is not None:
            return
        self._conn = connect(self.url, self.source_system, self.source_component)
        self._conn.mav.robust_parsing = True
        if self.signer is not None:
            self.signer.attach(self._conn.mav)
        self._stop.clear()
        self._send_heartbeat()  # a udpout link must speak first to be answered
        self._thread = threading.Thread(
            target=self._run, name=f"mavlink-rx-{self.target_system}", daemon=True
        )
        self._thread.start()

    def close(self) -> None:
        """Stop the thread and close the connection; safe to call twice."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join()
        conn, self._conn = self._conn, None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.close()

    def __enter__(self) -> VehicleLink:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ telemetry

    def telemetry(self) -> Telemetry:
        """The current snapshot (``heartbeat_age_s`` and the link evidence computed now)."""
        with self._cond:
            tel, last, packet = self._tel, self._last_heartbeat, self._last_packet
            q, p = self._quality, self._progress
            now = time.monotonic()
            return _replace(
                tel,
                heartbeat_age_s=None if last is None else now - last,
                packet_age_s=None if packet is None else now - packet,
                link_quality=q.quality,
                lost_packets=q.lost,
                duplicates=q.duplicates,
                late=q.late,
                signing_rejected=self._signing_rejected,
                reached_log=tuple(p.reached),
                highest_current=p.highest_current,
                restarts=p.restarts,
            )

    def restore_flight(
        self,
        reached: Sequence[int],
        highest_current: int | None,
        restarts: int,
        airborne_since_s: float | None,
        landed_at_s: float | None,
    ) -> None:
        """Take over the evidence of a flight that an earlier ground-station process saw
        (``airborne_since_s`` / ``landed_at_s`` on the vehicle's clock)."""
        with self._cond:
            self._progress.restore(list(reached), highest_current, restarts)
            tel = self._tel
            if airborne_since_s is not None:
                tel = _replace(tel, airborne_since_s=airborne_since_s)
                if landed_at_s is not None:
                    tel = _replace(tel, landed_at_s=landed_at_s)
            self._reached_set.update(reached)
            self._tel = _replace(tel, reached=tuple(dict.fromkeys([*reached, *tel.reached])))

    def new_flight(self) -> None:
        """Forget the evidence of an earlier flight (before a first upload and take-off)."""
        with self._cond:
            self._progress.reset()
            self._tel = _replace(self._tel, airborne_since_s=None, landed_at_s=None)

    def wait_heartbeat(self, timeout_s: float) -> bool:
        """Wait until a HEARTBEAT of the vehicle has been received (at any time)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._last_heartbeat is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    # ------------------------------------------------------------------ missions

    def upload_mission(self, items: Sequence[MissionItem]) -> float:
        """Upload a flight plan (mission_type MISSION), replacing the vehicle's.

        Parameters
        ----------
        items
            The items, ``items[i].seq == i``.

        Returns
        -------
        float
            Seconds from the first ``MISSION_COUNT`` to the vehicle's ``MISSION_ACK``.

        Raises
        ------
        MavlinkError
            The vehicle answered with an error ACK (``result`` is its
            :class:`MissionResult`), or the retries ran out (``result`` None; the
            vehicle is sent ``MISSION_ACK(OPERATION_CANCELLED)``).
        ValueError
            The items are not numbered 0..n-1.
        """
        items = list(items)
        for i, item in enumerate(items):
            if item.seq != i:
                raise ValueError(f"item {i} has seq {item.seq}: items must be numbered 0..n-1")
        count = len(items)
        mtype = int(MissionType.MISSION)
        ts, tc = self.target_system, self.target_component
        with self._op_lock:
            self._require_started()
            self._drain()
            t0 = time.monotonic()
            count_msg = mavlink.MAVLink_mission_count_message(ts, tc, count, mtype)
            lossy = self._lossy  # on a lossy link every item (and the COUNT) goes twice
            saw_loss = False  # a timeout or a genuine repeat request in this transfer
            for _ in range(2 if lossy else 1):
                self._send(count_msg)
            retries_left = self.retries
            deadline = t0 + self.timeout_s
            last_seq: int | None = None  # last requested item, re-sent on item timeout
            last_legacy = False
            sent_at: dict[int, float] = {}  # seq -> when we last answered its request
            guard = min(self.item_timeout_s / 4, _REPEAT_GUARD_S)
            ignored_ack: int | None = None
            stats = {"requests": 0, "resends": 0, "ignored_repeats": 0, "sent_items": 0}
            while True:
                msg = self._get(deadline)
                now = time.monotonic()
                if msg is None:
                    if retries_left == 0:
                        self._send(
                            mavlink.MAVLink_mission_ack_message(
                                ts, tc, MissionResult.OPERATION_CANCELLED, mtype
                            )
                        )
                        self.last_upload_stats = stats
                        self._lossy = True
                        where = "MISSION_COUNT" if last_seq is None else f"item {last_seq}"
                        also = (
                            f"; last ignored ACK {result_name(ignored_ack)}"
                            if ignored_ack is not None
                            else ""
                        )
                        raise MavlinkTimeout(
                            f"mission upload to system {ts} timed out after {self.retries} "
                            f"retries (waiting after {where}){also}"
                        )
                    retries_left -= 1
                    stats["resends"] += 1
                    lossy = saw_loss = True
                    if last_seq is None:
                        self._send(count_msg)
                        deadline = now + self.timeout_s
                    else:
                        # the vehicle either lost this item (and gets it now) or we lost
                        # its next request: then this copy is out of sequence, and the
                        # spec has the vehicle re-request the item it expects at once
                        stats["sent_items"] += self._send_item(items[last_seq], last_legacy, 2)
                        sent_at[last_seq] = now
                        # back off (up to timeout_s): a vehicle that ignores stale items
                        # but restarts its own re-request timer on each (MAVSDK's
                        # server) would never re-request if we kept resending quickly
                        silent = self.retries - retries_left
                        deadline = now + min(self.item_timeout_s * 2**silent, self.timeout_s)
                    continue
                kind = msg.get_type()
                if getattr(msg, "mission_type", mtype) != mtype:
                    continue
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    seq = int(msg.seq)
                    if not 0 <= seq < count:
                        log.warning("system %d requested item %d of %d", ts, seq, count)
                        continue
                    stats["requests"] += 1
                    retries_left = self.retries
                    deadline = now + self.item_timeout_s
                    legacy = kind == "MISSION_REQUEST"
                    if seq == last_seq:
                        if now - sent_at.get(seq, -1.0) < guard:
                            # the echo of our own second copy, not a loss: answering it
                            # too would double the traffic at every item
                            stats["ignored_repeats"] += 1
                            continue
                        lossy = saw_loss = True  # a repeat: the vehicle missed our answer
                    last_seq, last_legacy = seq, legacy
                    # answer at once (repeats included): waiting only adds latency; on a
                    # lossy link send two copies, the vehicle drops the extra one
                    stats["sent_items"] += self._send_item(items[seq], legacy, 2 if lossy else 1)
                    sent_at[seq] = now
                elif kind == "MISSION_ACK":
                    result = int(msg.type)
                    if result == MissionResult.ACCEPTED:
                        if last_seq is None and count > 0:
                            continue  # a late ACK of an earlier transfer
                        self.last_upload_stats = stats
                        self._lossy = saw_loss
                        with self._cond:
                            self._tel = _replace(self._tel, reached=())
                            self._reached_set.clear()
                        return now - t0
                    if result == MissionResult.INVALID_SEQUENCE:
                        # "out-of-sequence messages are recoverable, and are not treated
                        # as errors" (mission spec): some autopilots ACK our extra copies
                        # with it and go on requesting
                        ignored_ack = result
                        continue
                    self.last_upload_stats = stats
                    raise MavlinkError(
                        f"mission upload to system {ts} rejected: {result_name(result)}",
                        _mission_result(result),
                    )

    def download_mission(self) -> list[MissionItem]:
        """Download the vehicle's flight plan (mission_type MISSION).

        Raises
        ------
        MavlinkError
            An error ACK from the vehicle, or the retries ran out (``result`` None).
        """
        mtype = int(MissionType.MISSION)
        ts, tc = self.target_system, self.target_component
        with self._op_lock:
            self._require_started()
            self._drain()
            list_msg = mavlink.MAVLink_mission_request_list_message(ts, tc, mtype)
            lossy = self._lossy  # on a lossy link every request goes twice
            saw_loss = False
            count = self._request(
                list_msg,
                lambda m: m.get_type() == "MISSION_COUNT",
                self.timeout_s,
                "MISSION_COUNT",
                copies=2 if lossy else 1,
            ).count
            if count > MAX_DOWNLOAD_ITEMS:
                # a packet field must not size our work: refuse, and tell the vehicle
                self._send(
                    mavlink.MAVLink_mission_ack_message(
                        ts, tc, MissionResult.OPERATION_CANCELLED, mtype
                    )
                )
                raise MavlinkError(
                    f"mission download from system {ts}: MISSION_COUNT {count} is more than "
                    f"{MAX_DOWNLOAD_ITEMS} items"
                )
            items: list[MissionItem] = []
            stats = {"requests": 0, "resends": 0, "stale_items": 0}
            while len(items) < count:
                seq = len(items)
                req = mavlink.MAVLink_mission_request_int_message(ts, tc, seq, mtype)
                for _ in range(2 if lossy else 1):
                    self._send(req)
                stats["requests"] += 1
                deadline = time.monotonic() + self.item_timeout_s
                retries_left = self.retries
                while True:
                    got = self._get(deadline)
                    if got is None:
                        if retries_left == 0:
                            self._send(
                                mavlink.MAVLink_mission_ack_message(
                                    ts, tc, MissionResult.OPERATION_CANCELLED, mtype
                                )
                            )
                            self.last_download_stats = stats
                            self._lossy = True
                            raise MavlinkTimeout(
                                f"mission download from system {ts} timed out after "
                                f"{self.retries} retries (waiting for item {seq} of {count})"
                            )
                        retries_left -= 1
                        stats["resends"] += 1
                        lossy = saw_loss = True
                        for _ in range(2):
                            self._send(req)
                        deadline = time.monotonic() + self.item_timeout_s
                        continue
                    if getattr(got, "mission_type", mtype) != mtype:
                        continue
                    kind = got.get_type()
                    if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                        if int(got.seq) == seq:
                            items.append(MissionItem.from_message(got))
                            break
                        # an answer to an earlier (repeated) request: the spec drops
                        # out-of-sequence items; ours is already requested again
                        stats["stale_items"] += 1
                    elif kind == "MISSION_ACK" and int(got.type) != MissionResult.ACCEPTED:
                        self.last_download_stats = stats
                        raise MavlinkError(
                            f"mission download from system {ts} failed at item {seq}: "
                            f"{result_name(int(got.type))}",
                            _mission_result(int(got.type)),
                        )
            ack = mavlink.MAVLink_mission_ack_message(ts, tc, MissionResult.ACCEPTED, mtype)
            for _ in range(2 if lossy else 1):  # nobody confirms this one: send it twice
                self._send(ack)
            self.last_download_stats = stats
            self._lossy = saw_loss
        return items

    def verify_mission(self, items: Sequence[MissionItem]) -> None:
        """Download the mission and compare it item by item with ``items``.

        Raises
        ------
        MavlinkError
            Naming the count mismatch, or the first differing seq and its fields.
        """
        mismatch = mission_mismatch(items, self.download_mission())
        if mismatch is not None:
            raise MavlinkError(f"mission on system {self.target_system} {mismatch}")

    def clear_mission(self) -> None:
        """``MISSION_CLEAR_ALL`` (mission_type MISSION), confirmed by an ACCEPTED ACK."""
        mtype = int(MissionType.MISSION)
        ts, tc = self.target_system, self.target_component
        with self._op_lock:
            self._require_started()
            self._drain()
            ack = self._request(
                mavlink.MAVLink_mission_clear_all_message(ts, tc, mtype),
                lambda m: m.get_type() == "MISSION_ACK",
                self.timeout_s,
                "MISSION_ACK of MISSION_CLEAR_ALL",
            )
            if int(ack.type) != MissionResult.ACCEPTED:
                raise MavlinkError(
                    f"mission clear on system {ts} rejected: {result_name(int(ack.type))}",
                    _mission_result(int(ack.type)),
                )
            with self._cond:
                self._tel = _replace(self._tel, reached=())
                self._reached_set.clear()

    def set_current(self, seq: int) -> None:
        """``MISSION_SET_CURRENT``, confirmed by a later ``MISSION_CURRENT.seq == seq``.

        Raises
        ------
        MavlinkError
            No confirming MISSION_CURRENT after the retries.
        """
        ts, tc = self.target_system, self.target_component
        msg = mavlink.MAVLink_mission_set_current_message(ts, tc, seq)
        with self._op_lock:
            self._require_started()
            with self._cond:
                self._progress.expect_current(seq)  # a jump we asked for is no restart
            for _ in range(self.retries + 1):
                with self._cond:
                    seen = self._mission_current_count
                self._send(msg)
                deadline = time.monotonic() + self.timeout_s
                with self._cond:
                    while True:
                        if self._mission_current_count > seen and self._tel.mission_current == seq:
                            return
                        left = deadline - time.monotonic()
                        if left <= 0:
                            break
                        self._cond.wait(left)
        raise MavlinkError(
            f"MISSION_SET_CURRENT {seq} on system {ts} not confirmed after {self.retries} retries"
        )

    # ------------------------------------------------------------------ commands

    def command_long(
        self,
        command: int,
        *params: float,
        retries: int | None = None,
        done: Callable[[Telemetry], bool] | None = None,
        skip_if_done: bool = False,
    ) -> CommandResult:
        """Send ``COMMAND_LONG`` and wait for its ``COMMAND_ACK``.

        On a timeout the command is re-sent with ``confirmation`` + 1 (the command
        protocol's rule); ``IN_PROGRESS`` keeps waiting without re-sending. With
        ``done``, the vehicle's state decides first: a command whose effect the
        telemetry already shows is not sent (or not re-sent after a lost ACK), so that
        ARM, a mode change or MISSION_START is never executed twice.

        Parameters
        ----------
        command
            The ``MAV_CMD``.
        *params
            param1..param7 (missing ones are 0).
        retries
            Re-sends after a timeout; ``self.retries`` when None.
        done
            ``done(telemetry)`` is True once the command's effect shows in the vehicle's
            state (armed, in auto mode, flying the mission): checked before every re-send.
        skip_if_done
            Also check it before the first send (MISSION_START: never to a vehicle that
            flies a mission). Not for commands whose repeat is harmless: the state read
            then may be older than the vehicle's last change.

        Returns
        -------
        CommandResult
            Always ``ACCEPTED`` (anything else raises); also when ``done`` confirmed it.

        Raises
        ------
        MavlinkError
            A result other than ACCEPTED (``result`` is the :class:`CommandResult`), or
            no ACK after the retries (``result`` None).
        """
        if len(params) > 7:
            raise ValueError("COMMAND_LONG has 7 params")
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        retries = self.retries if retries is None else retries
        name = _command_name(command)
        ts, tc = self.target_system, self.target_component
        with self._op_lock:
            self._require_started()
            self._drain()
            if skip_if_done and done is not None and done(self.telemetry()):
                return CommandResult.ACCEPTED  # already in effect: sending it is a repeat
            confirmation = 0
            self._send(mavlink.MAVLink_command_long_message(ts, tc, command, confirmation, *p))
            deadline = time.monotonic() + self.timeout_s
            while True:
                msg = self._get(deadline)
                if msg is None:
                    if done is not None and done(self.telemetry()):
                        # the ACK was lost, not the command: the state shows its effect
                        log.info("%s to system %d: confirmed by the vehicle's state", name, ts)
                        return CommandResult.ACCEPTED
                    if confirmation >= retries:
                        raise MavlinkTimeout(
                            f"{name} to system {ts}: no COMMAND_ACK after {retries} retries"
                        )
                    confirmation += 1
                    self._send(
                        mavlink.MAVLink_command_long_message(ts, tc, command, confirmation, *p)
                    )
                    deadline = time.monotonic() + self.timeout_s
                    continue
                if msg.get_type() != "COMMAND_ACK" or int(msg.command) != command:
                    continue
                result = int(msg.result)
                if result == CommandResult.IN_PROGRESS:
                    # the vehicle is working on it: keep waiting, re-sending would restart it
                    deadline = time.monotonic() + self.timeout_s * (retries + 1)
                    continue
                if result == CommandResult.ACCEPTED:
                    return CommandResult.ACCEPTED
                try:
                    code: CommandResult | None = CommandResult(result)
                except ValueError:
                    code = None
                raise MavlinkError(
                    f"{name} to system {ts}: {result_name(result, CommandResult)}", code
                )

    def arm(self) -> None:
        """``MAV_CMD_COMPONENT_ARM_DISARM`` param1 = 1, unless HEARTBEAT says armed."""
        self.command_long(
            Command.COMPONENT_ARM_DISARM,
            1.0,
            done=lambda t: t.armed,
            retries=self._state_checked_retries(),
        )

    def _state_checked_retries(self) -> int:
        """Re-sends of a command whose effect the state shows: twice the usual (a
        re-send cannot execute it twice), so that 40 % loss each way does not fail it."""
        return 2 * self.retries

    def disarm(self) -> None:
        """``MAV_CMD_COMPONENT_ARM_DISARM`` param1 = 0."""
        self.command_long(Command.COMPONENT_ARM_DISARM, 0.0)

    def set_auto_mode(self) -> None:
        """``MAV_CMD_DO_SET_MODE`` with the standard base mode MAV_MODE_AUTO_ARMED or
        MAV_MODE_AUTO_DISARMED, per the armed state last reported (no custom modes: the
        simulated vehicles are MAV_AUTOPILOT_GENERIC); not sent when HEARTBEAT already
        says auto."""
        armed = self.telemetry().armed
        mode = mavlink.MAV_MODE_AUTO_ARMED if armed else mavlink.MAV_MODE_AUTO_DISARMED
        self.command_long(
            Command.DO_SET_MODE,
            float(mode),
            done=lambda t: t.auto,
            retries=self._state_checked_retries(),
        )

    def start_mission(self, first: int = 0, last: int = 0) -> None:
        """``MAV_CMD_MISSION_START`` from item ``first`` to ``last`` (0, 0: all).

        Never sent to a vehicle already flying a mission (:func:`mission_in_progress`):
        after a lost ACK a second MISSION_START would restart it from ``first``.
        """
        self.command_long(
            Command.MISSION_START,
            float(first),
            float(last),
            done=mission_in_progress,
            skip_if_done=True,
            retries=self._state_checked_retries(),
        )

    def set_message_interval(self, message_id: int, interval_s: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: stream ``message_id`` every ``interval_s`` seconds."""
        self.command_long(Command.SET_MESSAGE_INTERVAL, float(message_id), interval_s * 1e6)

    def request_home(self) -> None:
        """Ask for HOME_POSITION: ``MAV_CMD_REQUEST_MESSAGE``, or the deprecated
        ``MAV_CMD_GET_HOME_POSITION`` when the vehicle does not support the former.
        The answer lands in :meth:`telemetry` (``home``)."""
        try:
            self.command_long(Command.REQUEST_MESSAGE, float(mavlink.MAVLINK_MSG_ID_HOME_POSITION))
        except MavlinkError as err:
            if err.result != CommandResult.UNSUPPORTED:
                raise
            self.command_long(Command.GET_HOME_POSITION)

    # ------------------------------------------------------------------ internals

    def _require_started(self) -> None:
        if self._conn is None or self._thread is None:
            raise MavlinkError("VehicleLink not started (call start())")

    def _send(self, msg: Any) -> None:
        conn = self._conn
        if conn is None:
            raise MavlinkError("VehicleLink is closed")
        with self._send_lock:  # pymavlink's sequence counter and framing are not thread-safe
            conn.mav.send(msg)

    def _send_item(self, item: MissionItem, legacy: bool, copies: int = 1) -> int:
        ts, tc = self.target_system, self.target_component
        msg = item.to_legacy_message(ts, tc) if legacy else item.to_message(ts, tc)
        for _ in range(copies):
            self._send(msg)
        return copies

    def _send_heartbeat(self) -> None:
        self._send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
                3,
            )
        )

    def _drain(self) -> None:
        """Forget protocol messages left over from an earlier operation."""
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                return

    def _get(self, deadline: float) -> Any:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        try:
            return self._queue.get(timeout=left)
        except queue.Empty:
            return None

    def _request(
        self,
        msg: Any,
        match: Callable[[Any], bool],
        timeout_s: float,
        what: str,
        copies: int = 1,
    ) -> Any:
        """Send ``msg`` until a matching answer arrives; error ACKs of the vehicle raise."""
        for _ in range(copies):
            self._send(msg)
        deadline = time.monotonic() + timeout_s
        retries_left = self.retries
        while True:
            got = self._get(deadline)
            if got is None:
                if retries_left == 0:
                    raise MavlinkTimeout(
                        f"system {self.target_system}: no {what} after {self.retries} retries"
                    )
                retries_left -= 1
                self._lossy = True
                for _ in range(2):
                    self._send(msg)
                deadline = time.monotonic() + timeout_s
                continue
            if getattr(got, "mission_type", MissionType.MISSION) != MissionType.MISSION:
                continue
            if match(got):
                return got
            if got.get_type() == "MISSION_ACK" and int(got.type) != MissionResult.ACCEPTED:
                raise MavlinkError(
                    f"system {self.target_system} answered {what} with "
                    f"{result_name(int(got.type))}",
                    _mission_result(int(got.type)),
                )

    def _run(self) -> None:
        """Receive thread: block in select(), read, dispatch; send our HEARTBEAT."""
        conn = self._conn
        fd = conn.port.fileno()
        next_hb = time.monotonic() + self.heartbeat_period_s
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                with contextlib.suppress(OSError, MavlinkError):
                    self._send_heartbeat()
                next_hb = now + self.heartbeat_period_s
            wait = min(_IDLE_WAKE_S, max(0.0, next_hb - now))
            try:
                ready, _, _ = select.select([fd], [], [], wait)
            except (OSError, ValueError):
                return  # closed under us
            if not ready:
                continue
            while True:  # drain everything that is waiting, then block again
                got = read_datagram(conn)
                if got is None:
                    break
                msgs, bad = got
                if bad:
                    with self._cond:
                        self._tel = _replace(self._tel, malformed=self._tel.malformed + bad)
                for msg in msgs:
                    try:
                        use, late = self._admit(msg)
                        if use:
                            self._dispatch(msg, late)
                    except Exception:  # a bad field must not kill the link
                        log.exception("dispatching %s", msg.get_type())

    def _admit(self, msg: Any) -> tuple[bool, bool]:
        """Duplicates, signing, then the order of the vehicle's packets: (use it, late)."""
        ours = msg.get_srcSystem() == self.target_system and (
            not self.target_component or msg.get_srcComponent() == self.target_component
        )
        packet = bytes(msg.get_msgbuf())
        if ours:
            with self._cond:
                if self._quality.is_duplicate(packet):
                    return False, False  # a duplicated datagram (a signed copy is a replay)
        if self.signer is not None and not self.signer.accept(msg):
            with self._cond:
                self._signing_rejected += 1
            return False, False
        if not ours:
            return True, False  # _dispatch counts or skips it
        with self._cond:
            fate = self._quality.observe(msg.get_seq(), packet)
            if not fate.duplicate:
                self._last_packet = time.monotonic()
        return not fate.duplicate, fate.late

    def _dispatch(self, msg: Any, late: bool = False) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() != self.target_system:
            self._count_foreign()
            return
        if kind in PROTOCOL_TYPES:
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.source_system):
                self._count_foreign()
                return
            if self.target_component and msg.get_srcComponent() != self.target_component:
                return  # another component of the vehicle (a camera's mission, say)
            with contextlib.suppress(queue.Full):
                self._queue.put_nowait(msg)
            return
        reached: int | None = None
        event = False
        with self._cond:
            tel = self._tel
            if kind == "HEARTBEAT":
                if self.target_component and msg.get_srcComponent() != self.target_component:
                    return  # a gimbal's or camera's heartbeat says nothing about flight
                self._last_heartbeat = time.monotonic()
                tel = _replace(
                    tel,
                    armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                    auto=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED),
                    system_status=int(msg.system_status),
                )
            elif kind == "GLOBAL_POSITION_INT":
                tel = _replace(
                    tel,
                    lat_deg=msg.lat / 1e7,
                    lon_deg=msg.lon / 1e7,
                    alt_amsl_m=msg.alt / 1000.0,
                    relative_alt_m=msg.relative_alt / 1000.0,
                    velocity_m_s=(msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0),
                    time_boot_s=msg.time_boot_ms / 1000.0,
                )
            elif kind in ("EXTENDED_SYS_STATE", "MISSION_CURRENT") and late:
                return  # reordered: older than the state already known
            elif kind == "EXTENDED_SYS_STATE":
                # Take-off and landing on the vehicle's clock (its last position stamp):
                # heights above home say nothing over terrain lower than the pad.
                up = int(msg.landed_state) in AIRBORNE_STATES
                since, landed = tel.airborne_since_s, tel.landed_at_s
                if up and (since is None or landed is not None):
                    since, landed = tel.time_boot_s, None  # a (new) take-off
                elif not up and since is not None and landed is None:
                    landed = tel.time_boot_s
                event = (since, landed) != (tel.airborne_since_s, tel.landed_at_s)
                tel = _replace(
                    tel,
                    airborne_since_s=since,
                    landed_at_s=landed,
                    landed_state=int(msg.landed_state),
                )
            elif kind == "BATTERY_STATUS":
                self._have_battery_status = True
                cells = [v for v in msg.voltages if v != _UINT16_UNSET]
                tel = _replace(
                    tel,
                    battery_remaining_pct=(
                        None if msg.battery_remaining < 0 else int(msg.battery_remaining)
                    ),
                    voltage_v=sum(cells) / 1000.0 if cells else None,
                    current_a=None if msg.current_battery < 0 else msg.current_battery / 100.0,
                    energy_consumed_j=(
                        None if msg.energy_consumed < 0 else msg.energy_consumed * 100.0
                    ),
                    energy_time_s=tel.time_boot_s,
                )
            elif kind == "SYS_STATUS" and not self._have_battery_status:
                tel = _replace(
                    tel,
                    battery_remaining_pct=(
                        None if msg.battery_remaining < 0 else int(msg.battery_remaining)
                    ),
                    voltage_v=(
                        None
                        if msg.voltage_battery == _UINT16_UNSET
                        else msg.voltage_battery / 1000.0
                    ),
                    current_a=None if msg.current_battery < 0 else msg.current_battery / 100.0,
                )
            elif kind == "MISSION_CURRENT":
                self._mission_current_count += 1
                state = int(getattr(msg, "mission_state", 0))  # a MAVLink 2 extension
                active = state == mavlink.MISSION_STATE_ACTIVE or (
                    state == mavlink.MISSION_STATE_UNKNOWN and tel.armed
                )
                complete = state == mavlink.MISSION_STATE_COMPLETE
                self._progress.on_current(int(msg.seq), active, complete)
                tel = _replace(tel, mission_current=int(msg.seq), mission_state=state)
            elif kind == "MISSION_ITEM_REACHED":
                seq = int(msg.seq)
                self._progress.on_reached(seq)
                if seq not in self._reached_set:
                    self._reached_set.add(seq)
                    tel = _replace(tel, reached=(*tel.reached, seq))
                    reached = seq
            elif kind == "HOME_POSITION":
                tel = _replace(
                    tel, home=(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
                )
            else:
                return
            self._tel = tel
            self._cond.notify_all()
        if reached is not None and self.on_reached is not None:
            try:
                self.on_reached(reached)
            except Exception:
                log.exception("on_reached(%d) failed", reached)
        if event and self.on_flight_event is not None:
            try:
                self.on_flight_event()
            except Exception:
                log.exception("on_flight_event failed")

    def _count_foreign(self) -> None:
        with self._cond:
            self._tel = _replace(self._tel, ignored_foreign=self._tel.ignored_foreign + 1)


def mission_mismatch(want: Sequence[MissionItem], got: Sequence[MissionItem]) -> str | None:
    """How a downloaded mission ``got`` differs from ``want`` as sent over the wire: the
    first differing seq and its fields, or the counts; None when they are the same."""
    mine = [item.on_wire() for item in want]
    for w, g in zip(mine, got, strict=False):  # lengths checked below
        diffs = w.differences(g)
        if diffs:
            return f"differs at seq {w.seq}: " + "; ".join(diffs)
    if len(got) != len(mine):
        return f"has {len(got)} items, expected {len(mine)}"
    return None


def mission_in_progress(tel: Telemetry) -> bool:
    """The vehicle flies a mission: MISSION_CURRENT says active, or it is off the ground
    (since the last :meth:`VehicleLink.new_flight`), or it reached an item."""
    return (
        tel.mission_state == mavlink.MISSION_STATE_ACTIVE
        or (tel.airborne_since_s is not None and tel.landed_at_s is None)
        or bool(tel.reached_log)
    )


def _replace(tel: Telemetry, **changes: Any) -> Telemetry:
    # dataclasses.replace re-runs __init__ checks; this is the hot path of the rx thread
    new = object.__new__(Telemetry)
    new.__dict__.update(tel.__dict__)
    new.__dict__.update(changes)
    return new


def _mission_result(code: int) -> MissionResult:
    try:
        return MissionResult(code)
    except ValueError:
        return MissionResult.ERROR


def _command_name(command: int) -> str:
    try:
        return "MAV_CMD_" + Command(command).name
    except ValueError:
        entry = mavlink.enums["MAV_CMD"].get(command)
        return entry.name if entry is not None else f"MAV_CMD({command})"
