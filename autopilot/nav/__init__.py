"""Navigation: LBL trilateration, the position/current EKF, the dock's pose and USBL fixes. Pure numpy; the
parameters come from configs/navigation.toml through configs.navigation (plain keyword arguments:
`LblEkf(EkfParams(**cfg.ekf))`, `DockEstimator(DockParams(**cfg.dock))`); autopilot.nav imports no configs."""
from __future__ import annotations

from autopilot.nav.dock_estimator import DockEstimate, DockEstimator, DockParams, UsblPosition, usbl_relative
from autopilot.nav.ekf import EkfParams, LblEkf, NavHealth, RangeResult, body_to_ned, water_speed_from_rpm
from autopilot.nav.trilateration import TrilaterationResult, trilaterate

__all__ = [
    "DockEstimate",
    "DockEstimator",
    "DockParams",
    "EkfParams",
    "LblEkf",
    "NavHealth",
    "RangeResult",
    "TrilaterationResult",
    "UsblPosition",
    "body_to_ned",
    "trilaterate",
    "usbl_relative",
    "water_speed_from_rpm",
]
