"""DDS kept on this host (amb_plant.nodes.dds_profile): the profile chosen, and the sockets the running nodes
hold, read from the kernel's socket tables, not from the profile."""

from __future__ import annotations

import ipaddress
import os
import re
import socket
import time
import xml.etree.ElementTree as ET

import pytest

from amb_plant.nodes import dds_profile
from amb_plant.params import ParameterError

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_default_is_the_loopback_profile_and_rmw_sees_subnet():
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    line = dds_profile.configure(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds_profile.PROFILE) and "loopback" in line
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"      # rmw's LOCALHOST adds an any-address locator
    env = {}
    dds_profile.configure(env)                                   # unset means LOCALHOST here (the Makefile's too)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds_profile.PROFILE)


def test_a_profile_or_a_range_of_the_users_own_is_left_alone():
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/my/profile.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    dds_profile.configure(env)
    assert env == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/my/profile.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    dds_profile.configure(env)
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}


def whitelist_and_peers(path) -> tuple[list, list]:
    root = ET.parse(path).getroot()
    allowed = [e.text for e in root.iterfind(".//f:interfaceWhiteList/*", NS)]
    peers = [e.text for e in root.iterfind(".//f:initialPeersList//f:address", NS)]
    return allowed, peers


def test_the_loopback_profile_allows_loopback_only():
    allowed, peers = whitelist_and_peers(dds_profile.PROFILE)
    assert allowed == ["127.0.0.1"] and peers == ["127.0.0.1"]
    root = ET.parse(dds_profile.PROFILE).getroot()
    assert root.find(".//f:useBuiltinTransports", NS).text == "false"


def test_an_interface_opens_udp_to_it_and_discovery_by_multicast():
    name = socket.if_nameindex()[-1][1]
    env = {"AMB_DDS_INTERFACE": name}
    line = dds_profile.configure(env)
    allowed, peers = whitelist_and_peers(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert allowed == ["127.0.0.1", name] and peers == [] and name in line
    env = {"AMB_DDS_INTERFACE": "10.1.2.3"}
    dds_profile.configure(env)
    assert whitelist_and_peers(env["FASTRTPS_DEFAULT_PROFILES_FILE"])[0] == ["127.0.0.1", "10.1.2.3"]


def test_an_unknown_interface_is_refused_in_one_line():
    with pytest.raises(ParameterError, match=r"AMB_DDS_INTERFACE='nosuch0' is not an interface of this host: "
                                             r"allowed an IPv4 address or one of .*lo"):
        dds_profile.configure({"AMB_DDS_INTERFACE": "nosuch0"})


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of every UDP socket process ``pid`` holds: its fds' socket inodes matched against
    /proc/net/udp and udp6 (addresses in the kernel's hex, little-endian for IPv4)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        m = re.fullmatch(r"socket:\[(\d+)\]", target)
        if m:
            inodes.add(m.group(1))
    out = []
    for table, v6 in (("/proc/net/udp", False), ("/proc/net/udp6", True)):
        with open(table) as f:
            next(f)
            for line in f:
                fields = line.split()
                if fields[9] in inodes:
                    address, port = fields[1].split(":")
                    raw = bytes.fromhex(address)
                    ip = ipaddress.IPv6Address(raw) if v6 else ipaddress.IPv4Address(raw[::-1])
                    out.append((str(ip), int(port, 16)))
    return out


@pytest.mark.ros
def test_plant_and_controller_hold_loopback_sockets_only(procs, client):
    """Both nodes in realtime, closed loop: once they run, every UDP socket either holds is bound to
    127.0.0.1 (the controller found the plant, so discovery worked on loopback alone)."""
    plant = procs.node("plant", {"mode": "realtime", "sim.duration": 30.0, "exit_at_end": True})
    controller = procs.node("controller", {"mode": "realtime"})
    statuses = client.plant_statuses()

    def ticking() -> bool:
        return any(dict((kv.key, kv.value) for kv in s.values).get("waiting_for_controller") == "False"
                   for s in statuses)
    deadline = time.time() + 60
    while time.time() < deadline and not ticking():
        client.executor.spin_once(timeout_sec=0.1)
    assert ticking(), "the plant never saw the controller: discovery on loopback failed"
    assert plant.poll() is None and controller.poll() is None
    for p in (plant, controller):
        sockets = udp_sockets(p.pid)
        assert sockets, "no UDP socket at all: the test reads the wrong tables"
        assert all(ip == "127.0.0.1" for ip, _ in sockets), sockets
