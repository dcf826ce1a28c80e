"""The simulated fin and propeller node on the CAN bus: it validates command frames (length, checksum, range,
stale counter: each rejection counted by kind), holds the last valid command, drives the actuators from it,
and after a command timeout in simulated time sets the fins neutral and stops the propeller, reporting it.
It answers every executed command with a FIN_STATUS frame (measured positions, faults, the echoed counter)
and sends FIN_HEARTBEAT at 1 Hz. Frames in, frames out: the bus I/O is the process main's."""
from __future__ import annotations

from dataclasses import dataclass, field

import can
import numpy as np

from drivers.fin_codec import (
    FAULT_FRAME_ERROR,
    FAULT_STALE_COUNTER,
    FAULT_TIMEOUT_NEUTRAL,
    FIN_CMD_ID,
    FIN_STATUS_ID,
    CounterTracker,
    FinCodec,
    FinCommand,
    FinHeartbeat,
    FrameError,
    NodeState,
)

_F64 = np.dtype(np.float64)


@dataclass
class FinNodeCounters:
    accepted: int = 0
    rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(("id", "length", "checksum", "range", "stale"), 0))
    timeouts: int = 0  # transitions into timeout-neutral


class FinNode:
    """Fin node state machine; times are simulated seconds."""

    def __init__(self, codec: FinCodec, timeout_s: float, heartbeat_period_s: float = 1.0) -> None:
        if timeout_s <= 0 or heartbeat_period_s <= 0:
            raise ValueError("timeout and heartbeat period must be positive")
        self.codec = codec
        self.timeout_s = timeout_s
        self.heartbeat_period_s = heartbeat_period_s
        self.tracker = CounterTracker()
        self.counters = FinNodeCounters()
        self.last_command: FinCommand | None = None
        self.last_command_t: float | None = None
        self._faults_pending = 0
        self._in_timeout = False
        self._next_heartbeat_t = 0.0
        self._hb_counter = 0
        self._vector_of: FinCommand | None = None
        self._values: tuple | None = None
        self._vector = np.zeros(5)

    def on_frame(self, msg: can.Message, t_s: float) -> FinCommand | None:
        """Take one received frame; returns the command if it is a valid, fresh FIN_CMD."""
        if msg.arbitration_id != FIN_CMD_ID:
            return None  # other traffic on the bus (our own status, other nodes) is not for us
        try:
            cmd = self.codec.decode_command(msg)
            if self.timed_out(t_s):  # the sender was silent for the timeout (restarted): take its counter anew
                self.tracker.reset()
            self.tracker.check(cmd.counter)
        except FrameError as err:
            kind = err.kind if err.kind in self.counters.rejected else "range"
            self.counters.rejected[kind] += 1
            self._faults_pending |= FAULT_STALE_COUNTER if kind == "stale" else FAULT_FRAME_ERROR
            return None
        self.counters.accepted += 1
        self.last_command, self.last_command_t = cmd, t_s
        return cmd

    def timed_out(self, t_s: float) -> bool:
        return self.last_command_t is None or t_s - self.last_command_t > self.timeout_s + 1e-9

    def actuator_command(self, t_s: float) -> np.ndarray:
        """Set-points for the actuator model: the last valid command, or neutral after the timeout."""
        if self.timed_out(t_s):
            if not self._in_timeout and self.last_command is not None:
                self.counters.timeouts += 1
            self._in_timeout = True
            return np.zeros(5)
        self._in_timeout = False
        c = self.last_command
        assert c is not None  # not timed out: a command was accepted (last_command_t is set with it)
        if c is not self._vector_of:
            v = (c.rudder_rad, c.stern_rad, c.bow_port_rad, c.bow_stbd_rad, c.prop_rpm)
            if v != self._values:  # a new command with the same set-points keeps the (never changed) vector
                self._vector = np.array(v)
                self._values = v
            self._vector_of = c
        return self._vector

    def status_frame(self, actuators: np.ndarray, t_s: float, extra_faults: int = 0) -> can.Message:
        """FIN_STATUS for the executed step: measured positions, faults since the last status, echoed counter."""
        return can.Message(arbitration_id=FIN_STATUS_ID, is_extended_id=False, dlc=8,
                           data=self.status_data(actuators, t_s, extra_faults), check=False)

    def status_data(self, actuators: np.ndarray, t_s: float, extra_faults: int = 0) -> bytes:
        """The data bytes of status_frame (same state change: the pending faults are reported and cleared);
        extra_faults: bits the node diagnoses itself (an actuator fault, sitl.faults)."""
        faults = self._faults_pending | extra_faults | (FAULT_TIMEOUT_NEUTRAL if self.timed_out(t_s) else 0)
        self._faults_pending = 0
        counter = self.last_command.counter if self.last_command is not None else 0
        if type(actuators) is np.ndarray and actuators.dtype is _F64:
            a = actuators.tolist()  # Python floats, as float() of each element
        else:
            a = [float(actuators[i]) for i in range(5)]
        return self.codec.status_data(a[0], a[1], a[2], a[3], a[4], faults, counter)

    def heartbeat_frame(self, t_s: float) -> can.Message | None:
        """FIN_HEARTBEAT when due (1 Hz by default)."""
        if t_s + 1e-9 < self._next_heartbeat_t:
            return None
        self._next_heartbeat_t += self.heartbeat_period_s
        if self.last_command is None:
            state = NodeState.BOOTING
        else:
            state = NodeState.TIMEOUT_NEUTRAL if self.timed_out(t_s) else NodeState.OK
        r = self.counters.rejected
        hb = FinHeartbeat(state, int(t_s), min(255, r["length"] + r["checksum"] + r["id"]), min(255, r["stale"]),
                          min(255, r["range"]), self._hb_counter)
        self._hb_counter = (self._hb_counter + 1) % 16
        return self.codec.encode_heartbeat(hb)
