"""The vehicle side of the MAVLink mission protocol as a pure state machine.

:class:`MissionServer` holds a vehicle's stored mission and answers a ground station's
upload, download, clear and set-current operations (https://mavlink.io/en/services/
mission.html). It opens no socket and reads no clock: :meth:`MissionServer.handle` takes
one decoded pymavlink message and the current time and returns the messages to send;
:meth:`MissionServer.poll` runs the timeouts. Protocol tests therefore replay recorded
message sequences through it directly.

Behaviour (the spec's choices, and ours where it leaves one open):

* Upload: ``MISSION_COUNT`` -> ``MISSION_REQUEST_INT`` (seq 0, 1, ...) -> ``MISSION_ITEM_INT``
  (or the legacy ``MISSION_ITEM``) -> ``MISSION_ACK``. An unanswered request is re-sent
  after ``item_timeout_s`` (250 ms, the spec's mission-item timeout), at most
  ``max_retries`` (5) times; then the upload is cancelled with ``OPERATION_CANCELLED``
  and the stored mission is kept. A repeated ``MISSION_COUNT`` restarts the upload. An
  item for an earlier seq (a duplicate on a lossy link) or a later one (out of sequence)
  is dropped and the expected item re-requested; an item whose seq is not below the
  announced count is ``INVALID_SEQUENCE``. Every item is validated as it arrives
  (:func:`validate_item`): an error ends the upload with that code and keeps the old
  mission. A count above ``capacity`` is ``NO_SPACE``; ``count == 0`` clears. If the final
  ``ACCEPTED`` is lost, the ground station re-sends the last item and gets it again.
* Only ``MAV_MISSION_TYPE_MISSION`` is stored: uploads of a fence or rally plan are
  answered ``UNSUPPORTED``, their download is an empty plan (count 0), clearing them is
  ``ACCEPTED`` (there is nothing to clear).
* Download: ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT``; each ``MISSION_REQUEST_INT``
  is answered with a ``MISSION_ITEM_INT`` and each legacy ``MISSION_REQUEST`` with a
  legacy ``MISSION_ITEM``; a seq beyond the mission is ``INVALID_SEQUENCE``. The ground
  station drives the retries, so a download needs no state here. The ``current`` field
  of a downloaded item is 1 for the vehicle's current item.
* ``MISSION_CLEAR_ALL`` -> ``MISSION_ACK`` (it also cancels an upload in progress).
* ``MISSION_SET_CURRENT``: a valid seq is recorded in :attr:`MissionServer.requested_current`
  for the vehicle; when :attr:`MissionServer.defer_current` is false it takes effect at
  once and ``MISSION_CURRENT`` is broadcast, otherwise (the vehicle is flying a leg) the
  vehicle applies it when the leg ends. An invalid seq gets a ``STATUSTEXT``, as the spec
  asks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from hybridnet_nodes.mavlink.adapter import (
    Command,
    Frame,
    MavlinkError,
    MissionItem,
    MissionResult,
    MissionType,
    mavlink,
)

#: The spec's recommended timeouts and retries (mavlink.io, mission protocol).
DEFAULT_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5
#: Items a vehicle stores unless told otherwise.
DEFAULT_CAPACITY = 1000

#: Commands the simulated vehicle flies; a position item must be in MAV_FRAME_GLOBAL_INT.
POSITION_COMMANDS = frozenset({Command.NAV_WAYPOINT, Command.NAV_TAKEOFF})
#: Commands whose position fields are ignored (land here, return home): any frame.
POSITIONLESS_COMMANDS = frozenset({Command.NAV_LAND, Command.NAV_RETURN_TO_LAUNCH})
SUPPORTED_COMMANDS = POSITION_COMMANDS | POSITIONLESS_COMMANDS

UINT16_MAX = 65535
#: Mean Earth radius for the geofence distance, m (a fence is generous; this is plenty).
EARTH_RADIUS_M = 6_371_008.8
_PARAM_RESULTS = (
    MissionResult.INVALID_PARAM1,
    MissionResult.INVALID_PARAM2,
    MissionResult.INVALID_PARAM3,
    MissionResult.INVALID_PARAM4,
)


def validate_item(
    item: MissionItem,
    *,
    home: tuple[float, float, float] | None = None,
    ceiling_m: float | None = None,
    geofence_m: float | None = None,
) -> MissionResult:
    """Whether the simulated vehicle can fly ``item``: ``ACCEPTED`` or the error code.

    NAV_WAYPOINT and NAV_TAKEOFF need ``MAV_FRAME_GLOBAL_INT`` (altitude AMSL; legacy
    ``MAV_FRAME_GLOBAL`` items arrive converted), a latitude in [-90, 90], a longitude in
    [-180, 180] and a finite altitude; a NAV_WAYPOINT's hold time (param1) must be a finite
    number >= 0; param1..param4 must not be infinite (``INVALID_PARAMn``; NaN there is the
    MAVLink "default / unchanged", e.g. the yaw of a waypoint, and those params are not
    flown). NAV_LAND and NAV_RETURN_TO_LAUNCH are accepted in any frame (their fields are
    not used). Other commands are ``UNSUPPORTED``.

    With ``home`` (lat, lon deg, alt m AMSL): an altitude more than ``ceiling_m`` above
    home is ``INVALID_PARAM7``, and a position more than ``geofence_m`` from home
    (horizontally; a NAV_TAKEOFF without a position, lat = lon = 0, climbs in place) is
    ``INVALID_PARAM5_X`` when its latitude alone puts it outside, else ``INVALID_PARAM6_Y``.
    """
    if item.command not in SUPPORTED_COMMANDS:
        return MissionResult.UNSUPPORTED
    if item.command in POSITIONLESS_COMMANDS:
        return MissionResult.ACCEPTED
    if item.frame != Frame.GLOBAL_INT:
        return MissionResult.UNSUPPORTED_FRAME
    if item.command == Command.NAV_WAYPOINT and not (
        math.isfinite(item.param1) and item.param1 >= 0
    ):
        return MissionResult.INVALID_PARAM1
    params = (item.param1, item.param2, item.param3, item.param4)
    for value, result in zip(params, _PARAM_RESULTS, strict=True):
        if math.isinf(value):
            return result
    if not -90.0 <= item.lat_deg <= 90.0:
        return MissionResult.INVALID_PARAM5_X
    if not -180.0 <= item.lon_deg <= 180.0:
        return MissionResult.INVALID_PARAM6_Y
    if not math.isfinite(item.z):
        return MissionResult.INVALID_PARAM7
    if home is None:
        return MissionResult.ACCEPTED
    if ceiling_m is not None and item.z - home[2] > ceiling_m:
        return MissionResult.INVALID_PARAM7
    positioned = item.command != Command.NAV_TAKEOFF or item.x != 0 or item.y != 0
    if geofence_m is not None and positioned:
        north, east = _offset_m(home, item.lat_deg, item.lon_deg)
        if abs(north) > geofence_m:
            return MissionResult.INVALID_PARAM5_X
        if math.hypot(north, east) > geofence_m:
            return MissionResult.INVALID_PARAM6_Y
    return MissionResult.ACCEPTED


def _offset_m(
    home: tuple[float, float, float], lat_deg: float, lon_deg: float
) -> tuple[float, float]:
    """North and east offsets of a point from ``home``, m (equirectangular; fine for a fence)."""
    north = math.radians(lat_deg - home[0]) * EARTH_RADIUS_M
    dlon = math.remainder(lon_deg - home[1], 360.0)
    east = math.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(home[0]))
    return north, east


@dataclass
class _Upload:
    """An upload in progress: who sends it, how many items, what arrived so far."""

    partner: tuple[int, int]
    count: int
    items: list[MissionItem] = field(default_factory=list)
    requested_at: float = 0.0
    retries: int = 0

    @property
    def expected(self) -> int:
        return len(self.items)


@dataclass
class ServerCounters:
    """What the server saw: completed transfers and the anomalies it tolerated."""

    uploads_accepted: int = 0
    uploads_failed: int = 0
    rerequests: int = 0
    duplicates: int = 0
    out_of_sequence: int = 0
    stray: int = 0


class MissionServer:
    """A vehicle's mission store and its side of the mission protocol.

    Parameters
    ----------
    capacity
        Most items stored; a larger ``MISSION_COUNT`` is answered ``NO_SPACE``.
    item_timeout_s
        Wait for a requested item before re-requesting it, s (spec: 250 ms).
    max_retries
        Re-requests of one item before the upload is cancelled (spec: 5).
    reject_upload
        Answer every upload with this result instead of accepting it (a fault switch).
    validate
        Checks each uploaded item (default :func:`validate_item`).

    Attributes
    ----------
    items : tuple of MissionItem
        The stored mission (seq == index).
    current_seq : int
        The vehicle's current item (the vehicle sets it as it flies).
    generation : int
        Incremented whenever the stored mission changes (upload accepted, clear).
    requested_current : int or None
        The last seq a ground station asked for with ``MISSION_SET_CURRENT``; the vehicle
        takes it with :meth:`take_requested_current`.
    defer_current : bool
        Set by the vehicle while a leg is in flight: a set-current then waits for the leg
        to end and ``MISSION_CURRENT`` is broadcast when it takes effect.
    keep_current : bool
        Set by the vehicle while it flies the mission: an accepted upload keeps
        ``current_seq`` (clamped to the new mission) instead of resetting it to 0.
    mission_state, mission_mode : int
        ``MISSION_STATE_*`` and the mission-mode flag reported in ``MISSION_CURRENT``.
    """

    def __init__(
        self,
        *,
        capacity: int = DEFAULT_CAPACITY,
        item_timeout_s: float = ITEM_TIMEOUT_S,
        max_retries: int = MAX_RETRIES,
        reject_upload: MissionResult | None = None,
        validate: Callable[[MissionItem], MissionResult] = validate_item,
    ) -> None:
        if capacity < 0 or item_timeout_s <= 0 or max_retries < 0:
            raise ValueError("capacity >= 0, item_timeout_s > 0 and max_retries >= 0 required")
        self.capacity = capacity
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self.reject_upload = reject_upload
        self.validate = validate
        self.items: tuple[MissionItem, ...] = ()
        self.current_seq = 0
        self.generation = 0
        self.requested_current: int | None = None
        self.defer_current = False
        self.keep_current = False
        self.mission_state = mavlink.MISSION_STATE_NO_MISSION
        self.mission_mode = 0
        self.counters = ServerCounters()
        self._upload: _Upload | None = None
        # (partner, last item seq) of the last accepted upload: a re-sent last item means
        # our ACCEPTED was lost, and is answered with it again.
        self._last_accepted: tuple[tuple[int, int], int] | None = None
        self._handlers: dict[str, Callable[[Any, float], list[Any]]] = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_ACK": self._on_ack,
        }

    # --- public API -------------------------------------------------------------------
    @property
    def uploading(self) -> bool:
        """True while an upload is in progress."""
        return self._upload is not None

    def handles(self, msg_type: str) -> bool:
        """Whether messages of this type (``msg.get_type()``) belong to this server."""
        return msg_type in self._handlers

    def handle(self, msg: Any, now: float) -> list[Any]:
        """Process one mission-protocol message; return the messages to send.

        Parameters
        ----------
        msg
            A decoded pymavlink message (its source system / component are the partner).
        now
            Current time, s (any monotonic clock; the same one as :meth:`poll`).
        """
        handler = self._handlers.get(msg.get_type())
        return handler(msg, now) if handler is not None else []

    def poll(self, now: float) -> list[Any]:
        """Re-request an overdue item, or cancel the upload after the last retry."""
        up = self._upload
        if up is None or now - up.requested_at < self.item_timeout_s:
            return []
        if up.retries >= self.max_retries:
            self._upload = None
            self.counters.uploads_failed += 1
            return [_ack(up.partner, MissionResult.OPERATION_CANCELLED)]
        up.retries += 1
        self.counters.rerequests += 1
        return [self._request(up, now)]

    def next_deadline(self) -> float | None:
        """When :meth:`poll` next has something to do, or None."""
        up = self._upload
        return None if up is None else up.requested_at + self.item_timeout_s

    def take_requested_current(self) -> int | None:
        """The seq a ground station asked for (once), or None."""
        seq, self.requested_current = self.requested_current, None
        return seq

    def mission_current(self) -> Any:
        """The ``MISSION_CURRENT`` message of the current state."""
        total = len(self.items) if self.items else UINT16_MAX
        return mavlink.MAVLink_mission_current_message(
            self.current_seq, total, self.mission_state, self.mission_mode
        )

    def set_items(self, items: tuple[MissionItem, ...] | list[MissionItem]) -> None:
        """Replace the stored mission directly (a vehicle's initial mission, tests)."""
        self._store(tuple(item.with_seq(i) for i, item in enumerate(items)))

    # --- upload -----------------------------------------------------------------------
    def _on_count(self, msg: Any, now: float) -> list[Any]:
        partner = _source(msg)
        mission_type = _mission_type(msg)
        if self.reject_upload is not None:
            return [_ack(partner, self.reject_upload, mission_type)]
        if mission_type != MissionType.MISSION:
            return [_ack(partner, MissionResult.UNSUPPORTED, mission_type)]
        up = self._upload
        if up is not None and up.partner != partner and not self._stale(up, now):
            # Another ground station is mid-upload: one transaction at a time.
            return [_ack(partner, MissionResult.DENIED)]
        count = int(msg.count)
        if count > self.capacity:
            self._upload = None
            return [_ack(partner, MissionResult.NO_SPACE)]
        if count == 0:  # the spec: an empty upload clears the mission
            self._upload = None
            self._last_accepted = None
            self._store(())
            self.counters.uploads_accepted += 1
            return [_ack(partner, MissionResult.ACCEPTED)]
        # A repeated MISSION_COUNT restarts the upload from item 0.
        self._upload = _Upload(partner=partner, count=count)
        self._last_accepted = None
        return [self._request(self._upload, now)]

    def _on_item(self, msg: Any, now: float) -> list[Any]:
        partner = _source(msg)
        up = self._upload
        seq = int(msg.seq)
        if up is None or up.partner != partner:
            if up is None and self._last_accepted == (partner, seq):
                return [_ack(partner, MissionResult.ACCEPTED)]  # our ACCEPTED was lost
            self.counters.stray += 1
            return []
        if _mission_type(msg) != MissionType.MISSION:
            self.counters.stray += 1
            return []
        if seq >= up.count:
            self._upload = None
            self.counters.uploads_failed += 1
            return [_ack(partner, MissionResult.INVALID_SEQUENCE)]
        if seq != up.expected:
            # Duplicate (already stored) or out of sequence: drop it, ask for the expected.
            if seq < up.expected:
                self.counters.duplicates += 1
            else:
                self.counters.out_of_sequence += 1
            return [self._request(up, now)]
        try:
            item = MissionItem.from_message(msg)
        except MavlinkError:  # pragma: no cover - from_message gets only item messages
            return []
        result = self.validate(item)
        if result != MissionResult.ACCEPTED:
            self._upload = None
            self.counters.uploads_failed += 1
            return [_ack(partner, result)]
        up.items.append(item)
        up.retries = 0
        if up.expected < up.count:
            return [self._request(up, now)]
        self._upload = None
        self._store(tuple(up.items))
        self._last_accepted = (partner, up.count - 1)
        self.counters.uploads_accepted += 1
        return [_ack(partner, MissionResult.ACCEPTED)]

    def _request(self, up: _Upload, now: float) -> Any:
        up.requested_at = now
        return mavlink.MAVLink_mission_request_int_message(
            up.partner[0], up.partner[1], up.expected, MissionType.MISSION
        )

    def _stale(self, up: _Upload, now: float) -> bool:
        return now - up.requested_at > self.item_timeout_s * (self.max_retries + 1)

    def _store(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items
        self.generation += 1
        self.requested_current = None
        if not items:
            self.current_seq = 0
        elif self.keep_current:
            self.current_seq = min(self.current_seq, len(items) - 1)
        else:
            self.current_seq = 0

    # --- download, clear, set current -------------------------------------------------
    def _on_request_list(self, msg: Any, now: float) -> list[Any]:
        mission_type = _mission_type(msg)
        count = len(self.items) if mission_type == MissionType.MISSION else 0
        partner = _source(msg)
        return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], count, mission_type)]

    def _on_request(self, msg: Any, now: float) -> list[Any]:
        partner = _source(msg)
        seq = int(msg.seq)
        mission_type = _mission_type(msg)
        if mission_type != MissionType.MISSION or not 0 <= seq < len(self.items):
            return [_ack(partner, MissionResult.INVALID_SEQUENCE, mission_type)]
        item = self.items[seq]
        current = 1 if seq == self.current_seq else 0
        if item.current != current:
            item = replace(item, current=current)
        if msg.get_type() == "MISSION_REQUEST":
            return [item.to_legacy_message(*partner)]
        return [item.to_message(*partner)]

    def _on_clear(self, msg: Any, now: float) -> list[Any]:
        partner = _source(msg)
        mission_type = _mission_type(msg)
        if mission_type in (MissionType.MISSION, MissionType.ALL):
            self._upload = None
            self._last_accepted = None
            self._store(())
        return [_ack(partner, MissionResult.ACCEPTED, mission_type)]

    def _on_set_current(self, msg: Any, now: float) -> list[Any]:
        seq = int(msg.seq)
        if not self.request_current(seq):
            text = f"set current: seq {seq} not in mission of {len(self.items)} items"
            return [statustext(mavlink.MAV_SEVERITY_WARNING, text)]
        return [] if self.defer_current else [self.mission_current()]

    def request_current(self, seq: int) -> bool:
        """Record a set-current request; False (and no change) when seq is not an item.

        Applied at once when :attr:`defer_current` is false, else left to the vehicle.
        """
        if not 0 <= seq < len(self.items):
            return False
        self.requested_current = seq
        if not self.defer_current:
            self.current_seq = seq
        return True

    def _on_ack(self, msg: Any, now: float) -> list[Any]:
        # The end of a download (nothing to do), or the uploader cancelling (any ACK).
        up = self._upload
        if up is not None and up.partner == _source(msg):
            self._upload = None
            self.counters.uploads_failed += 1
        return []


def _source(msg: Any) -> tuple[int, int]:
    return int(msg.get_srcSystem()), int(msg.get_srcComponent())


def _mission_type(msg: Any) -> int:
    return int(getattr(msg, "mission_type", MissionType.MISSION))


def _ack(
    partner: tuple[int, int], result: MissionResult, mission_type: int = MissionType.MISSION
) -> Any:
    return mavlink.MAVLink_mission_ack_message(partner[0], partner[1], int(result), mission_type)


def statustext(severity: int, text: str) -> Any:
    """A ``STATUSTEXT`` (at most 50 characters, as the message carries)."""
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])
