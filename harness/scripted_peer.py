"""A minimal stand-in for the autopilot, for tests and benchmarks of the simulator: it says hello on the sim
link, and answers every HIL_SENSOR with one FIN_CMD on CAN (constant set-points). Not a controller.

Lean on purpose (the benchmark measures the simulator, and on a 2-core box this peer shares the machine with
it): it reads the sim link's datagrams straight from the socket and only looks for HIL_SENSOR packets in them
(MAVLink 2 header walk; the HIL_SENSOR packet's CRC is checked, nothing is decoded into message objects); the
16 possible FIN_CMD frames (constant set-points, rolling counter) are encoded once, and sent as data frames
(`data_frame_sender` on the loopback bus, byte-identical to bus.send of the can.Message)."""
from __future__ import annotations

import argparse
import math
import os
import select
import sys
import time
from collections.abc import Callable

import can

from configs.can import load_can_profile
from drivers.can_bus import open_bus
from drivers.fin_codec import (
    COUNTER_MODULO,
    FIN_CMD_ID,
    FinCodec,
    FinCommand,
    next_counter,
)
from drivers.mavlink_link import link_state, open_link
from drivers.mavlink_state import mcrf4xx as _mcrf4xx  # the CRC the receive fast path uses

CHECK_EVERY = 256  # empty polls between looks at the clock (heartbeat, idle)


def hil_sensor_counter(mod) -> Callable[[bytes], int]:
    """A function datagram -> number of valid HIL_SENSOR packets in it (MAVLink 2, signed or not). It stops at
    the first byte that does not start a MAVLink 2 packet, or at a truncated packet."""
    cls = mod.MAVLink_hil_sensor_message
    mid = cls.id
    lo, mi, hi = mid & 0xFF, (mid >> 8) & 0xFF, mid >> 16
    extra = bytes((cls.crc_extra,))
    crc = _mcrf4xx

    def count(data: bytes) -> int:
        n, o, k = len(data), 0, 0
        while o + 12 <= n and data[o] == 253:
            plen = data[o + 1]
            end = o + 12 + plen + (13 if data[o + 2] & 1 else 0)
            if end > n:
                break
            if data[o + 7] == lo and data[o + 8] == mi and data[o + 9] == hi:
                if crc is None or crc(data[o + 1:o + 10 + plen] + extra, 0xFFFF) == (
                        data[o + 10 + plen] | (data[o + 11 + plen] << 8)):
                    k += 1
            o = end
        return k

    return count


def serve(sim_port: int, can_port: int, rudder_deg: float = 0.0, stern_deg: float = 0.0, rpm: float = 1200.0,
          idle_s: float = 5.0, skip_every: int = 0, corrupt_every: int = 0) -> int:
    """Answer HIL_SENSOR with FIN_CMD until the simulator goes quiet for idle_s. skip_every / corrupt_every > 0
    leave out / corrupt (bad checksum) every n-th command. Returns the number of ticks served."""
    link = open_link(f"udpout:127.0.0.1:{sim_port}", source_system=1, source_component=1)
    bus = open_bus(load_can_profile("default", port=can_port))
    codec = FinCodec()
    frames = [codec.encode_command(FinCommand(math.radians(rudder_deg), math.radians(stern_deg), 0.0, 0.0, rpm, c))
              for c in range(COUNTER_MODULO)]
    datas = [bytes(f.data) for f in frames]
    spoiled = []
    for d in datas:
        b = bytearray(d)
        b[7] ^= 0xFF
        spoiled.append(bytes(b))
    make = getattr(bus, "data_frame_sender", None)
    if make is not None:
        send_data = make(FIN_CMD_ID, 8)
    else:  # another python-can interface: a can.Message per frame
        def send_data(data: bytes) -> None:
            bus.send(can.Message(arbitration_id=FIN_CMD_ID, is_extended_id=False, dlc=8, data=data, check=False))
    hil_sensors = hil_sensor_counter(link_state(link).dialect)
    sock = link.port  # non-blocking
    counter, ticks = 0, 0
    hb = link.mav.heartbeat_encode(12, 0, 0, 0, 0)
    monotonic = time.monotonic
    sched_yield = getattr(os, "sched_yield", lambda: None)
    last = monotonic()
    next_hb = 0.0
    polls = CHECK_EVERY - 1  # the first empty poll sends the hello
    try:
        while True:
            try:
                data = sock.recv(65536)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                polls += 1
                if polls < CHECK_EVERY:  # spin (the simulator waits for our answer), giving way to anything
                    sched_yield()  # that shares our core, as the simulator does: no spinning against it
                    continue
                polls = 0  # now and then: heartbeat, idle and stop checks
                now = monotonic()
                if now - last >= idle_s:
                    break
                if now >= next_hb:  # hello, and a 1 Hz heartbeat
                    link.mav.send(hb)
                    next_hb = now + 1.0
                if now - last > 0.05:
                    select.select([sock], [], [], 0.05)  # idle: stop spinning
                    polls = CHECK_EVERY - 1
                continue
            k = hil_sensors(data)
            if not k:
                continue
            for _ in range(k):
                ticks += 1
                if skip_every and ticks % skip_every == 0:
                    continue
                counter = next_counter(counter)
                send_data(spoiled[counter] if corrupt_every and ticks % corrupt_every == 0 else datas[counter])
            last = monotonic()
            polls = CHECK_EVERY - 1  # the heartbeat is checked on the next empty poll
    finally:
        bus.shutdown()
        link.close()
    return ticks


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sim-port", type=int, required=True)
    ap.add_argument("--can-port", type=int, required=True)
    ap.add_argument("--rudder-deg", type=float, default=0.0)
    ap.add_argument("--stern-deg", type=float, default=0.0)
    ap.add_argument("--rpm", type=float, default=1200.0)
    ap.add_argument("--idle", type=float, default=5.0)
    ap.add_argument("--skip-every", type=int, default=0)
    ap.add_argument("--corrupt-every", type=int, default=0)
    a = ap.parse_args(argv)
    n = serve(a.sim_port, a.can_port, a.rudder_deg, a.stern_deg, a.rpm, a.idle, a.skip_every, a.corrupt_every)
    print(f"ticks {n}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
