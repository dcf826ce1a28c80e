"""Heading and depth control: design models (eqs. 11, 12) and the SMC, HOSMC and SDRE-HOSMC laws."""
from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.control.design_model import DesignModel, Subsystem
from configs.control import LAWS, ControlConfig
from configs.vehicle import VehicleConfig

if TYPE_CHECKING:
    from autopilot.control.hosmc import SuperTwistingControl
    from autopilot.control.sdre_hosmc import SdreHosmc
    from autopilot.control.smc import SlidingModeControl


def make_law(name: str, subsystem: Subsystem | str, vehicle: VehicleConfig,
             control: ControlConfig) -> SlidingModeControl | SuperTwistingControl | SdreHosmc:
    """Build one control law for one subsystem from the vehicle and control files."""
    from autopilot.control.hosmc import SuperTwistingControl
    from autopilot.control.sdre_hosmc import SdreHosmc
    from autopilot.control.smc import SlidingModeControl

    if name not in LAWS:
        raise ValueError(f"unknown control law {name!r}; choose one of {', '.join(LAWS)}")
    sub = Subsystem(subsystem)
    g = control.heading if sub is Subsystem.HEADING else control.depth
    model = DesignModel(vehicle, sub)
    fin_max = vehicle.fin_max_rad
    if name.startswith("smc_"):
        return SlidingModeControl(model, g.poles, g.smc_k_rad, g.smc_phi, name[4:], fin_max,
                                  control.min_speed_m_s, control.speed_bin_m_s)
    if name == "hosmc":
        return SuperTwistingControl(model, g.poles, g.st_k1, g.st_k2, fin_max, control.min_speed_m_s,
                                    control.speed_bin_m_s)
    return SdreHosmc(model, g.sdre_q, g.sdre_r, g.sdre_k1, g.sdre_k2, fin_max, control.min_speed_m_s)
