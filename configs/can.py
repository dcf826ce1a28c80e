"""Load and validate configs/can.toml: CAN transport profiles as keyword arguments for ``can.Bus(**profile)``.

configs does not import python-can; drivers.can_bus.open_bus(profile) opens the bus.
"""
from __future__ import annotations

import ipaddress
import os
import re
from pathlib import Path
from typing import Any

from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml

DEFAULT_CAN = CONFIG_DIR / "can.toml"
PROFILE_ENV = "AUV_CAN_PROFILE"
DEFAULT_PROFILE = "default"

INTERFACES = ("auv_loopback", "socketcan", "virtual")
_IFNAME = re.compile(r"^[A-Za-z0-9_.:-]{1,15}$")  # Linux IFNAMSIZ - 1


class CanProfile(dict[str, Any]):
    """A plain dict of can.Bus keyword arguments that also remembers where it came from
    (``name``, ``path``, ``description``), so error messages can name the profile."""

    name: str
    path: str
    description: str

    def __init__(self, kwargs: dict[str, Any], name: str, path: str, description: str = "") -> None:
        super().__init__(kwargs)
        self.name = name
        self.path = path
        self.description = description

    def __repr__(self) -> str:
        return f"CanProfile({self.name!r}, {dict.__repr__(self)})"


def _boolean(t: Table, name: str, default: bool) -> bool:
    v = t._get(name, default)
    if not isinstance(v, bool):
        raise ConfigError(t.path, t.key(name), f"expected true or false, got {v!r}")
    return v


def _profile(t: Table, name: str) -> CanProfile:
    description = t.string("description", default="")
    interface = t.string("interface", INTERFACES)
    kw: dict[str, Any] = {"interface": interface}
    channel = t.string("channel")
    if interface == "auv_loopback":
        try:
            group = ipaddress.ip_address(channel)
        except ValueError:
            group = None
        if group is None or group.version != 4 or not group.is_multicast:
            raise ConfigError(t.path, t.key("channel"), f"{channel!r} is not an IPv4 multicast group (224.0.0.0/4)")
        kw["channel"] = channel
        kw["port"] = t.integer("port", 1024, 65535)
    elif interface == "socketcan":
        if not _IFNAME.match(channel):
            raise ConfigError(t.path, t.key("channel"), f"{channel!r} is not a network interface name")
        kw["channel"] = channel
    else:
        kw["channel"] = channel
    kw["bitrate"] = t.integer("bitrate", 10_000, 1_000_000, default=500_000)
    kw["receive_own_messages"] = _boolean(t, "receive_own_messages", False)
    if interface != "virtual":
        kw["fd"] = _boolean(t, "fd", False)
    t.finish()
    kw["ignore_config"] = True
    return CanProfile(kw, name, str(t.path), description)


def load_can_profiles(path: Path | str = DEFAULT_CAN) -> dict[str, CanProfile]:
    """Every profile in the file, validated."""
    path = Path(path)
    root = Table(read_toml(path), path)
    profiles = root.table("profiles")
    out = {n: _profile(profiles.table(n), n) for n in profiles.names()}
    root.finish()
    if not out:
        raise ConfigError(path, "profiles", "no profile defined")
    return out


def load_can_profile(name: str | None = None, *, port: int | None = None,
                     path: Path | str = DEFAULT_CAN) -> CanProfile:
    """The keyword arguments for ``can.Bus(**profile)`` of one profile, always with ``ignore_config=True``.

    name None -> the AUV_CAN_PROFILE environment variable, else "default". ``port`` replaces the port of a
    profile that has one (the loopback bus: tests and the launcher give each run its own); profiles without a
    port (SocketCAN, virtual) ignore it, their bus is the device itself. An unknown name raises ConfigError
    naming the file and the key ``profiles.<name>``.
    """
    path = Path(path)
    source = "argument"
    if name is None:
        name = os.environ.get(PROFILE_ENV) or None
        source = f"environment variable {PROFILE_ENV}" if name else "default"
        name = name or DEFAULT_PROFILE
    profiles = load_can_profiles(path)
    if name not in profiles:
        raise ConfigError(path, f"profiles.{name}",
                          f"unknown CAN profile (from the {source}); known: {', '.join(sorted(profiles))}")
    profile = profiles[name]
    if port is not None and "port" in profile:
        if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
            raise ConfigError(path, f"profiles.{name}.port", f"port override {port!r} is not in 1..65535")
        profile["port"] = port
    return profile
