"""A minimal stand-in for the autopilot, for tests and benchmarks of the simulator: it says hello on the sim
link, and answers every HIL_SENSOR with one FIN_CMD on CAN (constant set-points). Not a controller."""
from __future__ import annotations

import argparse
import math
import select
import sys
import time

from configs.can import load_can_profile
from drivers.can_bus import open_bus
from drivers.fin_codec import FinCodec, FinCommand, next_counter
from drivers.mavlink_link import drain, open_link


def serve(sim_port: int, can_port: int, rudder_deg: float = 0.0, stern_deg: float = 0.0, rpm: float = 1200.0,
          idle_s: float = 5.0, skip_every: int = 0, corrupt_every: int = 0) -> int:
    """Answer HIL_SENSOR with FIN_CMD until the simulator goes quiet for idle_s. skip_every / corrupt_every > 0
    leave out / corrupt (bad checksum) every n-th command. Returns the number of ticks served."""
    link = open_link(f"udpout:127.0.0.1:{sim_port}", source_system=1, source_component=1)
    bus = open_bus(load_can_profile("default", port=can_port))
    codec = FinCodec()
    counter, ticks = 0, 0
    hb = link.mav.heartbeat_encode(12, 0, 0, 0, 0)
    last = time.monotonic()
    next_hb = 0.0
    try:
        while time.monotonic() - last < idle_s:
            now = time.monotonic()
            if now >= next_hb:  # hello, and a 1 Hz heartbeat
                link.mav.send(hb)
                next_hb = now + 1.0
            msgs = drain(link, post=False)  # poll without sleeping: the simulator waits for our answer
            if not msgs:
                if time.monotonic() - last > 0.05:
                    select.select([link.port], [], [], 0.05)  # idle: stop spinning
                continue
            for m in msgs:
                if m.get_type() != "HIL_SENSOR":
                    continue
                last = time.monotonic()
                ticks += 1
                if skip_every and ticks % skip_every == 0:
                    continue
                counter = next_counter(counter)
                frame = codec.encode_command(FinCommand(math.radians(rudder_deg), math.radians(stern_deg), 0.0, 0.0,
                                                        rpm, counter))
                if corrupt_every and ticks % corrupt_every == 0:
                    data = bytearray(frame.data)
                    data[7] ^= 0xFF
                    frame.data = data
                bus.send(frame)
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
