"""The uploaded mission in AUTO (pure): waypoints with depth flown one after another by Line-of-Sight from
where each leg starts (eq. 24), then the homing item hands over to the homing-and-docking mission
(autopilot.mission.Mission), whose phases mark the homing and docking items reached. With no uploaded mission
AUTO is homing then docking, as before."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.gcs.mission_items import Docking, Homing, PlanStep, Waypoint
from autopilot.mission import Phase
from guidance.los import LosParams, LosState, los_step


@dataclass
class WaypointCommand:
    psi_d_rad: float
    depth_d_m: float
    seq: int


@dataclass
class Sequencer:
    los: LosParams
    default_accept_m: float
    steps: list[PlanStep] = field(default_factory=list)
    reached: list[int] = field(default_factory=list)  # seqs reached since the caller last emptied it
    finished: bool = False  # the last item was reached (a mission without a docking item ends in HOLD)
    _leg: np.ndarray | None = None
    _los: LosState = field(default_factory=LosState)
    _leg_seq: int | None = None

    def load(self, steps: list[PlanStep]) -> None:
        """The steps still to fly (the mission from its current item); a changed list restarts the leg."""
        if [s.seq for s in steps] != [s.seq for s in self.steps] or steps != self.steps:
            self.steps = list(steps)
            self._leg, self._leg_seq = None, None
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
        wp: Waypoint = cur.action
        target = np.array([wp.north_m, wp.east_m])
        if self._leg is None or self._leg_seq != cur.seq:
            self._leg = np.vstack([np.asarray(pos_ne, dtype=float), target])
            self._los, self._leg_seq = LosState(), cur.seq
        accept = wp.accept_radius_m if wp.accept_radius_m > 0 else self.default_accept_m
        out, self._los = los_step(self.los, self._leg, self._los, t, np.asarray(pos_ne, dtype=float))
        if out.done or float(np.hypot(*(target - pos_ne))) <= accept:
            self._advance()
            return self.step(t, pos_ne, phase)
        return WaypointCommand(out.psi_d_rad, wp.depth_m, cur.seq)

    def active_leg(self) -> tuple[np.ndarray, LosState] | None:
        """The waypoint leg being flown (start, waypoint) and its LoS state, or None."""
        return None if self._leg is None else (self._leg, self._los)
