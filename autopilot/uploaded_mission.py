"""The uploaded mission in AUTO (pure): waypoints with depth flown one after another by Line-of-Sight from
where each leg starts (eq. 24), then the homing item hands over to the homing-and-docking mission
(autopilot.homing_docking.Mission), whose phases mark the homing and docking items reached. A loiter item is flown to
like a waypoint, then circled for its time (guidance.los.orbit_heading); a change of speed holds for the legs
after it. With no uploaded mission AUTO is homing then docking, as before."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.gcs.mission_items import (
    ChangeSpeed,
    Docking,
    Homing,
    Loiter,
    PlanStep,
    Waypoint,
)
from autopilot.homing_docking import Phase
from guidance.los import LosParams, LosState, los_step, orbit_heading, orbit_lookahead


@dataclass
class WaypointCommand:
    psi_d_rad: float
    depth_d_m: float
    seq: int
    speed_m_s: float | None = None  # through the water, from the last change of speed (None: the cruise speed)


@dataclass
class Sequencer:
    los: LosParams
    default_accept_m: float
    default_loiter_radius_m: float  # [mission] loiter_radius_m
    steps: list[PlanStep] = field(default_factory=list)
    speed_m_s: float | None = None  # the last DO_CHANGE_SPEED's (None: cruise)
    reached: list[int] = field(default_factory=list)  # seqs reached since the caller last emptied it
    finished: bool = False  # the last item was reached (a mission without a docking item ends in HOLD)
    _leg: np.ndarray | None = None
    _los: LosState = field(default_factory=LosState)
    _leg_seq: int | None = None
    _loiter_until: float | None = None  # the current loiter item's end (s), once it is reached

    def load(self, steps: list[PlanStep]) -> None:
        """The steps still to fly (the mission from its current item); a changed list restarts the leg."""
        if [s.seq for s in steps] != [s.seq for s in self.steps] or steps != self.steps:
            self.steps = list(steps)
            self._leg, self._leg_seq = None, None
            self._loiter_until = None
            self.finished = False

    @property
    def active(self) -> bool:
        return bool(self.steps)

    def current(self) -> PlanStep | None:
        return self.steps[0] if self.steps else None

    def _advance(self) -> None:
        done = self.steps.pop(0)
        self.reached.append(done.seq)
        self._leg, self._leg_seq = None, None
        self._loiter_until = None
        if not self.steps:
            self.finished = True

    def step(self, t: float, pos_ne: np.ndarray, phase: Phase) -> WaypointCommand | None:
        """The set-points while a waypoint is the current item; None when the current item is homing or
        docking (the Mission steers) or nothing is left. `phase` is the Mission's, so the homing item is reached
        when the Mission starts docking and the docking item when it arrives."""
        cur = self.current()
        if cur is None:
            return None
        if isinstance(cur.action, Homing):
            if phase in (Phase.DOCKING, Phase.ARRIVED):
                self._advance()
                return self.step(t, pos_ne, phase)
            return None
        if isinstance(cur.action, Docking):
            if phase is Phase.ARRIVED:
                self._advance()
            return None
        if isinstance(cur.action, ChangeSpeed):
            self.speed_m_s = cur.action.speed_m_s
            self._advance()
            return self.step(t, pos_ne, phase)
        wp: Waypoint | Loiter = cur.action
        target = np.array([wp.north_m, wp.east_m])
        if self._loiter_until is not None:  # circling the loiter point
            if t >= self._loiter_until:
                self._advance()
                return self.step(t, pos_ne, phase)
            radius = wp.radius_m if isinstance(wp, Loiter) and wp.radius_m > 0 else self.default_loiter_radius_m
            look = orbit_lookahead(self.los.lookahead_m, radius)
            return WaypointCommand(orbit_heading(pos_ne, target, radius, look), wp.depth_m, cur.seq, self.speed_m_s)
        if self._leg is None or self._leg_seq != cur.seq:
            self._leg = np.vstack([np.asarray(pos_ne, dtype=float), target])
            self._los, self._leg_seq = LosState(), cur.seq
        accept = wp.accept_radius_m if isinstance(wp, Waypoint) and wp.accept_radius_m > 0 else self.default_accept_m
        out, self._los = los_step(self.los, self._leg, self._los, t, np.asarray(pos_ne, dtype=float))
        if out.done or float(np.hypot(*(target - pos_ne))) <= accept:
            if isinstance(wp, Loiter):  # there: circle it for its time
                self._loiter_until = t + wp.time_s
                return self.step(t, pos_ne, phase)
            self._advance()
            return self.step(t, pos_ne, phase)
        return WaypointCommand(out.psi_d_rad, wp.depth_m, cur.seq, self.speed_m_s)

    def resume(self) -> None:
        """AUTO again after a pause (HOLD, GUIDED, a cleared failsafe): the current item's leg starts afresh from
        where the vehicle is, as ArduPilot resumes a mission; the old leg's start lies wherever the pause began
        (HOLD circles, so up to 80 m from it), and its line of sight would fly the vehicle back onto that line
        first. A loiter in progress keeps its end time."""
        self._leg = None

    def active_leg(self) -> tuple[np.ndarray, LosState] | None:
        """The waypoint leg being flown (start, waypoint) and its LoS state, or None."""
        return None if self._leg is None else (self._leg, self._los)
