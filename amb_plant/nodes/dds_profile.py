"""The Fast DDS profile every process of this project loads before ``rclpy.init``: DDS kept on this host.

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps limits only discovery: the participant still
binds UDP sockets on 0.0.0.0 and on every external interface (read off ``ss -uanp`` here: its output
channels on 0.0.0.0 and on eth0, from the any-address unicast locator rmw adds in that mode). The profile
(``fastdds.xml`` beside this module, a Fast DDS 2.14 XML profile) instead gives the participant shared
memory and one UDPv4 transport restricted to 127.0.0.1, announces itself to 127.0.0.1 only (initial peers;
no multicast) and listens on 127.0.0.1 only, so every socket is on loopback. rmw's LOCALHOST handling
would add the any-address locator back, so while the profile is in use the range rmw sees is SUBNET:
the profile itself keeps discovery on this host.

A real HIL rig has its controller on another host: ``AMB_DDS_INTERFACE=eth0`` (an interface name or an
IPv4 address) opens the UDP transport to that interface as well and discovers by multicast there (plus
``ROS_STATIC_PEERS``, which rmw adds as initial peers). A profile of the user's own
(``FASTRTPS_DEFAULT_PROFILES_FILE`` set) is left alone, and so is an explicit
``ROS_AUTOMATIC_DISCOVERY_RANGE`` other than LOCALHOST (SUBNET, OFF, SYSTEM_DEFAULT).
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import tempfile
from pathlib import Path

from ..params import ParameterError

PROFILE = Path(__file__).with_name("fastdds.xml")
PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
INTERFACE_ENV = "AMB_DDS_INTERFACE"
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOOPBACK_ONLY = "<!-- loopback only -->"     # fastdds.xml: what lies between two of these is left out when opened
OPENED = "<!-- opened -->"                   # fastdds.xml: where the opened interface goes


class DdsProfileError(ParameterError):
    """AMB_DDS_INTERFACE names nothing usable; the message is one line."""


def configure(environ=os.environ) -> str:
    """Point Fast DDS at the project's profile in ``environ`` (the process's own by default: call before
    rclpy.init; for a child process, its env dict). Returns what was chosen, one line for the log."""
    if environ.get(PROFILE_ENV):
        given = Path(environ[PROFILE_ENV])
        if given == PROFILE or given.name.startswith("amb_fastdds_"):    # ours, set by a parent (amb experiment)
            return f"DDS profile {given} (set by the process that started this one)"
        return f"Fast DDS profile {given} (the user's: {PROFILE_ENV})"
    wanted = environ.get(RANGE_ENV, "LOCALHOST") or "LOCALHOST"
    interface = environ.get(INTERFACE_ENV, "").strip()
    if wanted != "LOCALHOST" and not interface:
        return f"Fast DDS defaults ({RANGE_ENV}={wanted})"
    environ[PROFILE_ENV] = str(PROFILE if not interface else opened_profile(interface))
    environ[RANGE_ENV] = "SUBNET"      # the profile sets the range itself (module doc)
    return ("DDS on loopback and shared memory only (" + str(PROFILE.name) + f"; {INTERFACE_ENV} opens an interface)"
            if not interface else f"DDS on loopback, shared memory and {interface} ({INTERFACE_ENV})")


def opened_profile(interface: str) -> Path:
    """The profile with ``interface`` (a name such as eth0, or an IPv4 address) allowed beside loopback and
    multicast discovery on it; written once to the temporary directory, named by its content."""
    text = PROFILE.read_text()
    try:
        element = f"<address>{ipaddress.IPv4Address(interface)}</address>"
    except ValueError:
        if interface not in {name for _, name in _interfaces()}:
            known = ", ".join(sorted(name for _, name in _interfaces()))
            raise DdsProfileError(f"{INTERFACE_ENV}={interface!r} is not an interface of this host: allowed an IPv4 "
                                  f"address or one of {known}") from None
        element = f"<interface>{interface}</interface>"
    head, _, tail = text.replace(OPENED, element, 1).partition(LOOPBACK_ONLY)
    opened = head + tail.partition(LOOPBACK_ONLY)[2]
    path = Path(tempfile.gettempdir()) / f"amb_fastdds_{hashlib.sha1(opened.encode()).hexdigest()[:12]}.xml"
    if not path.is_file():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(opened)
        tmp.replace(path)
    return path


def _interfaces() -> list[tuple[int, str]]:
    import socket

    return socket.if_nameindex()
