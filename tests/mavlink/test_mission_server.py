"""The mission protocol's vehicle side, replayed from recorded message sequences.

Each transcript is the record of one exchange as the vehicle sees it: ``(t, ">", msg)``
is a message from the ground station at time t (encoded and decoded through the MAVLink 2
wire format, so it carries its source ids), ``(t, "poll")`` is the vehicle's timer, and
``("<", TYPE, fields)`` lines are what the vehicle must send in answer, in order. Nothing
else may be sent.
"""

from __future__ import annotations

from typing import Any

import pytest

from hybridnet_nodes.mavlink.adapter import (
    Command,
    Frame,
    MissionItem,
    MissionResult,
    MissionType,
    mavlink,
)
from hybridnet_nodes.mavlink.mission_server import MissionServer, validate_item

GCS = (255, 190)
OTHER_GCS = (250, 1)
VEHICLE = (1, 1)


def wire(msg: Any, src: tuple[int, int] = GCS) -> Any:
    """``msg`` as the vehicle receives it: packed by the sender, decoded by the vehicle."""
    sender = mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(sender)))


def items(n: int = 3) -> list[MissionItem]:
    return [
        MissionItem.waypoint(i, 34.3 + 1e-4 * i, -118.2 - 2e-4 * i, 520.0 + i, hold_s=2.0 * i)
        for i in range(n)
    ]


def count(n: int, mission_type: int = MissionType.MISSION) -> Any:
    return mavlink.MAVLink_mission_count_message(*VEHICLE, n, mission_type)


def item_msg(item: MissionItem) -> Any:
    return item.to_message(*VEHICLE)


def replay(server: MissionServer, transcript: list[tuple], src: tuple[int, int] = GCS) -> None:
    """Feed the transcript's inputs and check that the outputs are exactly its "<" lines."""
    pending: list[Any] = []
    for step in transcript:
        if step[0] == "<":
            _, kind, fields = step
            assert pending, f"expected {kind} {fields}, the vehicle sent nothing"
            out = pending.pop(0)
            assert out.get_type() == kind, f"expected {kind} {fields}, got {out}"
            for name, value in fields.items():
                assert getattr(out, name) == value, f"{kind}.{name}: {out}"
            continue
        assert not pending, f"unexpected output before {step}: {pending}"
        t, what = step[0], step[1]
        if what == "poll":
            pending = list(server.poll(t))
        else:
            sender = step[3] if len(step) > 3 else src
            pending = list(server.handle(wire(step[2], sender), t))
    assert not pending, f"unexpected trailing output: {pending}"


def req(seq: int) -> tuple:
    return ("<", "MISSION_REQUEST_INT", {"seq": seq, "target_system": 255, "target_component": 190})


def ack(result: MissionResult) -> tuple:
    return ("<", "MISSION_ACK", {"type": int(result), "target_system": 255})


def test_clean_upload_of_three_items() -> None:
    srv = MissionServer()
    mission = items(3)
    replay(
        srv,
        [
            (0.00, ">", count(3)),
            req(0),
            (0.05, ">", item_msg(mission[0])),
            req(1),
            (0.10, ">", item_msg(mission[1])),
            req(2),
            (0.15, ">", item_msg(mission[2])),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == tuple(mission)
    assert srv.generation == 1 and not srv.uploading


def test_lost_item_is_rerequested_after_the_item_timeout() -> None:
    srv = MissionServer()
    mission = items(3)
    replay(
        srv,
        [
            (0.00, ">", count(3)),
            req(0),
            (0.05, ">", item_msg(mission[0])),
            req(1),
            # item 1 is lost: nothing until 250 ms after the request
            (0.20, "poll"),
            (0.31, "poll"),
            req(1),
            (0.35, ">", item_msg(mission[1])),
            req(2),
            (0.40, ">", item_msg(mission[2])),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == tuple(mission)
    assert srv.counters.rerequests == 1


def test_duplicate_items_are_tolerated() -> None:
    srv = MissionServer()
    mission = items(3)
    replay(
        srv,
        [
            (0.00, ">", count(3)),
            req(0),
            (0.05, ">", item_msg(mission[0])),
            req(1),
            (0.06, ">", item_msg(mission[0])),  # a late duplicate of item 0
            req(1),
            (0.10, ">", item_msg(mission[1])),
            req(2),
            (0.11, ">", item_msg(mission[1])),
            req(2),
            (0.15, ">", item_msg(mission[2])),
            ack(MissionResult.ACCEPTED),
            # our ACCEPTED was lost: the GCS re-sends the last item and gets it again
            (0.50, ">", item_msg(mission[2])),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == tuple(mission)
    assert srv.counters.duplicates == 2 and srv.generation == 1


def test_out_of_sequence_item_is_dropped_and_the_expected_one_rerequested() -> None:
    srv = MissionServer()
    mission = items(3)
    replay(
        srv,
        [
            (0.00, ">", count(3)),
            req(0),
            (0.05, ">", item_msg(mission[0])),
            req(1),
            (0.06, ">", item_msg(mission[2])),  # out of sequence (the spec: re-request)
            req(1),
            (0.10, ">", item_msg(mission[1])),
            req(2),
            (0.15, ">", item_msg(mission[2])),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == tuple(mission)
    assert srv.counters.out_of_sequence == 1


def test_item_beyond_the_count_is_invalid_sequence_and_keeps_the_old_mission() -> None:
    srv = MissionServer()
    srv.set_items(items(2))
    before = srv.items
    replay(
        srv,
        [
            (0.00, ">", count(2)),
            req(0),
            (0.05, ">", item_msg(items(3)[2])),  # seq 2 of a 2-item upload
            ack(MissionResult.INVALID_SEQUENCE),
        ],
    )
    assert srv.items == before and not srv.uploading


def test_upload_is_cancelled_after_the_retries() -> None:
    srv = MissionServer()
    srv.set_items(items(1))
    before = srv.items
    mission = items(3)
    transcript: list[tuple] = [
        (0.00, ">", count(3)),
        req(0),
        (0.05, ">", item_msg(mission[0])),
        req(1),
    ]
    t = 0.05
    for _ in range(5):  # five re-requests, 250 ms apart
        t += 0.26
        transcript += [(t, "poll"), req(1)]
    transcript += [(t + 0.26, "poll"), ack(MissionResult.OPERATION_CANCELLED)]
    transcript += [(t + 1.0, "poll")]  # and then silence
    replay(srv, transcript)
    assert srv.items == before and not srv.uploading
    assert srv.counters.rerequests == 5 and srv.counters.uploads_failed == 1
    # a late item of the cancelled upload is ignored
    assert srv.handle(wire(item_msg(mission[1])), t + 2.0) == []


def test_repeated_count_restarts_the_upload() -> None:
    srv = MissionServer()
    mission = items(2)
    replay(
        srv,
        [
            (0.00, ">", count(3)),
            req(0),
            (0.05, ">", item_msg(items(3)[0])),
            req(1),
            (0.10, ">", count(2)),  # the GCS starts over with another mission
            req(0),
            (0.15, ">", item_msg(mission[0])),
            req(1),
            (0.20, ">", item_msg(mission[1])),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == tuple(mission)


@pytest.mark.parametrize(
    "result", [MissionResult.NO_SPACE, MissionResult.DENIED, MissionResult.ERROR]
)
def test_rejected_upload_answers_the_configured_result(result: MissionResult) -> None:
    srv = MissionServer(reject_upload=result)
    srv.set_items(items(1))
    replay(srv, [(0.0, ">", count(3)), ack(result), (1.0, "poll")])
    assert srv.items == tuple(items(1))


def test_capacity_unsupported_frame_and_fence() -> None:
    srv = MissionServer(capacity=2)
    replay(srv, [(0.0, ">", count(3)), ack(MissionResult.NO_SPACE)])
    relative = MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=16)
    replay(
        srv,
        [
            (1.0, ">", count(1)),
            req(0),
            (1.1, ">", item_msg(relative)),
            ack(MissionResult.UNSUPPORTED_FRAME),
        ],
    )
    fence = (2.0, ">", count(2, MissionType.FENCE))
    replay(
        srv, [fence, ("<", "MISSION_ACK", {"type": MissionResult.UNSUPPORTED, "mission_type": 1})]
    )
    replay(
        srv,
        [
            (3.0, ">", mavlink.MAVLink_mission_request_list_message(*VEHICLE, MissionType.RALLY)),
            ("<", "MISSION_COUNT", {"count": 0, "mission_type": MissionType.RALLY}),
        ],
    )
    assert srv.items == ()


def test_validate_item() -> None:
    good = MissionItem.waypoint(0, 34.3, -118.2, 500.0, hold_s=5.0)
    assert validate_item(good) == MissionResult.ACCEPTED
    rtl = MissionItem(seq=1, frame=Frame.MISSION, command=Command.NAV_RETURN_TO_LAUNCH)
    assert validate_item(rtl) == MissionResult.ACCEPTED
    bad_hold = MissionItem.waypoint(0, 34.3, -118.2, 500.0, hold_s=-1.0)
    assert validate_item(bad_hold) == MissionResult.INVALID_PARAM1
    bad_lat = MissionItem(seq=0, frame=Frame.GLOBAL_INT, command=16, x=910_000_000)
    assert validate_item(bad_lat) == MissionResult.INVALID_PARAM5_X
    loiter = MissionItem(seq=0, frame=Frame.GLOBAL_INT, command=mavlink.MAV_CMD_NAV_LOITER_UNLIM)
    assert validate_item(loiter) == MissionResult.UNSUPPORTED
    takeoff_local = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_TAKEOFF)
    assert validate_item(takeoff_local) == MissionResult.UNSUPPORTED_FRAME


HOME = (34.3, -118.2, 500.0)
ENVELOPE: dict[str, Any] = {"home": HOME, "ceiling_m": 4000.0, "geofence_m": 10_000.0}


@pytest.mark.parametrize(
    ("lat", "lon", "alt", "result"),
    [
        (34.3 + 0.089, -118.2, 600.0, MissionResult.ACCEPTED),  # 9.9 km north
        (34.3 - 0.091, -118.2, 600.0, MissionResult.INVALID_PARAM5_X),  # 10.1 km south
        (34.3, -118.2 + 0.107, 600.0, MissionResult.ACCEPTED),  # 9.8 km east
        (34.3, -118.2 - 0.112, 600.0, MissionResult.INVALID_PARAM6_Y),  # 10.3 km west
        (34.3 + 0.07, -118.2 + 0.08, 600.0, MissionResult.INVALID_PARAM6_Y),  # 10.4 km NE
        (34.3 + 9.0, -118.2, 600.0, MissionResult.INVALID_PARAM5_X),  # 1000 km north
        (34.3, -118.2, 4500.0, MissionResult.ACCEPTED),  # the ceiling itself
        (34.3, -118.2, 4500.5, MissionResult.INVALID_PARAM7),
        (34.3, -118.2, 3e38, MissionResult.INVALID_PARAM7),
    ],
)
def test_validate_item_envelope(lat: float, lon: float, alt: float, result: MissionResult) -> None:
    item = MissionItem.waypoint(0, lat, lon, alt)
    assert validate_item(item, **ENVELOPE) == result
    assert validate_item(item) == MissionResult.ACCEPTED  # no home: no envelope


def test_validate_item_non_finite_fields_and_takeoff_in_place() -> None:
    from dataclasses import replace

    good = MissionItem.waypoint(0, 34.3, -118.2, 520.0)
    assert validate_item(replace(good, z=float("nan")), **ENVELOPE) == MissionResult.INVALID_PARAM7
    assert validate_item(replace(good, param1=float("nan"))) == MissionResult.INVALID_PARAM1
    assert validate_item(replace(good, param3=float("inf"))) == MissionResult.INVALID_PARAM3
    assert validate_item(replace(good, param4=float("nan"))) == MissionResult.ACCEPTED
    # A take-off without a position (lat = lon = 0) climbs at home: no fence check ...
    climb = MissionItem(seq=0, frame=Frame.GLOBAL_INT, command=Command.NAV_TAKEOFF, z=530.0)
    assert validate_item(climb, **ENVELOPE) == MissionResult.ACCEPTED
    # ... but its altitude is still under the ceiling, and a position is fenced.
    assert validate_item(replace(climb, z=5000.0), **ENVELOPE) == MissionResult.INVALID_PARAM7
    far = replace(climb, x=round(36.0 * 1e7), y=round(-118.2 * 1e7))
    assert validate_item(far, **ENVELOPE) == MissionResult.INVALID_PARAM5_X


def test_upload_refused_by_the_envelope_keeps_the_old_mission() -> None:
    srv = MissionServer(validate=lambda item: validate_item(item, **ENVELOPE))
    srv.set_items(items(2))
    old = srv.items
    far = MissionItem.waypoint(1, 40.0, -118.2, 520.0)
    replay(
        srv,
        [
            (0.0, ">", count(2)),
            req(0),
            (0.1, ">", item_msg(items(1)[0])),
            req(1),
            (0.2, ">", item_msg(far)),
            ack(MissionResult.INVALID_PARAM5_X),
        ],
    )
    assert srv.items == old and srv.counters.uploads_failed == 1


def test_download_answers_every_request_and_marks_the_current_item() -> None:
    srv = MissionServer()
    mission = items(3)
    srv.set_items(mission)
    srv.current_seq = 1
    got: list[MissionItem] = []
    out = srv.handle(wire(mavlink.MAVLink_mission_request_list_message(*VEHICLE, 0)), 0.0)
    assert [m.get_type() for m in out] == ["MISSION_COUNT"] and out[0].count == 3
    assert (out[0].target_system, out[0].target_component) == GCS
    for seq in (0, 1, 1, 2):  # the GCS re-requests item 1 (its answer was lost)
        out = srv.handle(wire(mavlink.MAVLink_mission_request_int_message(*VEHICLE, seq)), 0.1)
        assert [m.get_type() for m in out] == ["MISSION_ITEM_INT"]
        got.append(MissionItem.from_message(out[0]))
    assert [g.current for g in got] == [0, 1, 1, 0]
    for sent, back in zip(mission, [got[0], got[1], got[3]], strict=True):
        assert sent.differences(back) == []
    replay(
        srv,
        [
            (0.2, ">", mavlink.MAVLink_mission_request_int_message(*VEHICLE, 3)),
            ack(MissionResult.INVALID_SEQUENCE),
            (0.3, ">", mavlink.MAVLink_mission_ack_message(*VEHICLE, 0)),  # GCS: done
        ],
    )


def test_legacy_request_gets_legacy_item_and_legacy_items_upload() -> None:
    srv = MissionServer()
    mission = items(2)
    # upload with the deprecated float MISSION_ITEM
    replay(
        srv,
        [
            (0.0, ">", count(2)),
            req(0),
            (0.1, ">", mission[0].to_legacy_message(*VEHICLE)),
            req(1),
            (0.2, ">", mission[1].to_legacy_message(*VEHICLE)),
            ack(MissionResult.ACCEPTED),
        ],
    )
    for sent, stored in zip(mission, srv.items, strict=True):
        # float32 degrees keep ~7 digits: 118 deg to 7.6e-6 deg (76 units of 1e-7 deg)
        assert abs(sent.x - stored.x) <= 80 and abs(sent.y - stored.y) <= 80
        assert sent.differences(stored, ignore=("current", "x", "y")) == []
    out = srv.handle(wire(mavlink.MAVLink_mission_request_message(*VEHICLE, 1)), 0.3)
    assert [m.get_type() for m in out] == ["MISSION_ITEM"]
    assert out[0].frame == Frame.GLOBAL
    assert out[0].x == pytest.approx(srv.items[1].lat_deg, abs=1e-6)


def test_clear_all() -> None:
    srv = MissionServer()
    srv.set_items(items(3))
    gen = srv.generation
    replay(
        srv,
        [
            (0.0, ">", mavlink.MAVLink_mission_clear_all_message(*VEHICLE, 0)),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == () and srv.generation == gen + 1
    replay(srv, [(0.1, ">", count(0)), ack(MissionResult.ACCEPTED)])  # empty upload = clear
    replay(
        srv,
        [
            (0.2, ">", mavlink.MAVLink_mission_request_list_message(*VEHICLE, 0)),
            ("<", "MISSION_COUNT", {"count": 0}),
        ],
    )


def test_set_current_now_or_when_the_leg_ends() -> None:
    srv = MissionServer()
    srv.set_items(items(3))
    srv.mission_state = mavlink.MISSION_STATE_NOT_STARTED
    replay(
        srv,
        [
            (0.0, ">", mavlink.MAVLink_mission_set_current_message(*VEHICLE, 2)),
            ("<", "MISSION_CURRENT", {"seq": 2, "total": 3, "mission_state": 2}),
            (0.1, ">", mavlink.MAVLink_mission_set_current_message(*VEHICLE, 7)),
            ("<", "STATUSTEXT", {"severity": mavlink.MAV_SEVERITY_WARNING}),
        ],
    )
    assert srv.current_seq == 2 and srv.take_requested_current() == 2
    assert srv.take_requested_current() is None
    srv.defer_current = True  # the vehicle is flying a leg
    replay(srv, [(0.2, ">", mavlink.MAVLink_mission_set_current_message(*VEHICLE, 0))])
    assert srv.current_seq == 2 and srv.requested_current == 0


def test_upload_keeps_the_current_seq_while_flying() -> None:
    srv = MissionServer()
    srv.set_items(items(3))
    srv.current_seq = 2
    srv.keep_current = True
    mission = items(2)
    seqs = [(0.0, ">", count(2)), req(0), (0.1, ">", item_msg(mission[0])), req(1)]
    replay(srv, [*seqs, (0.2, ">", item_msg(mission[1])), ack(MissionResult.ACCEPTED)])
    assert srv.current_seq == 1  # clamped into the new mission
    srv.keep_current = False
    replay(srv, [*seqs, (0.2, ">", item_msg(mission[1])), ack(MissionResult.ACCEPTED)])
    assert srv.current_seq == 0


def test_second_ground_station_is_denied_during_an_upload() -> None:
    srv = MissionServer()
    mission = items(2)
    replay(
        srv,
        [
            (0.0, ">", count(2)),
            req(0),
            (0.1, ">", count(5), OTHER_GCS),
            ("<", "MISSION_ACK", {"type": MissionResult.DENIED, "target_system": 250}),
            (0.15, ">", item_msg(mission[0]), OTHER_GCS),  # not its upload: ignored
            (0.2, ">", item_msg(mission[0])),
            req(1),
            (0.3, ">", item_msg(mission[1])),
            ack(MissionResult.ACCEPTED),
        ],
    )
    assert srv.items == tuple(mission)


def test_gcs_cancel_ends_the_upload() -> None:
    srv = MissionServer()
    cancel = mavlink.MAVLink_mission_ack_message(*VEHICLE, MissionResult.OPERATION_CANCELLED, 0)
    replay(srv, [(0.0, ">", count(2)), req(0), (0.1, ">", cancel), (1.0, "poll")])
    assert not srv.uploading and srv.items == ()
