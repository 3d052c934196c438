"""MAVLink 2 message signing between the bridge and the vehicles, and the key file.

Each vehicle (system id) has its own 32-byte secret key. The keys live in one JSON file,
readable by its owner only (mode 0600, like an ssh key)::

    {"format": "hybridnet-mavlink-keys/1", "keys": {"1": "<64 hex chars>", ...}}

:func:`generate_key_file` writes one (``hybridnet-mavlink-keys`` on the command line),
:func:`load_key_file` reads and checks it. A :class:`LinkSigner` signs everything a link
sends and decides, packet by packet, what it accepts: the HMAC is checked before the
timestamp, and only a good signature advances a stream's timestamp (pymavlink's own
``check_signature`` records the timestamp first, so one forged packet with a huge
timestamp would make every later genuine packet look replayed).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import re
import secrets
import stat
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

KEY_BYTES = 32
#: The ``format`` tag of a key file.
KEY_FILE_FORMAT = "hybridnet-mavlink-keys/1"
#: A key file larger than this is refused before it is parsed.
MAX_KEY_FILE_BYTES = 64 * 1024
#: MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00:00 UTC.
SIGNING_EPOCH_S = 1420070400
TICKS_PER_S = 100_000
#: A new stream's first timestamp may be at most this far behind our clock (the spec's rule).
NEW_STREAM_MAX_AGE_TICKS = 60 * TICKS_PER_S
MAVLINK_IFLAG_SIGNED = 0x01
SIGNATURE_LEN = 13
_MAGIC_V2 = 0xFD
_HEADER_LEN_V2 = 10
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")


class KeyFileError(ValueError):
    """A key file that cannot be used; the message names the path and what is wrong."""


def signing_clock() -> int:
    """Now, in MAVLink signing ticks (10 us since 2015-01-01 UTC)."""
    return int((max(time.time(), SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * TICKS_PER_S)


def generate_key_file(path: str | Path, sysids: Sequence[int], *, overwrite: bool = False) -> None:
    """Write a new key file with a fresh random key per system id.

    Parameters
    ----------
    path : str or Path
        The file; created with mode 0600 (never readable by others, not even briefly).
    sysids : sequence of int
        System ids in 1..255, at least one; duplicates are merged.
    overwrite : bool
        Replace an existing file (its mode is reset to 0600); else an existing file is
        a :class:`KeyFileError`.
    """
    path = Path(path)
    ids = sorted(set(sysids))
    if not ids:
        raise KeyFileError(f"{path}: no system ids to make keys for")
    for s in ids:
        if not 1 <= s <= 255:
            raise KeyFileError(f"{path}: system id {s} is not in 1..255")
    doc = {
        "format": KEY_FILE_FORMAT,
        "keys": {str(s): secrets.token_bytes(KEY_BYTES).hex() for s in ids},
    }
    flags = os.O_CREAT | os.O_WRONLY | os.O_TRUNC | (0 if overwrite else os.O_EXCL)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise KeyFileError(f"{path}: exists (overwrite it explicitly)") from None
    except OSError as exc:
        raise KeyFileError(f"{path}: cannot create: {exc.strerror}") from None
    try:
        # O_CREAT's mode does not apply to an existing file, nor past the umask: set it.
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            fd = -1
            json.dump(doc, f, indent=1)
            f.write("\n")
    finally:
        if fd >= 0:
            os.close(fd)


def load_key_file(path: str | Path) -> dict[int, bytes]:
    """Read a key file: ``{system id: 32-byte key}``.

    Raises
    ------
    KeyFileError
        Missing or unreadable file, group/other permission bits set, larger than 64 KiB,
        not JSON, a wrong ``format`` tag, a system id not in 1..255 or a key that is not
        64 hex characters.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        raise KeyFileError(f"{path}: no such key file") from None
    except OSError as exc:
        raise KeyFileError(f"{path}: cannot open: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"{path}: not a regular file")
        if st.st_mode & 0o077:
            raise KeyFileError(
                f"{path}: mode {stat.S_IMODE(st.st_mode):04o} lets others read the keys "
                f"(chmod 600 {path})"
            )
        raw = f.read(MAX_KEY_FILE_BYTES + 1)
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise KeyFileError(f"{path}: larger than {MAX_KEY_FILE_BYTES} bytes")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise KeyFileError(f"{path}: not JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != KEY_FILE_FORMAT:
        raise KeyFileError(f"{path}: not a key file (format must be {KEY_FILE_FORMAT!r})")
    keys = doc.get("keys")
    if not isinstance(keys, dict) or not keys:
        raise KeyFileError(f"{path}: 'keys' must be a non-empty object")
    out: dict[int, bytes] = {}
    for name, value in keys.items():
        if not (name.isascii() and name.isdigit() and 1 <= int(name) <= 255):
            raise KeyFileError(f"{path}: system id {name!r} is not in 1..255")
        if not (isinstance(value, str) and _HEX_KEY.fullmatch(value)):
            raise KeyFileError(f"{path}: the key of system id {name} is not 64 hex characters")
        out[int(name)] = bytes.fromhex(value)
    return out


@dataclass
class SigningCounters:
    """What a :class:`LinkSigner` decided about the packets it saw."""

    signed: int = 0  #: good signature, fresh timestamp: accepted
    unsigned_accepted: int = 0
    unsigned_dropped: int = 0
    bad_signature: int = 0  #: wrong HMAC (wrong key, altered packet, forgery): dropped
    replayed: int = 0  #: good HMAC, timestamp not newer than the stream's (or stale): dropped


class LinkSigner:
    """Signs a link's outgoing packets and checks its incoming ones.

    Parameters
    ----------
    key : bytes or None
        The link's 32-byte secret key; None runs unsigned, which needs ``allow_unsigned``.
    allow_unsigned : bool
        Accept packets without a signature (interop with MAVSDK, MAVProxy). A packet with
        a bad signature is never accepted.
    link_id : int
        The link id (0..255) put in the signatures we send.
    """

    def __init__(
        self, key: bytes | None, *, allow_unsigned: bool = False, link_id: int = 0
    ) -> None:
        if key is None and not allow_unsigned:
            raise ValueError("no signing key: unsigned operation needs allow_unsigned=True")
        if key is not None and len(key) != KEY_BYTES:
            raise ValueError(f"a signing key has {KEY_BYTES} bytes, not {len(key)}")
        if not 0 <= link_id <= 255:
            raise ValueError(f"link_id {link_id} is not in 0..255")
        self.key = key
        self.allow_unsigned = allow_unsigned
        self.link_id = link_id
        self.counters = SigningCounters()
        #: Last accepted timestamp per (link id, system id, component id).
        self._streams: dict[tuple[int, int, int], int] = {}
        #: Our clock: never behind the wall clock, nor behind a timestamp we accepted.
        self._timestamp = signing_clock()

    def now(self) -> int:
        """Our signing clock, ticks."""
        self._timestamp = max(self._timestamp, signing_clock())
        return self._timestamp

    def attach(self, mav: Any) -> None:
        """Configure a pymavlink ``MAVLink`` object to sign with us and to pass everything.

        Outgoing packets are signed with strictly increasing timestamps that follow the
        wall clock. Incoming ones all get through pymavlink's parser (its own signature
        check is replaced by a no-op), so that :meth:`accept` alone decides.
        """
        if self.key is None:
            mav.signing.secret_key = None
            mav.signing.sign_outgoing = False
            mav.signing.allow_unsigned_callback = None
            return
        signing = _Signing(self)
        signing.secret_key = self.key
        signing.sign_outgoing = True
        signing.link_id = self.link_id
        signing.allow_unsigned_callback = _let_through
        mav.signing = signing
        # pymavlink would check (and mutate stream state) before accept(): never fail there.
        setattr(mav, "check_signature", _no_check)  # noqa: B010  (an instance attribute)

    def accept(self, msg: Any) -> bool:
        """True iff the parsed message ``msg`` is to be acted on; every verdict is counted.

        A signed packet needs a good HMAC (checked first), then a timestamp strictly newer
        than its stream's last one; a new stream's first timestamp may be at most 60 s
        behind our clock. Unsigned packets pass iff ``allow_unsigned``. Without a key every
        packet counts as unsigned. Not a MAVLink packet (pymavlink ``BAD_DATA``): False,
        not counted.
        """
        if msg.get_type() == "BAD_DATA":
            return False
        buf = bytes(msg.get_msgbuf())
        if not is_signed(msg) or self.key is None:
            if self.allow_unsigned:
                self.counters.unsigned_accepted += 1
                return True
            self.counters.unsigned_dropped += 1
            return False
        want = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(want, buf[-6:]):
            self.counters.bad_signature += 1
            return False
        link_id = buf[-13]
        timestamp = int.from_bytes(buf[-12:-6], "little")
        stream = (link_id, buf[5], buf[6])  # srcSystem, srcComponent of the v2 header
        last = self._streams.get(stream)
        if last is None:
            if timestamp + NEW_STREAM_MAX_AGE_TICKS < self.now():
                self.counters.replayed += 1
                return False
        elif timestamp <= last:
            self.counters.replayed += 1
            return False
        self._streams[stream] = timestamp
        # The spec: our next timestamp is at least the newest one accepted.
        self._timestamp = max(self._timestamp, timestamp)
        self.counters.signed += 1
        return True


def is_signed(msg: Any) -> bool:
    """Whether a parsed message carries a MAVLink 2 signature (not whether it is good)."""
    buf = msg.get_msgbuf()
    return bool(
        len(buf) >= _HEADER_LEN_V2 + 2 + SIGNATURE_LEN
        and buf[0] == _MAGIC_V2
        and buf[2] & MAVLINK_IFLAG_SIGNED
    )


def _let_through(mav: Any, msg_id: int) -> bool:
    return True


def _no_check(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    return False


class _Signing:
    """pymavlink's ``MAVLinkSigning`` state, with the timestamp taken from a LinkSigner.

    ``sign_packet`` reads ``timestamp`` and then adds 1; reading gives
    ``max(last + 1, now)``, so timestamps are strictly increasing and never lag the clock.
    """

    def __init__(self, signer: LinkSigner) -> None:
        self._signer = signer
        self.secret_key: bytes | None = None
        self.link_id = 0
        self.sign_outgoing = False
        self.allow_unsigned_callback: Any = None
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self.sig_count = 0
        self.badsig_count = 0
        self.goodsig_count = 0
        self.unsigned_count = 0
        self.reject_count = 0

    @property
    def timestamp(self) -> int:
        return self._signer.now()

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._signer._timestamp = max(self._signer._timestamp, int(value))
