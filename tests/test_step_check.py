"""autopilot.nav.step_check: a reading that steps where its rate sensor saw nothing is re-referenced; a turn, a
drift, a frozen reading and a wild sample are not steps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.nav.step_check import StepCheck
from geometry.angles import wrap_pi

DT = 0.02  # the AHRS's 50 Hz
SIGMA = math.radians(0.5)  # its heading noise
GATE = math.radians(4.0)


def heading_check() -> StepCheck:
    return StepCheck(GATE, 5, 1.0, angle=True)


def fly(check: StepCheck, truth: np.ndarray, rate: float, error: np.ndarray, seed: int = 1):
    """Feed truth + error + noise at 50 Hz with the gyro's rate; returns the outputs and the steps found."""
    rng = np.random.default_rng(seed)
    outs, steps = [], []
    for k, (x, e) in enumerate(zip(truth, error)):
        out, step = check.update(k * DT, float(wrap_pi(x + e + SIGMA * rng.standard_normal())), rate)
        outs.append(out)
        if step is not None:
            steps.append((k, step))
    return np.array(outs), steps


def test_a_noisy_steady_turn_is_no_step():
    rate = math.radians(10.0)  # a hard turn, through +-pi many times
    truth = rate * DT * np.arange(20_000)
    check = heading_check()
    outs, steps = fly(check, truth, rate, np.zeros_like(truth))
    assert steps == [] and check.steps == 0 and check.outliers == 0 and check.offset == 0.0
    assert np.abs(wrap_pi(outs - truth)).max() < 5 * SIGMA  # the readings themselves


def test_a_heading_step_is_found_in_the_confirm_samples_and_re_referenced():
    truth = math.radians(30.0) + math.radians(2.0) * DT * np.arange(1000)
    error = np.where(np.arange(1000) >= 400, math.radians(10.0), 0.0)
    check = heading_check()
    outs, steps = fly(check, truth, math.radians(2.0), error)
    assert len(steps) == 1 and steps[0][0] == 405  # the step's sample and 5 within the gate after it
    assert math.degrees(check.offset) == pytest.approx(10.0, abs=1.5)
    # the step never reaches the output: before, while suspect (carried by the gyro) and after (re-referenced)
    assert np.degrees(np.abs(wrap_pi(outs - truth))).max() < 3.0


def test_a_step_back_clears_the_offset_across_the_wrap():
    truth = math.radians(178.0) + np.zeros(1000)
    error = np.where((np.arange(1000) >= 300) & (np.arange(1000) < 700), math.radians(25.0), 0.0)  # past +-180
    check = heading_check()
    outs, steps = fly(check, truth, 0.0, error)
    assert [k for k, _ in steps] == [305, 705] and check.steps == 2
    assert math.degrees(steps[0][1]) == pytest.approx(25.0, abs=1.5)
    assert math.degrees(steps[1][1]) == pytest.approx(-25.0, abs=1.5)
    assert abs(math.degrees(check.offset)) < 1.5
    assert np.degrees(np.abs(wrap_pi(outs - truth))).max() < 3.0


def test_a_wild_sample_is_dropped_not_taken_for_a_step():
    truth = math.radians(-60.0) + np.zeros(600)
    error = np.zeros(600)
    error[200] = math.radians(40.0)  # one sample
    error[400:403] = math.radians(-15.0)  # three
    check = heading_check()
    outs, steps = fly(check, truth, 0.0, error)
    assert steps == [] and check.outliers == 2 and check.offset == 0.0
    assert np.degrees(np.abs(wrap_pi(outs - truth))).max() < 2.5  # neither reached the output


def test_a_frozen_or_drifting_depth_is_no_step():
    """A stuck pressure sensor while the DVL says the vehicle dives at 0.3 m/s changes 3 cm a sample from the
    prediction: under the gate (that is the stuck check's business, supervision.SensorSupervisor)."""
    check = StepCheck(0.15, 5, 1.0)
    for k in range(500):
        _out, step = check.update(0.1 * k, 12.0, 0.3)
        assert step is None
    for k in range(500, 1000):  # a bias that grows 1 cm/s
        _out, step = check.update(0.1 * k, 12.0 + 0.01 * 0.1 * (k - 500), 0.0)
        assert step is None
    assert check.steps == 0 and check.offset == 0.0


def test_a_depth_step_is_found_and_the_output_stays_on_the_true_depth():
    rng = np.random.default_rng(4)
    check = StepCheck(0.15, 5, 1.0)
    true_depth = 8.0 + 0.2 * 0.1 * np.arange(400)  # diving at 0.2 m/s, 10 Hz
    found = None
    for k, z in enumerate(true_depth):
        out, step = check.update(0.1 * k, float(z + (0.3 if k >= 100 else 0.0) + 0.02 * rng.standard_normal()), 0.2)
        if step is not None:
            found = (k, step)
        assert abs(out - z) < 0.1
    assert found is not None and found[0] == 105 and found[1] == pytest.approx(0.3, abs=0.07)


def test_no_rate_restarts_the_check_and_a_zero_gate_turns_it_off():
    check = StepCheck(0.15, 5, 1.0)
    check.update(0.0, 5.0, 0.0)
    out, step = check.update(0.1, 7.0, None)  # no DVL: nothing to compare with
    assert (out, step) == (7.0, None)
    off = StepCheck(0.0, 5, 1.0)
    for k in range(20):
        out, step = off.update(0.1 * k, 5.0 + (3.0 if k >= 5 else 0.0), 0.0)
        assert step is None and out == 5.0 + (3.0 if k >= 5 else 0.0)
    gap = StepCheck(0.15, 5, 1.0)
    gap.update(0.0, 5.0, 0.0)
    assert gap.update(5.0, 9.0, 0.0) == (9.0, None)  # 5 s without a sample: a restart, not a step


@pytest.mark.parametrize("fault, prefix", [("heading_step@8:step_deg=-12", "AHRS heading stepped -1"),
                                           ("depth_bias@8:bias_m=0.4", "depth reading stepped +0.")])
def test_the_autopilot_flies_on_the_re_referenced_reading(fault, prefix):
    """In the tick (autopilot.core), in process: the step is found within its 5 samples and the heading and
    depth the autopilot uses stay on the truth across it (the reading itself is 12 deg / 0.4 m off)."""
    from dataclasses import replace

    from configs.scenario import load_scenario, parse_fault
    from harness.inproc import run_scenario

    sc = load_scenario()
    sc = replace(sc, faults=(parse_fault(fault),), run=replace(sc.run, time_limit_s=20.0),
                 judge=replace(sc.judge, time_limit_s=20.0))
    worst = [0.0, 0.0]

    def probe(world, ap, out):
        if world.t_s > 6.0 and ap.last_att is not None and ap.last_depth_m is not None:
            worst[0] = max(worst[0], abs(math.degrees(wrap_pi(ap.last_att.yaw_rad - world.x[11]))))
            worst[1] = max(worst[1], abs(ap.last_depth_m - world.x[8]))

    res = run_scenario(sc, probe=probe, truth=False)
    found = [t for t, e in res["events"] if e.startswith(prefix)]
    assert len(found) == 1 and 8.0 < found[0] <= 8.6, res["events"]
    assert worst[0] < 3.0 and worst[1] < 0.12, worst  # the AHRS's noise and turn-on bias, the depth's noise
