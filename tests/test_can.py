"""The CAN transports: the loopback-only multicast bus across two real processes, its socket options and
receive_own_messages semantics, malformed datagrams, the profiles and open_bus (vcan skipped without
SocketCAN). Every test uses its own free port, so parallel sessions never share a bus."""
from __future__ import annotations

import os
import random
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import msgpack
import pytest

from configs.can import DEFAULT_CAN, PROFILE_ENV, load_can_profile, load_can_profiles
from configs.schema import ConfigError
from drivers.can_bus import CanBusUnavailable, open_bus
from drivers.can_loopback import DEFAULT_GROUP, IP_MULTICAST_ALL, LoopbackMulticastBus, free_port
from drivers.fin_codec import FinCodec, FinCommand

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def bus(port):
    b = can.Bus(interface="auv_loopback", channel=DEFAULT_GROUP, port=port, ignore_config=True)
    yield b
    b.shutdown()


@pytest.fixture
def echo_node(port):
    """A second process on the same bus that echoes every frame; ended by its pid."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "drivers.can_loopback", "echo", "--port", str(port), "--idle", "10"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 10.0)
        line = proc.stdout.readline() if ready else ""
        assert line.startswith("ready 127.0.0.1:"), (line, proc.poll(), proc.stderr.read() if proc.poll() else "")
        yield proc
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, 15)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, 9)
                proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_interface_resolves_through_the_entry_point(bus):
    assert isinstance(bus, LoopbackMulticastBus)
    assert "auv_loopback" in can.VALID_INTERFACES  # what `python -m can.logger -i` offers as choices
    assert can.interfaces.BACKENDS["auv_loopback"] == ("drivers.can_loopback", "LoopbackMulticastBus")
    assert bus.protocol == can.CanProtocol.CAN_20 and bus.channel_info.startswith("auv_loopback 239.74.163.2:")


def test_frames_cross_two_processes_intact(bus, echo_node):
    rng = random.Random(3)
    frames = [can.Message(arbitration_id=rng.randrange(0x800), is_extended_id=False,
                          data=rng.randbytes(n)) for n in range(9)]
    frames += [can.Message(arbitration_id=rng.randrange(1 << 29), is_extended_id=True, data=rng.randbytes(8))
               for _ in range(10)]
    frames.append(can.Message(arbitration_id=0x7FF, is_extended_id=False, is_remote_frame=True, dlc=4))
    codec = FinCodec()
    frames.append(codec.encode_command(FinCommand(0.1, -0.2, 0.3, -0.05, 1400.0, 9)))
    for f in frames:
        bus.send(f)
        echo = bus.recv(timeout=2.0)
        assert echo is not None, f
        assert (echo.arbitration_id, echo.is_extended_id, echo.is_remote_frame, echo.dlc, bytes(echo.data)) == (
            f.arbitration_id, f.is_extended_id, f.is_remote_frame, f.dlc, bytes(f.data))
        assert echo.is_rx and echo.channel == DEFAULT_GROUP and abs(echo.timestamp - time.time()) < 5
    assert codec.decode_command(echo) == codec.decode_command(frames[-1])
    assert bus.recv(timeout=0.02) is None  # own frames were not delivered back (receive_own_messages=False)
    assert bus.rejected_datagrams == 0


def test_receive_own_messages_by_source_address(port):
    with LoopbackMulticastBus(port=port, receive_own_messages=True) as a, LoopbackMulticastBus(port=port) as b:
        assert a.own_address != b.own_address
        a.send(can.Message(arbitration_id=0x10, is_extended_id=False, data=b"a"))
        own = a.recv(timeout=1.0)
        assert own is not None and own.data == b"a" and not own.is_rx
        heard = b.recv(timeout=1.0)
        assert heard is not None and heard.data == b"a" and heard.is_rx
        b.send(can.Message(arbitration_id=0x11, is_extended_id=False, data=b"b"))
        got = a.recv(timeout=1.0)
        assert got is not None and got.data == b"b" and got.is_rx
        assert b.recv(timeout=0.05) is None  # b does not hear itself


def _igmp_devices(group: str) -> list[str]:
    """Interfaces on which /proc/net/igmp lists the group (printed as the little-endian hex of its bytes)."""
    want = "".join(f"{int(x):02X}" for x in reversed(group.split(".")))
    devices, current = [], None
    for line in Path("/proc/net/igmp").read_text().splitlines()[1:]:
        if not line.startswith("\t"):
            current = line.split()[1]
        elif line.split()[0] == want:
            devices.append(current)
    return devices


def test_sockets_stay_on_loopback(port):
    group = f"239.255.{random.randrange(1, 255)}.{random.randrange(1, 255)}"
    with LoopbackMulticastBus(channel=group, port=port) as b:
        rx, tx = b.rx_socket, b.tx_socket
        assert rx.getsockname() == (group, port)
        assert rx.getsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL) == 0
        assert tx.getsockname()[0] == "127.0.0.1" and tx.getsockname() == b.own_address
        assert tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
        assert socket.inet_ntoa(tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)) == "127.0.0.1"
        assert tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP) == 1
        if Path("/proc/net/igmp").exists():
            assert _igmp_devices(group) == ["lo"]
    if Path("/proc/net/igmp").exists():
        assert _igmp_devices(group) == []  # left the group on shutdown


@pytest.mark.parametrize("kw", [dict(channel="127.0.0.1"), dict(channel="192.0.2.1"), dict(channel="vcan0"),
                                dict(hop_limit=1), dict(port=70000)])
def test_unsafe_or_invalid_settings_are_refused(port, kw):
    kw.setdefault("port", port)
    with pytest.raises(can.CanInitializationError):
        LoopbackMulticastBus(**kw)


def test_receive_timeout_and_shutdown(bus):
    t0 = time.monotonic()
    assert bus.recv(timeout=0.05) is None
    assert 0.045 <= time.monotonic() - t0 < 0.5
    t0 = time.monotonic()
    assert bus.recv(timeout=0) is None and time.monotonic() - t0 < 0.01
    with pytest.raises(can.CanOperationError):
        bus.send(can.Message(arbitration_id=1, is_fd=True, data=bytes(12)))
    rx, tx = bus.rx_socket, bus.tx_socket
    bus.shutdown()
    bus.shutdown()  # idempotent
    assert rx.fileno() == -1 and tx.fileno() == -1


def test_malformed_datagrams_are_counted_and_skipped(bus, port):
    good = can.Message(arbitration_id=0x120, is_extended_id=False, data=b"\x01\x02\x03")
    from can.interfaces.udp_multicast.utils import pack_message

    fields = msgpack.unpackb(pack_message(good), raw=False)
    bad = [
        b"",
        b"\xc1 not msgpack",
        msgpack.packb([1, 2, 3]),
        msgpack.packb({**fields, "bogus": 1}, use_bin_type=True),
        msgpack.packb({**fields, "data": bytes(9)}, use_bin_type=True),  # 9 bytes in a classical frame
        msgpack.packb({**fields, "arbitration_id": 0x800}, use_bin_type=True),  # 12 bits in a standard id
        msgpack.packb({**fields, "data": 5}, use_bin_type=True),
        msgpack.packb({**fields, "is_fd": True, "data": bytes(12), "dlc": 12}, use_bin_type=True),  # FD on fd=False
        pack_message(good)[:-2],  # truncated
    ]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        s.bind(("127.0.0.1", 0))
        for d in bad:
            s.sendto(d, (DEFAULT_GROUP, port))
        s.sendto(pack_message(good), (DEFAULT_GROUP, port))
    finally:
        s.close()
    msg = bus.recv(timeout=1.0)
    assert msg is not None and msg.arbitration_id == 0x120 and msg.data == b"\x01\x02\x03"
    assert bus.rejected_datagrams == len(bad)
    assert bus.recv(timeout=0.02) is None


# -- profiles --------------------------------------------------------------------------------------------------
def test_profiles_load_with_ignore_config():
    profiles = load_can_profiles()
    assert set(profiles) >= {"default", "vcan", "hil", "virtual"}
    for name, p in profiles.items():
        assert p["ignore_config"] is True and p.name == name and p.path == str(DEFAULT_CAN)
        assert p["receive_own_messages"] is False
    assert profiles["default"]["interface"] == "auv_loopback" and profiles["default"]["channel"] == DEFAULT_GROUP
    assert isinstance(profiles["default"]["port"], int)
    assert (profiles["vcan"]["interface"], profiles["vcan"]["channel"]) == ("socketcan", "vcan0")
    assert (profiles["hil"]["interface"], profiles["hil"]["channel"]) == ("socketcan", "can0")
    assert profiles["virtual"]["interface"] == "virtual"


def test_port_override_applies_to_the_loopback_profile_only(monkeypatch, port):
    monkeypatch.delenv(PROFILE_ENV, raising=False)
    p = load_can_profile(port=port)
    assert p.name == "default" and p["port"] == port
    assert "port" not in load_can_profile("vcan", port=port)
    with pytest.raises(ConfigError):
        load_can_profile("default", port=0)


def test_unknown_profile_names_the_key_and_the_file(monkeypatch):
    with pytest.raises(ConfigError) as err:
        load_can_profile("cann0")
    assert err.value.key == "profiles.cann0" and err.value.path == str(DEFAULT_CAN)
    assert str(DEFAULT_CAN) in str(err.value) and "default" in str(err.value)
    monkeypatch.setenv(PROFILE_ENV, "nope")
    with pytest.raises(ConfigError) as err:
        load_can_profile()
    assert err.value.key == "profiles.nope" and PROFILE_ENV in str(err.value)


def test_environment_variable_selects_the_profile(monkeypatch):
    monkeypatch.setenv(PROFILE_ENV, "virtual")
    assert load_can_profile().name == "virtual"
    assert load_can_profile("vcan").name == "vcan"  # an explicit name wins
    monkeypatch.setenv(PROFILE_ENV, "")
    assert load_can_profile().name == "default"


@pytest.mark.parametrize("old, new, key", [
    ('channel = "239.74.163.2"', 'channel = "10.0.0.1"', "profiles.default.channel"),
    ("receive_own_messages = false\nfd = false\n\n[profiles.vcan]",
     'receive_own_messages = "no"\nfd = false\n\n[profiles.vcan]', "profiles.default.receive_own_messages"),
    ('interface = "virtual"', 'interface = "virtaul"', "profiles.virtual.interface"),
    ('channel = "vcan0"', 'channel = "vcan0"\nchanel = "x"', "profiles.vcan.chanel"),
])
def test_bad_profile_entries_name_key_and_file(tmp_path, old, new, key):
    text = DEFAULT_CAN.read_text()
    assert old in text
    path = tmp_path / "can.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as err:
        load_can_profile("default", path=path)
    assert err.value.key == key and str(path) in str(err.value)


def test_open_bus_loopback_and_virtual(port):
    with open_bus(load_can_profile("default", port=port)) as a, open_bus(load_can_profile("default", port=port)) as b:
        a.send(can.Message(arbitration_id=0x121, is_extended_id=False, data=b"x"))
        assert b.recv(timeout=1.0).data == b"x"
    with open_bus(load_can_profile("virtual")) as a, open_bus(load_can_profile("virtual")) as b:
        a.send(can.Message(arbitration_id=0x121, is_extended_id=False, data=b"y"))
        assert b.recv(timeout=1.0).data == b"y" and a.recv(timeout=0) is None


def test_open_bus_error_names_the_profile(port):
    with open_bus(load_can_profile("default", port=port)):
        pass
    bad = load_can_profile("default", port=port)
    bad["channel"] = "239.74.163.300"
    with pytest.raises(CanBusUnavailable) as err:
        open_bus(bad)
    assert "'default'" in str(err.value) and err.value.profile == "default"


def test_vcan_when_socketcan_is_available():
    profile = load_can_profile("vcan")
    try:
        a = open_bus(profile)
    except CanBusUnavailable as exc:
        msg = str(exc)
        assert "'vcan'" in msg and "ip link add dev vcan0 type vcan" in msg and "ip link set up vcan0" in msg
        pytest.skip(f"SocketCAN vcan0 not available: {msg.split('. ')[0]}")
    with a, open_bus(profile) as b:
        a.send(can.Message(arbitration_id=0x120, is_extended_id=False, data=b"\x00" * 8))
        got = b.recv(timeout=1.0)
        assert got is not None and got.arbitration_id == 0x120
