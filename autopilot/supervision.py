"""Fin supervision and failsafes, pure: the loop feeds status frames and health figures, these decide."""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

from geometry.angles import wrap_pi


@dataclass
class FinSupervisor:
    """Fin fault when no FIN_STATUS arrives for status_timeout_s, a measured fin stays more than mismatch_rad
    from its command for mismatch_s (allowing for the lag and rate limit of the servos), or the node reports an
    actuator fault (FIN_STATUS fault_actuator, `actuator_fault_bit`)."""

    status_timeout_s: float
    mismatch_rad: float
    mismatch_s: float
    last_status_t: float | None = None
    mismatch_since: float | None = None
    fault: str | None = None
    actuator_fault_bit: int = 1 << 3  # configs/fins.dbc FIN_STATUS fault_actuator
    # the rudder's effect (on_steering): full rudder of one sign for steer_check_s at steerage way (at least
    # steer_min_speed_m_s through the water) must turn the heading steer_min_turn_rad its way (0 s: off)
    steer_check_s: float = 0.0
    steer_min_turn_rad: float = 0.0
    rudder_sign: float = 1.0  # sign of Ndr: a positive rudder's yaw moment
    fin_max_rad: float = math.inf
    steer_min_speed_m_s: float = 0.7
    _steer_since: float | None = None
    _steer_trace: collections.deque[tuple[float, float]] = field(default_factory=collections.deque)
    _steer_side: float = 0.0
    _steer_turned: float = 0.0
    _steer_yaw: float = 0.0

    def on_status(self, t_s: float, measured: tuple[float, float, float, float], commanded: tuple[float, ...],
                  node_faults: int) -> None:
        self.last_status_t = t_s
        if node_faults & self.actuator_fault_bit and self.fault is None:
            self.fault = "the fin node reports an actuator fault"
        worst = max(abs(m - c) for m, c in zip(measured, commanded))
        if worst > self.mismatch_rad:
            if self.mismatch_since is None:
                self.mismatch_since = t_s
            elif t_s - self.mismatch_since >= self.mismatch_s and self.fault is None:
                self.fault = f"fin position mismatch {math.degrees(worst):.1f} deg for {self.mismatch_s:.1f} s"
        else:
            self.mismatch_since = None

    def on_steering(self, t_s: float, rudder_cmd_rad: float, yaw_rad: float, water_speed_m_s: float,
                    prop_speed_m_s: float = math.inf) -> None:
        """A rudder that does nothing: a lost fin (free, broken off) or a servo that turns with no blade on it
        still reports the commanded angle, so the mismatch check cannot see it; its effect is missing instead.
        Full rudder of one sign held for steer_check_s at steerage way must have turned the heading
        steer_min_turn_rad its way over the last half of that time (the first half lets a turn the other way
        reverse: the yaw rate takes ~5 s to change sign). In the default mission the rudder stays saturated
        at most 6.6 s, turning the vehicle 3.4 deg/s its way, and 60 s in the loiter mission of
        tests/test_gcs_raw.py at 0.55-0.9 m/s turning 2.7-3.2 deg/s; with the rudder lost (`fin_loss` fin 0) it
        stayed saturated 537 s, turning it 0.6 deg/s at most. The propeller must drive the vehicle ahead at
        steerage way too (`prop_speed_m_s`: the straight-run speed of its command): the fin terms carry the
        propeller factor (Healey & Lienard), so braking astern takes the rudder's authority away, and a GUIDED
        braking at 0.7 m/s with -470 rpm turned 4.8 deg in 5 s of full rudder, a lost rudder's figure."""
        if self.steer_check_s <= 0.0:
            return
        side = math.copysign(1.0, rudder_cmd_rad)
        if (abs(rudder_cmd_rad) < 0.9 * self.fin_max_rad or water_speed_m_s < self.steer_min_speed_m_s
                or prop_speed_m_s < self.steer_min_speed_m_s):
            self._steer_since = None
            return
        if self._steer_since is None or side != self._steer_side:
            self._steer_since, self._steer_side, self._steer_turned = t_s, side, 0.0
            self._steer_trace.clear()
        else:  # along the way the rudder pushes (the sign of its yaw moment)
            self._steer_turned += wrap_pi(yaw_rad - self._steer_yaw) * side * self.rudder_sign
        self._steer_yaw = yaw_rad
        trace = self._steer_trace
        trace.append((t_s, self._steer_turned))
        half = 0.5 * self.steer_check_s
        while len(trace) > 1 and trace[1][0] <= t_s - half:
            trace.popleft()
        held = t_s - self._steer_since
        turned = self._steer_turned - trace[0][1]  # over the last half of the check time
        if held >= self.steer_check_s and turned < self.steer_min_turn_rad and self.fault is None:
            self.fault = (f"rudder without effect: full rudder for {held:.0f} s, the heading turned "
                          f"{math.degrees(turned):+.1f} deg its way in the last {half:.0f} s")

    def check(self, t_s: float, started_s: float) -> str | None:
        if self.fault is None:
            ref = self.last_status_t if self.last_status_t is not None else started_s
            if t_s - ref > self.status_timeout_s:
                self.fault = f"no FIN_STATUS for {t_s - ref:.2f} s (CAN or fin node silent)"
        return self.fault


@dataclass
class SensorSupervisor:
    """Faults the sensors cannot report themselves, from the samples (pure):

    - a stuck depth sensor: a real pressure sensor's reading moves with its noise (a few hPa here, one in
      2**24 of full scale on a 24-bit converter), so `stuck_samples` new samples in a row with the very same
      value mean a frozen sensor or converter;
    - lost propulsion: the DVL's speed over ground along the hull stays below `prop_ratio` of the speed
      through the water that the surge model predicts from the commanded propeller speed (which includes the
      acceleration from rest) for `prop_s`, while that prediction is above `prop_min_speed_m_s`. Over ground,
      not through the water: the navigation filter would take a missing speed for a current against the
      vehicle. A current of up to (1 - prop_ratio) of the cruise speed against the vehicle is not taken for a
      loss; a fouled propeller at half thrust gives ~0.7 of the speed and is no fault either: the mission
      goes on, slower."""

    stuck_samples: int
    prop_ratio: float
    prop_s: float
    prop_min_speed_m_s: float = 0.3
    _last_p: float | None = None
    _same: int = 0
    _slow_since: float | None = None
    depth_fault: str | None = None
    prop_fault: str | None = None

    def on_pressure(self, p_hpa: float) -> bool:
        """A new depth sample; True if its value differs from the last one."""
        moved = p_hpa != self._last_p
        self._same = 0 if moved else self._same + 1
        self._last_p = p_hpa
        if self._same + 1 >= self.stuck_samples and self.depth_fault is None:
            self.depth_fault = f"depth sensor stuck: {self._same + 1} samples at {p_hpa:.2f} hPa"
        return moved

    def on_speed(self, t_s: float, u_ground_m_s: float, u_model_m_s: float) -> None:
        if u_model_m_s > self.prop_min_speed_m_s and u_ground_m_s < self.prop_ratio * u_model_m_s:
            if self._slow_since is None:
                self._slow_since = t_s
            elif t_s - self._slow_since >= self.prop_s and self.prop_fault is None:
                self.prop_fault = (f"propulsion lost: {u_ground_m_s:.2f} m/s over ground against "
                                   f"{u_model_m_s:.2f} m/s expected, for {self.prop_s:.0f} s")
        else:
            self._slow_since = None


# failsafes after which the vehicle cannot steer safely: SURFACE then stops (Autopilot._crash_stop) and rises
# on its reserve of buoyancy. With a fin that does not follow, driving ahead makes the vehicle circle (a jammed
# rudder) or dive (a jammed plane). (A stuck depth sensor is not among them: the depth is dead-reckoned from
# the DVL and SURFACE steers on that.)
STEERLESS = ("fin",)


@dataclass
class Failsafes:
    """Latching failsafe conditions with their configured actions."""

    nav_silence_s: float
    nav_sigma_m: float
    max_depth_m: float
    actions: dict[str, str]
    active: dict[str, str] = field(default_factory=dict)  # name -> reason

    def evaluate(self, *, nav_initialised: bool, since_range_s: float, nav_sigma_m: float, depth_m: float | None,
                 fin_fault: str | None, depth_fault: str | None = None,
                 prop_fault: str | None = None) -> list[tuple[str, str, str]]:
        """New failsafes as (name, action, reason)."""
        new: list[tuple[str, str, str]] = []

        def trip(name: str, reason: str) -> None:
            if name not in self.active:
                self.active[name] = reason
                new.append((name, self.actions[name], reason))

        if nav_initialised and since_range_s > self.nav_silence_s:
            trip("nav", f"navigation lost: no accepted LBL range for {since_range_s:.0f} s")
        elif nav_initialised and nav_sigma_m > self.nav_sigma_m:
            trip("nav", f"navigation lost: position sigma {nav_sigma_m:.1f} m")
        if fin_fault is not None:
            trip("fin", f"fin fault: {fin_fault}")
        if depth_fault is not None:
            trip("depth_sensor", depth_fault)
        elif depth_m is not None and depth_m > self.max_depth_m:
            trip("depth", f"depth limit: {depth_m:.1f} m > {self.max_depth_m:.1f} m")
        if prop_fault is not None:
            trip("propulsion", prop_fault)
        return new
