"""Open the CAN bus a profile (configs/can.py) describes, with an actionable error when it cannot be opened."""
from __future__ import annotations

import errno
from collections.abc import Mapping
from typing import Any

import can

VCAN_SETUP = "sudo modprobe vcan; sudo ip link add dev {ch} type vcan; sudo ip link set up {ch}"
CAN_SETUP = "sudo ip link set {ch} type can bitrate {bitrate}; sudo ip link set up {ch}"


class CanBusUnavailable(can.CanInitializationError):
    """The bus of a profile could not be opened (SocketCAN missing, no such device, port unusable, ...)."""

    def __init__(self, message: str, profile: str) -> None:
        super().__init__(message)
        self.profile = profile


def describe(profile: Mapping[str, Any]) -> str:
    name = getattr(profile, "name", None)
    where = f"{profile.get('interface')} channel {profile.get('channel')}"
    if "port" in profile:
        where += f" port {profile['port']}"
    return f"CAN profile '{name}' ({where})" if name else f"CAN bus ({where})"


def _hint(profile: Mapping[str, Any], exc: BaseException) -> str:
    interface, ch = profile.get("interface"), profile.get("channel")
    if interface == "socketcan":
        code = getattr(exc, "errno", None) or getattr(exc.__cause__, "errno", None)
        if code == errno.EAFNOSUPPORT:  # the kernel has no SocketCAN (PF_CAN)
            head = "SocketCAN is not available in this kernel (or container)"
        elif code == errno.ENODEV:
            head = f"there is no network interface {ch}"
        else:
            head = f"{ch} could not be opened"
        if str(ch).startswith("vcan"):
            fix = f"create it with: {VCAN_SETUP.format(ch=ch)}"
        else:
            fix = (f"bring the controller up with: {CAN_SETUP.format(ch=ch, bitrate=profile.get('bitrate', 500000))}; "
                   f"without hardware use the vcan profile ({VCAN_SETUP.format(ch='vcan0')})")
        return f"{head}: {fix}; or use the loopback profile (AUV_CAN_PROFILE=default), which needs no kernel support"
    if interface == "auv_loopback":
        return ("the loopback multicast bus could not be opened; check that the port is free and that the "
                "auv-autopilot package is installed (pip install -e .) so the 'auv_loopback' interface is registered")
    return "check the profile in configs/can.toml"


def open_bus(profile: Mapping[str, Any]) -> can.BusABC:
    """``can.Bus(**profile)``, always with ignore_config=True; failures raise CanBusUnavailable naming the
    profile and how to fix it (e.g. how to create vcan0)."""
    kwargs = dict(profile)
    kwargs["ignore_config"] = True
    try:
        return can.Bus(**kwargs)
    except (OSError, can.CanError) as exc:
        raise CanBusUnavailable(f"{describe(profile)} could not be opened: {exc}. {_hint(profile, exc)}",
                                getattr(profile, "name", "") or "") from exc
