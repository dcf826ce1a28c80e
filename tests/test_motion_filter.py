"""autopilot.nav.motion_filter (what the laws are given of the motion) and the fin activity of the report."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.nav.motion_filter import MotionFilter, MotionFilterParams
from harness.report import fin_activity, fin_activity_by_phase

P = MotionFilterParams(heading_gain_1_s=0.5, pitch_gain_1_s=0.5, depth_gain_1_s=0.5, velocity_tau_s=0.5,
                       rate_tau_s=0.25, max_step_s=0.5)
DT = 0.02


def _turn(n: int, r0: float, bias: float = 0.0, seed: int = 1, psi0: float = 0.0):
    """A steady turn at r0 with the AHRS's noise (0.5 deg heading, 0.05 deg/s gyro), filtered."""
    rng = np.random.default_rng(seed)
    f = MotionFilter(P)
    errs, raw, rates = [], [], []
    for k in range(n):
        t = k * DT
        psi = psi0 + r0 * t
        meas = psi + math.radians(0.5) * rng.standard_normal()
        r = r0 + bias + math.radians(0.05) * rng.standard_normal()
        est = f.update(t, 0.0, 0.0, (meas + math.pi) % (2 * math.pi) - math.pi, 0.0, r, 10.0, 1.5, 0.0, 0.0)
        errs.append((est.psi_rad - psi + math.pi) % (2 * math.pi) - math.pi)
        raw.append(meas - psi)
        rates.append(est.r_rad_s - r0)
    return np.array(errs[500:]), np.array(raw[500:]), np.array(rates[500:])


def test_heading_noise_is_removed_without_lag():
    r0 = math.radians(2.0)
    err, raw, rate = _turn(15_000, r0)
    assert np.degrees(raw.std()) == pytest.approx(0.5, rel=0.05)
    assert np.degrees(err.std()) < 0.06  # sqrt(k dt / 2) of 0.5 deg is 0.035, plus the gyro's walk
    assert abs(np.degrees(err.mean())) < 0.02  # no lag in a turn (a plain low pass would lag r0 / k = 4 deg)
    assert np.degrees(rate.std()) < 0.015 and abs(np.degrees(rate.mean())) < 0.005  # 0.05 deg/s -> ~0.01


def test_gyro_bias_leaves_bias_over_gain_and_the_wrap_is_seamless():
    bias = math.radians(0.01)
    err, _, _ = _turn(15_000, math.radians(3.0), bias=bias, psi0=3.0)  # crosses +-pi many times
    assert np.degrees(err.mean()) == pytest.approx(np.degrees(bias / P.heading_gain_1_s), abs=0.02)
    assert np.abs(err).max() < math.radians(0.5)


def test_heading_at_carries_the_estimate_on_the_gyro_between_updates_without_changing_it():
    """The heading terminal homing steers the nose by (autopilot.core gives the mission the filter's, not the
    AHRS sample's 0.5 deg of noise): the last estimate carried on the body rates to the tick's time."""
    f = MotionFilter(P)
    assert f.heading_at(0.0, 0.0, 0.0, 0.1) is None  # nothing yet
    rng = np.random.default_rng(2)
    r0 = math.radians(2.0)
    samples, carried = [], []
    for k in range(3000):
        t = k * DT
        truth = r0 * t
        if k > 500:
            h = f.heading_at(t, 0.0, 0.0, r0)
            assert h is not None
            carried.append(h - truth)
        meas = truth + math.radians(0.5) * rng.standard_normal()
        samples.append(meas - truth)
        f.update(t, 0.0, 0.0, meas, 0.0, r0, 10.0, 1.5, 0.0, 0.0)
    assert np.degrees(np.std(samples)) == pytest.approx(0.5, rel=0.1)
    assert np.degrees(np.std(carried)) < 0.06 and abs(np.degrees(np.mean(carried))) < 0.02
    before = f.update(60.0, 0.0, 0.0, 2.0, 0.0, 0.0, 10.0, 1.5, 0.0, 0.0)
    assert f.heading_at(60.1, 0.0, 0.0, 0.5) == pytest.approx(before.psi_rad + 0.05)
    assert f.heading_at(60.1, 0.0, 0.0, 0.5) == f.heading_at(60.1, 0.0, 0.0, 0.5)  # no state changed
    assert f.heading_at(60.0 + 2 * P.max_step_s, 0.0, 0.0, 0.5) is None  # a gap: no estimate


def test_restarts_from_the_measurements_after_a_gap():
    f = MotionFilter(P)
    f.update(0.0, 0.0, 0.1, 0.2, 0.0, 0.0, 5.0, 1.5, 0.1, 0.0)
    est = f.update(0.02, 0.0, 0.1, 0.25, 0.0, 0.0, 5.0, 1.5, 0.1, 0.0)
    assert est.psi_rad == pytest.approx(0.2 + 0.02 * 0.5 * 0.05)  # one step of the filter (at rest)
    est = f.update(5.0, 0.0, -0.1, 1.0, 0.02, 0.01, 7.0, 1.5, 0.3, 0.2)
    assert est == (1.0, -0.1, 7.0, 0.3, 0.2, 0.02, 0.01)


def test_depth_follows_a_dive_from_its_kinematic_rate():
    f = MotionFilter(P)
    rng = np.random.default_rng(3)
    theta = math.radians(-5.0)  # nose down at 1.5 m/s: 0.13 m/s of descent
    errs = []
    for k in range(5000):
        t = k * DT
        z = 5.0 + 1.5 * math.sin(-theta) * t
        est = f.update(t, 0.0, theta, 0.0, 0.0, 0.0, z + 0.02 * rng.standard_normal(), 1.5, 0.0, 0.0)
        errs.append(est.depth_m - z)
    e = np.array(errs[500:])
    assert abs(e.mean()) < 0.003 and e.std() < 0.005


def test_fin_activity_total_variation_and_high_frequency_share():
    t = np.arange(0.0, 100.0, DT)
    slow = np.radians(5.0) * np.sin(2 * math.pi * 0.1 * t)  # 4 A f = 2 deg/s of total variation
    a = fin_activity(t, slow)
    assert a["total_variation_deg_s"] == pytest.approx(2.0, rel=0.01) and a["hf_share"] < 1e-3
    noisy = slow + np.radians(1.0) * np.random.default_rng(2).standard_normal(t.size)
    b = fin_activity(t, noisy)
    assert b["total_variation_deg_s"] > 20.0
    # white noise of 1 deg^2 has 24/25 of its power above 1 Hz (Nyquist 25 Hz); the sine has 12.5 deg^2
    assert b["hf_share"] == pytest.approx(0.96 / 13.5, rel=0.1)
    phases = fin_activity_by_phase(t, np.where(t < 50.0, slow, noisy), [(0.0, "HOMING"), (50.0, "DOCKING")], 100.0)
    assert phases["HOMING"]["hf_share"] < 0.01 < phases["DOCKING"]["hf_share"]
    assert fin_activity(t[:2], slow[:2]) is None


@pytest.mark.slow
@pytest.mark.e2e
def test_default_mission_fins_do_not_chatter():
    """The issue's in-flight figure: the default mission's commanded fins move at most 5 deg/s (total
    variation over the mission; 67.9 and 25.3 deg/s on raw samples)."""
    from benchmarks.inproc import run_scenario
    from configs.scenario import load_scenario

    res = run_scenario(load_scenario(), truth=False)
    assert res["docked"]
    assert res["fin_tv_deg_s"]["rudder"] <= 5.0 and res["fin_tv_deg_s"]["stern"] <= 5.0
