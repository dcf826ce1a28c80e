"""The scenario's scheduled faults ([[faults]], `auv-sitl --fault`) applied to what the simulated vehicle does
and senses, pure: the world calls `water_command` / `measured` around the 6-DOF step, `sense` on each step's
sensor samples, and the fin node's status takes `node_faults`. The kinds are configs.scenario.FAULT_KINDS;
what the autopilot is expected to do about each is docs/faults.md."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from configs.scenario import FaultSpec, Scenario
from drivers.fin_codec import FAULT_ACTUATOR
from geometry.angles import wrap_pi
from sitl.sensors import DepthSample


class FaultInjector:
    """`active(t)` and the hooks; with no faults every hook returns its input unchanged."""

    def __init__(self, faults: tuple[FaultSpec, ...], hpa_per_m: float) -> None:
        self.faults = faults
        self.hpa_per_m = hpa_per_m
        self._stuck: dict[int, DepthSample] = {}  # depth_stuck: the sample it repeats, per fault

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> FaultInjector:
        d = scenario.sensors.depth
        return cls(scenario.faults, d.rho_kg_m3 * d.g_m_s2 / 100.0)

    def active(self, t_s: float) -> list[tuple[int, FaultSpec]]:
        return [(i, f) for i, f in enumerate(self.faults) if f.active(t_s)]

    # -- actuators --------------------------------------------------------------------------------------------
    def _acting(self, t_s: float, values: np.ndarray) -> tuple[list[tuple[int, FaultSpec]], np.ndarray]:
        """The faults active now, and a copy of values to change (values itself when none is active)."""
        act = self.active(t_s) if self.faults else []
        return act, (np.array(values, dtype=float) if act else values)

    def water_command(self, t_s: float, cmd: np.ndarray) -> np.ndarray:
        """The set-points the actuators and the water see, from the fin node's command (rad, rpm)."""
        act, out = self._acting(t_s, cmd)
        for _i, f in act:
            k = f.kind
            if k == "fin_jam":
                out[int(f.param("fin"))] = math.radians(f.param("angle_deg"))
            elif k == "fin_offset":
                out[int(f.param("fin"))] += math.radians(f.param("offset_deg"))
            elif k == "fin_loss":
                out[int(f.param("fin"))] = 0.0  # a fin that is gone makes no force at any angle
            elif k in ("prop_degraded", "prop_lost"):
                out[4] *= math.sqrt(f.param("thrust_factor")) if k == "prop_degraded" else 0.0  # thrust ~ n^2
        return out

    def measured(self, t_s: float, actual: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        """What the servos' encoders and the motor report, from the actual actuator state and the command."""
        act, out = self._acting(t_s, actual)
        for _i, f in act:
            k = f.kind
            if k == "fin_offset":
                out[int(f.param("fin"))] -= math.radians(f.param("offset_deg"))
            elif k == "fin_loss":
                out[int(f.param("fin"))] = cmd[int(f.param("fin"))]  # the servo turns and reports as commanded
            elif k == "prop_degraded" and f.param("thrust_factor") > 0.0:
                out[4] = actual[4] / math.sqrt(f.param("thrust_factor"))
            elif k in ("prop_degraded", "prop_lost"):
                out[4] = cmd[4]  # the motor spins; the thrust is gone
        return out

    def node_faults(self, t_s: float) -> int:
        """Extra FIN_STATUS fault bits (the fin node's own diagnosis)."""
        if not self.faults:
            return 0
        return FAULT_ACTUATOR if any(f.kind == "actuator_fault" for _i, f in self.active(t_s)) else 0

    # -- sensors ----------------------------------------------------------------------------------------------
    def sense(self, t_s: float, sensed):
        """The step's samples (a sitl.world.Sensed) as the faulty sensors deliver them."""
        act = self.active(t_s) if self.faults else []
        for i, f in act:
            k = f.kind
            rd = sensed.readings
            if k == "beacon_dead":
                sensed.ranges = [r for r in sensed.ranges if r.beacon_id != int(f.param("beacon"))]
            elif k == "acoustics_lost":
                sensed.ranges = []
                sensed.dock = replace(sensed.dock, report=None, usbl=None)
            elif k == "usbl_off":
                sensed.dock = replace(sensed.dock, usbl=None)
            elif k == "dvl_lost" and rd.dvl is not None:
                nan = math.nan
                sensed.readings = replace(rd, dvl=replace(rd.dvl, velocity_body_m_s=(nan, nan, nan), valid=False,
                                                          altitude_m=nan))
            elif k == "depth_stuck" and rd.depth is not None:
                held = self._stuck.setdefault(i, rd.depth)
                sensed.readings = replace(rd, depth=replace(held, time_s=rd.depth.time_s))
            elif k == "depth_bias" and rd.depth is not None:
                b = f.param("bias_m")
                sensed.readings = replace(rd, depth=replace(rd.depth, pressure_hpa=rd.depth.pressure_hpa
                                                            + b * self.hpa_per_m, depth_m=rd.depth.depth_m + b))
            elif k == "heading_step" and rd.ahrs is not None:
                y = rd.ahrs.yaw_rad + math.radians(f.param("step_deg"))
                sensed.readings = replace(rd, ahrs=replace(rd.ahrs, yaw_rad=wrap_pi(y)))
        return sensed
