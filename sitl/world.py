"""Everything the simulator steps, without any I/O: the 6-DOF vehicle, the ocean current, the LBL network, the
vehicle's sensors, the drifting dock (its nodes, reports and USBL) and the docking judge. One `sense(t)` and
one `advance(command)` per step; deterministic for a scenario seed (each component its own random stream)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from configs.scenario import Scenario
from sitl.dock import DockPlatform, DockStep
from sitl.faults import FaultInjector
from sitl.judge import DockingJudge, JudgeResult
from sitl.lbl import LblNetwork, LblRange
from sitl.ocean import OceanCurrent
from sitl.sensors import SensorReadings, SensorSuite
from sitl.vehicle.dynamics import N_STATE, Environment, SixDofModel


@dataclass(slots=True)
class Sensed:
    """What the vehicle's sensors and the acoustic network deliver at one step (no truth)."""

    t_s: float
    readings: SensorReadings
    ranges: list[LblRange]
    dock: DockStep
    position_fix: tuple[float, float, float] | None = None  # (north, east, sigma_m): the start's prior


class World:
    """The simulated sea and vehicle. `x` is the true 17-state (nu, eta, actuators); the actuator part holds
    the angles the water sees, which differ from what the servos report (`measured_actuators`) by the plant's
    fin offsets."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.dt = scenario.run.step_s
        plant = scenario.plant
        self.model = SixDofModel(plant.apply(scenario.vehicle.config))
        # a fin offset: the servo drives to command + offset (what the water sees) and reports the angle less
        # the offset (what its encoder reads); None keeps the nominal arithmetic untouched
        self._fin_offset = np.array([*plant.fin_offset_rad, 0.0]) if any(plant.fin_offset_rad) else None
        self.ocean = OceanCurrent.from_scenario(scenario)
        self.lbl = LblNetwork.from_scenario(scenario)
        self.sensors = SensorSuite.from_scenario(scenario)
        self.dock = DockPlatform.from_scenario(scenario)
        self.judge = DockingJudge.from_scenario(scenario)
        self.faults = FaultInjector.from_scenario(scenario)
        self._has_faults = bool(scenario.faults)
        self._last_command = np.zeros(5)
        v = scenario.vehicle
        self.x = self.model.trim_state(v.speed_m_s, depth_m=v.depth_m, psi_rad=v.heading_rad)
        self.x[6], self.x[7] = v.north_m, v.east_m
        self.x[16] = v.propeller_rpm
        self.step_index = 0
        self.current_ned = self.ocean.update(0.0)
        self._env = Environment(self.current_ned, np.zeros(6))
        self.result: JudgeResult | None = None
        self.last_dock: DockStep | None = None
        # the position prior, sent with the first step: the true start plus an error of the stated sigma
        self.prior: tuple[float, float, float] | None = None
        if v.prior_sigma_m > 0.0:
            e = scenario.rng("prior").standard_normal(2) * v.prior_sigma_m
            self.prior = (v.north_m + float(e[0]), v.east_m + float(e[1]), v.prior_sigma_m)

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt

    def sense(self) -> Sensed:
        """Advance the environment to the current step time and take the sensor samples due now."""
        t = self.step_index * self.dt
        x = self.x
        pos = x[6:9]
        self.current_ned = self.ocean.update(t)
        dock = self.dock.update(t, pos)
        self.last_dock = dock
        self.lbl.set_beacon_positions(dock.beacons_ned)
        ranges = self.lbl.update(t, pos)
        readings = self.sensors.update(t, x, self.current_ned)
        s = Sensed(t, readings, ranges, dock, self.prior if self.step_index == 0 else None)
        return self.faults.sense(t, s) if self._has_faults else s

    def advance(self, actuator_command: np.ndarray) -> JudgeResult | None:
        """Integrate one step with the given actuator set-points, then let the judge look at the result."""
        self._env.current_ned_m_s = self.current_ned
        if self._has_faults:
            self._last_command = actuator_command
            actuator_command = self.faults.water_command(self.t_s, actuator_command)
        if self._fin_offset is not None:
            actuator_command = actuator_command + self._fin_offset
        self.x = self.model.step(self.x, actuator_command, self._env, self.dt)
        if not math.isfinite(sum(self.x.tolist())):
            raise FloatingPointError(f"the vehicle state diverged at t = {self.t_s:.2f} s")
        self.step_index += 1
        if self.result is None and self.last_dock is not None:
            self.result = self.judge.update(self.t_s, self.x, self.last_dock.pose)
        return self.result

    def measured_actuators(self) -> np.ndarray:
        """The fin and propeller positions the fin node measures and reports (x[12:17] less the offsets, as
        the scheduled faults let the encoders see them)."""
        m = self.x[12:17] if self._fin_offset is None else self.x[12:17] - self._fin_offset
        return self.faults.measured(self.t_s, m, self._last_command) if self._has_faults else m

    def truth_row(self, command: np.ndarray) -> list[float]:
        """One truth-log row: t, x (17), command (5), current (3), dock pose (north, east, down, heading)."""
        return truth_row(*self.truth_parts(command))

    def truth_parts(self, command: np.ndarray) -> tuple:
        """What truth_row is made of, taken now and turned into the row later (`truth_row(*parts)`), so that the
        conversion can wait until the process is idle: the time, a copy of the state, the command and current
        arrays and the (immutable) dock pose. The current is not copied: sense() replaces the array, never
        changes it; neither may the caller change `command` in place before the row is made."""
        d = self.last_dock
        return (self.step_index * self.dt, self.x.copy(), command, self.current_ned,
                d.pose if d is not None else None)


TRUTH_COLUMNS = (["t_s"] + [f"x{i}" for i in range(N_STATE)] + ["cmd_rudder_rad", "cmd_stern_rad", "cmd_bow_port_rad",
                 "cmd_bow_stbd_rad", "cmd_prop_rpm", "current_n", "current_e", "current_d", "dock_n", "dock_e",
                 "dock_d", "dock_heading_rad"])


def truth_row(t_s: float, x: np.ndarray, command: np.ndarray, current_ned: np.ndarray, pose) -> list[float]:
    """World.truth_row from World.truth_parts."""
    dock = [pose.north_m, pose.east_m, pose.down_m, pose.heading_rad] if pose is not None else [math.nan] * 4
    return [t_s, *x.tolist(), *command.tolist(), *current_ned.tolist(), *dock]
