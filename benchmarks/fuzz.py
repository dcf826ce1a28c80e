"""Structure-aware fuzzing of a whole flight: the default mission in real time (--speedup), with a storm of
well-formed MAVLink 2 messages on one ground-station link and random, malformed and spoofed frames on the CAN
bus, while a second, clean ground-station link checks that the vehicle still answers.

MAVLink: every message of the dialect (common + ours), fields drawn from pools of awkward values (NaN, +-inf,
extremes of each integer type, empty, full-length and unterminated strings), addressed to the vehicle, to
another system and broadcast, with a valid CRC (packed by pymavlink). A message addressed to the vehicle (or
broadcast) of a type that changes state is made invalid before it is sent, so that any change it causes is a
defect: SET_MODE / DO_SET_MODE get a mode the vehicle does not have or a non-finite number, PARAM_SET a
non-finite value (or an unknown name), COMMAND_* non-finite parameters, MISSION_COUNT 65535, MISSION_CLEAR_ALL
an unknown mission type. Left out, because they are valid whatever their fields: NAV_RETURN_TO_LAUNCH (no
parameters), and ARM / DISARM with exactly 1 / 0. Interleaved are the protocol edge cases: PARAM_SET NaN / inf
for every parameter, unknown names, reads of absent indices, MISSION_COUNT 65535 then silence, items out of
order and duplicated, commands with NaN parameters, unknown modes. (An over-long string cannot be sent in a
valid packet: MAVLink fields have fixed lengths; the full-length one without a terminator is the edge.)

CAN: random ids and lengths (0-8 bytes), the fin ids with wrong lengths, FIN_CMD / FIN_STATUS / FIN_HEARTBEAT
with a corrupted checksum, and a second sender spoofing FIN_CMD (rudder 17.35 deg, 1777 rpm) either with a bad
checksum or with a valid checksum and the counter the autopilot has just used (stale). A random 8-byte payload
at a fin id always gets a wrong checksum: with a right one (1 in 256) and a fresh counter it would be a valid
command, which the protocol's checksum cannot tell from the autopilot's (it is no authentication).

    python -m benchmarks.fuzz --json out/fuzz.json [--messages 100000] [--can-frames 10000] [--speedup 2]
                              [--seed 1] [--kill-loop 200]

Figures: `mavlink_messages`, `can_frames`, `crashes`, `overruns`, `invalid_state_changes`, `docked`,
`accepted`, `rejected` (by reason), `ignored`, `probes` (valid requests on the clean link and how many were
answered), `fin_node` (its counters), `spoof_executed` (truth steps whose executed command is the spoof's),
and `kill_loop` (`kills`, `corrupt_or_mixed`) with --kill-loop N.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MAVLINK20", "1")

from benchmarks.common import ROOT, finish, stop

VEHICLE = 1
OTHER_SYSTEM = 42
SPOOF_RUDDER_DEG, SPOOF_RPM = 17.35, 1777.0
UNKNOWN_COMMAND = 31999  # not a MAV_CMD of the common set
# state-changing message types the vehicle serves: sanitised when addressed to it (module docstring)
_STATEFUL = {"SET_MODE", "PARAM_SET", "COMMAND_LONG", "COMMAND_INT", "MISSION_COUNT", "MISSION_CLEAR_ALL",
             "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_SET_CURRENT"}
_INT_RANGE = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
              "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint64_t": (0, 2**64 - 1),
              "int64_t": (-(2**63), 2**63 - 1)}
_NONFINITE = (math.nan, math.inf, -math.inf)


def dialect():
    from drivers.mavlink_dialect import load_dialect

    return load_dialect()


class MavFuzzer:
    """Seeded generator of packed MAVLink 2 frames (bytes); `counts` says what was generated, by kind."""

    def __init__(self, seed: int, param_names: list[str] | None = None) -> None:
        self.mod = dialect()
        self.rng = np.random.default_rng(seed)
        self.classes = [self.mod.mavlink_map[i] for i in sorted(self.mod.mavlink_map)]
        self.mav = self.mod.MAVLink(None, srcSystem=255, srcComponent=190)
        self.param_names = param_names or []
        self.counts: dict[str, int] = {"random": 0, "to_vehicle": 0, "to_other": 0, "broadcast": 0, "edge": 0}
        self._edge = self._edge_cases()
        self._modes = self._mode_numbers()
        self._n = 0  # messages generated so far (the edge-case cadence)

    @staticmethod
    def _mode_numbers() -> set[int]:
        from autopilot.gcs.modes import MODES_BY_NUMBER

        return set(MODES_BY_NUMBER)

    # -- values ------------------------------------------------------------------------------------------------
    def _float(self) -> float:
        r = self.rng
        k = int(r.integers(0, 8))
        if k < 3:
            return _NONFINITE[k]
        return float((0.0, -0.0, 3.4e38, -3.4e38, 1e-45)[k - 3]) if r.random() < 0.5 else float(r.normal(0, 1e3))

    def _int(self, ftype: str) -> int:
        lo, hi = _INT_RANGE[ftype]
        k = int(self.rng.integers(0, 5))
        if k == 0:
            return lo
        if k == 1:
            return hi
        if k == 2:
            return min(max(0, lo), hi)
        return int(self.rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if ftype == "uint64_t" else np.int64))

    def _text(self, n: int) -> bytes:
        k = int(self.rng.integers(0, 4))
        if k == 0:
            return b""
        if k == 1:
            return bytes(self.rng.integers(33, 127, n, dtype=np.uint8))  # full length, no terminator
        if k == 2:
            return bytes(self.rng.integers(1, 256, n, dtype=np.uint8))  # not text
        return bytes(self.rng.integers(97, 123, int(self.rng.integers(1, n + 1)), dtype=np.uint8))

    def _value(self, ftype: str, n: int) -> Any:
        if ftype == "char":
            return self._text(max(n, 1))
        one = (lambda: self._float()) if ftype in ("float", "double") else (lambda: self._int(ftype))
        return [one() for _ in range(n)] if n else one()

    # -- messages ----------------------------------------------------------------------------------------------
    def random_message(self) -> Any:
        cls = self.classes[int(self.rng.integers(0, len(self.classes)))]
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        values = {f: self._value(t, lengths.get(f, 0)) for f, t in zip(cls.fieldnames, cls.fieldtypes)}
        if "target_system" in values:
            kind = ("to_vehicle", "to_other", "broadcast")[int(self.rng.integers(0, 3))]
            values["target_system"] = {"to_vehicle": VEHICLE, "to_other": OTHER_SYSTEM, "broadcast": 0}[kind]
            if "target_component" in values:
                values["target_component"] = int(self.rng.choice([0, 1, 77]))
            self.counts[kind] += 1
            if kind != "to_other":
                self._sanitise(cls.msgname, values)
        self.counts["random"] += 1
        return cls(*[values[f] for f in cls.fieldnames])

    def _sanitise(self, name: str, v: dict) -> None:
        """Make a state-changing message addressed to the vehicle invalid (the module docstring)."""
        if name not in _STATEFUL:
            return
        r = self.rng
        if name == "SET_MODE" and v["custom_mode"] in self._modes:
            v["custom_mode"] = int(r.integers(1000, 2**32))
        elif name in ("COMMAND_LONG", "COMMAND_INT"):
            if v["command"] == 20:
                v["command"] = UNKNOWN_COMMAND
            for p in ("param1", "param2", "param3", "param4"):  # the commands we serve read param1..2
                v[p] = _NONFINITE[int(r.integers(0, 3))]
        elif name == "PARAM_SET":
            v["param_value"] = _NONFINITE[int(r.integers(0, 3))]
        elif name == "MISSION_COUNT":
            v["count"] = 65535
        elif name == "MISSION_CLEAR_ALL" and v.get("mission_type", 0) in (0, 1, 2, 255):
            v["mission_type"] = 77

    def _edge_cases(self) -> Iterator[list[Any]]:
        """The protocol's edge cases, cycled (each a list of messages sent together)."""
        m = self.mav
        nan = math.nan
        cases: list[list[Any]] = []
        for name in self.param_names:
            for val in _NONFINITE:
                cases.append([m.param_set_encode(VEHICLE, 1, name.encode(), val, 9)])
        cases += [
            [m.param_set_encode(VEHICLE, 1, b"NO_SUCH_PARAM", 1.0, 9)],
            [m.param_set_encode(VEHICLE, 1, b"", 1.0, 9)],
            [m.param_request_read_encode(VEHICLE, 1, b"", 32767)],
            [m.param_request_read_encode(VEHICLE, 1, b"NO_SUCH_PARAM", -1)],
            [m.mission_count_encode(VEHICLE, 1, 65535, 0)],  # then silence
            [m.mission_count_encode(VEHICLE, 1, 65535, 1)],
            [m.mission_item_int_encode(VEHICLE, 1, 2, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 5.0, 0),
             m.mission_item_int_encode(VEHICLE, 1, 2, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 5.0, 0),
             m.mission_item_int_encode(VEHICLE, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 5.0, 0)],
            [m.mission_request_int_encode(VEHICLE, 1, 65535, 0)],
            [m.mission_set_current_encode(VEHICLE, 1, 65535)],
            [m.mission_clear_all_encode(VEHICLE, 1, 77)],
            [m.set_mode_encode(VEHICLE, 1, 99)],
            [m.set_mode_encode(VEHICLE, 0, 3)],  # no custom-mode flag
            [m.set_mode_encode(VEHICLE, 1, 0xFFFFFFFF)],
            [m.command_long_encode(VEHICLE, 1, UNKNOWN_COMMAND, 0, 1, 2, 3, 4, 5, 6, 7)],
        ]
        for cmd in (176, 300, 224, 400, 511, 510, 512):
            cases.append([m.command_long_encode(VEHICLE, 1, cmd, 0, nan, nan, nan, nan, nan, nan, nan)])
            cases.append([m.command_int_encode(VEHICLE, 1, 0, cmd, 0, 0, nan, nan, nan, nan, 0, 0, nan)])
        cases.append([m.command_long_encode(VEHICLE, 1, 176, 0, 1, 1e30, 0, 0, 0, 0, 0)])
        cases.append([m.command_long_encode(VEHICLE, 1, 176, 0, 1, 2.5, 0, 0, 0, 0, 0)])
        cases.append([m.request_data_stream_encode(VEHICLE, 1, 0, 65535, 1)])  # clamped to 50 Hz
        cases.append([m.request_data_stream_encode(VEHICLE, 1, 0, 4, 1)])  # and back
        while True:
            yield from cases

    def frames(self, n: int, edge_every: int = 50) -> list[bytes]:
        """n packed frames: random messages, an edge case every edge_every."""
        out = []
        mav = self.mav
        for _ in range(n):
            self._n += 1
            if self._n % edge_every == 0:
                msgs = next(self._edge)
                self.counts["edge"] += len(msgs)
            else:
                msgs = [self.random_message()]
            for msg in msgs:
                mav.srcSystem = int(self.rng.integers(1, 256))
                mav.srcComponent = int(self.rng.integers(0, 256))
                out.append(bytes(msg.pack(mav)))
        return out


class CanFuzzer:
    """Seeded generator of CAN frames (python-can Messages), by kind in `counts`."""

    KINDS = ("random_id", "fin_id_length", "bad_checksum", "spoof_bad_checksum", "spoof_stale")

    def __init__(self, seed: int) -> None:
        from drivers.fin_codec import FinCodec

        self.codec = FinCodec()
        self.rng = np.random.default_rng(seed + 7919)
        self.counts = dict.fromkeys(self.KINDS, 0)
        self.last_counter: int | None = None  # the autopilot's last FIN_CMD counter heard on the bus

    def frame(self):
        import can

        from drivers.fin_codec import FIN_CMD_ID, FIN_HEARTBEAT_ID, FIN_STATUS_ID

        r = self.rng
        fin_ids = (FIN_CMD_ID, FIN_STATUS_ID, FIN_HEARTBEAT_ID)
        kind = self.KINDS[int(r.integers(0, len(self.KINDS)))]
        if kind == "spoof_stale" and self.last_counter is None:
            kind = "spoof_bad_checksum"
        if kind == "random_id":
            fid = int(r.integers(0, 0x800))
            while fid in fin_ids:
                fid = int(r.integers(0, 0x800))
            data = bytes(r.integers(0, 256, int(r.integers(0, 9)), dtype=np.uint8))
        elif kind == "fin_id_length":
            fid = int(r.choice(fin_ids))
            data = bytes(r.integers(0, 256, int(r.integers(0, 8)), dtype=np.uint8))  # 0..7 bytes
        elif kind == "bad_checksum":
            fid = int(r.choice(fin_ids))
            data = self._bad(bytes(r.integers(0, 256, 8, dtype=np.uint8)), fid)
        else:
            fid = FIN_CMD_ID
            counter = self.last_counter if kind == "spoof_stale" else int(r.integers(0, 16))
            good = self.codec.command_data(math.radians(SPOOF_RUDDER_DEG), 0.0, 0.0, 0.0, SPOOF_RPM, counter)
            data = good if kind == "spoof_stale" else self._bad(good, fid)
        self.counts[kind] += 1
        return can.Message(arbitration_id=fid, is_extended_id=False, data=data, check=False)

    def _bad(self, data: bytes, fid: int) -> bytes:
        """data with its checksum byte (the last) made wrong for this frame id."""
        from drivers.fin_codec import FrameError

        frame = {0x120: self.codec.cmd_frame, 0x121: self.codec.status_frame,
                 0x122: self.codec.heartbeat_frame}[fid]
        for flip in range(1, 256):
            cand = data[:7] + bytes([data[7] ^ flip])
            try:
                frame.unpack(cand)
            except FrameError as exc:
                if exc.kind == "checksum":  # (a range error would hide the checksum's: try another flip)
                    return cand
        return data[:7] + bytes([data[7] ^ 0xFF])


@dataclass
class Storm:
    """The fuzzing threads' results."""

    mavlink_sent: int = 0
    can_sent: int = 0
    probes: int = 0
    answered: int = 0
    errors: list[str] = field(default_factory=list)


def _mav_storm(port: int, fuzzer: MavFuzzer, rate_hz: float, limit: int, done: threading.Event, st: Storm) -> None:
    from drivers.mavlink_link import open_link

    link = open_link(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        while not done.is_set() and link.recv_msg() is None:  # the vehicle's first datagram gives its address
            time.sleep(0.01)
        t0 = time.monotonic()
        while not done.is_set() and st.mavlink_sent < limit:
            due = int((time.monotonic() - t0) * rate_hz) - st.mavlink_sent
            if due <= 0:
                time.sleep(0.002)
                while link.recv_msg() is not None:  # keep the socket's buffer from filling
                    pass
                continue
            for frame in fuzzer.frames(min(due, 200)):
                link.write(frame)
                st.mavlink_sent += 1
    except Exception as exc:  # noqa: BLE001 - reported in the result, never silent
        st.errors.append(f"mavlink storm: {exc!r}")
    finally:
        link.close()


def _can_storm(can_port: int, fuzzer: CanFuzzer, rate_hz: float, limit: int, done: threading.Event,
               st: Storm) -> None:
    import can

    from drivers.can_loopback import DEFAULT_GROUP
    from drivers.fin_codec import FIN_CMD_ID

    bus = can.Bus(interface="auv_loopback", channel=DEFAULT_GROUP, port=can_port, ignore_config=True)
    try:
        t0 = time.monotonic()
        while not done.is_set() and st.can_sent < limit:
            while (m := bus.recv(0.0)) is not None:  # follow the autopilot's counter
                if m.arbitration_id == FIN_CMD_ID and len(m.data) == 8:
                    fuzzer.last_counter = (m.data[6] >> 4) & 0x0F
            due = int((time.monotonic() - t0) * rate_hz) - st.can_sent
            if due <= 0:
                time.sleep(0.002)
                continue
            for _ in range(min(due, 50)):
                bus.send(fuzzer.frame())
                st.can_sent += 1
    except Exception as exc:  # noqa: BLE001
        st.errors.append(f"can storm: {exc!r}")
    finally:
        bus.shutdown()


class Operator:
    """The clean ground-station link: parameter and mission snapshots, GCS heartbeats, and a valid request
    every probe_s (PARAM_REQUEST_READ) that must be answered within 1 s."""

    def __init__(self, port: int) -> None:
        from drivers.mavlink_link import open_link

        self.link = open_link(f"udpin:127.0.0.1:{port}", source_system=250, source_component=190)

    def wait_vehicle(self, timeout_s: float = 30.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            m = self.link.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if m is not None and m.get_srcSystem() == VEHICLE:
                return True
        return False

    def params(self, timeout_s: float = 10.0) -> dict[str, float]:
        self.link.mav.param_request_list_send(VEHICLE, 1)
        got: dict[str, float] = {}
        total = None
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and (total is None or len(got) < total):
            m = self.link.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
            if m is not None:
                got[m.param_id] = m.param_value
                total = m.param_count
        return got

    def mission_count(self, timeout_s: float = 3.0) -> int | None:
        self.link.mav.mission_request_list_send(VEHICLE, 1, 0)
        m = self.link.recv_match(type="MISSION_COUNT", blocking=True, timeout=timeout_s)
        return None if m is None else int(m.count)

    def probe(self, name: str = "LOS_LOOKAHEAD") -> bool:
        while self.link.recv_msg() is not None:
            pass
        self.link.mav.heartbeat_send(6, 8, 0, 0, 0)
        self.link.mav.param_request_read_send(VEHICLE, 1, name.encode(), -1)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            m = self.link.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if m is not None and m.param_id == name:
                return True
        return False


def run(out: Path, *, messages: int, can_frames: int, speedup: float, seed: int, time_limit_s: float | None,
        probe_s: float = 2.0) -> dict:
    """One fuzzed flight; the figures of the module docstring (without kill_loop)."""
    from configs.parameters import build_specs
    from configs.schema import CONFIG_DIR, read_toml
    from drivers.can_loopback import free_port as free_can_port
    from drivers.mavlink_link import free_udp_port
    from harness.pair import autopilot_command, sitl_command

    out.mkdir(parents=True, exist_ok=True)
    names = [s.name for s in build_specs({s: read_toml(CONFIG_DIR / f"{s}.toml")
                                          for s in ("autopilot", "control", "los", "docking", "homing")})]
    sim_port, can_port, fuzz_port, op_port = free_udp_port(), free_can_port(), free_udp_port(), free_udp_port()
    flight_s = 300.0 if time_limit_s is None else time_limit_s
    sitl_args = ["--realtime", "--speedup", str(speedup), "--quiet", "--connect-timeout", "60"]
    if time_limit_s is not None:
        sitl_args += ["--time-limit", str(time_limit_s)]
    ap_cmd = autopilot_command(sim_port, can_port, out, "--realtime", "--arm", "--mode", "AUTO", "--quiet",
                               "--no-state", gcs=[f"udpout:127.0.0.1:{op_port}", f"udpout:127.0.0.1:{fuzz_port}"],
                               prefix=(sys.executable, "-m"))
    op = Operator(op_port)
    ap = subprocess.Popen(ap_cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    sitl = None
    st = Storm()
    done = threading.Event()
    threads: list[threading.Thread] = []
    try:
        if not op.wait_vehicle():
            raise RuntimeError("the autopilot sent no heartbeat")
        before, mission_before = op.params(), op.mission_count()
        sitl = subprocess.Popen(sitl_command(sim_port, can_port, out, *sitl_args), cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall_s = flight_s / speedup
        mf, cf = MavFuzzer(seed, names), CanFuzzer(seed)
        threads = [threading.Thread(target=_mav_storm, args=(fuzz_port, mf, 1.15 * messages / wall_s, messages,
                                                             done, st), daemon=True),
                   threading.Thread(target=_can_storm, args=(can_port, cf, 1.15 * can_frames / wall_s, can_frames,
                                                             done, st), daemon=True)]
        for th in threads:
            th.start()
        next_probe = time.monotonic() + probe_s
        while sitl.poll() is None:
            time.sleep(0.05)
            if time.monotonic() >= next_probe:
                st.probes += 1
                st.answered += op.probe()
                next_probe = time.monotonic() + probe_s
        done.set()
        for th in threads:
            th.join(timeout=10)
        time.sleep(0.5)
        after, mission_after = op.params(), op.mission_count()
    finally:
        done.set()
        if sitl is not None:
            stop(sitl)
        stop(ap)
        op.link.close()
    sitl_err = sitl.stderr.read() if sitl is not None and sitl.stderr else ""
    ap_err = ap.stderr.read() if ap.stderr else ""
    res = json.loads((out / "sitl_result.json").read_text()) if (out / "sitl_result.json").exists() else {}
    apj = json.loads((out / "autopilot.json").read_text()) if (out / "autopilot.json").exists() else {}
    return summarise(res, apj, mf, cf, st, before, after, mission_before, mission_after, out,
                     rc={"sitl": sitl.returncode if sitl else None, "autopilot": ap.returncode},
                     stderr={"sitl": sitl_err[-2000:], "autopilot": ap_err[-2000:]})


def spoof_steps(truth_path: Path) -> int:
    """Truth steps whose executed command is the CAN spoofer's (rudder 17.35 deg and 1777 rpm)."""
    with np.load(truth_path) as z:
        cols = list(z["truth_columns"])
        tr = z["truth"]
    rud = np.degrees(tr[:, cols.index("cmd_rudder_rad")])
    rpm = tr[:, cols.index("cmd_prop_rpm")]
    return int(np.sum((np.abs(rud - SPOOF_RUDDER_DEG) < 0.03) & (np.abs(rpm - SPOOF_RPM) < 0.5)))


def summarise(res: dict, apj: dict, mf: MavFuzzer, cf: CanFuzzer, st: Storm, before: dict, after: dict,
              mission_before: int | None, mission_after: int | None, out: Path, rc: dict, stderr: dict) -> dict:
    g = apj.get("gcs", {})
    ms = g.get("missions", {})
    mission_refusals = {k: v for k, v in ms.items() if k.startswith("MAV_MISSION_") and v}
    rejected = {"param": g.get("param_refused", 0), "command_denied": g.get("command_refused", 0),
                "command_unsupported": g.get("command_unsupported", 0), "bad_packets": g.get("bad_packets", 0),
                "mission": sum(mission_refusals.values()), "mission_by_result": mission_refusals}
    ignored = {"wrong_target": g.get("wrong_target", 0), "unknown_message": g.get("unknown_message", 0),
               "unhandled_type": g.get("unhandled", 0),
               "mission_not_for_us": ms.get("not_for_us", 0), "mission_ignored": ms.get("ignored_messages", 0)}
    handled = g.get("handled", 0)
    accepted = (handled - rejected["param"] - rejected["command_denied"] - rejected["command_unsupported"]
                - rejected["mission"])
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k)
                     and not (isinstance(before.get(k), float) and math.isnan(before[k])))
    modes = [m for _, m in apj.get("modes", [])]
    bad_modes = [m for m in modes if m not in ("AUTO", "HOMING", "DOCKING")]
    state_events = [e for _, e in apj.get("events", []) if e.startswith(("param ", "disarmed", "mission "))]
    invalid = len(changed) + len(bad_modes) + len(state_events) + int(mission_before != mission_after)
    crashes = (sum(1 for v in rc.values() if v not in (0, None)) + apj.get("tick_errors", 0)
               + g.get("handler_errors", 0) + ms.get("bad_messages", 0) + ms.get("callback_errors", 0)
               + len(st.errors))
    truth = out / "truth.npz"
    return {
        "mavlink_messages": st.mavlink_sent, "can_frames": st.can_sent, "crashes": crashes,
        "overruns": apj.get("overruns"), "late_max_ms": apj.get("late_max_ms"),
        "io_us": apj.get("timing", {}).get("io_us"), "invalid_state_changes": invalid,
        "docked": bool(res.get("docked")), "reason": res.get("reason"), "time_s": res.get("time_s"),
        "accepted": accepted, "rejected": rejected, "ignored": ignored,
        "generated": dict(mf.counts), "can_generated": dict(cf.counts),
        "probes": {"sent": st.probes, "answered": st.answered},
        "fin_node": res.get("fin_node"), "autopilot_bad_fin_frames": apj.get("bad_fin_frames"),
        "spoof_executed": spoof_steps(truth) if truth.exists() else None,
        "state": {"params_changed": changed, "modes": modes, "state_events": state_events,
                  "mission_count": [mission_before, mission_after], "params_read": [len(before), len(after)]},
        "handler_errors": g.get("handler_errors", 0), "tick_errors": apj.get("tick_errors", 0),
        "storm_errors": st.errors, "returncodes": rc,
        "stderr": {k: v for k, v in stderr.items() if v},
    }


def main(argv: list[str] | None = None) -> int:
    ap_ = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap_.add_argument("--json", type=Path)
    ap_.add_argument("--messages", type=int, default=100_000)
    ap_.add_argument("--can-frames", type=int, default=10_000)
    ap_.add_argument("--speedup", type=float, default=2.0)
    ap_.add_argument("--seed", type=int, default=1)
    ap_.add_argument("--time-limit", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap_.add_argument("--kill-loop", type=int, default=0, metavar="N", help="also run benchmarks.kill_loop with N kills")
    ap_.add_argument("--out", type=Path, default=None, help="keep the run folder here")
    args = ap_.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        out = args.out or Path(d) / "fuzz"
        r = run(out, messages=args.messages, can_frames=args.can_frames, speedup=args.speedup, seed=args.seed,
                time_limit_s=args.time_limit)
    if args.kill_loop:
        from benchmarks.kill_loop import kill_loop

        with tempfile.TemporaryDirectory() as d:
            kl = kill_loop(args.kill_loop, args.seed, Path(d))
        r["kill_loop"] = {"kills": kl["kills"], "corrupt_or_mixed": kl["corrupt_or_mixed"]}
    print(f"mavlink {r['mavlink_messages']}  can {r['can_frames']}  crashes {r['crashes']}  overruns {r['overruns']}"
          f"  invalid_state_changes {r['invalid_state_changes']}  docked {r['docked']} ({r['reason']})")
    print(f"accepted {r['accepted']}  rejected {r['rejected']}  ignored {r['ignored']}")
    print(f"probes answered {r['probes']['answered']}/{r['probes']['sent']}  fin node {r['fin_node']}"
          f"  spoof executed {r['spoof_executed']}  io_us {r['io_us']}")
    if "kill_loop" in r:
        print(f"kill loop: {r['kill_loop']}")
    clean = r["crashes"] == 0 and r["invalid_state_changes"] == 0 and r["docked"]
    return finish(args.json, r, status=0 if clean else 1)


if __name__ == "__main__":
    sys.exit(main())
