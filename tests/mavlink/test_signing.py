"""MAVLink 2 signing (hybridnet_nodes.mavlink.signing): key files and LinkSigner verdicts."""

from __future__ import annotations

import itertools
import json
import os
import stat
from pathlib import Path
from typing import Any

import pytest

from hybridnet_nodes.mavlink import signing
from hybridnet_nodes.mavlink.adapter import mavlink
from hybridnet_nodes.mavlink.signing import (
    KEY_BYTES,
    TICKS_PER_S,
    KeyFileError,
    LinkSigner,
    generate_key_file,
    load_key_file,
)

KEY = bytes(range(KEY_BYTES))
OTHER_KEY = bytes(reversed(range(KEY_BYTES)))


def _mav(signer: LinkSigner | None, system: int = 255, component: int = 190) -> Any:
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    if signer is not None:
        signer.attach(mav)
    return mav


def _packet(mav: Any) -> bytes:
    msg = mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    buf = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return buf


def _parse(receiver_mav: Any, buf: bytes) -> Any:
    msgs = receiver_mav.parse_buffer(buf)
    assert msgs and len(msgs) == 1
    return msgs[0]


def _resign(buf: bytes, key: bytes, timestamp: int) -> bytes:
    """``buf`` (signed) with another timestamp, signed with ``key``."""
    body = buf[:-12] + timestamp.to_bytes(6, "little")
    return body + signing.hashlib.sha256(key + body).digest()[:6]


@pytest.fixture
def receiver() -> tuple[LinkSigner, Any]:
    signer = LinkSigner(KEY)
    return signer, _mav(signer, system=1, component=1)


def test_good_packet_accepted_and_outgoing_is_signed(receiver: tuple[LinkSigner, Any]) -> None:
    signer, rmav = receiver
    buf = _packet(_mav(LinkSigner(KEY, link_id=3)))
    assert buf[2] & signing.MAVLINK_IFLAG_SIGNED and buf[-13] == 3
    assert signer.accept(_parse(rmav, buf))
    assert signer.counters.signed == 1


def test_outgoing_timestamps_strictly_increase_and_follow_the_clock() -> None:
    mav = _mav(LinkSigner(KEY))
    stamps = [int.from_bytes(_packet(mav)[-12:-6], "little") for _ in range(50)]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert abs(stamps[0] - signing.signing_clock()) < 5 * TICKS_PER_S


def test_unsigned_dropped_unless_allowed() -> None:
    buf = _packet(_mav(None))
    strict = LinkSigner(KEY)
    assert not strict.accept(_parse(_mav(strict), buf))
    assert strict.counters.unsigned_dropped == 1
    lax = LinkSigner(KEY, allow_unsigned=True)
    assert lax.accept(_parse(_mav(lax), buf))
    assert lax.counters.unsigned_accepted == 1
    nokey = LinkSigner(None, allow_unsigned=True)
    assert nokey.accept(_parse(_mav(nokey), buf))
    assert nokey.counters.unsigned_accepted == 1


def test_no_key_needs_allow_unsigned() -> None:
    with pytest.raises(ValueError, match="allow_unsigned"):
        LinkSigner(None)
    with pytest.raises(ValueError, match="32 bytes"):
        LinkSigner(b"short")


def test_bad_key_refused_even_with_allow_unsigned() -> None:
    buf = _packet(_mav(LinkSigner(OTHER_KEY)))
    for signer in (LinkSigner(KEY), LinkSigner(KEY, allow_unsigned=True)):
        assert not signer.accept(_parse(_mav(signer), buf))
        assert signer.counters.bad_signature == 1
        assert signer.counters.signed == signer.counters.unsigned_accepted == 0


@pytest.mark.parametrize("where", ["signature", "timestamp", "link_id"])
def test_flipped_bit_refused(receiver: tuple[LinkSigner, Any], where: str) -> None:
    signer, rmav = receiver
    buf = bytearray(_packet(_mav(LinkSigner(KEY))))
    index = {"signature": -1, "timestamp": -8, "link_id": -13}[where]
    buf[index] ^= 0x04
    assert not signer.accept(_parse(rmav, bytes(buf)))
    assert signer.counters.bad_signature == 1


def test_flipped_payload_bit_refused(receiver: tuple[LinkSigner, Any]) -> None:
    signer, rmav = receiver
    buf = bytearray(_packet(_mav(LinkSigner(KEY))))
    buf[10] ^= 0x01  # first payload byte
    # Recompute the CRC so that the parser passes it and the HMAC is what stops it.
    crc = mavlink.x25crc(bytes(buf[1:-15]))
    crc.accumulate(bytes([mavlink.MAVLink_heartbeat_message.crc_extra]))
    buf[-15:-13] = crc.crc.to_bytes(2, "little")
    assert not signer.accept(_parse(rmav, bytes(buf)))
    assert signer.counters.bad_signature == 1


def test_replayed_packet_refused(receiver: tuple[LinkSigner, Any]) -> None:
    signer, rmav = receiver
    buf = _packet(_mav(LinkSigner(KEY)))
    assert signer.accept(_parse(rmav, buf))
    assert not signer.accept(_parse(rmav, buf))
    assert signer.counters.signed == 1 and signer.counters.replayed == 1


def test_forged_huge_timestamp_does_not_block_genuine_packets(
    receiver: tuple[LinkSigner, Any],
) -> None:
    signer, rmav = receiver
    sender = _mav(LinkSigner(KEY))
    first = _packet(sender)
    assert signer.accept(_parse(rmav, first))
    # A forger knows no key: huge timestamp, a signature made with the wrong key.
    forged = _resign(first, OTHER_KEY, 2**48 - 1)
    assert not signer.accept(_parse(rmav, forged))
    assert signer.counters.bad_signature == 1
    for _ in range(3):
        assert signer.accept(_parse(rmav, _packet(sender)))
    assert signer.counters.signed == 4


def test_new_stream_two_minutes_old_refused(receiver: tuple[LinkSigner, Any]) -> None:
    signer, rmav = receiver
    buf = _packet(_mav(LinkSigner(KEY)))
    old = signing.signing_clock() - 120 * TICKS_PER_S
    assert not signer.accept(_parse(rmav, _resign(buf, KEY, old)))
    assert signer.counters.replayed == 1
    # 30 s behind is within the spec's minute.
    assert signer.accept(_parse(rmav, _resign(buf, KEY, old + 90 * TICKS_PER_S)))


def test_streams_are_per_sender(receiver: tuple[LinkSigner, Any]) -> None:
    signer, rmav = receiver
    a = _mav(LinkSigner(KEY), system=255)
    b = _mav(LinkSigner(KEY), system=254)
    pa, pb = _packet(a), _packet(b)
    late_a = _packet(a)
    assert signer.accept(_parse(rmav, late_a))
    # b's older timestamp is its own stream's first: fine.
    assert signer.accept(_parse(rmav, pb))
    # a's older packet is now a replay of stream a.
    assert not signer.accept(_parse(rmav, pa))


def test_pymavlink_parser_lets_everything_through_to_accept(
    receiver: tuple[LinkSigner, Any],
) -> None:
    signer, rmav = receiver
    buf = _packet(_mav(LinkSigner(OTHER_KEY)))
    msg = _parse(rmav, buf)
    assert msg.get_type() == "HEARTBEAT"
    assert not signer.accept(msg)


# --- key files ---------------------------------------------------------------------------


def test_generated_key_file_is_0600_and_loads(tmp_path: Path) -> None:
    path = tmp_path / "keys.json"
    old = os.umask(0)  # the file must be 0600 whatever the umask
    try:
        generate_key_file(path, [3, 1, 2, 2])
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    keys = load_key_file(path)
    assert sorted(keys) == [1, 2, 3]
    assert all(len(k) == KEY_BYTES for k in keys.values())
    assert len(set(keys.values())) == 3
    doc = json.loads(path.read_text())
    assert doc["format"] == "hybridnet-mavlink-keys/1"


def test_generate_refuses_existing_file_unless_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "keys.json"
    generate_key_file(path, [1])
    first = load_key_file(path)
    with pytest.raises(KeyFileError, match="exists"):
        generate_key_file(path, [1])
    path.chmod(0o644)
    generate_key_file(path, [1], overwrite=True)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_key_file(path) != first


def test_generate_refuses_bad_sysids(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="256"):
        generate_key_file(tmp_path / "k", [1, 256])
    with pytest.raises(KeyFileError, match="no system ids"):
        generate_key_file(tmp_path / "k", [])
    assert not (tmp_path / "k").exists()


def test_key_file_readable_by_others_refused(tmp_path: Path) -> None:
    path = tmp_path / "keys.json"
    generate_key_file(path, [1])
    path.chmod(0o644)
    with pytest.raises(KeyFileError, match=r"0644.*chmod 600") as info:
        load_key_file(path)
    assert str(path) in str(info.value)


def test_missing_key_file(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="no such key file") as info:
        load_key_file(tmp_path / "nope.json")
    assert "nope.json" in str(info.value)


def _write(path: Path, text: str | bytes) -> Path:
    fd = os.open(path, os.O_CREAT | os.O_WRONLY | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(text.encode() if isinstance(text, str) else text)
    return path


GOOD_HEX = "ab" * 32


def _doc(keys: Any, fmt: str = "hybridnet-mavlink-keys/1") -> str:
    return json.dumps({"format": fmt, "keys": keys})


@pytest.mark.parametrize(
    ("content", "why"),
    [
        ("{not json", "not JSON"),
        (_doc({"1": GOOD_HEX}, "other/1"), "format"),
        (_doc({}), "non-empty"),
        (_doc({"0": GOOD_HEX}), "'0'"),
        (_doc({"256": GOOD_HEX}), "256"),
        (_doc({"x": GOOD_HEX}), "'x'"),
        (_doc({"1": "abc"}), "64 hex"),
        (_doc({"1": 5}), "64 hex"),
        (_doc({"1": "zz" * 32}), "64 hex"),
        ("[1, 2]", "format"),
        (b"\xff\xfe", "not JSON"),
        (" " * (70 * 1024), "larger than"),
    ],
)
def test_bad_key_file_contents_name_the_path(tmp_path: Path, content: str, why: str) -> None:
    path = _write(tmp_path / "bad.json", content)
    with pytest.raises(KeyFileError, match=why) as info:
        load_key_file(path)
    assert str(path) in str(info.value)


def test_interoperates_with_pymavlink_own_signing(receiver: tuple[LinkSigner, Any]) -> None:
    signer, rmav = receiver
    plain = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    plain.signing.secret_key = KEY
    plain.signing.sign_outgoing = True
    plain.signing.timestamp = signing.signing_clock()
    assert signer.accept(_parse(rmav, _packet(plain)))
    # ... and pymavlink's own check accepts what we sign.
    checker = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    checker.signing.secret_key = KEY
    checker.signing.timestamp = signing.signing_clock()
    _parse(checker, _packet(_mav(LinkSigner(KEY))))
    assert checker.signing.goodsig_count == 1
