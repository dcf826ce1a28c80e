"""The MAVLink mission microservice (https://mavlink.io/en/services/mission.html) of the autopilot daemon.

`MissionServer.handle(msg, now_s, send)` takes every mission message routed to it by the ground-station server,
`poll(now_s, send)` runs the upload's re-request timer every tick; time comes from the caller, the only I/O is the
store file. Protocol choices:

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT 0..n-1 (also when the GCS uploads legacy MISSION_ITEMs) ->
  MISSION_ACK. 250 ms per item, 5 re-requests, then MISSION_ACK OPERATION_CANCELLED. An out-of-sequence item
  is dropped and the expected one re-requested (the spec's rule). Each item is validated on arrival; the first
  invalid one ends the upload with its MAV_MISSION_RESULT. A MISSION_COUNT from the uploading GCS restarts the
  upload; one from another GCS during an upload gets MAV_MISSION_DENIED. count 0 = clear. The old mission is
  untouched until the new one is stored: the store is written (tmp + fsync + rename, then a second copy
  `<store>.bak` the same way) before MISSION_ACK ACCEPTED. The final item re-sent after the ACK is re-ACKed.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT; each MISSION_REQUEST_INT or legacy MISSION_REQUEST is
  answered with MISSION_ITEM_INT (the spec: legacy requests get the INT item), a seq past the end with
  MISSION_ACK INVALID_SEQUENCE; the GCS's MISSION_ACK ends it. `current` is 1 on the current item.
- One server per list: the mission, and the fence (mission_type FENCE, autopilot.gcs.fence) with its own
  validation and store. A type without a server (RALLY; FENCE when none is given): download count 0, clear
  accepted, upload of a non-empty one MAV_MISSION_UNSUPPORTED.
- MISSION_SET_CURRENT: a flyable seq becomes current and MISSION_CURRENT is sent; anything else is an error in
  `status` (the spec's STATUSTEXT) and changes nothing.
- Start: the store and its copy are read; the valid one with the higher generation is used; a corrupt or
  invalid file is a counted error and a `status` message, never an exception.

Every failure inside handle/poll/set_reached is caught, counted and, where the protocol has an answer,
acknowledged with an error (`counters`).
"""
from __future__ import annotations

import inspect
import json
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.mission_items import (
    ItemError,
    MissionItem,
    MissionLimits,
    PlanStep,
    is_home_item,
    item_from_message,
    result_name,
    to_plan,
    validate_item,
    validate_mission,
)
from drivers.atomic_file import remove_stale_temporaries, write_atomic

Send = Callable[[Any], None]

ITEM_TIMEOUT_S = 0.25  # the spec's per-item timeout
MAX_RETRIES = 5  # the spec's retries
STORE_FORMAT = "auv-autopilot mission"
STORE_VERSION = 1
STATUS_MAX = 32  # status messages kept until the caller drains them

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL

_RESULT_NAMES = [e.name for k, e in sorted(mavlink.enums["MAV_MISSION_RESULT"].items())
                 if 0 < k < mavlink.MAV_MISSION_RESULT_ENUM_END]
_COUNTER_KEYS = _RESULT_NAMES + [
    "timeouts", "retries", "bad_messages", "out_of_sequence", "unexpected_items", "not_for_us", "ignored_messages",
    "uploads_accepted", "uploads_cancelled_by_gcs", "downloads_acked", "download_errors", "clears",
    "set_current_rejected", "reached_rejected", "store_errors", "store_recovered", "stale_tmp_removed",
    "callback_errors", "status_dropped"]


class StoreError(Exception):
    pass


@dataclass
class _Upload:
    sysid: int
    compid: int
    count: int
    items: list[MissionItem]
    deadline_s: float
    retries: int = 0


class MissionServer:
    """The vehicle side of the mission protocol for one autopilot; see the module docstring."""

    def __init__(self, store_path: str | Path | None, origin_lat_deg: float, origin_lon_deg: float,
                 max_depth_m: float, max_range_m: float, capacity: int = 500, *, mav: Any = None,
                 broadcast: Send | None = None, system_id: int | None = None, component_id: int | None = None,
                 on_changed: Callable[[str], None] | None = None, mission_type: int = 0,
                 validate: Callable[[MissionItem, MissionLimits], tuple[int, str]] = validate_item,
                 validate_all: Callable[[list[MissionItem], MissionLimits], tuple[int, str]] | None = None,
                 default_items: tuple[MissionItem, ...] = ()) -> None:
        """store_path: the mission file (None: not persisted). mav: the pymavlink MAVLink object whose
        *_encode methods build the messages (default: a common-dialect encoder). broadcast: where
        set_reached sends when given no send. system_id / component_id: if given, messages targeted at another
        system / component are ignored. on_changed(kind | "current"): called after a change, kind "mission"
        or "fence". mission_type: the list this server keeps (MISSION, or FENCE with the fence's validate and
        validate_all, which checks the whole list before it is stored); default_items: the list before any
        upload or store (a fence: the chart), not written to the store."""
        self.limits = MissionLimits(float(origin_lat_deg), float(origin_lon_deg), float(max_depth_m),
                                    float(max_range_m))
        if not isinstance(capacity, int) or capacity < 1:
            raise ValueError("MissionServer: capacity must be an integer >= 1")
        self.capacity = capacity
        self.store_path = Path(store_path) if store_path is not None else None
        self.mav = mav if mav is not None else mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        if "mission_type" not in inspect.signature(self.mav.mission_ack_encode).parameters:
            raise ValueError("MissionServer: mav must be a MAVLink 2 dialect encoder (MISSION_ACK has no "
                             "mission_type: set MAVLINK20=1 before pymavlink.mavutil is imported)")
        self.broadcast = broadcast
        self.system_id, self.component_id = system_id, component_id
        self.mtype = int(mission_type)
        self.kind = "mission" if self.mtype == MISSION else "fence"
        # the mission's whole-list check: it must unroll (DO_JUMP) to a bounded plan
        self.validate = validate
        self.validate_all = validate_all if validate_all is not None or self.mtype != MISSION else validate_mission
        self.on_changed = on_changed
        self.counters: dict[str, int] = {k: 0 for k in _COUNTER_KEYS}
        self.status: list[tuple[int, str]] = []
        self.items: tuple[MissionItem, ...] = tuple(default_items)
        self.current_seq = 0
        self.current_index = 0  # the current step's place in the plan (a DO_JUMP repeats seqs)
        self.finished = False
        self.generation = 0
        self._upload: _Upload | None = None
        self._last_upload: tuple[int, int, int, int] | None = None  # sysid, compid, last seq, result
        self._handlers = {
            "MISSION_COUNT": self._on_count, "MISSION_ITEM_INT": self._on_item, "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list, "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request, "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": self._on_set_current, "MISSION_ACK": self._on_ack}
        self._load_store()

    # ------------------------------------------------------------ public API

    @property
    def upload_in_progress(self) -> bool:
        return self._upload is not None

    def plan(self, from_current: bool = False) -> list[PlanStep]:
        """The flyable steps (Waypoint / Homing / Docking with their seqs); from the current one if asked."""
        steps = to_plan(self.items, self.limits)
        if from_current:
            steps = [] if self.finished else steps[self.current_index:]
        return steps

    def pop_status(self) -> list[tuple[int, str]]:
        """(MAV_SEVERITY, text) messages for STATUSTEXT since the last call."""
        out, self.status = self.status, []
        return out

    def mission_current_msg(self) -> Any:
        """MISSION_CURRENT for the telemetry stream (seq, total items, mission_state)."""
        if not self.plan():
            state = mavlink.MISSION_STATE_NO_MISSION
        elif self.finished:
            state = mavlink.MISSION_STATE_COMPLETE
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED if self.current_seq == self._first_flyable() \
                else mavlink.MISSION_STATE_ACTIVE
        return self.mav.mission_current_encode(self.current_seq, len(self.items), state)

    def handle(self, msg: Any, now_s: float, send: Send) -> None:
        """One mission message from a GCS; replies go through send(msg). Never raises."""
        kind = "?"
        try:
            kind = msg.get_type()
            handler = self._handlers.get(kind)
            if handler is None:
                self.counters["ignored_messages"] += 1
                return
            if not self._for_us(msg):
                self.counters["not_for_us"] += 1
                return
            handler(msg, float(now_s), send)
        except Exception as exc:  # the boundary: count, answer with an error when the protocol has one
            self.counters["bad_messages"] += 1
            self._say(mavlink.MAV_SEVERITY_ERROR, f"mission: bad {kind}: {type(exc).__name__}: {exc}"[:120])
            try:
                src = (msg.get_srcSystem(), msg.get_srcComponent())
                up = self._upload
                if up is not None and (up.sysid, up.compid) == src:
                    self._upload = None
                    self._ack(send, src, mavlink.MAV_MISSION_ERROR, self.mtype)
                elif kind in ("MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_REQUEST_INT", "MISSION_REQUEST",
                              "MISSION_REQUEST_LIST"):
                    self._ack(send, src, mavlink.MAV_MISSION_ERROR, self.mtype)
            except Exception:
                pass

    def poll(self, now_s: float, send: Send) -> None:
        """Re-request the expected item when its timeout has passed; cancel after MAX_RETRIES. Never raises."""
        try:
            up = self._upload
            if up is None or now_s < up.deadline_s:
                return
            if up.retries < MAX_RETRIES:
                up.retries += 1
                self.counters["retries"] += 1
                self._request(send, up, len(up.items), now_s)
                return
            self._upload = None
            self.counters["timeouts"] += 1
            self._say(mavlink.MAV_SEVERITY_WARNING,
                      f"mission: upload timed out at item {len(up.items)}, old mission kept")
            self._ack(send, (up.sysid, up.compid), mavlink.MAV_MISSION_OPERATION_CANCELLED, self.mtype)
        except Exception as exc:
            self.counters["bad_messages"] += 1
            self._say(mavlink.MAV_SEVERITY_ERROR, f"mission: poll failed: {type(exc).__name__}")

    def set_reached(self, seq: int, send: Send | None = None) -> bool:
        """The autopilot reached item seq: MISSION_ITEM_REACHED, current advances to the next flyable item
        (after the last one the mission is finished), MISSION_CURRENT. False for a seq that is not flyable."""
        try:
            seqs = [s.seq for s in self.plan()]
            k = next((i for i in range(self.current_index, len(seqs)) if seqs[i] == seq), None)
            if k is None:
                self.counters["reached_rejected"] += 1
                self._say(mavlink.MAV_SEVERITY_WARNING, f"mission: reached {seq} is not a mission step")
                return False
            self.current_index = k + 1
            if k + 1 < len(seqs):
                self.current_seq, self.finished = seqs[k + 1], False
            else:
                self.current_seq, self.finished = seq, True
            return self._announce(send, self.mav.mission_item_reached_encode(seq), self.mission_current_msg())
        except Exception as exc:
            return self._failed("set_reached", exc)

    def set_current(self, seq: int, send: Send | None = None) -> bool:
        """Make a flyable item current and send MISSION_CURRENT (MISSION_SET_CURRENT, and the lead's
        MAV_CMD_DO_SET_MISSION_CURRENT, which MAVProxy's `wp set` sends first). False, with a status message
        and no change, for any other seq."""
        try:
            seq = int(seq)
            seqs = [s.seq for s in self.plan()]
            if seq not in seqs:
                self.counters["set_current_rejected"] += 1
                what = "home, not flown" if 0 <= seq < len(self.items) else f"not in the {len(self.items)} items"
                self._say(mavlink.MAV_SEVERITY_WARNING, f"mission: set current {seq} refused ({what})")
                return False
            self.current_seq, self.finished = seq, False
            self.current_index = seqs.index(seq)  # its first place in the plan
            return self._announce(send, self.mission_current_msg())
        except Exception as exc:
            return self._failed("set_current", exc)

    def _announce(self, send: Send | None, *msgs: Any) -> bool:
        """A changed current item: the messages to `send` (or broadcast), and the change recorded."""
        out = send if send is not None else self.broadcast
        if out is not None:
            for m in msgs:
                out(m)
        self._changed("current")
        return True

    def _failed(self, what: str, exc: Exception) -> bool:
        self.counters["bad_messages"] += 1
        self._say(mavlink.MAV_SEVERITY_ERROR, f"mission: {what} failed: {type(exc).__name__}")
        return False

    # ------------------------------------------------------------ handlers

    def _on_count(self, msg: Any, now_s: float, send: Send) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype, count = getattr(msg, "mission_type", MISSION), int(msg.count)
        if mtype != self.mtype:
            ok = mtype in (FENCE, RALLY) and count == 0
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_ACCEPTED if ok else mavlink.MAV_MISSION_UNSUPPORTED,
                                mtype, f"mission: type {mtype} upload not supported")
            return
        up = self._upload
        if up is not None and (up.sysid, up.compid) != src and now_s < up.deadline_s + ITEM_TIMEOUT_S * MAX_RETRIES:
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_DENIED, mtype,
                                f"mission: upload from {src[0]} refused, another in progress")
            return
        self._upload = None
        if count > self.capacity:
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_NO_SPACE, mtype,
                                f"mission: {count} items, capacity {self.capacity}")
            return
        if count == 0:
            self._finish(send, src, [])
            return
        self._upload = _Upload(src[0], src[1], count, [], now_s)
        self._request(send, self._upload, 0, now_s)

    def _on_item(self, msg: Any, now_s: float, send: Send) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self._upload
        if up is None or (up.sysid, up.compid) != src:
            last = self._last_upload
            if last is not None and last[:2] == src and msg.seq == last[2]:
                self._ack(send, src, last[3], self.mtype)  # our final ACK was lost: the GCS re-sent its last item
                return
            self.counters["unexpected_items"] += 1
            self._say(mavlink.MAV_SEVERITY_WARNING, f"mission: item {msg.seq} ignored, no upload in progress")
            return
        if getattr(msg, "mission_type", MISSION) != self.mtype:
            self.counters["unexpected_items"] += 1
            return
        expected = len(up.items)
        if msg.seq != expected:
            self.counters["out_of_sequence"] += 1
            self._request(send, up, expected, now_s)
            return
        try:
            item = item_from_message(msg)
            result, reason = self.validate(item, self.limits)
        except ItemError as err:
            result, reason = err.result, err.reason
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._upload = None
            self._last_upload = (src[0], src[1], expected, result)
            self._reject_or_ack(send, src, result, self.mtype,
                                f"{self.kind}: item {expected} {result_name(result)[12:]}: {reason}; old kept")
            return
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(send, up, len(up.items), now_s)
            return
        self._upload = None
        self._finish(send, src, up.items)

    def _on_request_list(self, msg: Any, now_s: float, send: Send) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype == self.mtype:
            send(self.mav.mission_count_encode(src[0], src[1], len(self.items), self.mtype))
        elif mtype in (FENCE, RALLY):
            send(self.mav.mission_count_encode(src[0], src[1], 0, mtype))
        else:
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_UNSUPPORTED, mtype, f"mission: type {mtype}")

    def _on_request(self, msg: Any, now_s: float, send: Send) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype, seq = getattr(msg, "mission_type", MISSION), int(msg.seq)
        if mtype not in (MISSION, FENCE, RALLY):
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_UNSUPPORTED, mtype, f"mission: type {mtype}")
            return
        if mtype != self.mtype or not 0 <= seq < len(self.items):
            n = len(self.items) if mtype == self.mtype else 0
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype,
                                f"{self.kind}: request for item {seq} of {n}")
            return
        it = self.items[seq]
        current = 1 if (self.mtype == MISSION and seq == self.current_seq and not is_home_item(it)) else 0
        send(self.mav.mission_item_int_encode(src[0], src[1], it.seq, it.frame, it.command, current,
                                              it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                              it.x, it.y, it.z, it.mission_type))

    def _on_clear(self, msg: Any, now_s: float, send: Send) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype != self.mtype and mtype in (FENCE, RALLY):
            self._ack(send, src, mavlink.MAV_MISSION_ACCEPTED, mtype)  # nothing stored
            return
        if mtype not in (self.mtype, ALL):
            self._reject_or_ack(send, src, mavlink.MAV_MISSION_UNSUPPORTED, mtype, f"mission: type {mtype}")
            return
        up = self._upload
        if up is not None and (up.sysid, up.compid) == src:
            self._upload = None
        if self._commit([], send, src, mtype):
            self.counters["clears"] += 1

    def _on_set_current(self, msg: Any, now_s: float, send: Send) -> None:
        self.set_current(int(msg.seq), send)

    def _on_ack(self, msg: Any, now_s: float, send: Send) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self._upload
        if up is not None and (up.sysid, up.compid) == src and msg.type != mavlink.MAV_MISSION_ACCEPTED \
                and getattr(msg, "mission_type", MISSION) == self.mtype:
            self._upload = None  # the GCS cancelled its upload: back to idle, old mission kept
            self.counters["uploads_cancelled_by_gcs"] += 1
            return
        if msg.type == mavlink.MAV_MISSION_ACCEPTED:
            self.counters["downloads_acked"] += 1
        else:
            self.counters["download_errors"] += 1

    # ------------------------------------------------------------ helpers

    def _for_us(self, msg: Any) -> bool:
        ts, tc = getattr(msg, "target_system", 0), getattr(msg, "target_component", 0)
        if self.system_id is not None and ts not in (0, self.system_id):
            return False
        return self.component_id is None or tc in (0, self.component_id)

    def _request(self, send: Send, up: _Upload, seq: int, now_s: float) -> None:
        up.deadline_s = now_s + ITEM_TIMEOUT_S
        send(self.mav.mission_request_int_encode(up.sysid, up.compid, seq, self.mtype))

    def _ack(self, send: Send, src: tuple[int, int], result: int, mtype: int) -> None:
        send(self.mav.mission_ack_encode(src[0], src[1], result, mtype))

    def _reject_or_ack(self, send: Send, src: tuple[int, int], result: int, mtype: int, text: str) -> None:
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.counters[result_name(result)] = self.counters.get(result_name(result), 0) + 1
            self._say(mavlink.MAV_SEVERITY_WARNING, text)
        self._ack(send, src, result, mtype)

    def _say(self, severity: int, text: str) -> None:
        if len(self.status) >= STATUS_MAX:
            self.status.pop(0)
            self.counters["status_dropped"] += 1
        self.status.append((severity, text))

    def _changed(self, what: str) -> None:
        if self.on_changed is None:
            return
        try:
            self.on_changed(what)
        except Exception as exc:
            self.counters["callback_errors"] += 1
            self._say(mavlink.MAV_SEVERITY_ERROR, f"mission: on_changed failed: {type(exc).__name__}")

    def _first_flyable(self, items: tuple[MissionItem, ...] | list[MissionItem] | None = None) -> int:
        steps = to_plan(self.items if items is None else items, self.limits)
        return steps[0].seq if steps else 0

    def _finish(self, send: Send, src: tuple[int, int], items: list[MissionItem]) -> None:
        if self._commit(items, send, src, self.mtype):
            self.counters["uploads_accepted"] += 1
            self._last_upload = (src[0], src[1], len(items) - 1, mavlink.MAV_MISSION_ACCEPTED)
            if self.mtype == MISSION and items and is_home_item(items[0]):
                self._say(mavlink.MAV_SEVERITY_INFO, "mission: item 0 taken as home (not flown)")
        else:
            self._last_upload = (src[0], src[1], len(items) - 1, mavlink.MAV_MISSION_ERROR)

    def _commit(self, items: list[MissionItem], send: Send, src: tuple[int, int], mtype: int) -> bool:
        """Store the new mission, then make it the mission, then ACK; on a store failure ACK an error and keep
        the old one."""
        if self.validate_all is not None and items:
            result, reason = self.validate_all(items, self.limits)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self._reject_or_ack(send, src, result, mtype, f"{self.kind}: {reason}; old kept")
                return False
        first = self._first_flyable(items) if self.mtype == MISSION else -1
        new = tuple(replace(it, current=int(it.seq == first and not is_home_item(it))) for it in items)
        try:
            self._write_store(new, self.generation + 1)
        except Exception as exc:
            self.counters["store_errors"] += 1
            self._say(mavlink.MAV_SEVERITY_ERROR, f"{self.kind}: store write failed ({type(exc).__name__}), old kept")
            self._ack(send, src, mavlink.MAV_MISSION_ERROR, mtype)
            return False
        self.items, self.generation = new, self.generation + 1
        self.current_seq, self.finished = max(first, 0), False
        self.current_index = 0
        self._ack(send, src, mavlink.MAV_MISSION_ACCEPTED, mtype)
        self._changed(self.kind)
        return True

    # ------------------------------------------------------------ the store

    def _backup_path(self) -> Path:
        assert self.store_path is not None
        return self.store_path.with_name(self.store_path.name + ".bak")

    @staticmethod
    def _crc(items_json: list[dict[str, Any]]) -> int:
        return zlib.crc32(json.dumps(items_json, sort_keys=True, separators=(",", ":")).encode())

    def _write_store(self, items: tuple[MissionItem, ...], generation: int) -> None:
        if self.store_path is None:
            return
        body = [it.to_dict() for it in items]
        data = json.dumps({"format": self._format(), "version": STORE_VERSION, "generation": generation,
                           "items": body, "crc32": self._crc(body)}, indent=1).encode()
        write_atomic(self.store_path, data)  # the mission is safe from here on
        try:
            write_atomic(self._backup_path(), data)
        except OSError as exc:
            self.counters["store_errors"] += 1
            self._say(mavlink.MAV_SEVERITY_WARNING, f"mission: backup copy not written ({type(exc).__name__})")

    def _read_store(self, path: Path) -> tuple[int, tuple[MissionItem, ...]]:
        try:
            doc = json.loads(path.read_bytes())
        except (OSError, ValueError) as exc:
            raise StoreError(f"unreadable ({type(exc).__name__})") from None
        if not isinstance(doc, dict) or doc.get("format") != self._format() or doc.get("version") != STORE_VERSION:
            raise StoreError(f"not a {self.kind} store of this version")
        body, gen = doc.get("items"), doc.get("generation")
        if not isinstance(body, list) or isinstance(gen, bool) or not isinstance(gen, int):
            raise StoreError("no items or generation")
        if self._crc(body) != doc.get("crc32"):
            raise StoreError("checksum mismatch")
        if len(body) > self.capacity:
            raise StoreError(f"{len(body)} items, capacity {self.capacity}")
        items = []
        for i, d in enumerate(body):
            try:
                it = MissionItem.from_dict(d)
            except (ValueError, TypeError) as exc:
                raise StoreError(f"item {i}: {exc}") from None
            if it.seq != i:
                raise StoreError(f"item {i} has seq {it.seq}")
            result, reason = self.validate(it, self.limits)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                raise StoreError(f"item {i} {result_name(result)}: {reason}")
            items.append(it)
        if self.validate_all is not None and items:
            result, reason = self.validate_all(items, self.limits)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                raise StoreError(reason)
        return gen, tuple(items)

    def _format(self) -> str:
        return STORE_FORMAT if self.mtype == MISSION else f"auv-autopilot {self.kind}"

    def _load_store(self) -> None:
        if self.store_path is None:
            return
        self.counters["stale_tmp_removed"] += remove_stale_temporaries(self.store_path)  # writes a kill interrupted
        found: list[tuple[int, int, tuple[MissionItem, ...]]] = []
        bad_primary = False
        for rank, path in enumerate((self.store_path, self._backup_path())):
            if not path.exists():
                continue
            try:
                gen, items = self._read_store(path)
                found.append((gen, -rank, items))
            except Exception as exc:  # StoreError, or anything a damaged file can provoke
                bad_primary |= rank == 0
                self.counters["store_errors"] += 1
                self._say(mavlink.MAV_SEVERITY_ERROR, f"{self.kind} store {path.name}: {exc}; ignored")
        if not found:
            return
        gen, _, items = max(found, key=lambda f: (f[0], f[1]))
        if bad_primary:
            self.counters["store_recovered"] += 1
            self._say(mavlink.MAV_SEVERITY_WARNING, f"{self.kind}: recovered {len(items)} items from the backup")
        self.items, self.generation = items, gen
        self.current_seq, self.finished = self._first_flyable(), False
        self.current_index = 0
