"""The issue's must-show figures of the controller comparison (paper Figs. 1-3), on the benchmark's own
scenario: nonlinear 6-DOF truth with +-20 % derivative errors, fin lag and rate limit, 0.2 m/s current and a
constant bias moment, 50 Hz control. No timing here (that lives in benchmarks/)."""
from __future__ import annotations

import pytest

from autopilot.control.design_model import Subsystem
from benchmarks.controllers import load_scenario, metrics, perturbed_truth, simulate_step
from configs.control import load_control

SMC = ("smc_sign", "smc_sat", "smc_tanh")


@pytest.fixture(scope="module")
def figures(vehicle):
    sc = load_scenario()
    control = load_control()
    truth = perturbed_truth(vehicle, sc.seed, sc.spread)
    out = {}
    for ch in (Subsystem.HEADING, Subsystem.DEPTH):
        out[ch] = {law: metrics(simulate_step(law, ch, sc, vehicle, truth, control), ch, sc)
                   for law in SMC + ("sdre_hosmc",)}
    return out

@pytest.mark.slow
@pytest.mark.parametrize("ch", [Subsystem.HEADING, Subsystem.DEPTH])
def test_sdre_hosmc_removes_chattering(figures, ch):
    f = figures[ch]
    assert f["sdre_hosmc"]["fin_tv_deg_per_s"] <= 0.10 * f["smc_sign"]["fin_tv_deg_per_s"]
    assert f["smc_sign"]["fin_hf_power_fraction"] > 0.5  # sign switching chatters above 1 Hz
    assert f["sdre_hosmc"]["fin_hf_power_fraction"] < 0.2

@pytest.mark.slow
@pytest.mark.parametrize("ch", [Subsystem.HEADING, Subsystem.DEPTH])
def test_sdre_hosmc_tracks_as_well_as_the_best_smc(figures, ch):
    f = figures[ch]
    best = min(f[law]["iae"] for law in SMC)
    assert f["sdre_hosmc"]["iae"] <= 1.10 * best
@pytest.mark.slow
def test_sdre_hosmc_steady_state_error_under_constant_disturbance(figures):
    assert figures[Subsystem.HEADING]["sdre_hosmc"]["steady_state_error"] <= 0.5  # deg
    assert figures[Subsystem.DEPTH]["sdre_hosmc"]["steady_state_error"] <= 0.05  # m
    # the boundary-layer SMC keeps an offset under the same disturbance (the reason for HOSMC)
    assert figures[Subsystem.HEADING]["smc_tanh"]["steady_state_error"] > 0.5
    for ch in figures:
        assert figures[ch]["sdre_hosmc"]["max_fin_deg"] <= 20.0 + 1e-9

@pytest.mark.slow
@pytest.mark.parametrize("ch", [Subsystem.HEADING, Subsystem.DEPTH])
def test_sdre_hosmc_removes_chattering_with_the_sitl_sensor_noise(vehicle, ch):
    """The comparison as flown: the SITL's sensor noise on the measured states, through the autopilot's motion
    filter. SDRE-HOSMC's fin total variation stays under a tenth of SMC-sign's (0.08 measured in both)."""
    from benchmarks.controllers import sitl_noise

    sc, control = load_scenario(), load_control()
    truth = perturbed_truth(vehicle, sc.seed, sc.spread)
    noise = sitl_noise(sc.seed)
    tv = {law: metrics(simulate_step(law, ch, sc, vehicle, truth, control, noise=noise), ch, sc)["fin_tv_deg_per_s"]
          for law in ("smc_sign", "sdre_hosmc")}
    assert tv["sdre_hosmc"] <= 0.10 * tv["smc_sign"]
    assert tv["sdre_hosmc"] < 3.0  # and it moves the fin a few degrees per second at most
