"""CAN figures, measured side by side in one run:

- fin codec: encode + decode of one FIN_CMD through the generated fast path (FinCodec: dataclass -> can.Message
  -> dataclass, checksum and range checks included) vs the same job done with cantools' encode/decode, and
  the bare frame packing of both (fast pack+unpack vs cantools Message.encode+decode);
- loopback bus: round trip between this process and an echo process on the auv_loopback bus (send a frame,
  wait for its echo), median and tail over a bounded number of frames, on a free port, loopback only.

    python -m benchmarks.can [--json out/can.json] [--frames 2000]
"""
from __future__ import annotations

import argparse
import math
import select
import statistics
import subprocess
import sys
import time
from pathlib import Path

import can

from benchmarks.common import finish, stop
from drivers.can_loopback import DEFAULT_GROUP, LoopbackMulticastBus, free_port
from drivers.fin_codec import FIN_CMD_ID, FinCodec, FinCommand, FrameError, frame_checksum

ROOT = Path(__file__).resolve().parents[1]


def _best_us(fn, n: int, repeats: int = 5) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def measure_codec(n: int = 20000) -> dict:
    codec = FinCodec()
    cmd = FinCommand(0.1, -0.2, 0.05, 0.3, 1200.0, 5)
    enc, dec = codec.encode_command, codec.decode_command
    msg_def = codec.db.get_message_by_frame_id(FIN_CMD_ID)
    d2r, r2d = math.pi / 180.0, 180.0 / math.pi

    def cantools_round_trip():
        sig = {"rudder_deg": cmd.rudder_rad * r2d, "stern_deg": cmd.stern_rad * r2d,
               "bow_port_deg": cmd.bow_port_rad * r2d, "bow_stbd_deg": cmd.bow_stbd_rad * r2d,
               "prop_rpm": cmd.prop_rpm, "counter": cmd.counter, "checksum": 0}
        body = bytearray(msg_def.encode(sig))
        body[7] = frame_checksum(FIN_CMD_ID, body)
        m = can.Message(arbitration_id=FIN_CMD_ID, is_extended_id=False, dlc=8, data=body, check=False)
        if m.data[7] != frame_checksum(FIN_CMD_ID, m.data):
            raise FrameError("checksum")
        v = msg_def.decode(m.data)
        return FinCommand(v["rudder_deg"] * d2r, v["stern_deg"] * d2r, v["bow_port_deg"] * d2r,
                          v["bow_stbd_deg"] * d2r, float(v["prop_rpm"]), v["counter"])

    assert cantools_round_trip() == dec(enc(cmd))
    pack, unpack = codec.cmd_frame.pack, codec.cmd_frame.unpack
    deg = (5.7, -11.4, 2.8, 17.2, 1200.0, 5)
    raw = pack(*deg)
    sig = dict(zip(codec.cmd_frame.order, unpack(raw)), checksum=raw[7])
    frame = enc(cmd)
    fast = _best_us(lambda: dec(enc(cmd)), n)
    slow = _best_us(cantools_round_trip, max(n // 10, 100))
    fast_bare = _best_us(lambda: unpack(pack(*deg)), n)
    slow_bare = _best_us(lambda: msg_def.decode(msg_def.encode(sig)), max(n // 10, 100))
    return {
        "codec_us_fast": fast,
        "codec_us_cantools": slow,
        "codec_cantools_over_fast": slow / fast,
        "pack_unpack_us_fast": fast_bare,
        "encode_decode_us_cantools": slow_bare,
        "pack_cantools_over_fast": slow_bare / fast_bare,
        "encode_us_fast": _best_us(lambda: enc(cmd), n),
        "decode_us_fast": _best_us(lambda: dec(frame), n),
    }


def measure_loopback(frames: int = 2000, timeout_s: float = 0.5) -> dict:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "drivers.can_loopback", "echo", "--port", str(port),
                             "--idle", "5"], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None  # stdout=PIPE
    rtt: list[float] = []
    lost = 0
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 10.0)
        if not ready or not proc.stdout.readline().startswith("ready"):
            raise RuntimeError("the echo process did not start")
        codec = FinCodec()
        with LoopbackMulticastBus(channel=DEFAULT_GROUP, port=port) as bus:
            for k in range(frames + 50):  # the first 50 warm up
                msg = codec.encode_command(FinCommand(0.01 * (k % 20), 0.0, 0.0, 0.0, 1000.0, k % 16))
                t0 = time.perf_counter()
                bus.send(msg)
                echo = bus.recv(timeout=timeout_s)
                dt = time.perf_counter() - t0
                if echo is None or bytes(echo.data) != bytes(msg.data):
                    lost += 1
                    while bus.recv(timeout=0.01) is not None:  # resynchronise
                        pass
                elif k >= 50:
                    rtt.append(dt * 1e6)
            rejected = bus.rejected_datagrams
    finally:
        stop(proc)
        proc.stdout.close()
    rtt.sort()
    q = lambda p: rtt[min(len(rtt) - 1, int(p * len(rtt)))] if rtt else None  # noqa: E731
    return {
        "loopback_frames": frames,
        "loopback_rtt_us_median": statistics.median(rtt) if rtt else None,
        "loopback_rtt_us_p90": q(0.90),
        "loopback_rtt_us_p99": q(0.99),
        "loopback_rtt_us_max": rtt[-1] if rtt else None,
        "loopback_lost": lost,
        "loopback_rejected_datagrams": rejected,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--frames", type=int, default=2000, help="round trips on the loopback bus (bounded)")
    args = ap.parse_args(argv)
    frames = max(10, min(args.frames, 100_000))
    r = {"python": sys.version.split()[0], "python_can": can.__version__}
    r.update(measure_codec())
    r.update(measure_loopback(frames))
    print(f"FIN_CMD encode+decode   fast {r['codec_us_fast']:6.2f} us   cantools {r['codec_us_cantools']:6.1f} us"
          f"   cantools/fast {r['codec_cantools_over_fast']:5.1f}x   (dataclass -> can.Message -> dataclass)")
    print(f"frame pack+unpack only  fast {r['pack_unpack_us_fast']:6.2f} us   "
          f"cantools {r['encode_decode_us_cantools']:6.1f} us"
          f"   cantools/fast {r['pack_cantools_over_fast']:5.1f}x")
    print(f"encode {r['encode_us_fast']:.2f} us, decode {r['decode_us_fast']:.2f} us (fast path)")
    if r["loopback_rtt_us_median"] is not None:
        print(f"auv_loopback round trip (2 processes, {frames} frames): median "
              f"{r['loopback_rtt_us_median']:.0f} us   p90 {r['loopback_rtt_us_p90']:.0f}   p99 "
              f"{r['loopback_rtt_us_p99']:.0f}   max {r['loopback_rtt_us_max']:.0f} us   lost {r['loopback_lost']}")
    return finish(args.json, r)


if __name__ == "__main__":
    sys.exit(main())
