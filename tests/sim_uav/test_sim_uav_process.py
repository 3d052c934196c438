"""``hybridnet-sim-uav`` as a process, driven by a plain pymavlink ground station.

Every link is loopback UDP; the simulator runs at 50-100x real time so that a whole
mission flies in a couple of wall seconds.
"""

from __future__ import annotations

import itertools
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sim_uav_gcs import (
    HOME,
    HOME_ARGS,
    SIM_UAV,
    Gcs,
    five_items,
    free_udp_ports,
    make_keys,
    sim_uav,
    stop,
)

from hybridnet_nodes.mavlink.adapter import (
    Command,
    CommandResult,
    MissionResult,
    mavlink,
)
from hybridnet_nodes.mavlink.signing import LinkSigner
from hybridnet_nodes.sim_uav.main import parse_args

PASS_M = 0.5  # the tuned controller's arrival accuracy (tests/core/planning)


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], dict[int, bytes]]:
    """``--key-file FILE`` of a fresh key file for sysids 1..8, and the keys."""
    path, keys = make_keys(tmp_path_factory.mktemp("keys"))
    return ["--key-file", str(path)], keys


def test_gcs_uploads_downloads_and_flies_a_mission(tmp_path: Path, keys) -> None:
    port = free_udp_ports()
    log = tmp_path / "flown.csv"
    args = ["--sysid", "3", "--connection", f"udpin:127.0.0.1:{port}", "--speedup", "50"]
    with sim_uav(*args, *keys[0], *HOME_ARGS, "--trajectory-log", str(log)) as proc:
        gcs = Gcs(port, target=3, key=keys[1][3])
        try:
            hb = gcs.connect()
            assert hb.type == mavlink.MAV_TYPE_QUADROTOR
            assert hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
            assert hb.base_mode == mavlink.MAV_MODE_GUIDED_DISARMED
            assert hb.system_status == mavlink.MAV_STATE_STANDBY
            items, pts = five_items()
            # an empty mission cannot be started
            assert gcs.command(Command.MISSION_START) == CommandResult.DENIED
            assert gcs.upload(items) == MissionResult.ACCEPTED
            back = gcs.download()
            assert len(back) == len(items)
            for sent, got in zip(items, back, strict=True):
                assert sent.differences(got, ignore=()) == [], sent.seq
            assert gcs.command(Command.COMPONENT_ARM_DISARM, 1) == CommandResult.ACCEPTED
            auto = gcs.command(Command.DO_SET_MODE, mavlink.MAV_MODE_AUTO_ARMED)
            assert auto == CommandResult.ACCEPTED
            hb = gcs.recv("HEARTBEAT", cond=lambda m: m.base_mode == mavlink.MAV_MODE_AUTO_ARMED)
            assert hb is not None and hb.system_status == mavlink.MAV_STATE_ACTIVE
            assert gcs.command(0xFFFF - 2) == CommandResult.UNSUPPORTED  # an unknown command
            assert gcs.command(Command.MISSION_START) == CommandResult.ACCEPTED
            reached: list[int] = []
            positions = []
            end = time.monotonic() + 15.0
            while len(reached) < len(items) and time.monotonic() < end:
                msg = gcs.recv(("MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT"), timeout=1.0)
                if msg is None:
                    continue
                if msg.get_type() == "MISSION_ITEM_REACHED":
                    reached.append(int(msg.seq))
                else:
                    positions.append(msg)
            assert reached == [0, 1, 2, 3, 4]
            assert len(positions) > 5
            top = max(p.relative_alt for p in positions)
            assert 25_000 < top < 50_000  # mm above home
            assert all(abs(p.lat / 1e7 - HOME[0]) < 0.01 for p in positions)
            # after the RTL: landed and disarmed, battery drawn
            hb = gcs.recv("HEARTBEAT", cond=lambda m: not m.base_mode & 128)
            assert hb is not None
            bat = gcs.recv("BATTERY_STATUS", timeout=3.0)
            assert bat is not None and bat.energy_consumed > 0 and 0 < bat.battery_remaining < 100
            cur = gcs.recv("MISSION_CURRENT", timeout=3.0)
            assert cur.mission_state == mavlink.MISSION_STATE_COMPLETE
        finally:
            gcs.close()
        code, err = stop(proc, signal.SIGINT)
    assert code == 0, err
    assert "sysid 3: received" in err
    assert "unsigned dropped 0, bad signature 0, replayed 0" in err
    table = np.genfromtxt(log, delimiter=",", names=True)
    xyz = np.column_stack([table["x_m"], table["y_m"], table["z_m"]])
    for p in pts:
        assert np.min(np.linalg.norm(xyz - p, axis=1)) < PASS_M
    assert np.linalg.norm(xyz[-1]) < PASS_M
    assert np.all(np.diff(table["energy_j"]) >= -1e-9) and table["energy_j"][-1] > 0


def test_heartbeat_stop_fault_silences_the_vehicle(keys) -> None:
    port = free_udp_ports()
    args = ["--connection", f"udpin:127.0.0.1:{port}", "--speedup", "50", *keys[0]]
    with sim_uav(*args, "--heartbeat-stop-s", "2.5") as proc:
        gcs = Gcs(port, key=keys[1][1])
        try:
            gcs.connect()
            assert gcs.recv("GLOBAL_POSITION_INT", 2.0) is not None  # alive: streaming
            # 2.5 s after its start it falls silent: drain what came before, then nothing
            end = time.monotonic() + 5.0
            while time.monotonic() < end and gcs.recv("HEARTBEAT", 1.5) is not None:
                pass  # (1.5 s: longer than the 1 Hz heartbeat period)
            assert time.monotonic() < end, "the heartbeats did not stop"
            gcs.heartbeat()
            gcs.mav.command_long_send(1, 1, Command.COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert gcs.recv(("HEARTBEAT", "COMMAND_ACK", "GLOBAL_POSITION_INT"), 2.0) is None
        finally:
            gcs.close()
        code, err = stop(proc)
    assert code == 0, err
    assert "silenced" in err and "silenced 0)" not in err


def test_reject_upload_fault_answers_with_that_result(keys) -> None:
    port = free_udp_ports()
    args = ["--connection", f"udpin:127.0.0.1:{port}", "--speedup", "50", *keys[0]]
    with sim_uav(*args, "--reject-upload", "NO_SPACE") as proc:
        gcs = Gcs(port, key=keys[1][1])
        try:
            gcs.connect()
            assert gcs.upload(five_items()[0]) == MissionResult.NO_SPACE
            assert gcs.download() == []
        finally:
            gcs.close()
        code, err = stop(proc)
    assert code == 0, err


def test_foreign_and_malformed_packets_are_ignored_and_counted(keys) -> None:
    port = free_udp_ports()
    args = ["--connection", f"udpin:127.0.0.1:{port}", "--speedup", "50", *keys[0]]
    with sim_uav(*args) as proc:
        gcs = Gcs(port, key=keys[1][1])
        try:
            gcs.connect()
            # a command for system 7: no answer
            gcs.mav.command_long_send(7, 1, Command.COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert gcs.recv("COMMAND_ACK", 1.0) is None
            # a command for us with a broken CRC: no answer either
            msg = mavlink.MAVLink_command_long_message(
                1, 1, Command.COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            )
            buf = bytearray(msg.pack(gcs.mav))
            buf[-15] ^= 0xFF  # (the CRC: a signed packet ends with its 13-byte signature)
            gcs.conn.write(bytes(buf))
            assert gcs.recv("COMMAND_ACK", 1.0) is None
            # nor with a broken signature
            buf = bytearray(msg.pack(gcs.mav))
            buf[-1] ^= 0xFF
            gcs.conn.write(bytes(buf))
            assert gcs.recv("COMMAND_ACK", 1.0) is None
            # and the good one is answered
            assert gcs.command(Command.COMPONENT_ARM_DISARM, 1) == CommandResult.ACCEPTED
            gcs.mav.command_long_send(1, 1, Command.REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)
            home = gcs.recv("HOME_POSITION", 2.0)
            assert home is not None and home.latitude == round(HOME[0] * 1e7)
            assert gcs.command(Command.REQUEST_AUTOPILOT_CAPABILITIES) == CommandResult.ACCEPTED
            ver = gcs.recv("AUTOPILOT_VERSION", 2.0)
            assert (
                ver is not None and ver.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            )
        finally:
            gcs.close()
        code, err = stop(proc)
    assert code == 0, err
    assert "foreign target 1," in err and "malformed 1," in err and "bad signature 1," in err


def test_fleet_mode_serves_one_vehicle_per_port(tmp_path: Path, keys) -> None:
    base = free_udp_ports(3)
    args = ["--fleet", "3", "--connection", f"udpin:127.0.0.1:{base}", "--speedup", "50"]
    with sim_uav(*args, *keys[0], "--trajectory-log", str(tmp_path / "traj.npz")) as proc:
        links = [Gcs(base + i, target=i + 1, key=keys[1][i + 1]) for i in range(3)]
        try:
            for i, gcs in enumerate(links):
                hb = gcs.connect()
                assert hb.get_srcSystem() == i + 1
            items, _ = five_items()
            assert links[1].upload(items[:2]) == MissionResult.ACCEPTED
            assert len(links[1].download()) == 2 and links[2].download() == []
        finally:
            for gcs in links:
                gcs.close()
        code, err = stop(proc)
    assert code == 0, err
    assert all(f"sysid {i}: received" in err for i in (1, 2, 3))
    for i in (1, 2, 3):  # one log per vehicle, on the ground at home all along
        with np.load(tmp_path / f"traj-sys{i}.npz") as log:
            assert log["t_s"][0] == 0.0 and log["t_s"][-1] > 0.0 and np.all(log["z_m"] == 0.0)
            assert np.all(log["energy_j"] == 0.0) and set(log.files) >= {"lat_deg", "seq"}


def test_udpout_reaches_a_listening_ground_station(keys) -> None:
    port = free_udp_ports()
    signer = LinkSigner(keys[1][1])
    rx = mavlink.MAVLink(None)
    signer.attach(rx)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", port))
        sock.settimeout(5.0)
        args = ["--connection", f"udpout:127.0.0.1:{port}", "--speedup", "50", *keys[0]]
        with sim_uav(*args) as proc:
            data, addr = sock.recvfrom(4096)
            assert addr[0] == "127.0.0.1"
            msgs = rx.parse_buffer(data)
            assert msgs and msgs[0].get_srcSystem() == 1
            assert signer.accept(msgs[0])  # signed with sysid 1's key
            code, err = stop(proc)
    assert code == 0, err


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--speedup", "0"], "--speedup"),
        (["--connection", "udpin:vehicle.invalid:14550"], "--connection"),
        (["--connection", "tcp:127.0.0.1:5760"], "--connection"),
        (["--fleet", "0"], "--fleet"),
        (["--sysid", "300"], "--sysid"),
        (["--drop-rate", "1.5"], "--drop-rate"),
        (["--reject-upload", "MAYBE"], "--reject-upload"),
        (["--speedup", "fast"], "--speedup"),
        (["--params", "/nonexistent/scenario.yaml"], "--params"),
        (["--allow-unsigned", "--gcs-sysid", "0"], "--gcs-sysid=0"),
        (["--allow-unsigned", "--gcs-sysid", "256"], "--gcs-sysid=256"),
        (["--allow-unsigned", "--geofence-m", "-1"], "--geofence-m=-1.0"),
        (["--allow-unsigned", "--geofence-m", "nan"], "--geofence-m=nan"),
        (["--allow-unsigned", "--geofence-m", "1e9"], "--geofence-m=1000000000.0"),
        (["--key-file", "/nonexistent/keys.json"], "--key-file='/nonexistent/keys.json'"),
        ([], "--key-file: missing; pass --key-file FILE"),
    ],
)
def test_bad_arguments_exit_2_naming_the_option(
    args: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        parse_args(args)
    assert exc.value.code == 2
    assert named in capsys.readouterr().err


def test_key_file_must_be_private_and_hold_every_vehicle(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, _ = make_keys(tmp_path, range(1, 3))
    a = parse_args(["--key-file", str(path), "--fleet", "2"])
    assert sorted(a.keys) == [1, 2] and not a.allow_unsigned
    with pytest.raises(SystemExit) as exc:
        parse_args(["--key-file", str(path), "--fleet", "3"])
    assert exc.value.code == 2
    assert "no key for system id 3" in capsys.readouterr().err
    path.chmod(0o644)
    with pytest.raises(SystemExit) as exc:
        parse_args(["--key-file", str(path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"--key-file='{path}'" in err and "chmod 600" in err


def test_no_key_file_nor_allow_unsigned_refuses_to_start() -> None:
    port = free_udp_ports()
    run = subprocess.run(
        [str(SIM_UAV), "--connection", f"udpin:127.0.0.1:{port}"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 2
    assert "--key-file" in run.stderr and "--allow-unsigned" in run.stderr


def test_bad_argument_exit_code_of_the_process() -> None:
    run = subprocess.run(
        [str(SIM_UAV), "--home-lat", "95"], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 2
    assert "--home-lat=95.0" in run.stderr


def test_drop_rate_fault_loses_outgoing_packets_visibly() -> None:
    port = free_udp_ports()
    args = ["--connection", f"udpin:127.0.0.1:{port}", "--speedup", "50", "--allow-unsigned"]
    with sim_uav(*args, "--drop-rate", "0.5", "--seed", "3") as proc:
        gcs = Gcs(port)
        try:
            gcs.connect()
            while len(gcs.seen) < 60:
                assert gcs.recv("GLOBAL_POSITION_INT", 5.0) is not None
        finally:
            gcs.close()
        code, err = stop(proc)
    assert code == 0, err
    # every packet advances the sequence number, dropped or not: the gaps show the loss
    seqs = [m.get_seq() for m in gcs.seen]
    gaps = [(b - a) % 256 for a, b in itertools.pairwise(seqs)]
    assert sum(gaps) / len(gaps) > 1.5  # ~2 at a drop rate of 0.5, 1 without loss
    assert "(dropped 0," not in err


def test_params_come_from_a_scenario_file(tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("params:\n  e_max_j: 123000.0\n  flight_dt_s: 0.01\n")
    a = parse_args(["--params", str(scenario), "--allow-unsigned"])
    assert a.params_obj.e_max_j == 123000.0 and a.params_obj.flight_dt_s == 0.01
    bad = tmp_path / "bad.yaml"
    bad.write_text("params:\n  e_max_j: -1\n")
    with pytest.raises(SystemExit):
        parse_args(["--params", str(bad), "--allow-unsigned"])
