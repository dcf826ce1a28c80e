"""Fin and propeller actuator dynamics: saturation, first-order lag and rate limit."""
from __future__ import annotations

import numpy as np

from configs.vehicle import VehicleConfig

# Actuator vector order, shared with the CAN fin node: rudder, stern plane, port bow, starboard bow (rad), rpm.
ACTUATORS = ("rudder_rad", "stern_rad", "bow_port_rad", "bow_stbd_rad", "prop_rpm")


class ActuatorModel:
    """delta_dot = clip((sat(delta_cmd) - delta) / T, -rate, rate) for each actuator."""

    def __init__(self, cfg: VehicleConfig) -> None:
        self.limit = np.array([cfg.fin_max_rad] * 4 + [cfg.prop_max_rpm])
        self.inv_lag = 1.0 / np.array([cfg.fin_lag_s] * 4 + [cfg.prop_lag_s])
        self.rate = np.array([cfg.fin_rate_rad_s] * 4 + [cfg.prop_rate_rpm_s])

    def saturate(self, command: np.ndarray) -> np.ndarray:
        return np.clip(command, -self.limit, self.limit)

    def derivative(self, state: np.ndarray, command_sat: np.ndarray) -> np.ndarray:
        """Rate of the actuator states for an already saturated command."""
        return np.clip((command_sat - state) * self.inv_lag, -self.rate, self.rate)
