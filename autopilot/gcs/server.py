"""The vehicle's ground-station services on one or more MAVLink links: heartbeat, parameters, missions,
commands, telemetry streams, STATUSTEXT, the GCS-loss failsafe and MAVLink 2 signing. Called from the
daemon's loop: `poll()` before a tick handles everything that arrived, `publish()` after it sends what is due.
Nothing here blocks: a slow or absent ground station costs one non-blocking receive per link and tick."""
from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.core import Autopilot, Mode
from autopilot.gcs import standard_modes
from autopilot.gcs.fence import FENCE, fence_from_items
from autopilot.gcs.ftp import FtpServer
from autopilot.gcs.guided import (
    REPOSITION_CHANGE_MODE,
    TargetError,
    position_target,
    reposition_target,
)
from autopilot.gcs.identity import Identity
from autopilot.gcs.logs import LogFolder
from autopilot.gcs.mission_items import MissionLimits
from autopilot.gcs.modes import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MODES_BY_NUMBER,
    custom_mode,
)
from autopilot.gcs.params import ParamStore
from autopilot.gcs.telemetry import (
    MSG_IDS,
    MSG_NAMES,
    NOT_STREAMABLE,
    Builders,
    LinkStreams,
    Origin,
)
from autopilot.pilot import PilotInput
from configs.param_metadata import GENERAL_FILE, mavlink_crc32, metadata_uri
from drivers.gcs_link import GcsLink
from drivers.mavlink_signing import REASONS

MAV_TYPE_GCS = 6
# the links are served at most this often (wall s): a ground station needs no more, and a lockstep run ticking
# every 0.4 ms of wall time must not pay a receive per link and tick
SERVICE_PERIOD_S = 0.005
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
SEV_CRITICAL, SEV_ERROR, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 3, 4, 5, 6
FTP_NAK, FTP_ERR_UNKNOWN_COMMAND = 129, 7
ALL_LISTS = 255  # MAV_MISSION_TYPE_ALL
LOG_PACKETS_PER_SERVICE = 16  # LOG_DATA per service period (5 ms): 288 kB/s, a few hundred us of the loop
# MISSION_INT, COMMAND_INT, SET_POSITION_TARGET_GLOBAL_INT, SET_POSITION_TARGET_LOCAL_NED, MAVLINK2 (all
# parameters are REAL32: no encoding bit)
CAPABILITIES = 4 | 8 | 256 | 128 | 8192

# the messages a ground station may send unsigned when the vehicle has a signing key: the read-only ones, so that
# a station without the key can still watch. Everything else (modes, parameters, missions, commands, stream
# rates, FTP, signing setup, and any message added later) changes state and must be signed.
READ_ONLY = frozenset({
    0,  # HEARTBEAT
    2,  # SYSTEM_TIME
    20, 21,  # PARAM_REQUEST_READ, PARAM_REQUEST_LIST
    40, 43, 51,  # MISSION_REQUEST, MISSION_REQUEST_LIST, MISSION_REQUEST_INT
    109,  # RADIO_STATUS
    111,  # TIMESYNC
    117, 119, 122,  # LOG_REQUEST_LIST, LOG_REQUEST_DATA, LOG_REQUEST_END (reading the logs; LOG_ERASE is signed)
    110,  # FILE_TRANSFER_PROTOCOL: the server is read-only (autopilot.gcs.ftp refuses every write)
})


@dataclass
class Peer:
    link: GcsLink
    streams: LinkStreams
    last_gcs_heartbeat: float | None = None  # monotonic s


def _whole(x: float, limit: int = 2**31) -> int | None:
    """x as an int if it is a finite whole number within +-limit, else None."""
    if not math.isfinite(x) or x != int(x) or abs(x) > limit:
        return None
    return int(x)


@dataclass
class Counters:
    handled: int = 0  # messages given to a handler (for this vehicle, of a type it serves)
    unhandled: int = 0  # well-formed messages of a type the vehicle does not serve: ignored
    wrong_target: int = 0
    unknown_message: int = 0
    param_refused: int = 0
    command_refused: int = 0
    command_unsupported: int = 0
    guided_refused: int = 0  # position targets refused (not in GUIDED, a bad frame, out of range)
    pilot_inputs: int = 0  # MANUAL_CONTROL messages taken
    pilot_timeouts: int = 0
    handler_errors: int = 0
    gcs_failsafes: int = 0


class GcsServer:
    def __init__(self, ap: Autopilot, links: list[GcsLink], params: ParamStore, *, system_id: int,
                 origin: Origin, stream_hz: dict[str, float],
                 apply_param: Callable[[str], list[str]], missions: Any = None, fence: Any = None,
                 log_dir: Path | None = None, fin_max_rad: float,
                 rpm_max: float, rate_hz: float, log: Callable[[str], None] = print,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.ap = ap
        self.peers = [Peer(link, LinkStreams(dict(stream_hz))) for link in links]
        self.params = params
        self.missions = missions
        self.sysid = system_id
        self.origin = origin
        self.default_hz = dict(stream_hz)
        self.apply_param = apply_param
        self.build = Builders(ap, origin, fin_max_rad, rpm_max)
        self.log = log
        self.tlog: Any = None  # the links' tlog writer (drivers.tlog), closed by the daemon at exit
        self.clock = clock
        self.period_s = 1.0 / rate_hz
        self.counters = Counters()
        self.events: list[str] = []  # what the ground station changed (the daemon logs them)
        self._next_hb = 0.0
        self._last_mode = ap.mode
        self._mission_peer: Peer | None = None
        self._next_poll = 0.0
        self._next_service = 0.0
        self._text_id = 0
        self.load_permille = 0
        self.identity = Identity.of(system_id, clock())
        self._intended_mode = ap.mode  # the mode the operator last asked for (CURRENT_MODE)
        self._pilot_at: float | None = None  # wall time of the latest MANUAL_CONTROL
        self._handlers: dict[str, Callable[[Peer, Any], None]] = {
            "HEARTBEAT": self._on_heartbeat, "PARAM_REQUEST_LIST": self._on_param_list,
            "PARAM_REQUEST_READ": self._on_param_read, "PARAM_SET": self._on_param_set,
            "COMMAND_LONG": self._on_command, "COMMAND_INT": self._on_command, "SET_MODE": self._on_set_mode,
            "REQUEST_DATA_STREAM": self._on_request_data_stream, "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "MANUAL_CONTROL": self._on_manual_control, "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_position_target, "TIMESYNC": self._on_timesync,
            "LOG_REQUEST_LIST": self._on_log, "LOG_REQUEST_DATA": self._on_log, "LOG_ERASE": self._on_log,
            "LOG_REQUEST_END": self._on_log,
        }
        self.fence = fence  # the fence's MissionServer (mission_type FENCE), or None
        # the log folder, over MAVLink FTP (read-only) and the log protocol; None: FTP NAKed, no logs
        self.ftp = FtpServer(log_dir) if log_dir is not None else None
        self.logs = LogFolder(log_dir) if log_dir is not None else None
        self._log_peer: Peer | None = None
        if missions is not None:
            missions.on_changed = self.on_mission_changed
            self.on_mission_changed("mission")
        if fence is not None:
            fence.on_changed = self.on_fence_changed
            if fence.generation > 0:  # a fence uploaded before this start, from the store: it replaces the chart
                self.on_fence_changed("fence")
        for m in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
                  "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK"):
            self._handlers[m] = self._on_mission

    def on_mission_changed(self, _what: str) -> None:
        """A new mission, a cleared one or a new current item: AUTO flies from the current item on."""
        self.ap.sequencer.load(self.missions.plan(from_current=True))

    def on_fence_changed(self, _what: str) -> None:
        """A new fence: its zones become the vehicle's chart and fence (autopilot.gcs.fence)."""
        zones = fence_from_items(self.fence.items, self.fence.limits)
        self._event(self.ap.set_fence(zones), SEV_INFO)

    def broadcast(self, msg: Any) -> None:
        for peer in self.peers:
            peer.link.send(msg)

    @staticmethod
    def may_be_unsigned(msg_id: int) -> bool:
        return msg_id in READ_ONLY

    # -- receive ----------------------------------------------------------------------------------------------
    def poll(self, t_sim: float | None) -> None:
        """Handle every message pending on every link (never blocks), run the mission protocol's timers and the
        GCS-loss failsafe."""
        now = self.clock()
        if now < self._next_poll:
            return
        self._next_poll = now + SERVICE_PERIOD_S
        for peer in self.peers:
            for msg in peer.link.receive():
                self._dispatch(peer, msg)
        if self._mission_peer is not None:
            send = self._mission_peer.link.send  # a transfer belongs to the link it started on
            for server in (self.missions, self.fence):
                if server is not None:
                    self._guard(functools.partial(server.poll, now, send))
        self._gcs_failsafe(now)
        self._pilot_timeout(now)

    def _dispatch(self, peer: Peer, msg: Any) -> None:
        kind = msg.get_type()
        handler = self._handlers.get(kind)
        if handler is None:
            if kind.startswith("UNKNOWN_"):
                self.counters.unknown_message += 1
            else:
                self.counters.unhandled += 1
            return
        ts = getattr(msg, "target_system", getattr(msg, "target", None))  # MANUAL_CONTROL names it "target"
        tc = getattr(msg, "target_component", None)
        if (ts is not None and ts not in (0, self.sysid)) or (tc is not None and tc not in (0, 1)):
            self.counters.wrong_target += 1
            return
        self.counters.handled += 1
        self._guard(lambda: handler(peer, msg))

    def _guard(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - a bad message must never stop the vehicle
            self.counters.handler_errors += 1
            self.log(f"gcs: handler error: {exc!r}")

    # -- heartbeat, failsafe ------------------------------------------------------------------------------
    def _on_heartbeat(self, peer: Peer, msg: Any) -> None:
        if msg.type == MAV_TYPE_GCS:
            peer.last_gcs_heartbeat = self.clock()
            if "gcs" in self.ap.failsafes.active:
                del self.ap.failsafes.active["gcs"]
                self.text(SEV_NOTICE, "GCS link regained")

    def _gcs_failsafe(self, now: float) -> None:
        """Ground station lost: no GCS heartbeat on any link for gcs_timeout_s of wall time (the ground station
        lives on the wall clock, so a faster-than-real-time simulation does not trip it). Only once a GCS has
        been heard; cleared when one is heard again."""
        seen = [p.last_gcs_heartbeat for p in self.peers if p.last_gcs_heartbeat is not None]
        if not seen or "gcs" in self.ap.failsafes.active:
            return
        silent = now - max(seen)
        f = self.ap.cfg.failsafe  # read each time: FS_GCS_TIMEOUT / FS_GCS_ACTION may change in flight
        if silent > f.gcs_timeout_s:
            reason = f"ground station lost: no heartbeat for {silent:.1f} s"
            self.ap.failsafes.active["gcs"] = reason
            self.counters.gcs_failsafes += 1
            for e in self.ap.failsafe_action("gcs", f.action_gcs, reason):
                self._event(e, SEV_CRITICAL)

    # -- parameters -------------------------------------------------------------------------------------------
    def _param_value(self, peer: Peer | None, name: str) -> None:
        spec = self.params.by_name[name]
        args = (name.encode(), self.params.value(name), self.params.mav_type(spec), len(self.params.specs),
                self.params.index[name])
        for p in ([peer] if peer is not None else self.peers):
            p.link.send(p.link.mav.param_value_encode(*args))

    def _on_param_list(self, peer: Peer, msg: Any) -> None:
        for s in self.params.specs:
            self._param_value(peer, s.name)

    def _on_param_read(self, peer: Peer, msg: Any) -> None:
        name = _text(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index < len(self.params.specs):
                self._param_value(peer, self.params.specs[msg.param_index].name)
            return
        if name in self.params.by_name:
            self._param_value(peer, name)

    def _on_param_set(self, peer: Peer, msg: Any) -> None:
        name = _text(msg.param_id)
        r = self.params.set(name, float(msg.param_value), int(msg.param_type))
        if not r.ok:
            self.counters.param_refused += 1
            self.text(SEV_WARNING, f"param refused: {r.message}")
            if name in self.params.by_name:
                self._param_value(peer, name)  # the unchanged value is the refusal's echo
            return
        for e in self.apply_param(r.source or ""):
            self._event(e)
        if r.source == "autopilot":
            self._refresh_streams(self.ap.cfg.gcs.stream_hz)
        self._event(f"param {r.message}", SEV_INFO)
        self._param_value(None, name)

    # -- commands ---------------------------------------------------------------------------------------------
    def _ack(self, peer: Peer, msg: Any, command: int, result: int) -> None:
        if result in (DENIED, FAILED, TEMPORARILY_REJECTED):
            self.counters.command_refused += 1
        elif result == UNSUPPORTED:
            self.counters.command_unsupported += 1
        peer.link.send(peer.link.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                        msg.get_srcComponent()))

    def _set_mode_number(self, number: int) -> int:
        mode = MODES_BY_NUMBER.get(int(number))
        if mode is None:
            self.text(SEV_WARNING, f"mode {number} is not a mode of this vehicle")
            return DENIED
        self._intended_mode = mode
        if mode is not self.ap.mode:
            self._event(self.ap.set_mode(mode))
        return ACCEPTED

    def _on_set_mode(self, peer: Peer, msg: Any) -> None:
        if not msg.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._ack(peer, msg, 11, DENIED)
            return
        self._ack(peer, msg, 11, self._set_mode_number(msg.custom_mode))

    def _on_command(self, peer: Peer, msg: Any) -> None:
        cmd = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if cmd == 400:  # COMPONENT_ARM_DISARM
            if p[0] not in (0.0, 1.0):
                self._ack(peer, msg, cmd, DENIED)
                return
            armed = p[0] == 1.0
            if armed != self.ap.armed:
                self._event(self.ap.arm(armed))
            self._ack(peer, msg, cmd, ACCEPTED)
        elif cmd == 20:  # NAV_RETURN_TO_LAUNCH: home is the dock, so return = homing (then docking)
            self._ack(peer, msg, cmd, self._set_mode_number(custom_mode(Mode.HOMING)))
        elif cmd in (176, 300, 224, 511, 510, 512, 520, 410, 262):
            self._command_with_numbers(peer, msg, cmd, p)
        elif cmd == 192:  # DO_REPOSITION
            self._ack(peer, msg, cmd, self._reposition(msg, p))
        else:
            self._ack(peer, msg, cmd, UNSUPPORTED)

    def _command_with_numbers(self, peer: Peer, msg: Any, cmd: int, p: list[float]) -> None:
        """The commands whose parameters carry integers (modes, items, message ids): a parameter that is not a
        finite whole number in range (NaN, inf, 2.5, 1e30) is DENIED before anything is done with it."""
        whole0 = _whole(p[0])
        if cmd not in (520, 410) and whole0 is None:
            self._ack(peer, msg, cmd, DENIED)
            return
        n0 = -1 if whole0 is None else whole0  # -1 only for 520 and 410, which take no parameter
        if cmd == 176:  # DO_SET_MODE
            n1 = _whole(p[1])
            if n1 is None or not n0 & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(peer, msg, cmd, DENIED)
                return
            self._ack(peer, msg, cmd, self._set_mode_number(n1))
        elif cmd == 300:  # MISSION_START: AUTO from item param1 (0: from the current item)
            if self.missions is not None and n0 >= 1:
                seqs = [st.seq for st in self.missions.plan()]
                first = min((q for q in seqs if q >= n0), default=None)
                if first is None or not self.missions.set_current(first, self.broadcast):
                    self._ack(peer, msg, cmd, DENIED)
                    return
            self._ack(peer, msg, cmd, self._set_mode_number(custom_mode(Mode.AUTO)))
        elif cmd == 262:  # DO_SET_STANDARD_MODE
            m = standard_modes.mode_for_standard(n0)
            self._ack(peer, msg, cmd, DENIED if m is None else self._set_mode_number(m.number))
        elif cmd == 224:  # DO_SET_MISSION_CURRENT (MAVProxy's `wp set`)
            ok = self.missions is not None and 0 <= n0 <= 65535 and self.missions.set_current(n0, self.broadcast)
            self._ack(peer, msg, cmd, ACCEPTED if ok else DENIED)
        elif cmd == 511:  # SET_MESSAGE_INTERVAL
            name = MSG_NAMES.get(n0)
            if name is None or name in NOT_STREAMABLE or not math.isfinite(p[1]):
                self._ack(peer, msg, cmd, DENIED)
                return
            default = self._default_interval(name)
            peer.streams.set_interval(name, p[1], default)
            self._ack(peer, msg, cmd, ACCEPTED)
        elif cmd == 510:  # GET_MESSAGE_INTERVAL
            name = MSG_NAMES.get(n0)
            if name is None:
                self._ack(peer, msg, cmd, DENIED)
                return
            iv = 1.0 if name == "HEARTBEAT" else peer.streams.interval_s(name)
            peer.link.send(peer.link.mav.message_interval_encode(n0, -1 if iv == math.inf else int(iv * 1e6)))
            self._ack(peer, msg, cmd, ACCEPTED)
        else:  # REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES, GET_HOME_POSITION
            want = n0 if cmd == 512 else (148 if cmd == 520 else 242)
            if want == 435:  # AVAILABLE_MODES: param2 0 = all, else the 1-based index
                n1 = _whole(p[1])
                modes = standard_modes.available_modes(n1) if n1 is not None else []
                for args in modes:
                    peer.link.send(peer.link.mav.available_modes_encode(*args))
                self._ack(peer, msg, cmd, ACCEPTED if modes else DENIED)
                return
            ok = self._send_one(peer, MSG_NAMES.get(want, ""))
            self._ack(peer, msg, cmd, ACCEPTED if ok else DENIED)

    def _limits(self) -> MissionLimits:
        g = self.ap.cfg.gcs
        return MissionLimits(self.origin.lat_deg, self.origin.lon_deg, self.ap.cfg.failsafe.max_depth_m,
                             g.mission_max_range_m)

    def _reposition(self, msg: Any, p: list[float]) -> int:
        """DO_REPOSITION: GUIDED to the point (autopilot.gcs.guided); param2's CHANGE_MODE flag switches to
        GUIDED, without it the vehicle must already be in GUIDED (ArduPilot's rule)."""
        flags = _whole(p[1]) or 0
        if self.ap.mode is not Mode.GUIDED and not flags & REPOSITION_CHANGE_MODE:
            self.counters.guided_refused += 1
            self.text(SEV_WARNING, "reposition refused: not in GUIDED (set the change-mode flag)")
            return DENIED
        depth_now = self.ap.guided_target[2] if self.ap.guided_target else (self.ap.last_depth_m or 0.0)
        try:
            n, e, depth = reposition_target(msg, self._limits(), depth_now)
        except TargetError as exc:
            self.counters.guided_refused += 1
            self.text(SEV_WARNING, f"reposition refused: {exc}")
            return DENIED
        if (why := self.ap.guided_point_refusal(n, e)) is not None:
            self.counters.guided_refused += 1
            self.text(SEV_WARNING, f"reposition refused: {why}")
            return DENIED
        if self.ap.mode is not Mode.GUIDED:
            self._set_mode_number(custom_mode(Mode.GUIDED))
        self._event(self.ap.set_guided_target(n, e, depth), SEV_INFO)
        return ACCEPTED

    def _on_position_target(self, peer: Peer, msg: Any) -> None:
        """SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT: a new GUIDED point, in GUIDED only (no reply: the
        protocol has none; a refusal is counted and said once per cause in STATUSTEXT)."""
        if self.ap.mode is not Mode.GUIDED:
            self.counters.guided_refused += 1
            return
        try:
            n, e, depth = position_target(msg, self._limits())
        except TargetError as exc:
            self.counters.guided_refused += 1
            self.text(SEV_WARNING, f"position target refused: {exc}")
            return
        if (why := self.ap.guided_point_refusal(n, e)) is not None:
            self.counters.guided_refused += 1
            self.text(SEV_WARNING, f"position target refused: {why}")
            return
        if self.ap.guided_target != (n, e, depth):
            self._event(self.ap.set_guided_target(n, e, depth), SEV_INFO)

    def _on_manual_control(self, peer: Peer, msg: Any) -> None:
        """MANUAL_CONTROL: the pilot's sticks, flown in MANUAL (autopilot.pilot) until FS_PILOT_TIMEOUT passes
        without another."""
        self.counters.pilot_inputs += 1
        self.ap.pilot = PilotInput(int(msg.x), int(msg.y), int(msg.z), int(msg.r))
        self._pilot_at = self.clock()

    def _pilot_timeout(self, now: float) -> None:
        if self._pilot_at is None or now - self._pilot_at <= self.ap.cfg.failsafe.pilot_timeout_s:
            return
        self._pilot_at = None
        self.ap.pilot = None
        self.counters.pilot_timeouts += 1
        if self.ap.mode is Mode.MANUAL and self.ap.armed:
            self._event("pilot input lost: fins neutral, propeller stopped", SEV_WARNING)

    def _on_timesync(self, peer: Peer, msg: Any) -> None:
        """TIMESYNC request (tc1 = 0): answered with our clock in ns (tc1) and the request's ts1."""
        if int(msg.tc1) != 0:
            return
        peer.link.send(peer.link.mav.timesync_encode(int(self.clock() * 1e9), int(msg.ts1)))

    def _default_interval(self, name: str) -> float:
        return LinkStreams(self.default_hz).interval_s(name)

    def _refresh_streams(self, stream_hz: dict[str, float]) -> None:
        """SR_* written: the changed default rates apply to every link (as ArduPilot's SRx_ parameters do)."""
        for group, hz in stream_hz.items():
            if hz != self.default_hz.get(group):
                for peer in self.peers:
                    peer.streams.group_hz[group] = hz
                    peer.streams.next_due.clear()
        self.default_hz = dict(stream_hz)

    def _on_request_data_stream(self, peer: Peer, msg: Any) -> None:
        peer.streams.request_stream(int(msg.req_stream_id), float(msg.req_message_rate), bool(msg.start_stop))

    def _on_ftp(self, peer: Peer, msg: Any) -> None:
        """MAVLink FTP: the log folder, read-only (autopilot.gcs.ftp); without one every request gets a NAK
        (UnknownCommand), so a ground station falls back to the parameter and mission protocols at once."""
        if msg.target_network != 0:
            return
        if self.ftp is not None:
            for reply in self.ftp.handle(bytes(msg.payload)):
                peer.link.send(peer.link.mav.file_transfer_protocol_encode(0, msg.get_srcSystem(),
                                                                           msg.get_srcComponent(), reply))
            return
        pl = list(msg.payload)
        if len(pl) < 12:
            return
        seq = (pl[0] | (pl[1] << 8)) + 1
        reply = [0] * 251
        reply[0], reply[1] = seq & 0xFF, (seq >> 8) & 0xFF
        reply[2] = pl[2]  # session
        reply[3] = FTP_NAK
        reply[4] = 1  # size of the data: the error code
        reply[5] = pl[3]  # the request's opcode
        reply[12] = FTP_ERR_UNKNOWN_COMMAND
        peer.link.send(peer.link.mav.file_transfer_protocol_encode(0, msg.get_srcSystem(), msg.get_srcComponent(),
                                                                   reply))

    def _on_log(self, peer: Peer, msg: Any) -> None:
        """The log protocol over the log folder (autopilot.gcs.logs); a download goes out a few packets per
        service period (publish)."""
        if self.logs is None:
            if msg.get_type() == "LOG_REQUEST_LIST":  # the protocol's "no logs"
                peer.link.send(peer.link.mav.log_entry_encode(0, 0, 0, 0, 0))
            return
        kind = msg.get_type()
        if kind == "LOG_REQUEST_LIST":
            for args in self.logs.entries(int(msg.start), int(msg.end)):
                peer.link.send(peer.link.mav.log_entry_encode(*args))
        elif kind == "LOG_REQUEST_DATA":
            if self.logs.request(int(msg.id), int(msg.ofs), int(msg.count)):
                self._log_peer = peer
        elif kind == "LOG_ERASE":
            self._event(f"logs erased: {self.logs.erase()}", SEV_INFO)
        else:
            self.logs.end()

    def _send_log_data(self) -> None:
        if self.logs is None or self.logs.transfer is None or self._log_peer is None:
            return
        link = self._log_peer.link
        for args in self.logs.pending(LOG_PACKETS_PER_SERVICE):
            link.send(link.mav.log_data_encode(*args))

    def _on_mission(self, peer: Peer, msg: Any) -> None:
        """Mission-protocol messages to the server of their list: the fence's (mission_type FENCE) or the
        mission's (everything else, which answers for the lists it does not keep). MISSION_CLEAR_ALL of every
        list clears the fence too (the mission's server sends the one ACK)."""
        self._mission_peer = peer
        mtype = int(getattr(msg, "mission_type", 0))
        if self.fence is not None and mtype == FENCE:
            self.fence.handle(msg, self.clock(), peer.link.send)
            return
        if self.fence is not None and mtype == ALL_LISTS and msg.get_type() == "MISSION_CLEAR_ALL":
            self.fence.handle(msg, self.clock(), lambda _m: None)
        if self.missions is not None:
            self.missions.handle(msg, self.clock(), peer.link.send)

    # -- send ---------------------------------------------------------------------------------------------------
    def text(self, severity: int, text: str) -> None:
        """STATUSTEXT to every link; texts over 50 characters go in chunks (id, chunk_seq)."""
        data = text.encode("utf-8", "replace")
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)] or [b""]
        self._text_id = (self._text_id % 65535) + 1 if len(chunks) > 1 else 0
        for peer in self.peers:
            for k, c in enumerate(chunks):
                peer.link.send(peer.link.mav.statustext_encode(severity, c, self._text_id, k))

    def _event(self, text: str, severity: int = SEV_NOTICE) -> None:
        self.events.append(text)
        self.text(severity, text)

    def _send_component_metadata(self, peer: Peer) -> bool:
        """COMPONENT_METADATA: the general metadata file in the FTP folder (written at start beside the
        parameters' metadata, configs.param_metadata.component_general), its URI and CRC32; False (the request
        DENIED) without a log folder or the file."""
        if self.ftp is None:
            return False
        try:
            data = (self.ftp.root / GENERAL_FILE).read_bytes()
        except OSError:
            return False
        boot_ms = self.identity.system_time(self.clock())[1]
        peer.link.send(peer.link.mav.component_metadata_encode(boot_ms, mavlink_crc32(data),
                                                               metadata_uri(GENERAL_FILE).encode()))
        return True

    def _send_one(self, peer: Peer, name: str) -> bool:
        b = self.build
        if name == "AUTOPILOT_VERSION":
            i = self.identity
            peer.link.send(peer.link.mav.autopilot_version_encode(
                CAPABILITIES, i.flight_sw_version, 0, 0, 0, list(i.custom_version), [0] * 8, [0] * 8, 0, 0, i.uid,
                list(i.uid2)))
            return True
        if name == "CURRENT_MODE":
            mode_args = standard_modes.current_mode(custom_mode(self.ap.mode), custom_mode(self._intended_mode))
            peer.link.send(peer.link.mav.current_mode_encode(*mode_args))
            return True
        if name == "AVAILABLE_MODES_MONITOR":
            peer.link.send(peer.link.mav.available_modes_monitor_encode(standard_modes.MODES_SEQ))
            return True
        if name == "COMPONENT_METADATA":
            return self._send_component_metadata(peer)
        if name == "SYSTEM_TIME":
            peer.link.send(peer.link.mav.system_time_encode(*self.identity.system_time(self.clock())))
            return True
        if name == "HOME_POSITION":
            peer.link.send(peer.link.mav.home_position_encode(*b.home_position()))
            return True
        if name == "HEARTBEAT":
            peer.link.send(peer.link.mav.heartbeat_encode(*b.heartbeat()))
            return True
        if name == "MISSION_CURRENT":
            if self.missions is None:
                return False
            peer.link.send(self.missions.mission_current_msg())
            return True
        if name == "NAMED_VALUE_FLOAT":
            for nv in b.named_values():
                peer.link.send(peer.link.mav.named_value_float_encode(*nv))
            return True
        args = self._fields(name)
        if args is None:
            return name in MSG_IDS
        peer.link.send(getattr(peer.link.mav, name.lower() + "_encode")(*args))
        return True

    def _fields(self, name: str) -> tuple | None:
        b = self.build
        if name == "SYS_STATUS":
            errors = sum(p.link.bad_packets for p in self.peers)
            return b.sys_status(self.load_permille, errors)
        return {"ATTITUDE": b.attitude, "LOCAL_POSITION_NED": b.local_position_ned,
                "GLOBAL_POSITION_INT": b.global_position_int, "VFR_HUD": b.vfr_hud,
                "NAV_CONTROLLER_OUTPUT": b.nav_controller_output,
                "SERVO_OUTPUT_RAW": b.servo_output_raw}[name]()

    def publish(self, t_sim: float | None, events: list[str], tick_s: float | None = None) -> None:
        """After a tick: STATUSTEXT for its events and mode change, the 1 Hz heartbeat, due telemetry."""
        if tick_s is not None:
            self.load_permille = int(min(1000.0, 1000.0 * tick_s / self.period_s))
        for e in events:
            sev = SEV_CRITICAL if e.startswith("FAILSAFE") else SEV_NOTICE
            self.text(sev, e)
        if self.missions is not None:
            if self.ap.sequencer.reached:
                reached, self.ap.sequencer.reached = self.ap.sequencer.reached, []
                for seq in reached:
                    self.missions.set_reached(seq, self.broadcast)
            if self.missions.status:
                for sev, text in self.missions.pop_status():
                    self._event(text, sev)
        if self.ap.mode is not self._last_mode:
            if not any(e.startswith("mode ") for e in events):
                self.text(SEV_NOTICE, f"mode {self.ap.mode.value}")
            self._last_mode = self.ap.mode
            for peer in self.peers:  # CURRENT_MODE on every change (and with each heartbeat)
                self._send_one(peer, "CURRENT_MODE")
        now = self.clock()
        if now < self._next_service:
            return
        self._next_service = now + SERVICE_PERIOD_S
        if now >= self._next_hb:
            hb = self.build.heartbeat()
            for peer in self.peers:
                peer.link.send(peer.link.mav.heartbeat_encode(*hb))
                self._send_one(peer, "CURRENT_MODE")
            self._next_hb = now + 1.0
        for peer in self.peers:
            for name in peer.streams.due(now):
                self._send_one(peer, name)
        self._send_log_data()

    def stats(self) -> dict:
        c = self.counters
        out = dict(c.__dict__)
        out["bad_packets"] = sum(p.link.bad_packets for p in self.peers)
        out["signature_rejected"] = sum(p.link.signature_rejected for p in self.peers)
        out["signing_refused"] = {r: sum(p.link.signing_refused.get(r, 0) for p in self.peers) for r in REASONS}
        out["unsigned_accepted"] = sum(p.link.unsigned_accepted for p in self.peers)
        out["links"] = [{"url": p.link.url, "sent": p.link.sent, "received": p.link.received,
                         "bad_packets": p.link.bad_packets} for p in self.peers]
        if self.missions is not None and hasattr(self.missions, "counters"):
            out["missions"] = dict(self.missions.counters)
        if self.fence is not None:
            out["fence"] = {k: v for k, v in self.fence.counters.items() if v}
        if self.ftp is not None and self.logs is not None:
            out["ftp"], out["logs"] = dict(self.ftp.counters), dict(self.logs.counters)
        return out

    def close(self) -> None:
        for p in self.peers:
            p.link.close()


def _text(v: Any) -> str:
    if isinstance(v, (bytes, bytearray)):
        v = v.decode("ascii", "replace")
    return str(v).split("\x00", 1)[0]
