"""DDS stays on this host: the Fast DDS profile every hybridnet process starts rclpy with.

``loopback_profile_env`` points Fast DDS at ``fastdds/loopback_only.xml`` (UDPv4 on
127.0.0.1 only, plus shared memory) unless the user set a profile of their own, in which
case only the old default ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` applies. It must run
before ``rclpy.init`` (Fast DDS reads both when the participant is created) and is
idempotent, so the launcher and each of its children may all call it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping, MutableMapping
from pathlib import Path
from typing import Final
from xml.etree import ElementTree

PROFILE: Final = Path(__file__).resolve().parent / "fastdds" / "loopback_only.xml"
# Fast DDS 2.x (ROS 2 Jazzy) reads the first, Fast DDS 3 the second.
PROFILE_VARS: Final = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
RANGE_VAR: Final = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def user_profile(env: Mapping[str, str]) -> str | None:
    """The profile file the user chose in ``env`` (set, even empty, and not the shipped one)."""
    for var in PROFILE_VARS:
        if var in env and env[var] != str(PROFILE):
            return env[var]
    return None


def loopback_profile_env(env: MutableMapping[str, str]) -> None:
    """Make ``env`` start DDS on loopback only, unless the user chose a profile; in place.

    With the shipped profile, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` unset or ``LOCALHOST``
    becomes ``SYSTEM_DEFAULT``: for ``LOCALHOST``, rmw_fastrtps (Jazzy) adds its own UDPv4
    transport, which binds sockets to 0.0.0.0 and to every interface, whatever the profile
    says; the profile itself keeps discovery on 127.0.0.1. ``OFF`` and ``SUBNET`` stay (the
    profile's whitelist still holds).
    """
    if user_profile(env) is not None or not profile_is_loopback_only():
        # fail safe: without our profile (a user's, or ours missing or damaged in an
        # install) LOCALHOST is what keeps discovery on this host
        env.setdefault(RANGE_VAR, "LOCALHOST")
        return
    for var in PROFILE_VARS:
        env[var] = str(PROFILE)
    if env.get(RANGE_VAR, "LOCALHOST") == "LOCALHOST":
        env[RANGE_VAR] = "SYSTEM_DEFAULT"


@functools.cache
def profile_is_loopback_only() -> bool:
    """The shipped profile is there, parses, has the builtin transports off and names no
    address but 127.0.0.1 (a broken file would make Fast DDS fall back to its defaults:
    every interface, multicast discovery)."""
    try:
        root = ElementTree.parse(PROFILE).getroot()
    except (OSError, ElementTree.ParseError):
        return False
    elements = [(e.tag.rsplit("}", 1)[-1], (e.text or "").strip()) for e in root.iter()]
    addresses = [text for tag, text in elements if tag == "address"]
    builtin_off = ("useBuiltinTransports", "false") in elements
    return builtin_off and bool(addresses) and set(addresses) == {"127.0.0.1"}


def ensure_loopback_profile() -> None:
    """``loopback_profile_env`` on this process's environment (call before ``rclpy.init``)."""
    loopback_profile_env(os.environ)


def stays_on_host(env: Mapping[str, str]) -> bool:
    """Whether rclpy started with ``env`` discovers only this host: the shipped profile, or
    a user's profile with ``LOCALHOST`` discovery."""
    if user_profile(env) is None and env.get(PROFILE_VARS[0]) == str(PROFILE):
        return True  # its whitelist holds whatever the range
    return env.get(RANGE_VAR) == "LOCALHOST"
