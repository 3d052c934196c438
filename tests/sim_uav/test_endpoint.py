"""The simulated UAV's MAVLink endpoint without sockets: commands, telemetry, faults."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hybridnet_nodes.mavlink.adapter import (
    Command,
    CommandResult,
    Frame,
    MissionItem,
    MissionResult,
    mavlink,
)
from hybridnet_nodes.sim_uav.endpoint import NOMINAL_VOLTAGE_V, SimUavEndpoint
from hybridnet_nodes.sim_uav.vehicle import SimVehicle

HOME = (34.3, -118.2, 500.0)
GCS = (255, 190)


def wire(msg: Any, src: tuple[int, int] = GCS) -> Any:
    sender = mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(sender)))


def command(cmd: int, *params: float, target: int = 1) -> Any:
    p = [*params, *([0.0] * (7 - len(params)))]
    return wire(mavlink.MAVLink_command_long_message(target, 1, cmd, 0, *p))


def acks(out: list[Any]) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in out if m.get_type() == "COMMAND_ACK"]


def of_type(out: list[Any], kind: str) -> list[Any]:
    return [m for m in out if m.get_type() == kind]


def make(**kwargs: Any) -> SimUavEndpoint:
    return SimUavEndpoint(SimVehicle(*HOME), system_id=1, speedup=50.0, **kwargs)


def upload(ep: SimUavEndpoint, items: list[MissionItem], wall: float) -> int:
    out = ep.receive(wire(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0)), wall)
    while True:
        req = of_type(out, "MISSION_REQUEST_INT")
        if not req:
            return int(of_type(out, "MISSION_ACK")[0].type)
        out = ep.receive(wire(items[req[0].seq].to_message(1, 1)), wall)


def climb_mission(ep: SimUavEndpoint) -> list[MissionItem]:
    lat, lon, alt = ep.vehicle.frame.to_wgs84(np.array([[200.0, 0.0, 40.0]]))
    return [
        MissionItem(seq=0, frame=Frame.GLOBAL_INT, command=Command.NAV_TAKEOFF, z=540.0).on_wire(),
        MissionItem.waypoint(1, lat[0], lon[0], alt[0], hold_s=30.0),
    ]


def test_every_command_is_acknowledged_and_unknown_ones_unsupported() -> None:
    ep = make()
    out = ep.receive(command(Command.MISSION_START), 0.0)
    assert acks(out) == [(Command.MISSION_START, CommandResult.DENIED)]  # no mission
    out = ep.receive(command(31337), 0.0)
    assert acks(out) == [(31337, CommandResult.UNSUPPORTED)]
    out = ep.receive(command(Command.COMPONENT_ARM_DISARM, 1), 0.0)
    assert acks(out) == [(Command.COMPONENT_ARM_DISARM, CommandResult.ACCEPTED)]
    out = ep.receive(command(Command.NAV_LAND), 0.0)
    assert acks(out) == [(Command.NAV_LAND, CommandResult.DENIED)]  # on the ground
    out = ep.receive(command(Command.DO_SET_MODE, 1, 4, 4), 0.0)  # a PX4 custom mode
    assert acks(out) == [(Command.DO_SET_MODE, CommandResult.DENIED)]
    out = ep.receive(command(Command.GET_HOME_POSITION), 0.0)
    home = of_type(out, "HOME_POSITION")[0]
    assert (home.latitude, home.longitude, home.altitude) == (343000000, -1182000000, 500000)
    out = ep.receive(command(Command.REQUEST_MESSAGE, 9999), 0.0)
    assert acks(out) == [(Command.REQUEST_MESSAGE, CommandResult.DENIED)]
    # NaN parameters ("unused") are safe
    out = ep.receive(command(Command.MISSION_START, math.nan, math.nan), 0.0)
    assert acks(out) == [(Command.MISSION_START, CommandResult.DENIED)]
    assert ep.counters.commands == 8


def test_foreign_target_other_component_and_bad_data_are_ignored_and_counted() -> None:
    ep = make()
    assert ep.receive(command(Command.COMPONENT_ARM_DISARM, 1, target=9), 0.0) == []
    other = wire(mavlink.MAVLink_command_long_message(1, 100, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert ep.receive(other, 0.0) == []
    bad = mavlink.MAVLink_bad_data(b"\xfd\x00", "invalid MAVLink CRC")
    assert ep.receive(bad, 0.0) == []
    c = ep.counters
    assert (c.received, c.foreign_target, c.other_component, c.malformed) == (3, 1, 1, 1)
    assert not ep.vehicle.armed


def test_heartbeat_modes_and_streams() -> None:
    ep = make()
    out = ep.tick(0.0)
    kinds = {m.get_type() for m in out}
    assert kinds >= {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "BATTERY_STATUS"}
    hb = of_type(out, "HEARTBEAT")[0]
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC)
    assert (hb.base_mode, hb.custom_mode) == (mavlink.MAV_MODE_GUIDED_DISARMED, 0)
    ep.receive(command(Command.COMPONENT_ARM_DISARM, 1), 0.01)
    ep.receive(command(Command.DO_SET_MODE, mavlink.MAV_MODE_AUTO_ARMED), 0.02)
    hb = of_type(ep.tick(1.0), "HEARTBEAT")[0]
    assert hb.base_mode == mavlink.MAV_MODE_AUTO_ARMED == 220
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    # 10 Hz position: ten in the next second, one heartbeat
    out = [m for k in range(1, 11) for m in ep.tick(1.001 + 0.1 * k)]
    assert len(of_type(out, "GLOBAL_POSITION_INT")) == 10
    assert len(of_type(out, "HEARTBEAT")) == 1
    # SET_MESSAGE_INTERVAL: -1 stops a stream
    ep.receive(command(Command.SET_MESSAGE_INTERVAL, 33, -1), 2.05)
    out = [m for k in range(1, 11) for m in ep.tick(2.051 + 0.1 * k)]
    assert not of_type(out, "GLOBAL_POSITION_INT")


def test_flight_telemetry_battery_and_in_flight_upload() -> None:
    ep = make()
    items = climb_mission(ep)
    assert upload(ep, items, 0.0) == MissionResult.ACCEPTED
    ep.receive(command(Command.COMPONENT_ARM_DISARM, 1), 0.0)
    out = ep.receive(command(Command.MISSION_START), 0.0)
    assert acks(out) == [(Command.MISSION_START, CommandResult.ACCEPTED)]
    # 0.3 s wall = 15 s simulated: on the way east to the waypoint
    out = ep.tick(0.3)
    pos = of_type(out, "GLOBAL_POSITION_INT")[0]
    assert pos.vy > 100 and abs(pos.vx) < 50  # east (NED y) in cm/s
    assert pos.relative_alt == pytest.approx(40_000, abs=600)
    assert pos.time_boot_ms == 15_000
    assert ep.vehicle.in_leg
    # a new mission while flying: the vehicle keeps its current seq (1)
    lat, lon, alt = ep.vehicle.frame.to_wgs84(np.array([[0.0, 150.0, 60.0]]))
    new = [items[0], MissionItem.waypoint(1, lat[0], lon[0], alt[0], hold_s=0.0)]
    assert upload(ep, new, 0.3) == MissionResult.ACCEPTED
    assert ep.server.current_seq == 1 and ep.vehicle.current_seq == 1
    out = [m for k in range(1, 40) for m in ep.tick(0.3 + 0.1 * k)]
    reached = [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")]
    assert reached == [1]  # the new item 1 (the old one's leg ended under the new mission)
    s = ep.vehicle.sample()
    assert np.linalg.norm(np.array(s.position_m) - [0.0, 150.0, 60.0]) < 0.5
    # the battery reports the energy model's energy
    bat = of_type(ep.tick(10.0), "BATTERY_STATUS")[0]
    e = ep.vehicle.energy_j
    assert bat.energy_consumed == round(e / 100.0)
    assert bat.current_consumed == round(e / NOMINAL_VOLTAGE_V / 3.6)
    assert bat.battery_remaining == round(100 * (1 - e / ep.vehicle.params.e_max_j))
    assert bat.voltages[0] == 22200
    # hovering at the last item: hover power
    assert bat.current_battery == round(ep.vehicle.params.p_hover_w / NOMINAL_VOLTAGE_V * 100)
    cur = ep.server.mission_current()
    assert cur.mission_state == mavlink.MISSION_STATE_COMPLETE and cur.total == 2


def test_heartbeat_stop_silences_everything() -> None:
    ep = make(heartbeat_stop_s=1.0)
    assert ep.tick(0.5)
    assert ep.tick(1.5) == []
    assert ep.receive(command(Command.COMPONENT_ARM_DISARM, 1), 1.6) == []
    assert ep.vehicle.armed  # still listening and flying, only silent
    assert ep.counters.silenced > 0


def test_a_leg_outside_the_envelope_is_announced_and_the_endpoint_keeps_serving() -> None:
    """Table II gains: the level leg is refused with a STATUSTEXT error, commands still ack."""
    from hybridnet_core.params import Params

    ep = SimUavEndpoint(
        SimVehicle(*HOME, Params(controller_gains="table_ii")), system_id=1, speedup=50.0
    )
    assert upload(ep, climb_mission(ep), 0.0) == MissionResult.ACCEPTED
    ep.receive(command(Command.COMPONENT_ARM_DISARM, 1), 0.0)
    ep.receive(command(Command.MISSION_START), 0.0)
    out = [m for k in range(1, 20) for m in ep.tick(0.05 * k)]  # 47 s simulated
    texts = [(m.severity, m.text) for m in of_type(out, "STATUSTEXT")]
    assert (mavlink.MAV_SEVERITY_ERROR, "leg refused: flight envelope") in texts
    # The take-off (a vertical leg) is flown, the waypoint is not.
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [0]
    assert not ep.vehicle.mission_active
    out = ep.receive(command(Command.NAV_LAND), 1.0)
    assert acks(out) == [(Command.NAV_LAND, CommandResult.ACCEPTED)]
